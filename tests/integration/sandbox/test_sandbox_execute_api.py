"""POST /v1/execute through the real app, with a real sandbox pool."""

import threading

import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    db = tmp_path_factory.mktemp("execute") / "exemplar.db"
    app = create_app(Settings(database={"url": f"sqlite:///{db}"},
                              sandbox={"workers": 2, "timeout_max_s": 30}))
    client = TestClient(app)  # no lifespan needed: the sandbox starts on first use
    yield client
    app.state.services.close()


def test_program_result_and_correct_verdict(client):
    body = {"kind": "python", "code": "eggs = 16 - 3 - 4\nans = eggs * 2", "expected": 18}
    resp = client.post("/v1/execute", json=body)
    assert resp.status_code == 200
    out = resp.json()
    assert out["ans"] == 18.0 and out["error"] is None and out["correct"] is True
    assert out["stdout"] == "" and out["duration_ms"] >= 0


def test_correct_is_absent_without_expected_and_false_when_wrong(client):
    out = client.post("/v1/execute", json={"code": "ans = 12"}).json()
    assert "correct" not in out
    assert client.post("/v1/execute", json={"code": "ans = 12", "expected": 13}).json()[
        "correct"] is False
    svamp = {"code": "ans = 3 - 8", "expected": 5, "use_abs": True}
    assert client.post("/v1/execute", json=svamp).json()["correct"] is True


def test_failing_program_is_a_200_with_the_error(client):
    resp = client.post("/v1/execute", json={"code": "x = 1\ny = x / 0", "expected": 1})
    assert resp.status_code == 200
    out = resp.json()
    assert out["error"] == {"type": "ZeroDivisionError", "message": "division by zero", "line": 2}
    assert out["ans"] is None and out["correct"] is False


def test_killed_program_is_a_200_with_the_error(client):
    resp = client.post("/v1/execute", json={"code": "while True:\n    pass", "timeout_s": 1})
    assert resp.status_code == 200
    assert resp.json()["error"]["type"] == "Timeout"


def test_non_finite_answers_are_valid_json(client):
    out = client.post("/v1/execute", json={"code": "ans = float('inf')"}).json()
    assert out["ans"] == "inf"


def test_unencodable_output_is_still_a_200(client):
    resp = client.post("/v1/execute", json={"code": "s = chr(0xDCFF)\nprint(s)\nans = s\nraise ValueError(s)"})
    assert resp.status_code == 200
    assert resp.json()["stdout"] == "\ufffd\n"
    assert resp.json()["error"]["message"] == "\ufffd"


@pytest.mark.parametrize(
    ("body", "field"),
    [({"code": "ans = 1", "kind": "ruby"}, "kind"), ({"code": ""}, "code"),
     ({"code": "ans = 1", "timeout_s": 0}, "timeout_s"), ({}, "code"),
     ({"code": "ans = 1", "surprise": 1}, "surprise")],
)
def test_bad_requests_are_4xx_naming_the_field(client, body, field):
    resp = client.post("/v1/execute", json=body)
    assert resp.status_code == 422
    assert field in resp.json()["detail"]


def test_timeout_above_the_maximum_is_refused(client):
    resp = client.post("/v1/execute", json={"code": "ans = 1", "timeout_s": 31})
    assert resp.status_code == 422
    assert "timeout_s" in resp.json()["detail"]


def test_api_keeps_answering_while_a_hostile_program_runs(client):
    started = threading.Event()
    slow = {}

    def run_hostile():
        started.set()
        slow["resp"] = client.post("/v1/execute",
                                   json={"code": "while True:\n    pass", "timeout_s": 20})

    thread = threading.Thread(target=run_hostile)
    thread.start()
    started.wait()
    try:
        assert client.get("/healthz").status_code == 200
        out = client.post("/v1/execute", json={"code": "ans = 6 * 7"}).json()
        assert out["ans"] == 42.0
        assert thread.is_alive()  # the hostile program is still running
    finally:
        thread.join()
    assert slow["resp"].status_code == 200
    assert slow["resp"].json()["error"]["type"] == "Timeout"


def test_readiness_reports_the_sandbox_isolation(client):
    check = client.app.state.services.readiness()["sandbox"]
    assert check["ok"] is True
    assert check["level"] in ("namespaces+seccomp", "namespaces", "seccomp", "rlimits")
