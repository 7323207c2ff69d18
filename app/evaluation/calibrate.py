"""Calibrate a pool on held-out train questions (never test questions).

For accuracy (what `strategy: "auto"` uses; `exemplar calibrate`, `bench math` with auto):
`run_accuracy_calibration` answers the dev questions with a small grid of settings (fixed, all,
top_k and mmr at a few k, Scheme 1 at a few epsilon and delta, with and without the LLM
metrics) through the solve service, and `choose_setting` keeps the cheapest setting whose dev
accuracy is not worse than fixed's by the paired test (one-sided exact McNemar, and at most a
margin of points lost); fixed when nothing cheaper qualifies or the dev set is too weak for the
test. The choice and its evidence go into the pool's selection_params["auto"].

For a number of examples (the older calibration, kept for bench/solve_cost.py): with the
default epsilon a small pool's weighted scores rarely differ by less than epsilon, so Scheme 1
keeps nearly every example (6.3 of PoT's 7 on SVAMP, where the paper keeps 3.26). `calibrate`
picks the (epsilon, delta) whose mean number of examples is nearest a target, by default the
paper's fraction of the fixed prompt (SVAMP 3.26 / 7, GSM8K 3.98 / 9: about 45 %), among the
points whose prompts stay within a share of the fixed prompt's tokens. With a small model that
costs accuracy (two examples on SVAMP: 4 % against fixed's 10 %), which is why `auto` is
calibrated for accuracy instead. `calibrate_metrics` calibrates Scheme 1 with and without the
LLM metrics and keeps them only when they answer more questions right.

>>> pick_nearest({(0.005, 0.3): 6.2, (0.05, 0.3): 3.4, (0.1, 0.3): 1.0}, target=3.3)
((0.05, 0.3), 3.4)
>>> pick_within({(0.005, 0.3): 6.2, (0.05, 0.3): 3.4, (0.1, 0.3): 1.0}, target=3.3,
...             tokens={(0.005, 0.3): 700, (0.05, 0.3): 420, (0.1, 0.3): 200}, max_tokens=400)
((0.1, 0.3), 1.0)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pathlib import Path

    from app.evaluation.data import MathQuestion
    from app.evaluation.math import QuestionResult
    from app.evaluation.solvers import MeteredLLM
    from app.protocols import LanguageModel
    from app.services import Services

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


# --- calibration for accuracy (what `strategy: "auto"` uses) -----------------------------------
#
# Choosing a number of examples is not choosing accuracy: with a small model, Scheme 1 held to
# the paper's share of the fixed prompt answers fewer questions right than the fixed prompt.
# `calibrate_accuracy` answers held-out train questions with a small grid of settings (the
# baselines and Scheme 1 at a few epsilon, delta, with and without the LLM metrics) and
# `choose_setting` keeps the cheapest one whose dev accuracy is not worse than fixed's by the
# paired test; when the dev set is too weak for that test, or nothing cheaper qualifies, fixed.

BASELINE = "fixed"
ALPHA = 0.05
MARGIN_POINTS = 2.0
AUTO_EPSILONS = (0.005, 0.05)
AUTO_DELTAS = (0.1, 0.3)
AUTO_KS = (3, 5)
DEFAULT_DEV_QUESTIONS = 100


@dataclass(frozen=True)
class Setting:
    """One point of the grid: a strategy and the selection knobs over the pool's."""

    name: str
    strategy: str
    overrides: dict[str, Any]


@dataclass(frozen=True)
class Outcome:
    """A setting's answers to the dev questions (in one order for every setting) and its cost."""

    correct: tuple[bool, ...]
    tokens: float           # per question: feature calls' + generation's prompt and completion
    seconds: float = 0.0    # LLM seconds per question
    examples: float = 0.0


def settings_grid(weights: Mapping[str, float], *, epsilons: Sequence[float] = AUTO_EPSILONS,
                  deltas: Sequence[float] = AUTO_DELTAS, ks: Sequence[int] = AUTO_KS,
                  ) -> list[Setting]:
    """fixed, all, top_k and mmr at each k, Scheme 1 at each (epsilon, delta) with the pool's
    weights and with the LLM metrics off.

    >>> [s.name for s in settings_grid({"relevance": 1.0}, epsilons=(0.05,), deltas=(0.3,), ks=(3,))]
    ['fixed', 'all', 'top_k k=3', 'mmr k=3', 'scheme1 eps=0.05 delta=0.3', 'scheme1-nollm eps=0.05 delta=0.3']
    """
    out = [Setting("fixed", "fixed", {}), Setting("all", "all", {})]
    for k in ks:
        out.append(Setting(f"top_k k={k}", "top_k", {"max_examples": k}))
    for k in ks:
        out.append(Setting(f"mmr k={k}", "mmr", {"max_examples": k}))
    without = {**weights, **{m: 0.0 for m in LLM_METRICS}}
    for label, w in (("scheme1", dict(weights)), ("scheme1-nollm", without)):
        for eps in epsilons:
            for delta in deltas:
                out.append(Setting(f"{label} eps={eps:g} delta={delta:g}", "scheme1",
                                   {"weights": w, "epsilon": eps, "delta": delta}))
    return out


