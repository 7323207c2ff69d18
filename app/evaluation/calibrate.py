"""Calibrate Scheme 1 per pool on held-out train questions: epsilon and delta, and whether the
LLM-derived metrics are worth their calls.

With the default epsilon a small pool's weighted scores rarely differ by less than epsilon,
so Scheme 1 keeps nearly every example (6.3 of PoT's 7 on SVAMP, where the paper keeps 3.26).
Calibration picks, on train questions (never test questions), the (epsilon, delta) whose mean
number of examples is nearest a target, by default the paper's fraction of the fixed prompt
(SVAMP 3.26 / 7, GSM8K 3.98 / 9: about 45 %), among the points whose prompts stay within a
share of the fixed prompt's tokens (a budget: a few long examples must not cost what the fixed
prompt costs). Selection is pure once a question's features are known, so each question's LLM
features are computed once and the grid costs nothing more.

The concept and rough-answer metrics cost two LLM calls a question (with a small model, as much
as the generation itself). `calibrate_metrics` calibrates Scheme 1 with them and without them,
answers the train questions with both, and keeps them only when they answer more of them right.

>>> pick_nearest({(0.005, 0.3): 6.2, (0.05, 0.3): 3.4, (0.1, 0.3): 1.0}, target=3.3)
((0.05, 0.3), 3.4)
>>> pick_within({(0.005, 0.3): 6.2, (0.05, 0.3): 3.4, (0.1, 0.3): 1.0}, target=3.3,
...             tokens={(0.005, 0.3): 700, (0.05, 0.3): 420, (0.1, 0.3): 200}, max_tokens=400)
((0.1, 0.3), 1.0)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

EPSILONS = (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2)
DELTAS = (0.05, 0.1, 0.2, 0.3, 0.5)
PAPER_FRACTION = {"svamp": 3.26 / 7, "gsm8k": 3.98 / 9}
DEFAULT_FRACTION = 0.45
TOKEN_SHARE = 0.45  # of the fixed prompt's tokens (the issue's bar for Scheme 1's prompts)


def pick_nearest(means: dict[tuple[float, float], float], target: float) -> tuple[tuple[float, float], float]:
    """The grid point whose mean is nearest the target; ties go to the larger delta (prunes
    less) and then the smaller epsilon."""
    best = min(means.items(), key=lambda kv: (abs(kv[1] - target), -kv[0][1], kv[0][0]))
    return best[0], best[1]


def pick_within(means: dict[tuple[float, float], float], target: float, *,
                tokens: dict[tuple[float, float], float], max_tokens: float | None
                ) -> tuple[tuple[float, float], float]:
    """`pick_nearest` among the points whose mean prompt tokens are within `max_tokens`; the
    cheapest point when none is."""
    if max_tokens is None:
        return pick_nearest(means, target)
    within = {k: v for k, v in means.items() if tokens[k] <= max_tokens}
    if not within:
        key = min(tokens, key=lambda k: (tokens[k], -k[1], k[0]))
        return key, means[key]
    return pick_nearest(within, target)


def calibrate(service: Any, pool: str, questions: Sequence[Any], *, target: float,
              token_share: float | None = None, overrides: dict | None = None,
              epsilons: Sequence[float] = EPSILONS, deltas: Sequence[float] = DELTAS,
              progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Mean Scheme 1 examples and prompt tokens over `questions` for every (epsilon, delta);
    the point nearest `target` examples whose prompts cost at most `token_share` of the fixed
    prompt's. `service` is a SelectionService (its feature cache makes the grid cheap)."""
    def select(q, strategy: str, extra: dict | None = None):
        return service.select(pool, q.question, passage=getattr(q, "passage", None),
                              strategy=strategy, overrides={**(overrides or {}), **(extra or {})})

    fixed_tokens = (sum(select(q, "fixed").prompt_tokens for q in questions) / len(questions)
                    if questions and token_share is not None else None)
    points = [(eps, delta) for eps in epsilons for delta in deltas]
    counts: dict[tuple[float, float], list[int]] = {p: [] for p in points}
    costs: dict[tuple[float, float], list[int]] = {p: [] for p in points}
    for done, q in enumerate(questions, start=1):
        outs = service.select_variants(
            pool, q.question, passage=getattr(q, "passage", None), strategy="scheme1",
            overrides=overrides, variants=[{"epsilon": e, "delta": d} for e, d in points])
        for point, sel in zip(points, outs):
            counts[point].append(len(sel.examples))
            costs[point].append(sel.prompt_tokens)
        if progress:
            progress(done, len(questions))
    means = {p: sum(v) / len(v) if v else 0.0 for p, v in counts.items()}
    tokens = {p: sum(v) / len(v) if v else 0.0 for p, v in costs.items()}
    cap = fixed_tokens * token_share if fixed_tokens is not None else None
    (eps, delta), mean_examples = pick_within(means, target, tokens=tokens, max_tokens=cap)
    return {"epsilon": eps, "delta": delta, "mean_examples": round(mean_examples, 3),
            "target_examples": round(target, 3), "questions": len(questions),
            "mean_prompt_tokens": round(tokens[(eps, delta)], 1),
            "fixed_prompt_tokens": round(fixed_tokens, 1) if fixed_tokens is not None else None,
            "token_share": token_share,
            "grid": [{"epsilon": e, "delta": d, "mean_examples": round(v, 3),
                      "mean_prompt_tokens": round(tokens[(e, d)], 1)}
                     for (e, d), v in sorted(means.items())]}


