"""Example selection as a service: pool matrices cached by version, per-question features
cached, the strategies of `app.core.selection`, prompt rendering; the result is the route's
`SelectOut` (app/selection/schemas.py). See selector.py."""

from __future__ import annotations

from typing import TYPE_CHECKING

from app.selection.features import FeatureSource, NoLlmFeatures, StaticFeatures
from app.selection.selector import SelectionService, params_from_settings

if TYPE_CHECKING:
    from app.services import Services


def build_service(services: Services) -> SelectionService:
    """The selection service over a process's `Services`: its sessions, embedder, LLM and
    settings."""
    from app.selection.features import QueryFeatureCache
    from app.selection.llm_features import ProviderFeatureSource
    from app.selection.matrix_cache import MatrixCache

    settings = services.settings
    return SelectionService(
        services.sessions,
        services.embedder,
        ProviderFeatureSource(services.llm),
        defaults=params_from_settings(settings),
        matrix_cache=MatrixCache(settings.selection.pool_cache_pools),
        feature_cache=QueryFeatureCache(settings.selection.feature_cache_size),
        prompt_order=settings.selection.prompt_order,
        vector_search=settings.selection.vector_search,
        hnsw_ef_search=settings.selection.hnsw_ef_search,
    )


__all__ = ["FeatureSource", "NoLlmFeatures", "SelectionService", "StaticFeatures", "build_service",
           "params_from_settings"]
