"""Handler registry, job context and request validation: pure logic."""

from __future__ import annotations

import pytest

from app.jobs import registry
from app.jobs.registry import JobCancelled, JobContext, get_handler, register_handler


def test_registered_handler_is_found_by_kind():
    @register_handler("unit-echo")
    def echo(ctx):
        return {"echo": ctx.payload}

    assert "unit-echo" in registry.registered_kinds()
    assert get_handler("unit-echo") is echo


def test_handler_named_by_import_path_is_imported_on_first_use():
    register_handler("unit-path", "json:dumps")
    import json

    assert get_handler("unit-path") is json.dumps


def test_unknown_kind_raises_key_error():
    with pytest.raises(KeyError):
        get_handler("no-such-kind")


def test_tabletop_and_augment_are_the_services_kinds():
    from app.job_kinds import register_job_kinds

    register_job_kinds()
    assert {"tabletop", "augment"} <= set(registry.registered_kinds())
    assert get_handler("tabletop").__module__ == "app.tabletop.jobs"


def test_context_raises_once_cancelled_and_reports_progress():
    seen = []
    ctx = JobContext(job_id="j", kind="k", payload={}, attempt=1, worker_id="w",
                     _report=seen.append)
    ctx.raise_if_cancelled()
    ctx.report_progress({"done": 1})
    ctx.cancel_event.set()
    with pytest.raises(JobCancelled):
        ctx.raise_if_cancelled()
    assert seen == [{"done": 1}] and ctx.cancelled