LLM_METRICS = ("concept", "similarity")


def calibrate_metrics(service: Any, solve: Callable[..., Any], pool: str, questions: Sequence[Any],
                      *, target: float, token_share: float | None, weights: dict[str, float],
                      progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Scheme 1 with and without the LLM metrics, each with its own (epsilon, delta), each
    answering `questions` (`solve(question, overrides)` -> a scored result with `correct`,
    `llm_seconds`, `feature_seconds`); the LLM metrics stay only if they answer more right."""
    candidates: dict[str, dict[str, Any]] = {}
    without = {**weights, **{m: 0.0 for m in LLM_METRICS}}
    for name, w in (("with_llm_metrics", dict(weights)), ("without_llm_metrics", without)):
        grid = calibrate(service, pool, questions, target=target, token_share=token_share,
                         overrides={"weights": w}, progress=progress)
        rows = [solve(q, {"weights": w, "epsilon": grid["epsilon"], "delta": grid["delta"]})
                for q in questions]
        n = max(1, len(rows))
        candidates[name] = {
            **{k: v for k, v in grid.items() if k != "grid"}, "weights": w,
            "correct": sum(bool(r.correct) for r in rows),
            "llm_seconds": round(sum(r.llm_seconds for r in rows) / n, 3),
            "feature_seconds": round(sum(r.feature_seconds for r in rows) / n, 3),
            "grid": grid["grid"]}
    on, off = candidates["with_llm_metrics"], candidates["without_llm_metrics"]
    chosen = "with_llm_metrics" if on["correct"] > off["correct"] else "without_llm_metrics"
    best = candidates[chosen]
    return {"epsilon": best["epsilon"], "delta": best["delta"], "weights": best["weights"],
            "mean_examples": best["mean_examples"], "target_examples": best["target_examples"],
            "mean_prompt_tokens": best["mean_prompt_tokens"], "questions": len(questions),
            "chosen": chosen,
            "why": (f"on {len(questions)} train questions the LLM metrics answered {on['correct']} "
                    f"right against {off['correct']} without them, at {on['feature_seconds']} s of "
                    "feature calls a question"),
            "candidates": {k: {kk: vv for kk, vv in v.items() if kk != "grid"}
                           for k, v in candidates.items()},
            "grid": best["grid"]}


def store_calibration(sessions: Any, pool: str, calibration: dict[str, Any], source: str) -> None:
    """Write epsilon and delta (and the weights, when calibration chose them) into the pool's
    selection_params, with a note of what they were calibrated on; bumps the pool version so
    cached matrices reload."""
    from sqlalchemy import select

    from app.store.models import Pool

    with sessions() as session:
        row = session.scalar(select(Pool).where(Pool.name == pool))
        params = dict(row.selection_params or {})
        params.update(epsilon=calibration["epsilon"], delta=calibration["delta"])
        if calibration.get("weights"):
            params["weights"] = {**(params.get("weights") or {}), **calibration["weights"]}
        note_keys = ("mean_examples", "target_examples", "questions", "mean_prompt_tokens",
                     "chosen", "why", "candidates")
        params["calibration"] = {k: calibration[k] for k in note_keys
                                 if k in calibration} | {"on": source}
        row.selection_params = params
        row.version = (row.version or 0) + 1
        session.commit()
