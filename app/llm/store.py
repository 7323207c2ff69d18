"""Where the LLM layer keeps its completion cache and its per-call token accounting.

`LLMStore` is the small interface the service uses; `MemoryLLMStore` keeps everything in
this process (tests, benchmarks), `SqlLLMStore` (app/llm/sql_store.py) uses the `llm_cache`
and `llm_calls` tables so every replica and worker shares one cache and reports sum one log.

Accounting rule: a call record's tokens are what the endpoint actually processed, so a cache
hit is recorded with `cached=True` and zero tokens; summing `prompt_tokens` over records gives
the cost, and `hits / (hits + misses)` the cache's worth.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True)
class CachedCompletion:
    text: str
    finish_reason: str | None
    prompt_tokens: int
    completion_tokens: int


@dataclass(frozen=True)
class CallRecord:
    """One LLM call as the reports see it."""

    role: str
    model: str
    kind: str  # "completion" | "chat"
    prompt_tokens: int
    completion_tokens: int
    latency_ms: float
    cached: bool
    cache_key: str | None = None
    ok: bool = True
    error: str | None = None
    tag: str | None = None


@dataclass
class RoleUsage:
    """Sums over the calls of one role."""

    role: str
    calls: int = 0
    cache_hits: int = 0
    cache_misses: int = 0
    errors: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    latency_ms: float = 0.0

    def add(self, call: CallRecord) -> None:
        self.calls += 1
        self.errors += 0 if call.ok else 1
        if call.ok:
            if call.cached:
                self.cache_hits += 1
            else:
                self.cache_misses += 1
        self.prompt_tokens += call.prompt_tokens
        self.completion_tokens += call.completion_tokens
        self.latency_ms += call.latency_ms


@dataclass
class UsageSummary:
    roles: dict[str, RoleUsage] = field(default_factory=dict)

    @classmethod
    def of(cls, calls: Iterable[CallRecord]) -> UsageSummary:
        summary = cls()
        for call in calls:
            summary.roles.setdefault(call.role, RoleUsage(call.role)).add(call)
        return summary

    @property
    def total(self) -> RoleUsage:
        total = RoleUsage("*")
        for usage in self.roles.values():
            for name in ("calls", "cache_hits", "cache_misses", "errors", "prompt_tokens",
                         "completion_tokens", "latency_ms"):  # fmt: skip
                setattr(total, name, getattr(total, name) + getattr(usage, name))
        return total

    def as_dict(self) -> dict[str, Any]:
        return {
            "total": asdict(self.total),
            "roles": [asdict(self.roles[name]) for name in sorted(self.roles)],
        }


class LLMStore(Protocol):
    def cache_get(self, key: str) -> CachedCompletion | None: ...

    def cache_put(
        self,
        key: str,
        model: str,
        entry: CachedCompletion,
        *,
        role: str | None = None,
        prompt: Any = "",
        params: dict[str, Any] | None = None,
    ) -> None: ...

    def record(self, call: CallRecord) -> None: ...

    def usage(self, *, tag: str | None = None) -> UsageSummary: ...


def cache_key(model: str, kind: str, prompt: Any, params: dict[str, Any]) -> str:
    """sha256 of (model, endpoint kind, prompt or messages, sampling parameters), canonical JSON."""
    canonical = json.dumps(
        {"model": model, "kind": kind, "prompt": prompt, "params": params},
        sort_keys=True,
        ensure_ascii=False,
        separators=(",", ":"),
    )
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


class MemoryLLMStore:
    """Process-local store: a dict cache and a list of call records."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cache: dict[str, CachedCompletion] = {}
        self.calls: list[CallRecord] = []

    def cache_get(self, key: str) -> CachedCompletion | None:
        with self._lock:
            return self._cache.get(key)

    def cache_put(self, key: str, model: str, entry: CachedCompletion, **_details: Any) -> None:
        with self._lock:
            self._cache[key] = entry

    def record(self, call: CallRecord) -> None:
        with self._lock:
            self.calls.append(call)

    def usage(self, *, tag: str | None = None) -> UsageSummary:
        with self._lock:
            calls = [c for c in self.calls if tag is None or c.tag == tag]
        return UsageSummary.of(calls)
