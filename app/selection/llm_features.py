"""The LLM layer as a `FeatureSource`: concept lists and zero-shot rough answers through
`app.llm.LLM.run`, so they land in (and come back from) the LLM cache like any other call.

A failing LLM does not fail selection: the feature is left out (its metric is 0 for every
example), the error is reported, and the question's features are not cached, so the next
request asks again.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import TYPE_CHECKING

from app.core.texts import embedded_text
from app.selection.features import LlmText

if TYPE_CHECKING:
    from app.protocols import LanguageModel, LLMSource

log = logging.getLogger(__name__)

ROUGH_ANSWER_TEMPLATES = {"math": "zero_shot_answer", "tabletop": "zero_shot_answer_cap"}


def clean_concepts(text: str) -> str:
    """One line of comma-separated concepts, lower-cased, duplicates dropped.

    >>> clean_concepts(" Division, equal groups,division\\n")
    'division, equal groups'
    """
    seen: list[str] = []
    for part in text.replace("\n", ",").split(","):
        item = part.strip().strip(".").lower()
        if item and item not in seen:
            seen.append(item)
    return ", ".join(seen)


class LlmFeatureSource:
    """Concepts and rough answers from an `app.llm.LLM` (or anything with its `run`)."""

    def __init__(self, llm: LanguageModel, *, tag: str | None = None) -> None:
        self.llm = llm
        self.tag = tag
        self.name = f"llm:{getattr(llm, 'model', 'unknown')}"
        self.errors: list[str] = []

    def _run(self, template: str, query: dict) -> LlmText:
        from app.llm.errors import LLMError

        try:
            done = self.llm.run(template, None, query, tag=self.tag)
        except LLMError as exc:
            log.warning("selection feature %s failed: %s", template, exc)
            return LlmText(None, 1, error=f"{template}: {exc}")
        return LlmText(done.text, 0 if done.cached else 1, cached_calls=int(done.cached),
                       prompt_tokens=done.usage.prompt_tokens,
                       completion_tokens=done.usage.completion_tokens)

    def concepts(self, text: str) -> LlmText:
        out = self._run("concept_extraction", {"text": text})
        return out if out.text is None else replace(out, text=clean_concepts(out.text) or None)

    def rough_answer(self, question: str, *, passage: str | None = None, domain: str = "math") -> LlmText:
        template = ROUGH_ANSWER_TEMPLATES.get(domain, "zero_shot_answer")
        if domain == "tabletop":
            query = {"question": question, "context": passage or ""}
        else:
            query = {"question": embedded_text(question, passage)}
        out = self._run(template, query)
        if out.text is not None and not out.text.strip():
            return replace(out, text=None)
        return out


class ProviderFeatureSource:
    """Resolves the process's LLM at call time (an `LLMProvider`, whose first `get()` may start
    the embedded model): the LLM layer when it starts, no LLM features when it cannot (the
    error is then reported)."""

    def __init__(self, provider: LLMSource) -> None:
        self._provider = provider
        self._cached: LlmFeatureSource | None = None
        self._last_error: str | None = None

    def _llm(self):
        from app.llm.errors import LLMError

        try:
            return self._provider.get()
        except LLMError as exc:
            self._last_error = f"LLM unavailable: {exc}"
            return None

    def _source(self):
        llm = self._llm()
        if llm is None:
            return None
        if self._cached is None or self._cached.llm is not llm:
            self._cached = LlmFeatureSource(llm)
        return self._cached

    @property
    def name(self) -> str:
        src = self._source()
        return src.name if src is not None else "none"

    def _unavailable(self) -> LlmText:
        return LlmText(None, 0, error=self._last_error)

    def concepts(self, text: str) -> LlmText:
        src = self._source()
        return src.concepts(text) if src is not None else self._unavailable()

    def rough_answer(self, question: str, *, passage: str | None = None, domain: str = "math") -> LlmText:
        src = self._source()
        if src is None:
            return self._unavailable()
        return src.rough_answer(question, passage=passage, domain=domain)
