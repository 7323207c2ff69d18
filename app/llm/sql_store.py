"""`LLMStore` on the database: `llm_cache` (completions by key) and `llm_calls` (accounting)."""

from __future__ import annotations

import json
from typing import Any

from sqlalchemy import case, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from app.llm.store import CachedCompletion, CallRecord, RoleUsage, UsageSummary
from app.store.models import LlmCacheEntry, LlmCall


class SqlLLMStore:
    """Shared by every replica and worker on the same database; each method is one short
    transaction, so it is safe from any thread."""

    def __init__(self, session_factory: sessionmaker[Session]):
        self._sessions = session_factory

    def cache_get(self, key: str) -> CachedCompletion | None:
        with self._sessions() as session:
            row = session.get(LlmCacheEntry, key)
            if row is None:
                return None
            session.execute(update(LlmCacheEntry).where(LlmCacheEntry.key == key).values(hits=LlmCacheEntry.hits + 1))
            session.commit()
            r = row.response or {}
            return CachedCompletion(
                text=str(r.get("text", "")),
                finish_reason=r.get("finish_reason"),
                prompt_tokens=int(r.get("prompt_tokens", 0)),
                completion_tokens=int(r.get("completion_tokens", 0)),
            )

    def cache_put(
        self,
        key: str,
        model: str,
        entry: CachedCompletion,
        *,
        role: str | None = None,
        prompt: Any = "",
        params: dict[str, Any] | None = None,
    ) -> None:
        text = prompt if isinstance(prompt, str) else json.dumps(prompt, ensure_ascii=False)
        row = LlmCacheEntry(
            key=key,
            model=model,
            role=role,
            prompt=text,
            params=params or {},
            response={
                "text": entry.text,
                "finish_reason": entry.finish_reason,
                "prompt_tokens": entry.prompt_tokens,
                "completion_tokens": entry.completion_tokens,
            },
            hits=0,
        )
        with self._sessions() as session:
            session.add(row)
            try:
                session.commit()
            except IntegrityError:  # another process cached the same key first: same answer
                session.rollback()

    def record(self, call: CallRecord) -> None:
        with self._sessions() as session:
            session.add(
                LlmCall(
                    role=call.role[:40],
                    model=call.model[:200],
                    prompt_tokens=call.prompt_tokens,
                    completion_tokens=call.completion_tokens,
                    latency_ms=call.latency_ms,
                    cached=call.cached,
                    cache_key=call.cache_key,
                    kind=call.kind,
                    ok=call.ok,
                    error=call.error,
                    tag=call.tag[:100] if call.tag else None,
                )
            )
            session.commit()

    def usage(self, *, tag: str | None = None) -> UsageSummary:
        failed = case((LlmCall.ok.is_(False), 1), else_=0)
        hit = case(((LlmCall.ok.is_(True)) & (LlmCall.cached.is_(True)), 1), else_=0)
        miss = case(((LlmCall.ok.is_(True)) & (LlmCall.cached.is_(False)), 1), else_=0)
        query = select(
            LlmCall.role,
            func.count(),
            func.sum(hit),
            func.sum(miss),
            func.sum(failed),
            func.sum(LlmCall.prompt_tokens),
            func.sum(LlmCall.completion_tokens),
            func.sum(LlmCall.latency_ms),
        ).group_by(LlmCall.role)
        if tag is not None:
            query = query.where(LlmCall.tag == tag)
        summary = UsageSummary()
        with self._sessions() as session:
            for role, calls, hits, misses, errors, p_tok, c_tok, lat in session.execute(query):
                summary.roles[role] = RoleUsage(
                    role=role,
                    calls=int(calls),
                    cache_hits=int(hits or 0),
                    cache_misses=int(misses or 0),
                    errors=int(errors or 0),
                    prompt_tokens=int(p_tok or 0),
                    completion_tokens=int(c_tok or 0),
                    latency_ms=float(lat or 0.0),
                )
        return summary
