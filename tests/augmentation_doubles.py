"""Stand-ins for the protocols `app.core.augmentation` runs over, for unit tests: a scripted
LLM, an in-process executor for trusted test programs and a tiny deterministic embedding."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from app.core.augmentation import Item
from app.core.consistency import RunOutcome


class ScriptedGenerator:
    """Answers each template with the next scripted text (then repeats the last one)."""

    def __init__(self, script: Mapping[str, Sequence[str]]):
        self.script = {k: list(v) for k, v in script.items()}
        self.calls: list[tuple[str, list[dict], dict]] = []

    def generate(self, template, examples, query, *, attempt):
        self.calls.append((template, [dict(e) for e in examples], dict(query)))
        texts = self.script.get(template) or [""]
        return texts.pop(0) if len(texts) > 1 else texts[0]


class PythonEvalExecutor:
    """Runs trusted test programs in this process (never LLM output: use the sandbox)."""

    domain = "math"

    def run(self, program: str, item: Item) -> list[RunOutcome]:
        namespace: dict[str, Any] = {}
        try:
            exec(compile(program, "<program>", "exec"), namespace)  # noqa: S102 - tests only
        except Exception as exc:  # noqa: BLE001
            return [RunOutcome(error=f"{type(exc).__name__}: {exc}")]
        return [RunOutcome(ans=namespace.get("ans"))]


def bag_of_words_embed(texts: Sequence[str]) -> np.ndarray:
    """A tiny deterministic embedding (hashed identifiers), for tests."""
    dim = 64
    out = np.zeros((len(texts), dim), dtype=np.float32)
    for row, text in enumerate(texts):
        for token in re.findall(r"[A-Za-z_]+|\d+", text):
            out[row, sum(map(ord, token)) % dim] += 1.0
        norm = np.linalg.norm(out[row])
        if norm:
            out[row] /= norm
    return out
