"""Selection for one question over one pool: what POST /v1/select, `exemplar tune` and the
benchmarks call.

Per request: one small query for the pool row (its version tells whether the cached pool matrix
is current), the question's features (cached), one matrix-vector product for relevance over the
whole pool, then the other metrics only for the top candidates, a strategy from
`app.core.selection`, and the few-shot prompt rendered in the pool's format.

>>> service = SelectionService(sessionmaker, embedder, NoLlmFeatures())   # doctest: +SKIP
>>> result = service.select("gsm8k-pot", "How many eggs are left?")       # doctest: +SKIP
>>> [e.id for e in result.examples], result.llm_calls                    # doctest: +SKIP
([4, 1, 7], 0)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.core import metrics as m
from app.core.selection import (
    STRATEGIES,
    USES_LLM_FEATURES,
    PromptOrder,
    SelectionInput,
    SelectionParams,
    get_strategy,
    top_k_rows,
)
from app.errors import InvalidInput, NotFound
from app.selection.features import (
    FeatureSource,
    NoLlmFeatures,
    QueryFeatureCache,
    QueryFeatures,
    compute_query_features,
    feature_key,
)
from app.selection.pool_cache import PoolMatrix, PoolMatrixCache, approx_tokens
from app.store.models import Pool

# pools.prompt_format -> the code-generation template in app/llm/prompts/
FORMAT_TEMPLATES: dict[str, str] = {"pot": "code_pot", "pot_passage": "code_pot_passage", "cap": "code_cap"}
# Request/pool keys that override SelectionParams fields
PARAM_KEYS = ("weights", "epsilon", "delta", "candidates", "max_examples", "exact_k", "token_budget",
              "mmr_lambda")


def query_text(question: str, passage: str | None) -> str:
    """What relevance compares: the passage belongs to the question (as the store embeds it)."""
    return f"{passage.strip()} {question}" if passage else question


@dataclass(frozen=True)
class ChosenExample:
    id: int
    question: str
    answer: str
    passage: str | None
    origin: str
    score: float
    metrics: dict[str, float]


@dataclass(frozen=True)
class TraceStep:
    iteration: int
    chosen: int | None  # example id
    score: float | None
    pruned: int | None  # example id
    redundancy: tuple[float, float] | None
    skipped_over_budget: list[int]
    stop: str | None


@dataclass
class SelectResult:
    pool: str
    strategy: str
    examples: list[ChosenExample]  # prompt order
    prompt: str
    prompt_tokens: int
    params: SelectionParams
    trace: list[TraceStep]
    stop_reason: str
    candidates: int
    llm_calls: int
    concepts: str | None
    rough_answer: str | None
    llm_errors: list[str] = field(default_factory=list)
    timings_ms: dict[str, float] = field(default_factory=dict)
    # the feature calls' accounting (all 0 when the question's features were cached here)
    feature_cached_calls: int = 0
    feature_prompt_tokens: int = 0
    feature_completion_tokens: int = 0
    domain: str = "math"
    prompt_format: str = "pot"


@dataclass(frozen=True)
class PoolInfo:
    id: int
    name: str
    domain: str
    prompt_format: str
    prompt_header: str | None
    selection_params: dict[str, Any]
    stamp: tuple


def params_from_settings(settings: Any) -> SelectionParams:
    """Service-wide defaults: SelectionParams' own, then any `selection_*` settings fields."""
    overrides = {}
    for key in PARAM_KEYS:
        value = getattr(settings, f"selection_{key}", None)
        if value is not None:
            overrides[key] = value
    if isinstance(overrides.get("weights"), str):
        overrides["weights"] = [float(x) for x in overrides["weights"].split(",")]
    return SelectionParams().merged(overrides)


def resolve_params(defaults: SelectionParams, pool_params: dict | None, request: dict | None) -> SelectionParams:
    """defaults <- the pool's stored selection_params <- the request's fields; None means unset."""
    params = defaults
    for layer, where in ((pool_params, "pool selection_params"), (request, "request")):
        if not layer:
            continue
        try:
            params = params.merged({k: v for k, v in layer.items() if k in PARAM_KEYS})
        except (ValueError, TypeError) as exc:
            raise InvalidInput(f"{where}: {exc}", field=_field_of(str(exc))) from None
    return params


def _field_of(message: str) -> str | None:
    for key in PARAM_KEYS:
        if key in message:
            return key
    return None


