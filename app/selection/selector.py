"""Selection for one question over one pool: what POST /v1/select, `exemplar tune` and the
benchmarks call.

Per request: one small query for the pool row (its version tells whether cached pool data is
current), the question's features (cached), the top candidates by relevance, the other metrics
for those candidates only, a strategy from `app.core.selection`, and the few-shot prompt
rendered in the pool's format.

The candidates come from one of two places, with the same result:
- numpy (SQLite, PostgreSQL without pgvector): one matrix-vector product over the pool matrix,
  which is read once per pool version and cached (`matrix_cache.py`);
- pgvector (PostgreSQL with the extension, every example of the pool indexed): one query over
  the HNSW index returns the K nearest ids, and only those K rows are read. Nothing grows with
  the pool in the process, and a restarted process has nothing to load.
The result is the route's own `SelectOut`, built straight from core's `Selection` (`chosen_out`,
`trace_out`).

    service = SelectionService(sessionmaker, embedder, NoLlmFeatures())
    result = service.select("gsm8k-pot", "How many eggs are left?")
    [e.id for e in result.examples], result.llm_calls     # ([4, 1, 7], 0)
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app import telemetry
from app.core import metrics as m
from app.core.selection import (
    STRATEGIES,
    USES_LLM_FEATURES,
    PromptOrder,
    Selection,
    SelectionInput,
    SelectionParams,
    get_strategy,
    top_k_rows,
)
from app.core.texts import embedded_text
from app.errors import InvalidInput, NotFound
from app.examples.pool_embedding import check_selectable
from app.selection.auto import AUTO, resolve_strategy
from app.selection.features import (
    FeatureSource,
    NoLlmFeatures,
    QueryFeatureCache,
    QueryFeatures,
    compute_query_features,
    feature_key,
)
from app.selection.matrix_cache import MatrixCache, PoolMatrix, approx_tokens, load_rows_matrix
from app.selection.schemas import ChosenOut, MetricsOut, ParamsOut, SelectOut, TraceStepOut
from app.store import pgvector
from app.store.models import Pool

if TYPE_CHECKING:
    from app.config import Settings
    from app.protocols import Encoder

# pools.prompt_format -> the code-generation template in app/llm/prompts/
FORMAT_TEMPLATES: dict[str, str] = {"pot": "code_pot", "pot_passage": "code_pot_passage", "cap": "code_cap"}
# Request/pool keys that override SelectionParams fields
PARAM_KEYS = ("weights", "epsilon", "delta", "candidates", "max_examples", "exact_k", "token_budget",
              "mmr_lambda")


@dataclass(frozen=True)
class PoolStats:
    """What the pgvector path needs of the whole pool, read once per pool version."""

    count: int
    all_indexed: bool  # every row has a pgvector question vector
    complexity_range: tuple[int, int]


@dataclass(frozen=True)
class PoolInfo:
    id: int
    name: str
    domain: str
    prompt_format: str
    prompt_header: str | None
    selection_params: dict[str, Any]
    stamp: tuple
    embedding_model: str | None = None
    embedding_dim: int | None = None
    require_approval: bool = False

    @property
    def states(self) -> tuple[str, ...]:
        """The review states selection may use in this pool (never rejected ones)."""
        from app.examples.review import selectable_states

        return selectable_states(self.require_approval)


def params_from_settings(settings: Settings) -> SelectionParams:
    """The service-wide defaults: the `selection_*` settings."""
    return SelectionParams().merged({
        "weights": [float(w) for w in settings.selection.weights.split(",")],
        "epsilon": settings.selection.epsilon, "delta": settings.selection.delta,
        "candidates": settings.selection.candidates,
        "max_examples": settings.selection.max_examples})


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
        embedder: Encoder,
        features: FeatureSource | None = None,
        *,
        defaults: SelectionParams | None = None,
        matrix_cache: MatrixCache | None = None,
        feature_cache: QueryFeatureCache | None = None,
        prompt_order: PromptOrder = "best_last",
        vector_search: bool = True,
        hnsw_ef_search: int = 400,
    ) -> None:
        self.sessions = sessions
        self.embedder = embedder
        self.features = features or NoLlmFeatures()
        self.defaults = defaults or SelectionParams()
        self.matrix_cache = matrix_cache or MatrixCache()
        self.feature_cache = feature_cache or QueryFeatureCache()
        self.prompt_order = prompt_order
        self.vector_search = vector_search
        self.hnsw_ef_search = hnsw_ef_search
        self._stats: dict[int, tuple[tuple, PoolStats]] = {}

    # --- pieces ---------------------------------------------------------------------------

    def pool_info(self, session: Session, name: str) -> PoolInfo:
        row = session.execute(
            select(Pool.id, Pool.name, Pool.domain, Pool.prompt_format, Pool.prompt_header,
                   Pool.selection_params, Pool.version, Pool.created_at, Pool.embedding_model,
                   Pool.embedding_dim, Pool.require_approval).where(Pool.name == name)
        ).first()
        if row is None:
            raise NotFound(f"no pool named {name!r}; create it with POST /v1/pools or list them "
                           "with GET /v1/pools", field="pool")
        return PoolInfo(row.id, row.name, row.domain, row.prompt_format, row.prompt_header,
                        dict(row.selection_params or {}),
                        (int(row.version), str(row.created_at), bool(row.require_approval)),
                        row.embedding_model, row.embedding_dim, bool(row.require_approval))

    def pool_matrix(self, session: Session, info: PoolInfo) -> PoolMatrix:
        return self.matrix_cache.get_or_load(session, info.id, info.stamp, info.states)

    def pool_stats(self, session: Session, info: PoolInfo) -> PoolStats | None:
        """Count, indexed count and complexity range of a pool on a pgvector database (else
        None), cached by pool version like the matrix."""
        if not self.vector_search or pgvector.indexed_dim(session) is None:
            return None
        hit = self._stats.get(info.id)
        if hit is not None and hit[0] == info.stamp:
            return hit[1]
        count, all_indexed, low, high = pgvector.pool_stats(session, info.id, info.states)
        stats = PoolStats(count, all_indexed, (low, high))
        if len(self._stats) >= 4 * self.matrix_cache.max_pools:
            self._stats.clear()
        self._stats[info.id] = (info.stamp, stats)
        return stats

    def uses_vector_search(self, session: Session, info: PoolInfo, strategy: str) -> bool:
        """pgvector finds this request's candidates: the database has the index, every example
        of the pool is in it, and the strategy looks at the top candidates only."""
        if strategy in ("fixed", "all"):
            return False
        stats = self.pool_stats(session, info)
        return stats is not None and stats.all_indexed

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
            texts = [embedded_text(texts[0], passage)] + list(texts[1:])
            return self.embedder.encode(texts)

        return embed

    def invalidate(self, pool_id: int | None = None) -> None:
        self.matrix_cache.invalidate(pool_id)

    # --- the whole request ------------------------------------------------------------------

    def select(
        self,
        pool: str,
        question: str,
        *,
        passage: str | None = None,
        overrides: dict | None = None,
        strategy: str | None = None,
        order: PromptOrder | None = None,
        session: Session | None = None,
    ) -> SelectOut:
        return self.select_variants(pool, question, passage=passage, overrides=overrides,
                                    strategy=strategy, order=order, session=session)[0]

    def select_variants(
        self,
        pool: str,
        question: str,
        *,
        passage: str | None = None,
        overrides: dict | None = None,
        strategy: str | None = None,
        order: PromptOrder | None = None,
        session: Session | None = None,
        variants: Sequence[dict] = ({},),
    ) -> list[SelectOut]:
        """`select` once per variant (knobs over `overrides` that leave the candidates and the
        weights alone, such as epsilon and delta): the pool, the question's features and the
        candidates' metrics are computed once (calibration's grid). With tracing on, a
        `selection` span holds one span per step (pool, features, candidates, select, render).

        `strategy` None is the default ("auto" on a calibrated pool, else Scheme 1); "auto" is
        the pool's calibrated choice (app/selection/auto.py)."""
        with telemetry.span("selection", {"exemplar.pool": pool,
                                          "exemplar.selection.strategy": strategy or "default"}) as span:
            outs = self._select_variants(pool, question, passage=passage, overrides=overrides,
                                         strategy=strategy, order=order, session=session,
                                         variants=variants)
            telemetry.set_attributes(span, {
                "exemplar.selection.examples": len(outs[0].examples),
                "exemplar.selection.candidates": outs[0].candidates,
                "exemplar.selection.stop_reason": outs[0].stop_reason,
                "exemplar.selection.prompt_tokens": outs[0].prompt_tokens,
                "exemplar.selection.llm_calls": outs[0].llm_calls} if outs else {})
        return outs

    def _select_variants(self, pool: str, question: str, *, passage: str | None,
                         overrides: dict | None, strategy: str | None, order: PromptOrder | None,
                         session: Session | None, variants: Sequence[dict]) -> list[SelectOut]:
        t0 = time.perf_counter()
        requested = strategy
        if strategy is not None and strategy != AUTO and strategy not in STRATEGIES:
            raise InvalidInput(f"strategy must be one of {sorted(STRATEGIES) + [AUTO]}", field="strategy")
        if not question or not question.strip():
            raise InvalidInput("question must be a non-empty string", field="question")
        own = session is None
        session = session or self.sessions()
        try:
            with telemetry.span("selection.pool"):
                info = self.pool_info(session, pool)
                check_selectable(info.name, info.embedding_model, info.embedding_dim, self.embedder)
                strategy, overrides, why = resolve_strategy(requested, info.selection_params,
                                                            overrides)
                params = resolve_params(self.defaults, info.selection_params, overrides)
                vector_search = self.uses_vector_search(session, info, strategy)
                matrix = None if vector_search else self.pool_matrix(session, info)
            if own:
                session.close()  # no connection held while the encoder runs
            t_pool = time.perf_counter()

            # only Scheme 1 reads the concept and similarity metrics, and only with a weight on them
            uses_llm = strategy in USES_LLM_FEATURES
            with telemetry.span("selection.features") as span:
                feats, _cached = self.query_features(
                    question, passage, info.domain,
                    want_concepts=uses_llm and params.weights[m.Metric.CONCEPT] != 0,
                    want_rough_answer=uses_llm and params.weights[m.Metric.SIMILARITY] != 0)
                telemetry.set_attributes(span, {"exemplar.cached": _cached,
                                                "exemplar.llm_calls": feats.llm_calls})
            t_feat = time.perf_counter()
            if vector_search:
                with telemetry.span("selection.candidates", {"exemplar.vector_search": True}):
                    matrix = self.candidate_matrix(session, info, feats.question_vector, params)
        finally:
            if own:
                session.close()

        with telemetry.span("selection.metrics"):
            rows, inputs = self.selection_inputs(matrix, feats, params, strategy)
        fixed_tokens = self._fixed_tokens(info, question, passage)
        outs = []
        for variant in variants:
            t_start = time.perf_counter()
            chosen = resolve_params(self.defaults, info.selection_params, {**(overrides or {}), **variant}) \
                if variant else params
            with telemetry.span("selection.select"):
                selection = get_strategy(strategy)(inputs, params_for_budget(chosen, fixed_tokens))
            t_sel = time.perf_counter()
            with telemetry.span("selection.render"):
                examples = chosen_out(selection, order or self.prompt_order, matrix, rows, inputs)
                prompt = render_prompt(info, examples, question, passage)
            t_render = time.perf_counter()
            outs.append(SelectOut(
                pool=info.name, strategy=requested or (AUTO if why else strategy),
                strategy_used=strategy, why=why, examples=examples, prompt=prompt,
                prompt_tokens=approx_tokens(prompt), params=ParamsOut(**chosen.as_dict()),
                trace=trace_out(selection, matrix.example_ids[rows]),
                stop_reason=selection.stop_reason, candidates=len(selection.candidates),
                llm_calls=0 if _cached else feats.llm_calls, concepts=feats.concepts,
                rough_answer=feats.rough_answer, llm_errors=list(feats.errors),
                timings_ms={"pool": _ms(t0, t_pool), "features": _ms(t_pool, t_feat),
                            "select": _ms(t_feat if not outs else t_start, t_sel),
                            "render": _ms(t_sel, t_render), "total": _ms(t0, t_render)},
                feature_cached_calls=0 if _cached else feats.cached_calls,
                feature_prompt_tokens=0 if _cached else feats.prompt_tokens,
                feature_completion_tokens=0 if _cached else feats.completion_tokens,
                domain=info.domain, prompt_format=info.prompt_format,
            ))
        return outs

    def candidate_matrix(self, session: Session, info: PoolInfo, query_vector: np.ndarray,
                         params: SelectionParams) -> PoolMatrix:
        """The rows around the pool's top candidates by relevance, found by pgvector, as a
        small PoolMatrix; `selection_inputs` then ranks them exactly as over the whole pool.

        A few more rows than the candidates are fetched: the index returns equal distances in
        no set order, while the numpy path breaks ties by example id.
        """
        stats = self.pool_stats(session, info)
        want = candidate_count(params)
        fetch = min(want + max(8, want // 4), stats.count)
        ids = pgvector.nearest_ids(session, info.id, query_vector, fetch, ef_search=self.hnsw_ef_search,
                                   states=info.states) if fetch else []
        return load_rows_matrix(session, info.id, info.stamp, ids, complexity_range=stats.complexity_range)

    def selection_inputs(self, matrix: PoolMatrix, feats: QueryFeatures, params: SelectionParams,
                         strategy: str) -> tuple[np.ndarray, SelectionInput]:
        """The rows a strategy may look at (pool order) and their metrics.

        "all" sees the whole pool and "fixed" its seed examples (the whole pool when it has
        none), both in pool order. Every other strategy only ever considers the top candidates
        by relevance, so relevance is the one full pass over the matrix (the pool, or on
        pgvector the rows the index found); the other metrics are computed for the candidates
        alone.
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
            rows = np.sort(top_k_rows(relevance, min(candidate_count(params), n)))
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


def chosen_out(selection: Selection, order: PromptOrder, matrix: PoolMatrix, rows: np.ndarray,
               inputs: SelectionInput) -> list[ChosenOut]:
    """core's chosen positions (into ``rows``) -> the chosen examples, in prompt order."""
    score_of = dict(zip(selection.indices, selection.scores))
    out = []
    for position, pos in enumerate(selection.prompt_order(order)):
        r = int(rows[pos])
        out.append(ChosenOut(
            id=int(matrix.example_ids[r]), position=position, question=matrix.questions[r],
            answer=matrix.answers[r], passage=matrix.passages[r], origin=matrix.origins[r],
            score=round(float(score_of[pos]), 6),
            metrics=MetricsOut(**{metric.label: round(float(inputs.metrics[pos, metric]), 6)
                                  for metric in m.Metric})))
    return out


def trace_out(selection: Selection, example_ids: np.ndarray) -> list[TraceStepOut]:
    """core's trace (positions into the rows) -> the trace by example id."""
    def eid(pos: int | None) -> int | None:
        return None if pos is None else int(example_ids[pos])

    return [TraceStepOut(iteration=s.iteration, chosen=eid(s.chosen),
                         score=None if s.score is None else round(s.score, 6),
                         pruned=eid(s.pruned),
                         redundancy=list(s.redundancy) if s.redundancy else None,
                         skipped_over_budget=[eid(x) for x in s.skipped_over_budget], stop=s.stop)
            for s in selection.trace]


def candidate_count(params: SelectionParams) -> int:
    """Rows a request looks at: Scheme 1's K, and enough for top_k's and MMR's own picks."""
    return max(params.candidates, 4 * params.size_limit)


def params_for_budget(params: SelectionParams, fixed_tokens: int) -> SelectionParams:
    """The request's budget is for the whole prompt; the strategy gets what examples may use."""
    if params.token_budget is None:
        return params
    return params.merged({"token_budget": max(0, params.token_budget - fixed_tokens)})


def render_prompt(info: PoolInfo, examples: list[ChosenOut], question: str, passage: str | None) -> str:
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
