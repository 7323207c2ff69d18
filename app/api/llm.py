"""/v1/llm/stats: which LLM the service uses, its cache, and the tokens spent by role."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field
from sqlalchemy import func, select

from app.api.bodies import BoundedJSONRoute
from app.api.deps import ServicesDep
from app.llm.sql_store import SqlLLMStore
from app.store.models import LlmCacheEntry

router = APIRouter(prefix="/v1/llm", tags=["llm"], route_class=BoundedJSONRoute)


class RoleUsageOut(BaseModel):
    role: str = Field(description="The call's role, e.g. code_generation, concept_extraction; '*' for the total")
    calls: int
    cache_hits: int
    cache_misses: int
    errors: int
    prompt_tokens: int = Field(description="Tokens the endpoint processed (cache hits count 0)")
    completion_tokens: int
    latency_ms: float = Field(description="Sum of call latencies")


class CacheOut(BaseModel):
    entries: int = Field(description="Completions stored in llm_cache")
    hits: int = Field(description="Times a stored completion was served instead of a call")


class LLMStatsOut(BaseModel):
    model: str
    endpoint: str = Field(description="The configured base URL, or 'embedded' for the built-in model")
    started: bool = Field(description="Whether this process has started its LLM client yet")
    cache: CacheOut
    total: RoleUsageOut
    roles: list[RoleUsageOut]


@router.get("/stats", response_model=LLMStatsOut, name="get_llm_stats")
def llm_stats(
    services: ServicesDep,
    tag: Annotated[str | None, Query(max_length=100, description="Only calls made with this tag "
                                     "(a job or benchmark run id)")] = None,
) -> LLMStatsOut:
    """Token accounting and cache counters from the database (all replicas and workers)."""
    sessions = services.sessions
    usage = SqlLLMStore(sessions).usage(tag=tag).as_dict()
    with sessions() as session:
        entries, hits = session.execute(
            select(func.count(), func.coalesce(func.sum(LlmCacheEntry.hits), 0))
        ).one()
    provider = services.llm
    started = provider.started
    model = provider.get().model if started else str(services.settings.llm.model)
    return LLMStatsOut(
        model=model,
        endpoint=provider.endpoint,
        started=started,
        cache=CacheOut(entries=int(entries), hits=int(hits)),
        total=RoleUsageOut(**usage["total"]),
        roles=[RoleUsageOut(**r) for r in usage["roles"]],
    )
