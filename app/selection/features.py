"""Per-question features for selection: the question's embedding, its LLM concept list and the
LLM's zero-shot rough answer, computed once per question and kept in an LRU cache.

The LLM side is behind a small protocol, `FeatureSource`, so selection works with the real LLM
layer (`LlmFeatureSource`), with no LLM at all (`NoLlmFeatures`: concept and similarity become 0),
or with fixed texts in tests and benchmarks (`StaticFeatures`).

>>> src = StaticFeatures(concepts={"2 + 3?": "addition"}, rough_answers={"2 + 3?": "ans = 2 + 3"})
>>> src.concepts("2 + 3?").text, src.concepts("2 + 3?").llm_calls
('addition', 0)
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class LlmText:
    """A text the LLM produced, and how many LLM calls producing it took (0 on a cache hit);
    the tokens are the server's count of its prompt and answer (also for a cache hit)."""

    text: str | None
    llm_calls: int = 0
    error: str | None = None
    cached_calls: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0


class FeatureSource(Protocol):
    """Where the LLM-derived parts of the metrics come from."""

    name: str

    def concepts(self, text: str) -> LlmText:
        """The concepts a question relies on, as a short comma-separated list."""

    def rough_answer(self, question: str, *, passage: str | None = None, domain: str = "math") -> LlmText:
        """A zero-shot program for the question (code semantic similarity compares against it)."""


class NoLlmFeatures:
    """No LLM: concept and similarity metrics are 0 for every example."""

    name = "none"

    def concepts(self, text: str) -> LlmText:
        return LlmText(None, 0)

    def rough_answer(self, question: str, *, passage: str | None = None, domain: str = "math") -> LlmText:
        return LlmText(None, 0)


class StaticFeatures:
    """Fixed texts by question (tests, benchmarks); a question without one gets None, or the
    `default_*` callables' result when given."""

    def __init__(
        self,
        concepts: Mapping[str, str] | None = None,
        rough_answers: Mapping[str, str] | None = None,
        *,
        default_concepts: Callable[[str], str] | None = None,
        default_rough_answer: Callable[[str], str] | None = None,
        name: str = "static",
    ) -> None:
        self._concepts = dict(concepts or {})
        self._answers = dict(rough_answers or {})
        self._default_concepts = default_concepts
        self._default_answer = default_rough_answer
        self.name = name

    def concepts(self, text: str) -> LlmText:
        if text in self._concepts:
            return LlmText(self._concepts[text], 0)
        return LlmText(self._default_concepts(text) if self._default_concepts else None, 0)

    def rough_answer(self, question: str, *, passage: str | None = None, domain: str = "math") -> LlmText:
        if question in self._answers:
            return LlmText(self._answers[question], 0)
        return LlmText(self._default_answer(question) if self._default_answer else None, 0)


@dataclass(frozen=True)
class QueryFeatures:
    """Everything selection needs to know about one test question."""

    question_vector: np.ndarray
    concepts_vector: np.ndarray | None
    rough_answer_vector: np.ndarray | None
    concepts: str | None
    rough_answer: str | None
    llm_calls: int
    errors: tuple[str, ...] = ()
    cached_calls: int = 0  # answered from the LLM cache
    prompt_tokens: int = 0
    completion_tokens: int = 0


def feature_key(question: str, passage: str | None, domain: str, source: str, embedder: str,
                want_concepts: bool, want_rough_answer: bool) -> str:
    raw = "\x1f".join([question, passage or "", domain, source, embedder,
                       str(int(want_concepts)), str(int(want_rough_answer))])
    return hashlib.sha256(raw.encode("utf-8")).hexdigest()


class QueryFeatureCache:
    """A thread-safe LRU of `QueryFeatures` by `feature_key`."""

    def __init__(self, max_entries: int = 4096) -> None:
        self.max_entries = max_entries
        self._items: OrderedDict[str, QueryFeatures] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> QueryFeatures | None:
        with self._lock:
            item = self._items.get(key)
            if item is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return item

    def put(self, key: str, value: QueryFeatures) -> None:
        if self.max_entries <= 0:
            return
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.max_entries:
                self._items.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


def compute_query_features(
    question: str,
    *,
    passage: str | None,
    domain: str,
    embed: Callable[[list[str]], np.ndarray],
    source: FeatureSource,
    want_concepts: bool = True,
    want_rough_answer: bool = True,
) -> QueryFeatures:
    """Ask the source for the LLM texts, then embed the question and those texts in one batch."""
    concepts = source.concepts(question) if want_concepts else LlmText(None, 0)
    rough = (source.rough_answer(question, passage=passage, domain=domain)
             if want_rough_answer else LlmText(None, 0))
    texts = [question]
    if concepts.text:
        texts.append(concepts.text)
    if rough.text:
        texts.append(rough.text)
    vectors = embed(texts)
    pos = 1
    concepts_vec = rough_vec = None
    if concepts.text:
        concepts_vec = vectors[pos]
        pos += 1
    if rough.text:
        rough_vec = vectors[pos]
    return QueryFeatures(
        question_vector=vectors[0],
        concepts_vector=concepts_vec,
        rough_answer_vector=rough_vec,
        concepts=concepts.text,
        rough_answer=rough.text,
        llm_calls=concepts.llm_calls + rough.llm_calls,
        errors=tuple(e for e in (concepts.error, rough.error) if e),
        cached_calls=concepts.cached_calls + rough.cached_calls,
        prompt_tokens=concepts.prompt_tokens + rough.prompt_tokens,
        completion_tokens=concepts.completion_tokens + rough.completion_tokens,
    )