def choose_setting(outcomes: Mapping[str, Outcome], *, baseline: str = BASELINE,
                   alpha: float = ALPHA, margin_points: float = MARGIN_POINTS
                   ) -> dict[str, Any]:
    """The cheapest setting (fewest tokens a question, then fewest seconds) that is not worse
    than `baseline` on the same dev questions: the one-sided exact McNemar test does not find
    it worse at `alpha`, and it loses at most `margin_points` points. The baseline always
    qualifies; when the dev set cannot detect a setting that loses half the baseline's right
    answers (`stats.detectable`), the baseline is kept whatever the others score.

    >>> fixed = Outcome((True,) * 12 + (False,) * 8, tokens=700)
    >>> two = Outcome((True,) * 4 + (False,) * 16, tokens=290)
    >>> same = Outcome((True,) * 12 + (False,) * 8, tokens=430)
    >>> choice = choose_setting({"fixed": fixed, "two": two, "same": same})
    >>> choice["chosen"], choice["settings"]["two"]["qualifies"]
    ('same', False)
    """
    from app.core.stats import detectable, mcnemar_worse, paired_comparison, wilson_interval

    base = outcomes[baseline]
    n = len(base.correct)
    rows: dict[str, dict[str, Any]] = {}
    for name, o in outcomes.items():
        if len(o.correct) != n:
            raise ValueError(f"{name}: {len(o.correct)} answers, {baseline}: {n}; a paired test "
                             "needs the same questions")
        right = sum(o.correct)
        lo, hi = wilson_interval(right, n)
        vs = paired_comparison(o.correct, base.correct)
        p_worse = round(mcnemar_worse(o.correct, base.correct), 4)
        qualifies = name == baseline or (p_worse >= alpha
                                         and vs["difference_points"] >= -margin_points)
        rows[name] = {"correct": right, "questions": n,
                      "accuracy": round(right / n, 4) if n else 0.0,
                      "accuracy_ci95": [round(lo, 4), round(hi, 4)],
                      "tokens": round(o.tokens, 1), "seconds": round(o.seconds, 3),
                      "examples": round(o.examples, 2),
                      "tokens_ratio": round(o.tokens / base.tokens, 4) if base.tokens else None,
                      "vs_baseline": {**vs, "mcnemar_p_worse": p_worse},
                      "qualifies": qualifies}
    power = detectable(sum(base.correct), alpha)
    if not power:
        chosen = baseline
    else:
        chosen = min((k for k, r in rows.items() if r["qualifies"]),
                     key=lambda k: (rows[k]["tokens"], rows[k]["seconds"], k != baseline, k))
    return {"chosen": chosen, "baseline": baseline, "questions": n, "alpha": alpha,
            "margin_points": margin_points, "test_has_power": power,
            "why": why_chosen(chosen, baseline, rows, power, alpha, margin_points),
            "settings": rows}


def why_chosen(chosen: str, baseline: str, rows: Mapping[str, Mapping[str, Any]], power: bool,
               alpha: float, margin_points: float) -> str:
    """One sentence a reader can act on: what was chosen, at what cost, on what evidence."""
    b = rows[baseline]
    n = b["questions"]
    lo, hi = b["accuracy_ci95"]
    base = f"{baseline} answers {b['correct']}/{n} dev (train) questions right ({100 * b['accuracy']:.1f} %, 95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"
    if not power:
        return (f"{baseline}: {base}, too few for a paired test to tell a setting that loses half "
                "of them from noise, so nothing cheaper can be shown not to be worse"
                + ("" if len(rows) > 1 else " (the other settings were not run: no answer of theirs "
                   "could change that)"))
    if chosen == baseline:
        cheaper = [k for k, r in rows.items() if r["tokens"] < b["tokens"]]
        return (f"{baseline}: {base}; none of the {len(cheaper)} cheaper settings is not worse "
                f"(one-sided exact McNemar p >= {alpha:g} and at most {margin_points:g} points lost)")
    r = rows[chosen]
    vs = r["vs_baseline"]
    clo, chi = vs["ci95_points"]
    return (f"{chosen}: {r['tokens_ratio']:.2f}x {baseline}'s tokens a question, "
            f"{vs['difference_points']:+.1f} points against it on {n} dev (train) questions "
            f"(paired 95 % CI {clo:+.1f} to {chi:+.1f}, McNemar p {vs['mcnemar_p']:.2f}); {base}")


