"""What the benches call to answer one question, and LLM wrappers for cost measurements.

`math_solver` turns one (question, strategy) into a `QuestionResult`: one call of the /v1/solve
service (`app.solve.solve`), with the bench's metered LLM and per-strategy selection service.

`MeteredLLM` charges each call what it cost (a cache hit what its original call took) and can
keep the server from reusing the previous prompt's prefix (the paper's setting).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from app.core import pot
from app.evaluation.data import MathQuestion
from app.evaluation.math import QuestionResult, strategy_spec

if TYPE_CHECKING:
    from app.llm.completion import LLM
    from app.protocols import LanguageModel
    from app.services import Services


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

    def __init__(self, llm: LLM, *, sessions: Any = None, reuse_prefix: bool = True) -> None:
        self._llm = llm
        self._sessions = sessions
        self.reuse_prefix = reuse_prefix
        self.ledger: list[Metered] = []
        self._seconds: dict[str, float] = {}
        self.flushes = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._llm, name)

    def _key(self, prompt: str, kw: dict[str, Any]) -> str | None:
        return self._llm.completion_key(prompt, **kw)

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
        from app.llm.completion import LLM

        return LLM.run(self, template, examples, query, **kwargs)  # renders, then self.complete

    def charged(self, roles=None, *, exclude=None) -> tuple[float, int, int]:
        """(seconds, calls, cached calls) of the ledger's calls with these roles."""
        rows = [m for m in self.ledger if (roles is None or m.role in roles)
                and (exclude is None or m.role not in exclude)]
        return sum(m.seconds for m in rows), len(rows), sum(m.cached for m in rows)


def metered_llm(llm: LanguageModel, services: Services, prefix_cache: str = "on") -> MeteredLLM:
    """The bench's LLM: metered, and with `prefix_cache` "off" every prompt processed in full."""
    return MeteredLLM(llm, sessions=services.sessions, reuse_prefix=prefix_cache == "on")


class BenchServices:
    """The process's `Services` seen through a bench: its LLM metered, its selection service
    one of the bench's own (a feature cache per strategy, so each is charged its own calls)."""

    def __init__(self, services: Services, llm: LanguageModel, selection: Any) -> None:
        from app.llm.factory import LLMProvider

        self._services = services
        self.llm = LLMProvider.of(llm)
        self.selection = selection

    def __getattr__(self, name: str) -> Any:
        return getattr(self._services, name)


def math_solver(services: Services, pool: str, llm: MeteredLLM, *, use_abs: bool, tag: str = "bench:math",
                retries: int = 0, samples: int = 1,
                specs: dict[str, tuple[str, dict[str, Any]]] | None = None):
    """A `Solver` for `run_math_bench`: one `app.solve.solve` (select, prompt, generate, run in
    the sandbox; by default no retries and one greedy program, as PoT) per question and
    strategy, its LLM calls metered. `specs`: bench names -> (strategy, knobs) beyond
    `strategy_spec`'s (calibration's grid)."""
    from app.selection.llm_features import LlmFeatureSource
    from app.selection.schemas import SelectKnobs
    from app.selection.selector import SelectionService
    from app.solve import SolveIn, solve

    base = services.selection
    features = LlmFeatureSource(llm, tag=tag)
    views: dict[str, BenchServices] = {}

    def view_for(name: str) -> BenchServices:
        if name not in views:
            selection = SelectionService(base.sessions, base.embedder, features,
                                         defaults=base.defaults, matrix_cache=base.matrix_cache,
                                         prompt_order=base.prompt_order)
            views[name] = BenchServices(services, llm, selection)
        return views[name]

    def run(q: MathQuestion, name: str, extra: dict[str, Any] | None = None) -> QuestionResult:
        """`extra`: selection knobs over the strategy's own (calibration tries its candidates)."""
        strategy, overrides = (specs or {}).get(name) or strategy_spec(name)
        if extra:
            weights = {**overrides.get("weights", {}), **extra.get("weights", {})}
            overrides = {**overrides, **extra, **({"weights": weights} if weights else {})}
        spec = SolveIn(pool=pool, question=q.question, passage=q.passage, strategy=strategy,
                       select=SelectKnobs.model_validate(overrides) if overrides else None,
                       retries=retries, samples=samples, expected=q.gold, use_abs=use_abs,
                       timeout_s=pot.TIMEOUT_S)
        llm.ledger.clear()
        out = solve(view_for(name), spec, tag=tag).out
        feat_s, feat_calls, feat_cached = llm.charged(FEATURE_ROLES)
        gen_s, _, gen_cached = llm.charged(exclude=FEATURE_ROLES)
        first = out.tries[0]
        execution = sum(st.seconds for st in out.steps if st.step == "execution")
        return QuestionResult(
            strategy=name, index=q.index, correct=bool(out.correct), crashed=first.failure is not None,
            answer=out.ans, gold=q.gold, examples=len(out.examples), prompt_tokens=out.prompt_tokens,
            completion_tokens=first.completion_tokens, feature_calls=feat_calls,
            feature_seconds=round(feat_s, 4), generation_seconds=round(gen_s, 4),
            execution_seconds=round(execution, 4), cached_calls=feat_cached + gen_cached,
            error=first.failure, code=out.code[:2000], example_ids=[e.id for e in out.examples],
            finish_reason=first.finish_reason, strategy_used=out.strategy_used,
            total_tokens=out.totals.prompt_tokens + out.totals.completion_tokens,
            tries=len(out.tries), failed=not out.ok)

    return run
