"""Settings by area: every EXEMPLAR_* name of the flat `Settings` (before the split) still sets
its field, now at `settings.<area>.<field>`; `.env` too; overrides by area are checked."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.config import AuthSettings, Settings

# Every field of the flat Settings, by its old name (the environment variable EXEMPLAR_<NAME>),
# and where it lives now.
OLD_FIELDS = {
    "database_url": "database.url", "database_echo": "database.echo",
    "embedding_model": "embedding.model", "embedding_batch_size": "embedding.batch_size",
    "embedding_device": "embedding.device", "embedding_backend": "embedding.backend",
    "embedding_precision": "embedding.precision", "embedding_cache_dir": "embedding.cache_dir",
    "embedding_microbatch": "embedding.microbatch",
    "embedding_microbatch_max_texts": "embedding.microbatch_max_texts",
    "embedding_base_url": "embedding.base_url", "embedding_api_key": "embedding.api_key",
    "embedding_timeout_s": "embedding.timeout_s", "embedding_retries": "embedding.retries",
    "embedding_backoff_s": "embedding.backoff_s", "embedding_cache_size": "embedding.cache_size",
    "llm_base_url": "llm.base_url", "llm_model": "llm.model", "llm_api_key": "llm.api_key",
    "llm_timeout_s": "llm.timeout_s", "llm_max_concurrency": "llm.max_concurrency",
    "llm_retries": "llm.retries", "llm_api": "llm.api", "llm_dialect": "llm.dialect",
    "llm_extra_body": "llm.extra_body", "llm_backoff_s": "llm.backoff_s", "llm_cache": "llm.cache",
    "llm_cut_loops": "llm.cut_loops", "llm_start": "llm.start",
    "llm_embedded_model_path": "llm.embedded_model_path", "llm_embedded_threads": "llm.embedded_threads",
    "llm_embedded_ctx": "llm.embedded_ctx",
    "llm_embedded_startup_timeout_s": "llm.embedded_startup_timeout_s",
    "llm_embedded_extra_buffers": "llm.embedded_extra_buffers",
    "sandbox_workers": "sandbox.workers", "sandbox_timeout_s": "sandbox.timeout_s",
    "sandbox_timeout_max_s": "sandbox.timeout_max_s", "sandbox_memory_mb": "sandbox.memory_mb",
    "sandbox_max_output_chars": "sandbox.max_output_chars", "sandbox_isolation": "sandbox.isolation",
    "sandbox_prestart": "sandbox.prestart",
    "max_batch_examples": "limits.max_batch_examples", "max_text_chars": "limits.max_text_chars",
    "max_import_bytes": "limits.max_import_bytes", "page_size_default": "limits.page_size_default",
    "page_size_max": "limits.page_size_max", "max_body_bytes": "limits.max_body_bytes",
    "max_json_depth": "limits.max_json_depth", "max_json_values": "limits.max_json_values",
    "json_thread_bytes": "limits.json_thread_bytes", "max_metadata_depth": "limits.max_metadata_depth",
    "max_metadata_bytes": "limits.max_metadata_bytes", "max_import_records": "limits.max_import_records",
    "import_timeout_s": "limits.import_timeout_s", "import_batch_examples": "limits.import_batch_examples",
    "auth": "auth.mode", "rate_limit_per_minute": "auth.rate_limit_per_minute",
    "rate_limit_anonymous_per_minute": "auth.rate_limit_anonymous_per_minute",
    "max_active_jobs_per_key": "auth.max_active_jobs_per_key",
    "rate_limit_failed_auth_per_minute": "auth.rate_limit_failed_auth_per_minute",
    "rate_limit_store": "auth.rate_limit_store", "trusted_proxies": "auth.trusted_proxies",
    "metrics_require_key": "auth.metrics_require_key", "console_origins": "auth.console_origins",
    "log_format": "server.log_format", "log_level": "server.log_level",
    "host": "server.host", "port": "server.port", "load_seeds_on_start": "server.load_seeds_on_start",
    "worker_metrics_port": "worker.metrics_port", "worker_concurrency": "worker.concurrency",
    "worker_lease_s": "worker.lease_s", "worker_poll_s": "worker.poll_s",
    "worker_shutdown_grace_s": "worker.shutdown_grace_s", "worker_handler_modules": "worker.handler_modules",
    "job_max_attempts": "jobs.max_attempts", "job_wait_timeout_s": "jobs.wait_timeout_s",
    "job_retry_backoff_s": "jobs.retry_backoff_s", "job_retention_days": "jobs.retention_days",
    "job_purge_interval_s": "jobs.purge_interval_s", "job_purge_batch": "jobs.purge_batch",
    "tabletop_timeout_s": "tabletop.timeout_s", "tabletop_max_actions": "tabletop.max_actions",
    "selection_weights": "selection.weights", "selection_epsilon": "selection.epsilon",
    "selection_delta": "selection.delta", "selection_candidates": "selection.candidates",
    "selection_max_examples": "selection.max_examples", "selection_prompt_order": "selection.prompt_order",
    "selection_pool_cache_pools": "selection.pool_cache_pools",
    "selection_feature_cache_size": "selection.feature_cache_size",
    "selection_vector_search": "selection.vector_search",
    "selection_hnsw_ef_search": "selection.hnsw_ef_search",
    "augment_similarity_threshold": "augment.similarity_threshold",
    "augment_temperature": "augment.temperature", "augment_seed": "augment.seed",
    "augment_max_iterations": "augment.max_iterations", "augment_max_retries": "augment.max_retries",
    "data_dir": "paths.data_dir", "reports_dir": "paths.reports_dir",
}

# A value unlike each field's default, as the environment spells it, and as the field holds it.
VALUES: dict[str, tuple[str, object]] = {
    "database_url": ("sqlite:////tmp/x.db", "sqlite:////tmp/x.db"), "database_echo": ("true", True),
    "embedding_backend": ("torch", "torch"), "embedding_precision": ("f32", "f32"),
    "embedding_cache_dir": ("/tmp/enc", Path("/tmp/enc")), "embedding_microbatch": ("true", True),
    "llm_api": ("chat", "chat"), "llm_dialect": ("vllm", "vllm"),
    "llm_extra_body": ('{"top_k": 1}', {"top_k": 1}), "llm_cache": ("false", False),
    "llm_cut_loops": ("false", False), "llm_start": ("lazy", "lazy"),
    "llm_embedded_extra_buffers": ("off", "off"), "sandbox_prestart": ("true", True),
    "auth": ("on", "on"), "rate_limit_store": ("process", "process"),
    "trusted_proxies": ("10.0.0.0/8", "10.0.0.0/8"), "metrics_require_key": ("true", True),
    "log_format": ("text", "text"), "load_seeds_on_start": ("true", True),
    "selection_weights": ("1,0,0,0", "1,0,0,0"), "selection_prompt_order": ("pool", "pool"),
    "selection_vector_search": ("false", False), "data_dir": ("/tmp/data", Path("/tmp/data")),
    "reports_dir": ("/tmp/reports", Path("/tmp/reports")), "worker_metrics_port": ("9101", 9101),
    "selection_hnsw_ef_search": ("77", 77), "augment_similarity_threshold": ("0.25", 0.25),
}


def _value_for(old: str, default: object) -> tuple[str, object]:
    if old in VALUES:
        return VALUES[old]
    if isinstance(default, bool):
        raise AssertionError(f"give {old} a value in VALUES")
    if isinstance(default, int):
        return str(default + 7), default + 7
    if isinstance(default, float):
        return str(default + 1.5), default + 1.5
    return f"x-{old}", f"x-{old}"


def _at(settings: Settings, path: str) -> object:
    area, field = path.split(".")
    return getattr(getattr(settings, area), field)


@pytest.fixture
def clean_env(monkeypatch, tmp_path):
    """No EXEMPLAR_* variable and no .env from the caller's environment."""
    import os

    for name in list(os.environ):
        if name.startswith("EXEMPLAR_"):
            monkeypatch.delenv(name)
    monkeypatch.chdir(tmp_path)
    return monkeypatch


