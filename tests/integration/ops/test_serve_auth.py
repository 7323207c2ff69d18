"""`exemplar serve` the way an operator runs it: keys asked for off loopback, not on it; the
sandbox's isolation printed at start; request ids in the answers and in the JSON logs."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import httpx
import pytest

from tests.integration.api.serving import ROOT, own_non_loopback_ipv4, serve


def _cli(db_url: str, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXEMPLAR_")}
    env.update({"EXEMPLAR_DATABASE_URL": db_url, "PYTHONPATH": str(ROOT)})
    return subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


def test_off_loopback_needs_a_key_and_a_read_key_cannot_post(db_url, settings, tmp_path):
    host = own_non_loopback_ipv4()
    if host is None:
        pytest.skip("this machine has no non-loopback IPv4 address (the auto decision is "
                    "tested in test_auth.py)")
    made = _cli(db_url, "keys", "create", "--scope", "read", "--name", "ci")
    assert made.returncode == 0, made.stderr
    key = made.stdout.strip()
    assert key.startswith("exk_") and "shown only now" in made.stderr
    with serve(db_url, host=host, operator=True, log_path=tmp_path / "serve.log") as served:
        base = served.base_url
        r = httpx.get(f"{base}/v1/pools")
        assert r.status_code == 401 and "API key" in r.json()["detail"]
        assert httpx.get(f"{base}/readyz").status_code in (200, 503)  # open either way
        auth = {"Authorization": f"Bearer {key}"}
        assert httpx.get(f"{base}/v1/pools", headers=auth).status_code == 200
        r = httpx.post(f"{base}/v1/pools", json={"name": "x", "domain": "math"}, headers=auth)
        assert r.status_code == 403
    log = (tmp_path / "serve.log").read_text()
    assert "API keys on" in log
    assert key not in log and key.split("_", 2)[2] not in log

    listed = _cli(db_url, "keys", "list")
    assert listed.returncode == 0 and "read" in listed.stdout and key not in listed.stdout
    key_id = key.split("_")[1]
    assert _cli(db_url, "keys", "revoke", key_id).returncode == 0
    assert key_id not in _cli(db_url, "keys", "list").stdout


def test_loopback_serves_without_keys_and_says_how_isolated(db_url, settings, tmp_path):
    with serve(db_url, host="127.0.0.1", operator=True, log_path=tmp_path / "serve.log") as served:
        base = served.base_url
        assert httpx.get(f"{base}/v1/pools").status_code == 200
        r = httpx.get(f"{base}/v1/pools", headers={"X-Request-ID": "client-id-1"})
        assert r.headers["x-request-id"] == "client-id-1"
        r = httpx.get(f"{base}/v1/pools", headers={"X-Request-ID": "bad id <script>"})
        generated = r.headers["x-request-id"]
        assert generated != "bad id <script>" and len(generated) == 32
    log = (tmp_path / "serve.log").read_text()
    assert "sandbox isolation: " in log
    if "bubblewrap is missing" in log:
        assert "apt-get install -y bubblewrap" in log
    assert "API keys off" in log
    access = [json.loads(line) for line in log.splitlines()
              if line.startswith("{") and '"exemplar.access"' in line]
    mine = [a for a in access if a.get("request_id") == "client-id-1"]
    assert mine and mine[0]["route"] == "/v1/pools" and mine[0]["status"] == 200
