"""API keys, kept as hashes.

A key reads ``exk_<id>_<secret>``: `id` (12 hex digits) is the row's primary key and appears in
listings and logs; `secret` is 32 random bytes (urlsafe base64). The database keeps the key's
SHA-256 only. A slow password hash (bcrypt, argon2) buys nothing here: the secret has 256 bits of
entropy, so the hash cannot be reversed by guessing, and verifying stays cheap enough for every
request.

Scopes nest: ``read`` (GET and HEAD), ``write`` (read, and POST/PUT/PATCH/DELETE on resources),
``admin`` (write, and key management).

    key, info = create_key(session, scope="read", name="dashboard")    # show `key` once
    KeyVerifier(sessions).verify(key)                                  # -> ApiKeyInfo | None
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
import threading
import time
from dataclasses import dataclass
from datetime import datetime
from typing import Literal

from sqlalchemy import select, update
from sqlalchemy.orm import Session, sessionmaker

from app.core.clock import as_utc, utcnow
from app.errors import InvalidInput, NotFound
from app.store.models import ApiKey

Scope = Literal["read", "write", "admin"]
SCOPES: tuple[str, ...] = ("read", "write", "admin")
PREFIX = "exk_"
_KEY = re.compile(r"exk_([0-9a-f]{12})_[A-Za-z0-9_-]{43}")
# Anything that looks like a key's secret part in free text (a URL, a log line).
_KEY_IN_TEXT = re.compile(r"(exk_[0-9a-f]{12}_)[A-Za-z0-9_-]{16,}")
MISS = object()  # verify_cached: the answer needs the database
# How long a process trusts what it looked up: a key revoked elsewhere stops working this soon.
CACHE_S = 5.0


@dataclass(frozen=True)
class ApiKeyInfo:
    id: str
    name: str
    scope: str
    created_at: datetime | None
    revoked_at: datetime | None = None

    @property
    def active(self) -> bool:
        return self.revoked_at is None


def scope_allows(have: str, need: str) -> bool:
    """Whether a key of scope `have` may do what needs scope `need` (scopes nest)."""
    return SCOPES.index(have) >= SCOPES.index(need)


def holds_key(text: str) -> bool:
    """Whether `text` holds what looks like a whole key (its secret part, not only the id).

    >>> holds_key("/v1/keys/exk_0123456789ab_" + "A" * 43), holds_key("/v1/keys/0123456789ab")
    (True, False)
    """
    return _KEY_IN_TEXT.search(text) is not None


def redact_keys(text: str) -> str:
    """`text` with each key's secret part replaced: ``exk_<id>_<redacted>``.

    >>> redact_keys("/v1/keys/exk_0123456789ab_" + "A" * 43)
    '/v1/keys/exk_0123456789ab_<redacted>'
    """
    return _KEY_IN_TEXT.sub(r"\1<redacted>", text)


def _hash(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def _info(row: ApiKey) -> ApiKeyInfo:
    return ApiKeyInfo(row.id, row.name, row.scope, as_utc(row.created_at), as_utc(row.revoked_at))


def create_key(session: Session, *, scope: str, name: str = "") -> tuple[str, ApiKeyInfo]:
    """A new key (the only time its text exists) and what is stored of it. Commits."""
    if scope not in SCOPES:
        raise InvalidInput(f"scope must be one of {', '.join(SCOPES)}", field="scope")
    key_id = secrets.token_hex(6)
    key = f"{PREFIX}{key_id}_{secrets.token_urlsafe(32)}"
    row = ApiKey(id=key_id, name=name, scope=scope, key_hash=_hash(key),
                 created_at=utcnow())
    session.add(row)
    session.commit()
    return key, _info(row)


def list_keys(session: Session, *, include_revoked: bool = False) -> list[ApiKeyInfo]:
    stmt = select(ApiKey).order_by(ApiKey.created_at, ApiKey.id)
    if not include_revoked:
        stmt = stmt.where(ApiKey.revoked_at.is_(None))
    return [_info(row) for row in session.scalars(stmt)]


def revoke_key(session: Session, key_id: str) -> ApiKeyInfo:
    """Revoke a key by its id (or the whole key); revoking twice is harmless. Commits."""
    match = _KEY.fullmatch(key_id)
    key_id = match.group(1) if match else key_id
    row = session.get(ApiKey, key_id)
    if row is None:
        raise NotFound(f"no API key {key_id!r}; `exemplar keys list` shows the ids", field="key_id")
    if row.revoked_at is None:
        session.execute(update(ApiKey).where(ApiKey.id == key_id)
                        .values(revoked_at=utcnow()))
        session.commit()
        session.refresh(row)
    return _info(row)


class KeyVerifier:
    """Checks presented keys against the database, remembering each answer for `CACHE_S`."""

    def __init__(self, sessions: sessionmaker[Session], *, cache_s: float = CACHE_S) -> None:
        self.sessions = sessions
        self.cache_s = cache_s
        self._cache: dict[str, tuple[float, str | None, ApiKeyInfo | None]] = {}
        self._lock = threading.Lock()

    def verify_cached(self, key: str) -> ApiKeyInfo | None | object:
        """`verify` without I/O: its answer, or MISS when that needs a database lookup."""
        return self.verify(key, lookup=False)

    def verify(self, key: str, *, lookup: bool = True) -> ApiKeyInfo | None | object:
        """The key's record when the key is well formed, known and not revoked; else None."""
        match = _KEY.fullmatch(key.strip())
        if match is None:
            return None
        key_id = match.group(1)
        now = time.monotonic()
        with self._lock:
            cached = self._cache.get(key_id)
        if cached is None or now - cached[0] > self.cache_s:
            if not lookup:
                return MISS
            with self.sessions() as session:
                row = session.get(ApiKey, key_id)
                cached = (now, row.key_hash if row else None, _info(row) if row else None)
            with self._lock:
                if len(self._cache) > 10_000:
                    self._cache.clear()
                self._cache[key_id] = cached
        _, stored_hash, info = cached
        if stored_hash is None or info is None or not info.active:
            return None
        return info if hmac.compare_digest(stored_hash, _hash(key.strip())) else None

    def forget(self, key_id: str) -> None:
        with self._lock:
            self._cache.pop(key_id, None)
