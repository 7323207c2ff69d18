"""Prompt templates: one TOML file per role, rendered from examples and a query.

A template file (`app/llm/prompts/<name>.toml`) holds plain text with `{field}` slots
(`str.format`; write `{{` / `}}` for a literal brace):

    role        the role recorded with the call (token accounting groups by it)
    header      text before the first example ("" for none); callers may pass their own
    example     how one example is rendered; slots name the example's fields
    separator   text between rendered blocks (PoT: a blank line)
    query       the last block, left open for the model to continue
    prefill     optional start of the answer (slots name query fields): appended to the
                prompt, so the model only continues it; `LLM.run` puts it back in front of
                the completion (a small model then writes only what is new)
    grammar     optional GBNF grammar the answer must match (slots name query fields):
                constrained decoding on a llama.cpp server, ignored by other dialects, so
                the caller still checks the answer
    demos       optional built-in examples, used when the caller passes none
    stop        stop sequences; max_tokens, repeat_penalty: call defaults

Examples and the query are mappings (`question`, `answer`, `context`, `text`, ... as each
template names them); a missing field renders as "". A field that is a list renders as one
item per line.

>>> prompt = render("code_pot", [{"question": "2 + 3?", "answer": "ans = 2 + 3"}],
...                 {"question": "4 + 5?"})
>>> print(prompt.text)
Question: 2 + 3?
# Python code, return ans
ans = 2 + 3
<BLANKLINE>
Question: 4 + 5?
# Python code, return ans
<BLANKLINE>
>>> prompt.stop
['\\n\\n', '\\nQuestion:']
"""

from __future__ import annotations

import string
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

PROMPTS_DIR = Path(__file__).parent

# The seven roles of the paper (code generation has one template per prompt format).
ROLES = (
    "question_rephraser",
    "answer_inferrer",
    "answer_generator",
    "question_generator",
    "concept_extraction",
    "zero_shot_answer",
    "code_generation",
)


@dataclass(frozen=True)
class Prompt:
    """A rendered prompt with the call settings its template asks for."""

    text: str
    role: str
    template: str
    stop: list[str]
    max_tokens: int
    repeat_penalty: float | None = None
    prefill: str = ""
    grammar: str = ""


@dataclass(frozen=True)
class PromptTemplate:
    name: str
    role: str
    example: str
    query: str
    header: str = ""
    separator: str = "\n\n"
    stop: list[str] = field(default_factory=list)
    max_tokens: int = 256
    repeat_penalty: float | None = None
    demos: list[dict[str, Any]] = field(default_factory=list)
    description: str = ""
    prefill: str = ""
    grammar: str = ""

    def render(
        self,
        examples: Sequence[Mapping[str, Any]] | None,
        query: Mapping[str, Any],
        *,
        header: str | None = None,
    ) -> Prompt:
        """Header, examples (or the built-in demos when none are given), then the open query."""
        shots = list(examples) if examples else list(self.demos)
        blocks = []
        head = self.header if header is None else header
        if head:
            blocks.append(_fill(head, query))
        blocks.extend(_fill(self.example, shot) for shot in shots)
        prefill = _fill(self.prefill, query) if self.prefill else ""
        blocks.append(_fill(self.query, query) + prefill)
        return Prompt(
            text=self.separator.join(blocks),
            role=self.role,
            template=self.name,
            stop=list(self.stop),
            max_tokens=self.max_tokens,
            repeat_penalty=self.repeat_penalty,
            prefill=prefill,
            grammar=_fill(self.grammar, query) if self.grammar else "",
        )

    def fields(self) -> set[str]:
        """Names of the slots the example and query blocks use."""
        names = set()
        for text in (self.header, self.example, self.query, self.prefill):
            names.update(name for _, name, _, _ in string.Formatter().parse(text) if name)
        return names


def available() -> list[str]:
    return sorted(p.stem for p in PROMPTS_DIR.glob("*.toml"))


@cache
def load(name: str) -> PromptTemplate:
    """The template `app/llm/prompts/<name>.toml`; `KeyError` naming the choices if absent."""
    path = PROMPTS_DIR / f"{name}.toml"
    if not path.is_file():
        raise KeyError(f"no prompt template {name!r}; available: {', '.join(available())}")
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    known = set(PromptTemplate.__dataclass_fields__) - {"name"}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"{path.name}: unknown keys {sorted(unknown)}")
    if data.get("role") not in ROLES:
        raise ValueError(f"{path.name}: role must be one of {ROLES}")
    return PromptTemplate(name=name, **data)


def render(
    name: str,
    examples: Sequence[Mapping[str, Any]] | None,
    query: Mapping[str, Any],
    *,
    header: str | None = None,
) -> Prompt:
    return load(name).render(examples, query, header=header)


class _Blank(dict):
    def __missing__(self, key: str) -> str:
        return ""


def _fill(text: str, values: Mapping[str, Any]) -> str:
    clean = _Blank()
    for key, value in values.items():
        if isinstance(value, (list, tuple)):
            value = "\n".join(str(v) for v in value)
        clean[key] = "" if value is None else str(value).strip("\n")
    return text.format_map(clean)
