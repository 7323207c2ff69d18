"""Calibrate Scheme 1's epsilon and delta per pool, on held-out train questions.

With the default epsilon a small pool's weighted scores rarely differ by less than epsilon,
so Scheme 1 keeps nearly every example (6.3 of PoT's 7 on SVAMP, where the paper keeps 3.26).
Calibration picks, on train questions (never test questions), the (epsilon, delta) whose mean
number of examples is nearest a target, by default the paper's fraction of the fixed prompt
(SVAMP 3.26 / 7, GSM8K 3.98 / 9: about 45 %). Selection is pure once a question's features are
known, so each question's LLM features are computed once and the grid costs nothing more.

>>> pick_nearest({(0.005, 0.3): 6.2, (0.05, 0.3): 3.4, (0.1, 0.3): 1.0}, target=3.3)
((0.05, 0.3), 3.4)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

EPSILONS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2)
DELTAS = (0.05, 0.1, 0.2, 0.3, 0.5)
PAPER_FRACTION = {"svamp": 3.26 / 7, "gsm8k": 3.98 / 9}
DEFAULT_FRACTION = 0.45


def pick_nearest(means: dict[tuple[float, float], float], target: float) -> tuple[tuple[float, float], float]:
    """The grid point whose mean is nearest the target; ties go to the larger delta (prunes
    less) and then the smaller epsilon."""
    best = min(means.items(), key=lambda kv: (abs(kv[1] - target), -kv[0][1], kv[0][0]))
    return best[0], best[1]


def calibrate(service: Any, pool: str, questions: Sequence[Any], *, target: float,
              overrides: dict | None = None, epsilons: Sequence[float] = EPSILONS,
              deltas: Sequence[float] = DELTAS,
              progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Mean Scheme 1 examples over `questions` for every (epsilon, delta); the nearest to
    `target`. `service` is a SelectionService (its feature cache makes the grid cheap)."""
    means: dict[tuple[float, float], float] = {}
    total = len(epsilons) * len(deltas) * len(questions)
    done = 0
    for eps in epsilons:
        for delta in deltas:
            counts = []
            for q in questions:
                sel = service.select(pool, q.question, passage=getattr(q, "passage", None),
                                     strategy="scheme1",
                                     overrides={**(overrides or {}), "epsilon": eps, "delta": delta})
                counts.append(len(sel.examples))
                done += 1
                if progress:
                    progress(done, total)
            means[(eps, delta)] = sum(counts) / len(counts) if counts else 0.0
    (eps, delta), mean_examples = pick_nearest(means, target)
    return {"epsilon": eps, "delta": delta, "mean_examples": round(mean_examples, 3),
            "target_examples": round(target, 3), "questions": len(questions),
            "grid": [{"epsilon": e, "delta": d, "mean_examples": round(v, 3)}
                     for (e, d), v in sorted(means.items())]}


def store_calibration(sessions: Any, pool: str, calibration: dict[str, Any], source: str) -> None:
    """Write epsilon and delta into the pool's selection_params (weights untouched), with a note
    of what they were calibrated on; bumps the pool version so cached matrices reload."""
    from sqlalchemy import select

    from app.store.models import Pool

    with sessions() as session:
        row = session.scalar(select(Pool).where(Pool.name == pool))
        params = dict(row.selection_params or {})
        params.update(epsilon=calibration["epsilon"], delta=calibration["delta"])
        params["calibration"] = {k: calibration[k] for k in ("mean_examples", "target_examples",
                                                             "questions")} | {"on": source}
        row.selection_params = params
        row.version = (row.version or 0) + 1
        session.commit()
