"""API keys: create, list, revoke and verify them (`exemplar keys ...`, /v1/keys, app/api/auth.py)."""

from app.keys.store import (
    SCOPES,
    ApiKeyInfo,
    KeyVerifier,
    create_key,
    list_keys,
    revoke_key,
    scope_allows,
)

__all__ = ["SCOPES", "ApiKeyInfo", "KeyVerifier", "create_key", "list_keys", "revoke_key",
           "scope_allows"]
