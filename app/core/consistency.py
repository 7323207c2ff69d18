"""Consistency checking (paper section 3.1): is a generated answer the same answer as the original?

Two checks, in order:

1. **Output.** Both programs were executed; a generated program that failed, or whose output
   differs from the original's by Program-of-Thought comparison, is inconsistent.
2. **Steps.** Equal outputs can come from unrelated steps, so the answers' embeddings (unit
   vectors) must have a cosine similarity of at least ``threshold``.

Robot programs have no single output: both run in the same seeded scenes and their final object
positions (and the task's success check, when there is one) must agree. A scene in which the
*original* program fails says nothing about the candidate, so it is reported and skipped; only
when every scene is skipped is the verdict ``original_failed``.

Pure: execution results and embeddings come in, a :class:`Verdict` goes out.

>>> import numpy as np
>>> v = np.array([1.0, 0.0], dtype=np.float32)
>>> check_program(RunOutcome(ans=42), RunOutcome(ans=42.0), v, v, threshold=0.5).consistent
True
>>> check_program(RunOutcome(ans=42), RunOutcome(ans=41), v, v, threshold=0.5).reason
'output_mismatch'

The threshold is the caller's: the service passes ``settings.augment.similarity_threshold``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.core.answers import answers_match

DEFAULT_POSITION_TOLERANCE_M = 0.05

# Why a candidate was judged inconsistent (and the two outcomes that are not about it).
CONSISTENT = "consistent"
CANDIDATE_FAILED = "candidate_failed"        # the generated program raised or timed out
OUTPUT_MISMATCH = "output_mismatch"          # it ran, but answered something else
STEPS_DISSIMILAR = "steps_dissimilar"        # same output, steps too far apart
ORIGINAL_FAILED = "original_failed"          # the reference program itself failed: skip
FINAL_STATE_MISMATCH = "final_state_mismatch"  # robot: objects ended up elsewhere
TASK_CHECK_MISMATCH = "task_check_mismatch"    # robot: the task's success check disagrees


@dataclass(frozen=True)
class RunOutcome:
    """What one execution of a program did, as the consistency check needs it.

    ``ans``: the program's answer (math). ``error``: None, or a short "Type: message".
    ``final_positions``: robot programs, ``{object name: [x, y, z]}`` at the end.
    ``success``: robot programs with a task, the task check's verdict.
    """

    ans: Any = None
    error: str | None = None
    final_positions: Mapping[str, Sequence[float]] | None = None
    success: bool | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class Verdict:
    consistent: bool
    reason: str
    detail: str = ""
    similarity: float | None = None
    skipped_scenes: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"consistent": self.consistent, "reason": self.reason}
        if self.detail:
            out["detail"] = self.detail
        if self.similarity is not None:
            out["similarity"] = round(self.similarity, 4)
        if self.skipped_scenes:
            out["skipped_scenes"] = self.skipped_scenes
        return out


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine similarity of two vectors (0 for a zero vector)."""
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    norm = float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(a @ b / norm) if norm > 0 else 0.0


def _steps_verdict(original_embedding: np.ndarray, candidate_embedding: np.ndarray,
                   threshold: float) -> Verdict:
    similarity = cosine(original_embedding, candidate_embedding)
    if similarity < threshold:
        return Verdict(False, STEPS_DISSIMILAR,
                       f"answer steps cosine {similarity:.3f} < threshold {threshold:.3f}",
                       similarity)
    return Verdict(True, CONSISTENT, "", similarity)


def check_program(
    original: RunOutcome,
    candidate: RunOutcome,
    original_embedding: np.ndarray,
    candidate_embedding: np.ndarray,
    *,
    threshold: float,
    use_abs: bool = False,
) -> Verdict:
    """A PoT-style program against the original: same output, then similar enough steps."""
    if not original.ok:
        return Verdict(False, ORIGINAL_FAILED, f"the original program failed: {original.error}")
    if not candidate.ok:
        return Verdict(False, CANDIDATE_FAILED, f"the generated program failed: {candidate.error}")
    if not answers_match(candidate.ans, original.ans, use_abs=use_abs):
        return Verdict(False, OUTPUT_MISMATCH,
                       f"output {_short(candidate.ans)} != original {_short(original.ans)}")
    return _steps_verdict(original_embedding, candidate_embedding, threshold)


def positions_match(a: Mapping[str, Sequence[float]], b: Mapping[str, Sequence[float]],
                    tolerance_m: float = DEFAULT_POSITION_TOLERANCE_M) -> tuple[bool, str]:
    """Whether every object ends within ``tolerance_m`` (x-y distance) of the same place."""
    if set(a) != set(b):
        return False, f"different objects: {sorted(set(a) ^ set(b))}"
    for name in sorted(a):
        pa, pb = a[name], b[name]
        distance = math.hypot(float(pa[0]) - float(pb[0]), float(pa[1]) - float(pb[1]))
        if distance > tolerance_m:
            return False, f"{name} ends {distance:.3f} m from where the original put it"
    return True, ""


def check_robot(
    original_runs: Sequence[RunOutcome],
    candidate_runs: Sequence[RunOutcome],
    original_embedding: np.ndarray,
    candidate_embedding: np.ndarray,
    *,
    threshold: float,
    tolerance_m: float = DEFAULT_POSITION_TOLERANCE_M,
) -> Verdict:
    """Robot programs run pairwise in the same seeded scenes (``original_runs[i]`` and
    ``candidate_runs[i]`` share scene ``i``): final positions, then the task check, must agree in
    every scene the original handles; then the steps are compared as for math."""
    if len(original_runs) != len(candidate_runs):
        raise ValueError("original_runs and candidate_runs must cover the same scenes")
    skipped: list[dict[str, Any]] = []
    compared = 0
    for scene, (orig, cand) in enumerate(zip(original_runs, candidate_runs)):
        if not orig.ok:
            skipped.append({"scene": scene, "error": orig.error})
            continue
        compared += 1
        if not cand.ok:
            return Verdict(False, CANDIDATE_FAILED,
                           f"scene {scene}: the generated program failed: {cand.error}",
                           skipped_scenes=skipped)
        same, why = positions_match(orig.final_positions or {}, cand.final_positions or {},
                                    tolerance_m)
        if not same:
            return Verdict(False, FINAL_STATE_MISMATCH, f"scene {scene}: {why}",
                           skipped_scenes=skipped)
        if orig.success is not None and cand.success != orig.success:
            return Verdict(False, TASK_CHECK_MISMATCH,
                           f"scene {scene}: task check {cand.success} != original {orig.success}",
                           skipped_scenes=skipped)
    if compared == 0:
        return Verdict(False, ORIGINAL_FAILED, "the original program failed in every scene",
                       skipped_scenes=skipped)
    steps = _steps_verdict(original_embedding, candidate_embedding, threshold)
    return Verdict(steps.consistent, steps.reason, steps.detail, steps.similarity, skipped)


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
