"""Example selection as a service: pool matrices cached by version, per-question features
cached, the strategies of `app.core.selection`, prompt rendering. See service.py."""

from __future__ import annotations

from typing import Any

from app.selection.features import FeatureSource, NoLlmFeatures, StaticFeatures
from app.selection.service import SelectionService, SelectResult, params_from_settings


def build_service(services: Any) -> SelectionService:
    """The selection service over a process's `Services`: its sessions, embedder, LLM and
    settings."""
    from app.selection.features import QueryFeatureCache
    from app.selection.llm_features import ProviderFeatureSource
    from app.selection.pool_cache import PoolMatrixCache

    settings = services.settings
    return SelectionService(
        services.sessions,
        services.embedder,
        ProviderFeatureSource(services.llm),
        defaults=params_from_settings(settings),
        pool_cache=PoolMatrixCache(settings.selection_pool_cache_pools),
        feature_cache=QueryFeatureCache(settings.selection_feature_cache_size),
        prompt_order=settings.selection_prompt_order,
        vector_search=settings.selection_vector_search,
        hnsw_ef_search=settings.selection_hnsw_ef_search,
    )


def result_out(result: SelectResult):
    """SelectResult -> the API's SelectOut."""
    from app.selection.schemas import ChosenOut, MetricsOut, ParamsOut, SelectOut, TraceStepOut

    p = result.params.as_dict()
    return SelectOut(
        pool=result.pool,
        strategy=result.strategy,
        examples=[ChosenOut(id=e.id, position=i, question=e.question, answer=e.answer, passage=e.passage,
                            origin=e.origin, score=e.score, metrics=MetricsOut(**e.metrics))
                  for i, e in enumerate(result.examples)],
        prompt=result.prompt,
        prompt_tokens=result.prompt_tokens,
        params=ParamsOut(**p),
        trace=[TraceStepOut(iteration=s.iteration, chosen=s.chosen, score=s.score, pruned=s.pruned,
                            redundancy=list(s.redundancy) if s.redundancy else None,
                            skipped_over_budget=s.skipped_over_budget, stop=s.stop)
               for s in result.trace],
        stop_reason=result.stop_reason,
        candidates=result.candidates,
        llm_calls=result.llm_calls,
        concepts=result.concepts,
        rough_answer=result.rough_answer,
        llm_errors=result.llm_errors,
        timings_ms=result.timings_ms,
    )


__all__ = ["FeatureSource", "NoLlmFeatures", "SelectResult", "SelectionService", "StaticFeatures",
           "build_service", "params_from_settings", "result_out"]
