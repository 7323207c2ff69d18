"""Prometheus metrics (prometheus-client): what /metrics serves, and `exemplar worker
--metrics-port` for a worker's own.

In-process series (each process counts what it does itself):
  exemplar_http_request_duration_seconds{method, route, status}   route = the path template
  exemplar_llm_calls_total{role, outcome}          outcome: ok | cache_hit | error
  exemplar_llm_cache_hits_total{role}
  exemplar_llm_tokens_total{role, type}            type: prompt | completion (cache hits: 0)
  exemplar_llm_call_duration_seconds{role}         calls that reached the endpoint
  exemplar_sandbox_runs_total{pool, outcome}       outcome: ok | error | timeout | killed | violation
  exemplar_sandbox_run_duration_seconds{pool}
From the database at scrape time (the same for every replica: jobs are shared):
  exemplar_jobs{kind, state}                       jobs in each state
  exemplar_job_queue_oldest_age_seconds            age of the oldest queued job (0 when none)
  exemplar_database_up                             1 when the scrape's query worked

LLM calls and sandbox runs made by a job happen in the worker process, so they are in that
worker's series (its --metrics-port), not the API's; the jobs' own states are in every API's.
"""

from __future__ import annotations

import logging
from typing import Any

from prometheus_client import REGISTRY, CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import GaugeMetricFamily
from prometheus_client.exposition import CONTENT_TYPE_LATEST

from app.core.clock import as_utc, utcnow

log = logging.getLogger("exemplar.metrics")

CONTENT_TYPE = CONTENT_TYPE_LATEST

HTTP_LATENCY = Histogram(
    "exemplar_http_request_duration_seconds", "HTTP requests by route template and status",
    ["method", "route", "status"],
    buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60))
LLM_CALLS = Counter("exemplar_llm_calls_total", "LLM calls by role and outcome",
                    ["role", "outcome"])
LLM_CACHE_HITS = Counter("exemplar_llm_cache_hits_total", "LLM calls answered from the cache",
                         ["role"])
LLM_TOKENS = Counter("exemplar_llm_tokens_total", "Tokens the LLM endpoint processed",
                     ["role", "type"])
LLM_LATENCY = Histogram("exemplar_llm_call_duration_seconds", "LLM calls that reached the endpoint",
                        ["role"], buckets=(0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 120))
SANDBOX_RUNS = Counter("exemplar_sandbox_runs_total", "Sandboxed programs by outcome",
                       ["pool", "outcome"])
SANDBOX_LATENCY = Histogram("exemplar_sandbox_run_duration_seconds", "Sandboxed program runs",
                            ["pool"], buckets=(0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5,
                                               1, 2.5, 5, 10, 30, 60))

SANDBOX_OUTCOMES = ("ok", "error", "timeout", "killed", "violation")
_ERROR_OUTCOME = {"Timeout": "timeout", "Killed": "killed", "OutputLimitExceeded": "killed",
                  "SandboxViolation": "violation"}


def sandbox_outcome(error_type: str | None) -> str:
    """ok, or what stopped the program: timeout, killed (by a limit), violation, error."""
    if error_type is None:
        return "ok"
    return _ERROR_OUTCOME.get(error_type, "error")


def record_sandbox_run(pool: str, error_type: str | None, duration_s: float) -> None:
    SANDBOX_RUNS.labels(pool=pool, outcome=sandbox_outcome(error_type)).inc()
    SANDBOX_LATENCY.labels(pool=pool).observe(duration_s)


def record_llm_call(role: str, *, ok: bool, cached: bool, prompt_tokens: int,
                    completion_tokens: int, latency_s: float) -> None:
    if not ok:
        LLM_CALLS.labels(role=role, outcome="error").inc()
        return
    if cached:
        LLM_CALLS.labels(role=role, outcome="cache_hit").inc()
        LLM_CACHE_HITS.labels(role=role).inc()
        return
    LLM_CALLS.labels(role=role, outcome="ok").inc()
    LLM_TOKENS.labels(role=role, type="prompt").inc(prompt_tokens)
    LLM_TOKENS.labels(role=role, type="completion").inc(completion_tokens)
    LLM_LATENCY.labels(role=role).observe(latency_s)


class JobsCollector:
    """Counts the jobs table at scrape time: two grouped queries on (status, created_at)."""

    def __init__(self, engine: Any) -> None:
        self.engine = engine

    def collect(self):
        from sqlalchemy import func, select

        from app.jobs.states import JobState
        from app.store.models import Job

        jobs = GaugeMetricFamily("exemplar_jobs", "Jobs by kind and state", labels=["kind", "state"])
        age = GaugeMetricFamily("exemplar_job_queue_oldest_age_seconds",
                                "Age of the oldest queued job (0 when none is queued)")
        up = GaugeMetricFamily("exemplar_database_up", "1 when the scrape could read the jobs")
        try:
            with self.engine.connect() as conn:
                counts = conn.execute(select(Job.kind, Job.status, func.count())
                                      .group_by(Job.kind, Job.status)).all()
                oldest = conn.execute(select(func.min(Job.created_at))
                                      .where(Job.status == JobState.QUEUED)).scalar()
        except Exception as exc:  # noqa: BLE001 - a scrape reports the outage, it does not fail
            log.warning("metrics: could not count jobs: %s", str(exc)[:200])
            up.add_metric([], 0)
            yield up
            return
        seen = {(kind, status): n for kind, status, n in counts}
        for kind in sorted({k for k, _ in seen}):
            for status in JobState:
                jobs.add_metric([kind, status], seen.get((kind, status), 0))
        oldest = as_utc(oldest)
        age.add_metric([], (utcnow() - oldest).total_seconds() if oldest else 0.0)
        up.add_metric([], 1)
        yield from (jobs, age, up)


def jobs_registry(engine: Any) -> CollectorRegistry:
    """A registry holding the jobs collector of `engine`'s database (keep one per app)."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(JobsCollector(engine))
    return registry


def render(jobs: CollectorRegistry | None = None) -> bytes:
    """The text exposition of this process's series, plus `jobs_registry`'s when given."""
    out = generate_latest(REGISTRY)
    return out + generate_latest(jobs) if jobs is not None else out


def serve_metrics(port: int, host: str = "127.0.0.1", engine: Any | None = None) -> None:
    """Serve /metrics on `host:port` from a daemon thread (`exemplar worker --metrics-port`)."""
    from prometheus_client import start_http_server

    if engine is not None:
        REGISTRY.register(JobsCollector(engine))
    start_http_server(port, addr=host)
