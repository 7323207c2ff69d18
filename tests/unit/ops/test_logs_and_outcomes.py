"""JSON log records carry the request context; sandbox errors map to their metric outcome."""

from __future__ import annotations

import json
import logging

from app.context import accept_request_id, bound
from app.logs import ContextFilter, JsonFormatter
from app.metrics import sandbox_outcome


def _format(record: logging.LogRecord) -> dict:
    ContextFilter().filter(record)
    return json.loads(JsonFormatter().format(record))


def test_json_record_has_request_id_key_id_and_extra():
    with bound(request_id="r-1", key_id="abc123def456"):
        record = logging.makeLogRecord({"name": "exemplar.x", "levelname": "INFO", "msg": "hi %s",
                                        "args": ("there",), "job_id": "j-1"})
        line = _format(record)
    assert line["message"] == "hi there" and line["logger"] == "exemplar.x"
    assert line["request_id"] == "r-1" and line["key_id"] == "abc123def456"
    assert line["job_id"] == "j-1" and line["ts"].endswith("+00:00")


def test_outside_a_request_there_is_no_request_id():
    line = _format(logging.makeLogRecord({"msg": "idle"}))
    assert "request_id" not in line


def test_only_well_formed_client_request_ids_are_kept():
    assert accept_request_id("abc-123_x.y:z") == "abc-123_x.y:z"
    for bad in ("", None, "has space", "x" * 101, "new\nline"):
        assert accept_request_id(bad) != bad


def test_sandbox_outcomes():
    assert [sandbox_outcome(t) for t in (None, "Timeout", "Killed", "OutputLimitExceeded",
                                         "SandboxViolation", "ZeroDivisionError", "Crashed")] == [
        "ok", "timeout", "killed", "killed", "violation", "error", "error"]