class SelectionService:
    """Selects examples for questions; holds the pool-matrix and question-feature caches."""

    def __init__(
        self,
        sessions: sessionmaker[Session] | Callable[[], Session],
        embedder: Any,
        features: FeatureSource | None = None,
        *,
        defaults: SelectionParams | None = None,
        pool_cache: PoolMatrixCache | None = None,
        feature_cache: QueryFeatureCache | None = None,
        prompt_order: PromptOrder = "best_last",
    ) -> None:
        self.sessions = sessions
        self.embedder = embedder
        self.features = features or NoLlmFeatures()
        self.defaults = defaults or SelectionParams()
        self.pool_cache = pool_cache or PoolMatrixCache()
        self.feature_cache = feature_cache or QueryFeatureCache()
        self.prompt_order = prompt_order

    # --- pieces ---------------------------------------------------------------------------

    def pool_info(self, session: Session, name: str) -> PoolInfo:
        row = session.execute(
            select(Pool.id, Pool.name, Pool.domain, Pool.prompt_format, Pool.prompt_header,
                   Pool.selection_params, Pool.version, Pool.created_at).where(Pool.name == name)
        ).first()
        if row is None:
            raise NotFound(f"no pool named {name!r}; create it with POST /v1/pools or list them "
                           "with GET /v1/pools", field="pool")
        return PoolInfo(row.id, row.name, row.domain, row.prompt_format, row.prompt_header,
                        dict(row.selection_params or {}), (int(row.version), str(row.created_at)))

    def pool_matrix(self, session: Session, info: PoolInfo) -> PoolMatrix:
        return self.pool_cache.get_or_load(session, info.id, info.stamp)

    def query_features(self, question: str, passage: str | None, domain: str, *,
                       want_concepts: bool, want_rough_answer: bool) -> tuple[QueryFeatures, bool]:
        """(features, cached?) for one question; the LLM is asked only on a miss."""
        source_name = self.features.name if (want_concepts or want_rough_answer) else "none"
        key = feature_key(question, passage, domain, source_name, getattr(self.embedder, "name", ""),
                          want_concepts, want_rough_answer)
        hit = self.feature_cache.get(key)
        if hit is not None:
            return hit, True
        feats = compute_query_features(
            question, passage=passage, domain=domain, embed=self._embed_query(passage),
            source=self.features, want_concepts=want_concepts, want_rough_answer=want_rough_answer)
        if not feats.errors:  # a failed LLM call is asked again next time
            self.feature_cache.put(key, feats)
        return feats, False

    def _embed_query(self, passage: str | None) -> Callable[[list[str]], np.ndarray]:
        def embed(texts: list[str]) -> np.ndarray:
            texts = [query_text(texts[0], passage)] + list(texts[1:])
            return self.embedder.encode(texts)

        return embed

    def invalidate(self, pool_id: int | None = None) -> None:
        self.pool_cache.invalidate(pool_id)

    # --- the whole request ------------------------------------------------------------------

    def select(
        self,
        pool: str,
        question: str,
        *,
        passage: str | None = None,
        overrides: dict | None = None,
        strategy: str = "scheme1",
        order: PromptOrder | None = None,
        session: Session | None = None,
    ) -> SelectResult:
        t0 = time.perf_counter()
        if strategy not in STRATEGIES:
            raise InvalidInput(f"strategy must be one of {sorted(STRATEGIES)}", field="strategy")
        if not question or not question.strip():
            raise InvalidInput("question must be a non-empty string", field="question")
        own = session is None
        session = session or self.sessions()
        try:
            info = self.pool_info(session, pool)
            params = resolve_params(self.defaults, info.selection_params, overrides)
            matrix = self.pool_matrix(session, info)
        finally:
            if own:
                session.close()
        t_pool = time.perf_counter()

        # only Scheme 1 reads the concept and similarity metrics, and only with a weight on them
        uses_llm = strategy in USES_LLM_FEATURES
        feats, _cached = self.query_features(
            question, passage, info.domain,
            want_concepts=uses_llm and params.weights[1] != 0,
            want_rough_answer=uses_llm and params.weights[3] != 0)
        t_feat = time.perf_counter()

        rows, inputs = self.selection_inputs(matrix, feats, params, strategy)
        selection = get_strategy(strategy)(inputs, params_for_budget(params, self._fixed_tokens(info, question, passage)))
        t_sel = time.perf_counter()

        ordered = selection.prompt_order(order or self.prompt_order)
        score_of = dict(zip(selection.indices, selection.scores))
        chosen = []
        for pos in ordered:
            r = int(rows[pos])
            chosen.append(ChosenExample(
                id=int(matrix.example_ids[r]), question=matrix.questions[r], answer=matrix.answers[r],
                passage=matrix.passages[r], origin=matrix.origins[r], score=round(float(score_of[pos]), 6),
                metrics={name: round(float(inputs.metrics[pos, j]), 6) for j, name in enumerate(m.METRIC_NAMES)},
            ))
        prompt = render_prompt(info, chosen, question, passage)
        t_render = time.perf_counter()

        def eid(pos: int | None) -> int | None:
            return None if pos is None else int(matrix.example_ids[rows[pos]])

        trace = [TraceStep(s.iteration, eid(s.chosen), None if s.score is None else round(s.score, 6),
                           eid(s.pruned), s.redundancy, [eid(x) for x in s.skipped_over_budget], s.stop)
                 for s in selection.trace]
        return SelectResult(
            pool=info.name, strategy=strategy, examples=chosen, prompt=prompt,
            prompt_tokens=approx_tokens(prompt), params=params, trace=trace,
            stop_reason=selection.stop_reason, candidates=len(selection.candidates),
            llm_calls=0 if _cached else feats.llm_calls, concepts=feats.concepts,
            rough_answer=feats.rough_answer, llm_errors=list(feats.errors),
            timings_ms={"pool": _ms(t0, t_pool), "features": _ms(t_pool, t_feat),
                        "select": _ms(t_feat, t_sel), "render": _ms(t_sel, t_render),
                        "total": _ms(t0, t_render)},
            feature_cached_calls=0 if _cached else feats.cached_calls,
            feature_prompt_tokens=0 if _cached else feats.prompt_tokens,
            feature_completion_tokens=0 if _cached else feats.completion_tokens,
            domain=info.domain, prompt_format=info.prompt_format,
        )

    def selection_inputs(self, matrix: PoolMatrix, feats: QueryFeatures, params: SelectionParams,
                         strategy: str) -> tuple[np.ndarray, SelectionInput]:
        """The rows a strategy may look at (pool order) and their metrics.

        "all" sees the whole pool and "fixed" its seed examples (the whole pool when it has
        none), both in pool order. Every other strategy only ever considers the top candidates
        by relevance, so relevance is the one full pass over the pool; the other metrics are
        computed for those rows alone.
        """
        n = len(matrix)
        if n == 0:
            rows = np.zeros(0, dtype=np.int64)
        elif strategy == "all":
            rows = np.arange(n)
        elif strategy == "fixed":
            seeds = np.flatnonzero(np.asarray(matrix.origins) == "seed")
            rows = seeds if len(seeds) else np.arange(n)
        else:
            relevance = matrix.question_vectors @ feats.question_vector
            want = max(params.candidates, 4 * params.size_limit)
            rows = np.sort(top_k_rows(relevance, min(want, n)))
        metric_rows = m.metric_matrix(
            question_vectors=matrix.question_vectors, concept_vectors=matrix.concept_vectors,
            answer_vectors=matrix.answer_vectors, complexity=matrix.complexity,
            query_vector=feats.question_vector, query_concepts_vector=feats.concepts_vector,
            rough_answer_vector=feats.rough_answer_vector, rows=rows)
        return rows, SelectionInput(
            metrics=metric_rows,
            answer_vectors=matrix.answer_vectors[rows],
            question_vectors=matrix.question_vectors[rows],
            token_costs=matrix.token_costs[rows],
        )

    def _fixed_tokens(self, info: PoolInfo, question: str, passage: str | None) -> int:
        """Tokens the prompt costs before any example: header and the open query."""
        return approx_tokens(render_prompt(info, [], question, passage))


