"""Selection for many questions over one pool in one request (POST /v1/select:batch).

What a batch shares, it does once: the pool row and its matrix, the parameters, and the
encoder. Every question's LLM texts (concepts, rough answer: only Scheme 1 with a weight on
them asks) are fetched first, then all the texts of all the questions go to the encoder in one
`encode` call, and each question's selection runs as `SelectionService.select` runs it, on
those features. A question whose features the service has cached costs no encoding at all.

    out = select_batch(service, "gsm8k", [BatchQuestion(question="How many eggs?"), ...])
    out.embedding_calls, [len(r.examples) for r in out.results]     # (1, [4, 4, ...])
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.core.metrics import Metric
from app.core.selection import USES_LLM_FEATURES, PromptOrder
from app.core.texts import embedded_text
from app.examples.pool_embedding import check_selectable
from app.schema_types import NoNulText
from app.selection.features import LlmText, QueryFeatureCache, QueryFeatures, feature_key
from app.selection.schemas import SelectKnobs, SelectOut, StrategyName
from app.selection.selector import SelectionService, resolve_params

MAX_BATCH_QUESTIONS = 256


class BatchQuestion(BaseModel):
    model_config = ConfigDict(extra="forbid")

    question: NoNulText = Field(min_length=1, max_length=100_000, description="The test question.")
    passage: NoNulText | None = Field(default=None, max_length=100_000,
                                      description="Context of the question (SVAMP passage, CaP "
                                      "`objects = [...]`).")

    @field_validator("question")
    @classmethod
    def _not_blank(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must not be blank")
        return v


class SelectBatchIn(SelectKnobs):
    pool: str = Field(min_length=1, max_length=100, description="Name of the pool to select from.")
    questions: list[BatchQuestion] = Field(
        min_length=1, max_length=MAX_BATCH_QUESTIONS,
        description=f"The test questions (at most {MAX_BATCH_QUESTIONS}); each gets the "
        "selection /v1/select would give it, in this order.")
    strategy: StrategyName = Field(default="scheme1", description="As in /v1/select, for every "
                                   "question.")


class SelectBatchOut(BaseModel):
    pool: str
    strategy: str
    results: list[SelectOut] = Field(description="One per question, in the request's order.")
    embedding_calls: int = Field(description="Encoder calls this request made: 1, or 0 when "
                                 "every question's features were cached.")
    llm_calls: int = Field(description="LLM calls for the questions' features, all questions.")
    timings_ms: dict[str, float] = Field(description="features (LLM texts and the one encoder "
                                         "call), select (every question's selection), total")


@dataclass(frozen=True)
class _Wanted:
    key: str
    question: str
    passage: str | None
    domain: str
    want_concepts: bool
    want_rough_answer: bool


def select_batch(
    service: SelectionService,
    pool: str,
    questions: Sequence[BatchQuestion],
    *,
    overrides: dict | None = None,
    strategy: str = "scheme1",
    order: PromptOrder | None = None,
) -> SelectBatchOut:
    t0 = time.perf_counter()
    with service.sessions() as session:
        info = service.pool_info(session, pool)
    check_selectable(info.name, info.embedding_model, info.embedding_dim, service.embedder)
    params = resolve_params(service.defaults, info.selection_params, overrides)
    uses_llm = strategy in USES_LLM_FEATURES
    source = service.features
    want_concepts = uses_llm and params.weights[Metric.CONCEPT] != 0
    want_rough = uses_llm and params.weights[Metric.SIMILARITY] != 0
    source_name = source.name if (want_concepts or want_rough) else "none"
    embedder_name = getattr(service.embedder, "name", "")

    wanted = [_Wanted(feature_key(q.question, q.passage, info.domain, source_name, embedder_name,
                                  want_concepts, want_rough),
                      q.question, q.passage, info.domain, want_concepts, want_rough)
              for q in questions]
    known: dict[str, QueryFeatures] = {}
    for w in wanted:
        hit = service.feature_cache.get(w.key) if w.key not in known else None
        if hit is not None:
            known[w.key] = hit
    computed = _compute(service, [w for w in dict((w.key, w) for w in wanted).values()
                                  if w.key not in known])
    for key, feats in computed.items():
        if not feats.errors:  # as the service does: a failed LLM call is asked again next time
            service.feature_cache.put(key, feats)
    t_feat = time.perf_counter()

    # The service's own selection, its feature lookups answered by this batch's features.
    prefetched = QueryFeatureCache(max_entries=len(known) + len(computed))
    for key, feats in {**known, **computed}.items():
        prefetched.put(key, feats)
    view = copy.copy(service)
    view.feature_cache = prefetched
    results = []
    reported: set[str] = set()
    for q, w in zip(questions, wanted):
        out = view.select(pool, q.question, passage=q.passage, overrides=overrides,
                          strategy=strategy, order=order)
        feats = computed.get(w.key)
        if feats is not None and w.key not in reported:  # its LLM cost, once, where it was paid
            reported.add(w.key)
            out = out.model_copy(update={
                "llm_calls": feats.llm_calls, "feature_cached_calls": feats.cached_calls,
                "feature_prompt_tokens": feats.prompt_tokens,
                "feature_completion_tokens": feats.completion_tokens})
        results.append(out)
    t_end = time.perf_counter()
    return SelectBatchOut(
        pool=info.name, strategy=strategy, results=results, embedding_calls=1 if computed else 0,
        llm_calls=sum(f.llm_calls for f in computed.values()),
        timings_ms={"features": _ms(t0, t_feat), "select": _ms(t_feat, t_end),
                    "total": _ms(t0, t_end)})


def _compute(service: SelectionService, wanted: Sequence[_Wanted]) -> dict[str, QueryFeatures]:
    """The features of every question in `wanted`: its LLM texts, then one encoder call for
    all the texts of all of them."""
    if not wanted:
        return {}
    source = service.features
    none = LlmText(None, 0)
    llm: list[tuple[LlmText, LlmText]] = []
    texts: list[str] = []
    for w in wanted:
        concepts = source.concepts(w.question) if w.want_concepts else none
        rough = (source.rough_answer(w.question, passage=w.passage, domain=w.domain)
                 if w.want_rough_answer else none)
        llm.append((concepts, rough))
        texts.append(embedded_text(w.question, w.passage))
        texts.extend(t.text for t in (concepts, rough) if t.text)
    vectors = service.embedder.encode(texts)
    out: dict[str, QueryFeatures] = {}
    pos = 0
    for w, (concepts, rough) in zip(wanted, llm):
        question_vector = vectors[pos]
        pos += 1
        concepts_vector = rough_vector = None
        if concepts.text:
            concepts_vector = vectors[pos]
            pos += 1
        if rough.text:
            rough_vector = vectors[pos]
            pos += 1
        out[w.key] = QueryFeatures(
            question_vector=question_vector, concepts_vector=concepts_vector,
            rough_answer_vector=rough_vector, concepts=concepts.text, rough_answer=rough.text,
            llm_calls=concepts.llm_calls + rough.llm_calls,
            errors=tuple(e for e in (concepts.error, rough.error) if e),
            cached_calls=concepts.cached_calls + rough.cached_calls,
            prompt_tokens=concepts.prompt_tokens + rough.prompt_tokens,
            completion_tokens=concepts.completion_tokens + rough.completion_tokens)
    return out


def _ms(a: float, b: float) -> float:
    return round((b - a) * 1000.0, 3)
