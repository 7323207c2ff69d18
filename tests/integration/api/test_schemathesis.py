"""The API holds to openapi.yaml under generated requests: schemathesis (4.x, its CLI, as a
client would run it) against the app served by uvicorn on loopback, on SQLite and PostgreSQL.

Every operation, all four phases (examples, coverage, fuzzing, stateful over the links it infers),
and the checks below; any failure fails the test with schemathesis' report. It runs twice: with
API keys on, as off loopback, schemathesis holding an admin key (its malformed Authorization
headers must be refused), and with keys off, as on loopback, sending none. The rate and job
limits are off so that the fuzz reaches the operations. The seed is random unless
EXEMPLAR_FUZZ_SEED is set, and is printed (and in the failure message) to replay a run:
``EXEMPLAR_FUZZ_SEED=<seed> pytest tests/integration/api/test_schemathesis.py``.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from tests.integration.api.serving import serve

pytestmark = pytest.mark.slow  # minutes of generated requests per backend

CHECKS = ("not_a_server_error", "status_code_conformance", "content_type_conformance",
          "response_schema_conformance", "negative_data_rejection", "use_after_free",
          "ensure_resource_availability")
CONFIG = Path(__file__).with_name("schemathesis.toml")
MIN_TEST_CASES = 2000  # per backend
MAX_EXAMPLES = int(os.environ.get("EXEMPLAR_FUZZ_MAX_EXAMPLES", "100"))


@pytest.mark.parametrize("auth", ["on", "off"])
def test_schemathesis_finds_no_failure(settings, tmp_path, auth):
    # One worker thread: with two, hypothesis' lambda descriptions (ast.parse in both threads)
    # hit CPython 3.11's "AST constructor recursion depth mismatch" now and then.
    seed = int(os.environ.get("EXEMPLAR_FUZZ_SEED") or random.randrange(2**32))
    print(f"schemathesis seed: {seed} (replay with EXEMPLAR_FUZZ_SEED={seed})")
    report = tmp_path / "schemathesis.json"
    key = _admin_key(settings.database.url)
    env = {"EXEMPLAR_JOB_WAIT_TIMEOUT_S": "0.2",  # no worker runs: ?wait=true must not hang
           "EXEMPLAR_AUTH": auth, "EXEMPLAR_RATE_LIMIT_PER_MINUTE": "0",
           "EXEMPLAR_MAX_ACTIVE_JOBS_PER_KEY": "0"}
    # keys on: schemathesis holds an admin key; keys off: it sends none, as a local user does
    auth_args = ["--header", f"Authorization: Bearer {key}"] if auth == "on" else []
    with serve(settings.database.url, env=env) as server:
        proc = subprocess.run(
            [sys.executable, "-m", "schemathesis.cli", "--config-file", str(CONFIG), "--no-color",
             "run", f"{server.base_url}/openapi.json", "--checks", ",".join(CHECKS),
             *auth_args,
             "--max-examples", str(MAX_EXAMPLES), "--seed", str(seed), "--workers", "1",
             "--request-timeout", "30", "--report", "json", "--report-json-path", str(report)],
            capture_output=True, text=True, timeout=600, cwd=tmp_path)
        server_log = server.log()
    output = proc.stdout + proc.stderr
    context = f"seed {seed}, auth {auth}, backend {settings.database.url.split(':')[0]}\n{output[-12000:]}"
    assert report.exists(), context
    summary = json.loads(report.read_text())
    print(f"schemathesis: {summary['test_cases']['generated']} test cases in "
          f"{summary['running_time']:.0f} s, seed {seed}")
    assert proc.returncode == 0 and summary["exit_code"] == 0, context
    assert summary["complete"] and not summary["failures"] and not summary["errors"], context
    assert summary["operations"]["tested"] == summary["operations"]["total"], context
    assert summary["test_cases"]["generated"] >= MIN_TEST_CASES, context
    assert summary["phases"]["stateful"]["status"] == "success", context
    assert "Traceback" not in server_log, server_log[-8000:]
    assert key not in server_log, "the API key reached the server's log"


def _admin_key(database_url: str) -> str:
    from app.keys.store import create_key
    from app.store.db import make_engine, make_sessionmaker, session_scope

    engine = make_engine(database_url)
    try:
        with session_scope(make_sessionmaker(engine)) as session:
            key, _ = create_key(session, scope="admin", name="schemathesis")
    finally:
        engine.dispose()
    return key