def params_for_budget(params: SelectionParams, fixed_tokens: int) -> SelectionParams:
    """The request's budget is for the whole prompt; the strategy gets what examples may use."""
    if params.token_budget is None:
        return params
    return params.merged({"token_budget": max(0, params.token_budget - fixed_tokens)})


def render_prompt(info: PoolInfo, examples: list[ChosenExample], question: str, passage: str | None) -> str:
    """The few-shot prompt in the pool's format (app/llm/prompts/code_*.toml)."""
    from app.llm import prompts

    template = FORMAT_TEMPLATES.get(info.prompt_format, info.prompt_format)
    split = _split_cap_query if template == "code_cap" else _as_is
    shots = [{**split(e.question, e.passage), "answer": e.answer} for e in examples]
    # code_* templates carry no built-in demos, so zero shots renders header + query only
    return prompts.render(template, shots, split(question, passage), header=info.prompt_header).text


def _as_is(question: str, passage: str | None) -> dict[str, str]:
    return {"question": question, "context": passage or ""}


def _split_cap_query(question: str, passage: str | None) -> dict[str, str]:
    """A CaP query stored whole ("objects = [...]\n# put ...") as the template's two fields,
    the scene line as context and the instruction as question, so that it renders as CaP's
    prompt does rather than as "# objects = [...]"."""
    head, _, rest = question.strip().partition("\n")
    if passage or not head.startswith("objects = [") or not rest.lstrip().startswith("#"):
        return _as_is(question, passage)
    return {"context": head, "question": rest.lstrip().lstrip("#").strip()}


def _ms(a: float, b: float) -> float:
    return round((b - a) * 1000.0, 3)