def calibrate_accuracy(settings: Sequence[Setting], questions: Sequence[Any],
                       answer: Callable[[Any, Setting], Any], *,
                       progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Answer every question with every setting (`answer(question, setting)` -> a scored
    `QuestionResult`; a resumable log is the caller's) and choose the setting."""
    results: dict[str, list[Any]] = {s.name: [] for s in settings}
    total, done = len(settings) * len(questions), 0
    for q in questions:
        for s in settings:
            results[s.name].append(answer(q, s))
            done += 1
            if progress:
                progress(done, total)
    return choose_from_results(settings, results)


def choose_from_results(settings: Sequence[Setting],
                        results: Mapping[str, Sequence[QuestionResult]]) -> dict[str, Any]:
    """`choose_setting` over each setting's QuestionResults, with the choice as auto stores it."""
    def per_q(rows, f):
        return sum(f(r) for r in rows) / len(rows) if rows else 0.0

    outcomes = {s.name: Outcome(tuple(bool(r.correct) for r in results[s.name]),
                                tokens=per_q(results[s.name], total_tokens),
                                seconds=per_q(results[s.name], lambda r: r.llm_seconds),
                                examples=per_q(results[s.name], lambda r: r.examples))
                for s in settings}
    choice = choose_setting(outcomes)
    by_name = {s.name: s for s in settings}
    picked = by_name[choice["chosen"]]
    return {**choice, "strategy": picked.strategy, "overrides": picked.overrides,
            "grid": [{"name": s.name, "strategy": s.strategy, "overrides": s.overrides}
                     for s in settings]}


def total_tokens(result: Any) -> float:
    """A QuestionResult's tokens: every call's prompt and completion (features included)."""
    return float(getattr(result, "total_tokens", 0) or
                 (result.prompt_tokens + result.completion_tokens))


def store_auto_choice(sessions: Any, pool: str, choice: Mapping[str, Any], source: str) -> None:
    """Keep the choice and its evidence in the pool's selection_params["auto"] (what
    `strategy: "auto"` reads); the pool's own selection knobs stay as they were."""
    from sqlalchemy import select

    from app.core.clock import utcnow
    from app.selection.auto import AUTO_KEY
    from app.store.models import Pool

    with sessions() as session:
        row = session.scalar(select(Pool).where(Pool.name == pool))
        if row is None:
            from app.errors import NotFound

            raise NotFound(f"no pool named {pool!r}", field="pool")
        params = dict(row.selection_params or {})
        params[AUTO_KEY] = {
            "strategy": choice["strategy"], "overrides": dict(choice["overrides"]),
            "setting": choice["chosen"], "why": choice["why"], "on": source,
            "at": utcnow().isoformat(timespec="seconds"),
            "evidence": {k: choice[k] for k in ("baseline", "questions", "alpha", "margin_points",
                                                "test_has_power", "settings")}}
        row.selection_params = params
        session.commit()


def run_accuracy_calibration(services: Services, llm: MeteredLLM, pool: str,
                             questions: Sequence[MathQuestion], *,
                             out: Path, source: str, commit: str, model: str,
                             weights: Mapping[str, float],
                             progress: Callable[[int, int], None] | None = None,
                             settings: Sequence[Setting] | None = None) -> dict[str, Any]:
    """Answer `questions` (held-out train questions) with every setting of the grid through
    the solve service (one greedy program each, PoT's protocol), resumably (`out`/results.jsonl),
    choose, store the choice on the pool and write the calibration's report in `out`."""
    from pathlib import Path

    from app.evaluation import report
    from app.evaluation.math import ResultLog, paired_against, run_math_bench, summarise
    from app.evaluation.solvers import math_solver

    out = Path(out)
    grid = list(settings or settings_grid(weights))
    solver = math_solver(services, pool, llm, use_abs=False, tag="bench:calibrate",
                         specs={s.name: (s.strategy, s.overrides) for s in grid})
    log = ResultLog(out / "results.jsonl")
    described = report.portable_llm(llm.describe())

    def write(results: Mapping[str, Sequence[Any]], partial: str | None) -> dict[str, Any]:
        choice = choose_from_results(grid, results)
        summary = {s.name: summarise(results[s.name]) for s in grid}
        write_calibration_report(out, choice, summary, paired_against(dict(results), BASELINE),
                                 pool=pool, model=model, source=source, commit=commit,
                                 questions=len(next(iter(results.values()))), llm=described,
                                 partial=partial)
        return choice

    every = 10 * len(grid)
    seen = {"n": 0}

    def on_result(_r: Any) -> None:
        seen["n"] += 1
        if seen["n"] % every:
            return
        done = log.load()
        complete = [q for q in questions if all((s.name, q.index) in done for s in grid)]
        if complete:
            write({s.name: [done[(s.name, q.index)] for q in complete] for s in grid},
                  f"{len(complete)} of {len(questions)} dev questions so far; the pool keeps "
                  "its previous choice until the calibration ends")

    # fixed first: when it answers too few dev questions right for the paired test, no other
    # setting's answers can change the choice, and the grid is not run
    base = run_math_bench(questions, [BASELINE], solver, log=log, use_abs=False,
                          progress=progress)
    from app.core.stats import detectable

    if not detectable(sum(r.correct for r in base[BASELINE]), ALPHA):
        grid = [s for s in grid if s.name == BASELINE]
        results = base
    else:
        results = run_math_bench(questions, [s.name for s in grid], solver, log=log,
                                 use_abs=False, progress=progress, on_result=on_result)
    choice = write(results, None)
    store_auto_choice(services.sessions, pool, choice, source)
    return choice


def write_calibration_report(out: Path, choice: Mapping[str, Any], summary: Mapping[str, Any],
                             paired: Mapping[str, Any], *, pool: str, model: str, source: str,
                             commit: str, questions: int, llm: Mapping[str, Any],
                             partial: str | None = None) -> None:
    """report.md (+ result.json, the Pareto plot) of one calibration."""
    import datetime as dt
    import json
    from pathlib import Path

    from app.evaluation import report

    out = Path(out)
    rows = choice["settings"]
    result = {"bench": "calibration", "pool": pool, "questions": questions, "choice": {
        k: choice[k] for k in ("chosen", "strategy", "overrides", "why", "test_has_power", "alpha",
                               "margin_points")}, "settings": rows, "summary": summary,
        "paired": paired, "partial": partial, "meta": {"commit": commit, "llm": llm, "source": source,
                                   "date": dt.datetime.now().isoformat(timespec="seconds")}}
    report.write_result(out, result)
    points = {n: {"x": r["tokens"], "accuracy": r["accuracy"], "accuracy_ci95": r["accuracy_ci95"]}
              for n, r in rows.items()}
    report.plot_pareto(out / "accuracy_vs_tokens.png", points,
                       f"calibration of {pool}, {model}", chosen=choice["chosen"],
                       xlabel="LLM tokens per question (mean, every call)")
    lines = [f"**auto for pool `{pool}` with {model}: `{choice['chosen']}`.** {choice['why']}.", "",
             *([f"**Partial**: {partial}.", ""] if partial else []),
             f"# Calibration of `{pool}` for accuracy", "",
             f"{questions} held-out train questions ({source}); LLM **{model}** "
             f"({llm.get('server')}; loop cut {'on' if llm.get('cut_loops') else 'off'}, prefix "
             f"cache on); one greedy program a question (PoT's protocol); commit `{commit}`.", "",
             f"Rule: the cheapest setting (tokens a question, every call) that is not worse than "
             f"fixed on the same questions: the one-sided exact McNemar test does not find it worse "
             f"at {choice['alpha']:g}, and it loses at most {choice['margin_points']:g} points. "
             "When fixed answers too few questions right for that test to detect a setting that "
             "loses half of them, fixed is kept.", "",
             "| setting | accuracy (95 % CI) | difference | paired 95 % CI | McNemar p | p (worse) "
             "| examples | tokens/question | tokens | qualifies |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in sorted(rows.items(), key=lambda kv: kv[1]["tokens"]):
        lo, hi = r["accuracy_ci95"]
        vs = r["vs_baseline"]
        clo, chi = vs["ci95_points"]
        mark = " **(chosen)**" if name == choice["chosen"] else ""
        lines.append(f"| {name}{mark} | {report.pct(r['accuracy'])} ({report.pct(lo)} – "
                     f"{report.pct(hi)}) | {report.points_text(vs['difference_points'])} | "
                     f"{clo:+.1f} to {chi:+.1f} | {vs['mcnemar_p']:.3f} | {vs['mcnemar_p_worse']:.3f} "
                     f"| {r['examples']:.2f} | {r['tokens']:.0f} | {report.ratio_text(r['tokens_ratio'])} "
                     f"| {'yes' if r['qualifies'] else 'no'} |")
    lines += ["", "![accuracy against tokens, the Pareto front, the chosen point ringed]"
              "(accuracy_vs_tokens.png)", "",
              "The choice is stored on the pool (`selection_params.auto`); `strategy: \"auto\"` "
              "(the default on a calibrated pool) uses it. Knobs of each setting:", "",
              "```json", json.dumps({g["name"]: {"strategy": g["strategy"], **g["overrides"]}
                                     for g in choice["grid"]}, indent=1), "```",
              "", "Per-question results: `results.jsonl`.", ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")


class NotAMathPool(ValueError):
    """Accuracy calibration answers math train questions: a pool of another domain has none."""


def calibration_dir(root: Path, model: str, pool: str, questions: int) -> Path:
    """reports/math/<llm>/calibration-<pool>-n<N>: where a pool's calibration report goes."""
    from pathlib import Path

    from app.evaluation.report import slug

    return Path(root) / "math" / slug(model) / f"calibration-{slug(pool)}-n{questions}"


def calibrate_pool_for_accuracy(services: Services, llm: LanguageModel, pool: str, dataset: str,
                                data_dir: Path, n: int, say: Callable[[str], None], *,
                                out: Path, commit: str, prefix_cache: str = "on",
                                recalibrate: bool = False, progress: bool = True) -> dict[str, Any]:
    """The pool's `auto` choice: reused when the pool has one (unless `recalibrate`), else
    calibrated on `n` held-out GSM8K train questions (`run_accuracy_calibration`), resumably in
    `out`. `prefix_cache` "off" makes the server process every prompt in full; `progress` draws
    a bar on stderr."""
    import sys

    from tqdm import tqdm

    from app.evaluation.data import as_passage_question, load_train_questions
    from app.evaluation.solvers import metered_llm
    from app.selection.auto import calibrated_choice

    base = services.selection
    with services.sessions() as session:
        info = base.pool_info(session, pool)
    choice = calibrated_choice(info.selection_params)
    if choice and not recalibrate:
        say(f"pool {pool}: auto calibrated before: {choice['setting']} ({choice['why']})")
        return choice
    questions = load_train_questions(dataset, data_dir, n=n, seed=1)
    if info.prompt_format == "pot_passage":
        questions = [as_passage_question(q) for q in questions]
    weights = {**base.defaults.as_dict()["weights"], **(info.selection_params.get("weights") or {})}
    source = (f"{n} GSM8K train questions (seed 1)" +
              (", split into passage and question as SVAMP's" if info.prompt_format == "pot_passage" else ""))
    bar = tqdm(total=0, desc=f"calibrate {pool}", unit="answer", file=sys.stderr, dynamic_ncols=True,
               disable=not progress)

    def on_progress(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        run_accuracy_calibration(services, metered_llm(llm, services, prefix_cache), pool, questions,
                                 out=out, source=source, commit=commit, model=llm.model,
                                 weights=weights, progress=on_progress)
    finally:
        bar.close()
    with services.sessions() as session:
        chosen = calibrated_choice(base.pool_info(session, pool).selection_params)
    assert chosen is not None  # run_accuracy_calibration stored it
    say(f"pool {pool}: auto calibrated: {chosen['setting']} ({chosen['why']}); report {out / 'report.md'}")
    return chosen


def calibrate_math_pool(services: Services, pool: str, *, questions: int, commit: str,
                        data_dir: Path | None = None, out: Path | None = None,
                        prefix_cache: str = "on", say: Callable[[str], None] = print,
                        progress: bool = True) -> dict[str, Any]:
    """`exemplar calibrate`: calibrate a math pool's `auto` for accuracy again, on `questions`
    held-out GSM8K train questions, its report in `out` (default `calibration_dir` under the
    reports root); the choice. Raises `NotAMathPool` for a pool of another domain."""
    from pathlib import Path

    from app.evaluation.report import reports_root

    with services.sessions() as session:
        info = services.selection.pool_info(session, pool)
    if info.domain != "math":
        raise NotAMathPool(f"pool {pool} is a {info.domain} pool; calibration answers math train "
                           "questions")
    llm = services.llm.get()
    folder = Path(data_dir or services.settings.paths.data_dir)
    path = out or calibration_dir(reports_root(services.settings), llm.model, pool, questions)
    return calibrate_pool_for_accuracy(services, llm, pool, "gsm8k", folder, questions, say,
                                       out=path, commit=commit, prefix_cache=prefix_cache,
                                       recalibrate=True, progress=progress)
