"""What the benches call to answer one question, and LLM wrappers for cost measurements.

`math_solver` turns one (question, strategy) into a `QuestionResult` with its verdict inputs
and costs. INTERIM: until the /v1/solve service (app/solve) is on this branch it chains the
selection service, the LLM and the math sandbox itself; it is then pointed at that service.

`MeteredLLM` charges each call what it cost (a cache hit what its original call took) and can
keep the server from reusing the previous prompt's prefix (the paper's setting).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from app.evaluation.data import MathQuestion
from app.evaluation.math import QuestionResult, strategy_spec

POT_TIMEOUT_S = 5.0


@dataclass
class Metered:
    """One LLM call as a bench charges it."""

    role: str
    seconds: float          # the call's latency; a cache hit is charged its original miss's
    cached: bool
    prompt_tokens: int
    completion_tokens: int


FEATURE_ROLES = frozenset({"concept_extraction", "zero_shot_answer"})


class MeteredLLM:
    """An `LLM` that records every call in `ledger`, charging a cache hit what its original call
    took (seen in this process, else from the llm_calls table), so that a strategy whose prompt
    another strategy already sent is not reported as free.

    With `reuse_prefix=False` every call first sends an untimed, uncached one-token prompt that
    shares nothing with the next one, so the server processes each timed prompt in full (the
    paper's setting). llama-cpp-python's server ignores `cache_prompt: false` and always reuses
    the previous prompt's longest common prefix, hence the flush.
    """

    FLUSH_PROMPT = "~"

    def __init__(self, llm: Any, *, sessions: Any = None, reuse_prefix: bool = True) -> None:
        self._llm = llm
        self._sessions = sessions
        self.reuse_prefix = reuse_prefix
        self.ledger: list[Metered] = []
        self._seconds: dict[str, float] = {}
        self.flushes = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._llm, name)

    def _key(self, prompt: str, kw: dict[str, Any]) -> str | None:
        from app.llm.store import cache_key

        llm = self._llm
        cache, temperature = kw.get("cache"), kw.get("temperature", 0.0)
        if llm.store is None or llm.api != "completions":
            return None
        if not (cache if cache is not None else (llm.cache_enabled and temperature == 0)):
            return None
        params = llm._params(kw.get("stop"), kw.get("max_tokens", 256), temperature,
                             kw.get("top_p"), kw.get("seed"), kw.get("repeat_penalty"),
                             kw.get("grammar"))
        return cache_key(llm.model, "completion", prompt, params)

    def _original_seconds(self, key: str) -> float:
        if key in self._seconds:
            return self._seconds[key]
        if self._sessions is None:
            return 0.0
        from sqlalchemy import select

        from app.store.models import LlmCall

        with self._sessions() as session:
            ms = session.scalar(select(LlmCall.latency_ms).where(
                LlmCall.cache_key == key, LlmCall.cached.is_(False), LlmCall.ok.is_(True))
                .order_by(LlmCall.id).limit(1))
        return float(ms or 0.0) / 1000.0

    def flush(self) -> None:
        self._llm.complete(self.FLUSH_PROMPT, role="bench.flush", max_tokens=1, cache=False,
                           tag="bench:flush")
        self.flushes += 1

    def complete(self, prompt: str, **kwargs: Any):
        key = self._key(prompt, kwargs)
        if not self.reuse_prefix and not (key and self._llm.store.cache_get(key)):
            self.flush()
        done = self._llm.complete(prompt, **kwargs)
        if done.cached and key:
            seconds = self._original_seconds(key)
        else:
            seconds = done.latency_s
            if key:
                self._seconds[key] = seconds
        self.ledger.append(Metered(kwargs.get("role", "?"), seconds, done.cached,
                                   done.usage.prompt_tokens, done.usage.completion_tokens))
        return done

    def run(self, template, examples, query, **kwargs: Any):
        from app.llm.service import LLM

        return LLM.run(self, template, examples, query, **kwargs)  # renders, then self.complete

    def charged(self, roles=None, *, exclude=None) -> tuple[float, int, int]:
        """(seconds, calls, cached calls) of the ledger's calls with these roles."""
        rows = [m for m in self.ledger if (roles is None or m.role in roles)
                and (exclude is None or m.role not in exclude)]
        return sum(m.seconds for m in rows), len(rows), sum(m.cached for m in rows)


def math_solver(services: Any, pool: str, llm: MeteredLLM, *, use_abs: bool, tag: str = "bench:math"):
    """A `Solver` for `run_math_bench` over `pool`; `llm` meters every call."""
    from app.llm import prompts
    from app.selection.llm_features import LlmFeatureSource
    from app.selection.service import FORMAT_TEMPLATES, SelectionService

    base = services.selection
    features = LlmFeatureSource(llm, tag=tag)
    by_strategy: dict[str, SelectionService] = {}
    with base.sessions() as session:
        fmt = base.pool_info(session, pool).prompt_format
    tpl = prompts.load(FORMAT_TEMPLATES.get(fmt, fmt))

    def selection_for(name: str) -> SelectionService:
        # one feature cache per strategy, so each one's feature calls are charged to it
        if name not in by_strategy:
            by_strategy[name] = SelectionService(base.sessions, base.embedder, features,
                                                 defaults=base.defaults, pool_cache=base.pool_cache,
                                                 prompt_order=base.prompt_order)
        return by_strategy[name]

    def solve(q: MathQuestion, name: str) -> QuestionResult:
        strategy, overrides = strategy_spec(name)
        selection = selection_for(name)
        llm.ledger.clear()
        sel = selection.select(pool, q.question, passage=q.passage, strategy=strategy,
                               overrides=overrides or None)
        feat_s, feat_calls, feat_cached = llm.charged(FEATURE_ROLES)
        llm.ledger.clear()
        done = llm.complete(sel.prompt, role="code_generation", stop=tpl.stop,
                            max_tokens=tpl.max_tokens, repeat_penalty=tpl.repeat_penalty,
                            temperature=0.0, tag=tag)
        gen_s, _, gen_cached = llm.charged()
        t1 = time.perf_counter()
        run = services.math_pool.run(done.text, timeout_s=POT_TIMEOUT_S)
        t_exec = time.perf_counter() - t1
        error = None
        if run.error is not None:
            error = f"{run.error.type}: {run.error.message}"[:300]
        elif run.ans is None:
            error = "no ans"
        return QuestionResult(
            strategy=name, index=q.index, correct=False, crashed=error is not None,
            answer=run.ans if run.error is None else None, gold=q.gold,
            examples=len(sel.examples), prompt_tokens=done.usage.prompt_tokens,
            completion_tokens=done.usage.completion_tokens, feature_calls=feat_calls,
            feature_seconds=round(feat_s, 4), generation_seconds=round(gen_s, 4),
            execution_seconds=round(t_exec, 4), cached_calls=feat_cached + gen_cached,
            error=error, code=done.text[:2000], example_ids=[e.id for e in sel.examples])

    return solve
