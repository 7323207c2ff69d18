"""The owned-process attacks through POST /v1/execute, as a client sends them: a server on
loopback with one warm parent per math pool, the real sandbox, two API keys (a thief and a
victim), and plain HTTP."""

from __future__ import annotations

import json
import threading
import time
import uuid

import httpx
import owned_process as attacks
import pytest
import uvicorn

from app.config import Settings
from app.main import create_app
from app.sandbox import isolation

pytestmark = pytest.mark.skipif(isolation.bubblewrap_works() is None,
                                reason="the OS boundary under test is bubblewrap's")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    db = tmp_path_factory.mktemp("owned") / "exemplar.db"
    app = create_app(Settings(database={"url": f"sqlite:///{db}"},
                              sandbox={"workers": 1, "timeout_max_s": 30}))
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="on")
    srv = uvicorn.Server(config)
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 300
    while not srv.started:
        assert thread.is_alive() and time.monotonic() < deadline, "the server did not start"
        time.sleep(0.02)
    port = srv.servers[0].sockets[0].getsockname()[1]
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as client:
        yield client
    srv.should_exit = True
    thread.join(timeout=30)
    app.state.services.close()


def _execute(client: httpx.Client, code: str, **extra) -> dict:
    response = client.post("/v1/execute", json={"code": code, "timeout_s": 20, **extra})
    assert response.status_code == 200, response.text
    return response.json()


def test_a_thief_run_reads_nothing_of_the_next_clients_program(server):
    forged = _execute(server, attacks.FORGE_AND_LINGER, timeout_s=5)
    assert forged["ans"] == "forged early"
    secret = f"SECRET-{uuid.uuid4().hex}"
    victim = _execute(server, attacks.victim(secret), expected=len(secret) * 3)
    assert victim["correct"] is True
    seen = json.loads(_execute(server, attacks.COLLECT)["ans"])
    for pid, info in seen["seen"].items():
        assert info["secret"] != "found" and info["loot"] != "found", (pid, info)
        assert "app.sandbox.warm" in info["cmd"], f"an earlier run's process lives on: {info}"
    assert seen["own_secret"] == "absent"


def test_a_forged_result_is_capped_and_normalised_by_the_host(server):
    flood = _execute(server, attacks.huge_stdout(1_000_000))
    assert flood["error"]["type"] == "OutputLimitExceeded" and len(flood["stdout"]) <= 65_536
    raw = _execute(server, attacks.RAW_ANSWERS, expected=42)
    assert raw["ans"] == 42.0 and raw["correct"] is True
    nan = _execute(server, attacks.NAN_ANSWER)
    assert nan["ans"] == "nan" and nan["error"] is None


def test_the_sandbox_survives_attacks_on_its_parent(server):
    for code in (attacks.KILL_PARENT, attacks.DEEP_FRAME, attacks.SYSV_SHM):
        _execute(server, code)
    after = _execute(server, "ans = 6 * 7", expected=42)
    assert after["correct"] is True and after["error"] is None
    shm = json.loads(_execute(server, attacks.SYSV_SHM)["ans"])
    assert all(shm_id == -1 for shm_id, _ in shm["shm"])


def test_a_sleeping_run_is_stopped_at_its_timeout(server):
    started = time.monotonic()
    out = _execute(server, attacks.ESCAPE + "real_import('time').sleep(3600)", timeout_s=1)
    assert out["error"]["type"] == "Timeout" and time.monotonic() - started < 10
