"""Keys never in URLs nor in the access log; failed keys rate limited per client address; and
X-Forwarded-For believed only from EXEMPLAR_TRUSTED_PROXIES, so it cannot pick a client's
rate-limit bucket. Against `exemplar serve` (its uvicorn options and its logging), SQLite."""

from __future__ import annotations

import secrets

import httpx
import pytest

from app.store.migrate import upgrade
from tests.integration.api.security.attack import bearer, error, exemplar_serve, new_key


@pytest.fixture
def db(tmp_path):
    url = f"sqlite:///{tmp_path / 'exemplar.db'}"
    upgrade(url)
    return url


def _secret(key: str) -> str:
    return key.split("_", 2)[2]


def test_a_key_in_a_url_is_refused_never_revokes_and_never_reaches_the_log(db):
    mine, other = new_key(db), new_key(db, name="other")
    with exemplar_serve(db, EXEMPLAR_AUTH="on", EXEMPLAR_LOG_LEVEL="INFO") as server:
        with httpx.Client(base_url=server.base_url, timeout=30, headers=bearer(mine)) as api:
            # The report's attack: the whole key as the path revoked the caller's own key.
            assert "never in a URL" in error(api.delete(f"/v1/keys/{mine}"), 400)
            assert "never in a URL" in error(api.delete(f"/v1/keys/{other}"), 400)
            assert error(api.get("/v1/pools", params={"api_key": mine}), 400)
            assert api.get("/v1/keys").status_code == 200  # mine still works
            assert api.get("/v1/pools", headers=bearer(other)).status_code == 200
            # Anything but a 12-hex-digit id is not a key id.
            assert error(api.delete(f"/v1/keys/exk_{other.split('_')[1]}"), 422)
            # By its id, the other key is revoked as before; its own id is a 409.
            assert api.delete(f"/v1/keys/{other.split('_')[1]}").status_code == 200
            assert error(api.delete(f"/v1/keys/{mine.split('_')[1]}"), 409)
            assert api.get("/v1/pools", headers=bearer(other)).status_code == 401
        log = server.log()
    assert "/v1/keys/" in log  # the access log did write those requests
    assert f"exk_{mine.split('_')[1]}_<redacted>" in log
    for key in (mine, other):
        assert _secret(key) not in log


def test_failed_keys_are_rate_limited_per_client_address(db):
    good = new_key(db, scope="read")
    with exemplar_serve(db, EXEMPLAR_AUTH="on",
                        EXEMPLAR_RATE_LIMIT_FAILED_AUTH_PER_MINUTE="4") as server:
        with httpx.Client(base_url=server.base_url, timeout=30) as api:
            assert api.get("/v1/pools", headers=bearer(good)).status_code == 200
            codes = []
            for _ in range(8):
                guess = f"exk_{secrets.token_hex(6)}_{secrets.token_urlsafe(32)}"
                r = api.get("/v1/pools", headers=bearer(guess))
                codes.append(r.status_code)
            assert codes == [401] * 4 + [429] * 4
            assert int(r.headers["retry-after"]) >= 1
            assert "invalid API keys" in error(r, 429)
            # Malformed keys and the X-API-Key header count the same.
            assert api.get("/v1/pools", headers={"X-API-Key": "nope"}).status_code == 429
            # Spoofed X-Forwarded-For does not open a new bucket (no trusted proxy).
            r = api.get("/v1/pools", headers={**bearer("exk_x"), "X-Forwarded-For": "203.0.113.9"})
            assert r.status_code == 429


def _codes(base_url: str, headers: list[dict[str, str]]) -> list[int]:
    with httpx.Client(base_url=base_url, timeout=30) as api:
        return [api.get("/v1/pools", headers=h).status_code for h in headers]


def test_x_forwarded_for_cannot_defeat_the_anonymous_rate_limit(db):
    spoofed = [{"X-Forwarded-For": f"198.51.100.{i}"} for i in range(1, 7)]
    with exemplar_serve(db, EXEMPLAR_RATE_LIMIT_ANONYMOUS_PER_MINUTE="3") as server:
        # uvicorn's default trusts proxy headers from 127.0.0.1: each spoofed address was a
        # new client with a full bucket. Now the TCP peer is the client.
        assert _codes(server.base_url, spoofed) == [200, 200, 200, 429, 429, 429]
        assert _codes(server.base_url, [{"Forwarded": "for=198.51.100.99"}]) == [429]


def test_trusted_proxies_are_believed(db):
    with exemplar_serve(db, EXEMPLAR_RATE_LIMIT_ANONYMOUS_PER_MINUTE="2",
                        EXEMPLAR_TRUSTED_PROXIES="127.0.0.1") as server:
        # Behind a configured proxy, each client address has its own bucket...
        one, two = {"X-Forwarded-For": "198.51.100.1"}, {"X-Forwarded-For": "198.51.100.2"}
        assert _codes(server.base_url, [one, one, one, two, two, two]) == [200, 200, 429,
                                                                          200, 200, 429]
        assert "proxy headers trusted from 127.0.0.1" in server.log()


def test_an_untrusted_proxy_setting_is_refused_at_start():
    from app.config import Settings

    with pytest.raises(ValueError, match="EXEMPLAR_TRUSTED_PROXIES"):
        Settings(auth={"trusted_proxies": "10.0.0.1, not-an-address"})
    assert Settings(auth={"trusted_proxies": "10.0.0.0/8,::1"}).auth.trusted_proxies == "10.0.0.0/8,::1"
