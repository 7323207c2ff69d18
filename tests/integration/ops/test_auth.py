"""API keys, scopes and rate limits on both databases (app/api/auth.py, app/keys)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.api.auth import auth_required, is_loopback
from app.config import Settings
from app.keys import create_key
from app.main import create_app
from app.services import build_services


@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.3.4.5", True), ("::1", True), ("[::1]", True),
    ("localhost", True), ("0.0.0.0", False), ("::", False), ("192.0.2.2", False),
    ("example.org", False),
])
def test_loopback_hosts_are_recognised(host, loopback):
    assert is_loopback(host) is loopback


def test_auto_is_off_on_loopback_and_on_elsewhere():
    assert auth_required(Settings(server={"host": "127.0.0.1"}, auth={"mode": "auto"})) is False
    assert auth_required(Settings(server={"host": "0.0.0.0"}, auth={"mode": "auto"})) is True
    assert auth_required(Settings(server={"host": "192.0.2.2"}, auth={"mode": "auto"})) is True
    # An app told it is on loopback but reached through another address still asks for keys.
    assert auth_required(Settings(server={"host": "127.0.0.1"}, auth={"mode": "auto"}), "192.0.2.2") is True
    assert auth_required(Settings(server={"host": "127.0.0.1"}, auth={"mode": "auto"}), "testserver") is False
    assert auth_required(Settings(server={"host": "0.0.0.0"}, auth={"mode": "off"})) is False
    assert auth_required(Settings(server={"host": "127.0.0.1"}, auth={"mode": "on"})) is True


@pytest.fixture
def keyed(settings, embedder):
    """An app with auth on, and one key of each scope."""
    settings = settings.override(auth={"mode": "on", "rate_limit_per_minute": 1000,
                                            "max_active_jobs_per_key": 2})
    services = build_services(settings, embedder=embedder)
    with services.sessions() as session:
        keys = {scope: create_key(session, scope=scope, name=f"test {scope}")[0]
                for scope in ("read", "write", "admin")}
    with TestClient(create_app(services=services)) as client:
        yield client, keys
    services.close()


def _bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def test_no_key_is_401_with_a_challenge(keyed):
    client, _ = keyed
    r = client.get("/v1/pools")
    assert r.status_code == 401
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert "API key" in r.json()["detail"]
    for open_path in ("/healthz", "/metrics", "/openapi.json"):
        assert client.get(open_path).status_code == 200, open_path


def test_unknown_and_revoked_keys_are_401(keyed):
    client, keys = keyed
    forged = keys["read"][:-4] + "AAAA"
    assert client.get("/v1/pools", headers=_bearer(forged)).status_code == 401
    assert client.get("/v1/pools", headers=_bearer("not-a-key")).status_code == 401
    key_id = keys["read"].split("_")[1]
    assert client.delete(f"/v1/keys/{key_id}", headers=_bearer(keys["admin"])).status_code == 200
    r = client.get("/v1/pools", headers=_bearer(keys["read"]))
    assert r.status_code == 401 and "revoked" in r.json()["detail"]


def test_read_key_reads_but_cannot_post(keyed):
    client, keys = keyed
    assert client.get("/v1/pools", headers=_bearer(keys["read"])).status_code == 200
    assert client.get("/v1/pools", headers={"X-API-Key": keys["read"]}).status_code == 200
    r = client.post("/v1/pools", json={"name": "p", "domain": "math"}, headers=_bearer(keys["read"]))
    assert r.status_code == 403
    assert "needs 'write'" in r.json()["detail"]
    r = client.post("/v1/pools", json={"name": "p", "domain": "math"}, headers=_bearer(keys["write"]))
    assert r.status_code == 201


def test_only_admin_manages_keys(keyed):
    client, keys = keyed
    assert client.get("/v1/keys", headers=_bearer(keys["write"])).status_code == 403
    r = client.post("/v1/keys", json={"scope": "read", "name": "new"}, headers=_bearer(keys["admin"]))
    assert r.status_code == 201
    new = r.json()
    assert new["key"].startswith("exk_") and new["scope"] == "read"
    listed = client.get("/v1/keys", headers=_bearer(keys["admin"])).json()["items"]
    assert new["id"] in {k["id"] for k in listed}
    assert all("key" not in k for k in listed)
    assert client.get("/v1/pools", headers=_bearer(new["key"])).status_code == 200
    admin_id = next(k["id"] for k in listed if k["scope"] == "admin")
    mine = client.delete(f"/v1/keys/{admin_id}", headers=_bearer(keys["admin"]))
    assert mine.status_code == 409 and mine.json()["field"] == "key_id"
    assert client.get("/v1/keys", headers=_bearer(keys["admin"])).status_code == 200


def test_rate_limit_is_429_with_retry_after(settings, embedder):
    settings = settings.override(auth={"mode": "on", "rate_limit_per_minute": 3})
    services = build_services(settings, embedder=embedder)
    with services.sessions() as session:
        key, _ = create_key(session, scope="read")
        other, _ = create_key(session, scope="read")
    try:
        with TestClient(create_app(services=services)) as client:
            codes = [client.get("/v1/pools", headers=_bearer(key)).status_code for _ in range(4)]
            assert codes == [200, 200, 200, 429]
            r = client.get("/v1/pools", headers=_bearer(key))
            assert r.status_code == 429
            assert 1 <= int(r.headers["retry-after"]) <= 20
            assert "3 requests a minute" in r.json()["detail"]
            # Buckets are per key.
            assert client.get("/v1/pools", headers=_bearer(other)).status_code == 200
    finally:
        services.close()


def test_anonymous_clients_share_a_bucket_by_address(settings, embedder):
    settings = settings.override(auth={"rate_limit_anonymous_per_minute": 2})
    services = build_services(settings, embedder=embedder)
    try:
        with TestClient(create_app(services=services)) as client:
            codes = [client.get("/v1/pools").status_code for _ in range(3)]
            assert codes == [200, 200, 429]
    finally:
        services.close()


def test_a_key_may_have_only_so_many_active_jobs(keyed):
    client, keys = keyed
    body = {"kind": "tabletop", "code": "say('hi')",
            "scene": {"objects": ["red block", "blue bowl"], "seed": 1}}
    headers = _bearer(keys["write"])
    first = [client.post("/v1/execute", json=body, headers=headers) for _ in range(2)]
    assert [r.status_code for r in first] == [202, 202]
    r = client.post("/v1/execute", json=body, headers=headers)
    assert r.status_code == 429
    assert "2 jobs queued or running" in r.json()["detail"]
    # Another key is not held back; cancelling one frees a place.
    assert client.post("/v1/execute", json=body, headers=_bearer(keys["admin"])).status_code == 202
    job_id = first[0].json()["id"]
    assert client.post(f"/v1/jobs/{job_id}/cancel", headers=headers).status_code == 200
    assert client.post("/v1/execute", json=body, headers=headers).status_code == 202