def test_the_map_covers_every_field_of_every_area():
    new = {f"{area}.{field}" for area, info in Settings.model_fields.items()
           for field in info.annotation.model_fields}
    assert set(OLD_FIELDS.values()) == new


def test_every_old_environment_variable_sets_its_field(clean_env):
    defaults = Settings()
    for old, path in OLD_FIELDS.items():
        raw, expected = _value_for(old, _at(defaults, path))
        assert _at(defaults, path) != expected, old
        clean_env.setenv(f"EXEMPLAR_{old.upper()}", raw)
    settings = Settings()
    wrong = {old: _at(settings, path) for old, path in OLD_FIELDS.items()
             if _at(settings, path) != _value_for(old, _at(defaults, path))[1]}
    assert wrong == {}


def test_names_are_case_insensitive_and_dotenv_still_works(clean_env, tmp_path):
    (tmp_path / ".env").write_text("EXEMPLAR_LLM_MODEL=from-dotenv\nexemplar_sandbox_workers=5\n"
                                   "EXEMPLAR_AUTH=on\nEXEMPLAR_WORKER_CONCURRENCY=3\n")
    clean_env.setenv("EXEMPLAR_WORKER_CONCURRENCY", "4")  # the environment wins over .env
    settings = Settings()
    assert (settings.llm.model, settings.sandbox.workers, settings.auth.mode) == ("from-dotenv", 5, "on")
    assert settings.worker.concurrency == 4


def test_no_new_names_for_the_aliased_field(clean_env):
    clean_env.setenv("EXEMPLAR_MODE", "on")
    assert Settings().auth.mode == "auto"
    assert AuthSettings(mode="off").mode == "off"


def test_overrides_by_area_keep_the_environment_for_the_rest(clean_env):
    clean_env.setenv("EXEMPLAR_LLM_MODEL", "env-model")
    settings = Settings(llm={"timeout_s": 3.0}, auth={"mode": "on"})
    assert (settings.llm.model, settings.llm.timeout_s, settings.auth.mode) == ("env-model", 3.0, "on")
    copy = settings.override(llm={"start": "lazy"}, sandbox={"workers": 1})
    assert (copy.llm.start, copy.llm.model, copy.sandbox.workers, copy.auth.mode) == ("lazy", "env-model", 1, "on")
    assert settings.llm.start == "eager" and settings.sandbox.workers == 2


@pytest.mark.parametrize("build", [
    lambda: Settings(sandbox_workers=1),             # a flat name of before the split
    lambda: Settings(sandbox={"wokers": 1}),         # a misspelt field
    lambda: Settings().override(sandbox={"wokers": 1}),
    lambda: Settings().override(sandbox={"workers": 0}),  # validated
    lambda: Settings().override(nowhere={"x": 1}),
    lambda: Settings().model_copy(update={"llm_model": "x"}),
    lambda: Settings(auth={"trusted_proxies": "not-an-address"}),
])
def test_wrong_overrides_are_refused(clean_env, build):
    with pytest.raises(ValueError):
        build()
