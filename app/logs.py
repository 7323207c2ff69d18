"""Log set-up for the API and the worker: JSON lines (EXEMPLAR_LOG_FORMAT=json, the default) or
plain text, each record carrying the request id and API key id of the work it belongs to
(app/context.py). A record's `extra` fields (job_id, route, status, ...) become JSON keys.

    configure_logging(settings)                  # once, at process start
    log.info("job done", extra={"job_id": job_id})
    # {"ts": "...", "level": "INFO", "logger": "exemplar.worker", "message": "job done",
    #  "request_id": "9f0c...", "job_id": "..."}

API keys never reach a record: the API reads them from headers only, and logs no headers.

Every process `make run` starts logs this way: the API, the workers and the embedded LLM server
(app/llm/serve_embedded.py). Lines that come per request and say nothing new (httpx's line per
LLM call, the access log of the LLM server, which /readyz polls) show only at DEBUG.
"""

from __future__ import annotations

import json
import logging
import sys
from datetime import UTC, datetime
from typing import Any

from app import context

# Attributes every LogRecord has; anything else on a record came from `extra`.
_STANDARD = set(vars(logging.makeLogRecord({}))) | {"message", "asctime", "taskName"}
_DROPPED = {"color_message"}  # uvicorn's copy of the message with terminal colour codes


class ContextFilter(logging.Filter):
    """Adds request_id and key_id (None outside a request or job) to every record."""

    def filter(self, record: logging.LogRecord) -> bool:
        if not hasattr(record, "request_id"):
            record.request_id = context.current_request_id.get()
        if not hasattr(record, "key_id"):
            record.key_id = context.current_key_id.get()
        return True


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(
                timespec="milliseconds"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        for name, value in vars(record).items():
            if name not in _STANDARD and name not in _DROPPED and value is not None:
                entry[name] = value
        if record.exc_info:
            entry["exc_info"] = self.formatException(record.exc_info)
        return json.dumps(entry, default=str, ensure_ascii=False)


class TextFormatter(logging.Formatter):
    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        line = super().format(record)
        rid = getattr(record, "request_id", None)
        return f"{line} [request_id={rid}]" if rid else line


def configure_logging(log_format: str = "json", level: str = "INFO") -> None:
    """Send every logger (uvicorn's too) to stderr in `log_format`; idempotent."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonFormatter() if log_format == "json" else TextFormatter())
    handler.addFilter(ContextFilter())
    root = logging.getLogger()
    for old in list(root.handlers):
        if getattr(old, "_exemplar", False):
            root.removeHandler(old)
    handler._exemplar = True  # type: ignore[attr-defined]
    root.addHandler(handler)
    root.setLevel(level.upper())
    for name in ("uvicorn", "uvicorn.error", "uvicorn.access"):
        logger = logging.getLogger(name)
        logger.handlers.clear()
        logger.propagate = True
    chatty = logging.DEBUG if root.level <= logging.DEBUG else logging.WARNING
    for name in CHATTY_LOGGERS:
        logging.getLogger(name).setLevel(chatty)


# A record per HTTP request made or served: useful when debugging, noise otherwise.
CHATTY_LOGGERS = ("httpx", "httpcore", "uvicorn.access", "urllib3", "sentence_transformers")
