"""`exemplar tune`: Bayesian optimisation of a pool's selection weights (app/evaluation/tune.py);
`exemplar calibrate`: a math pool's `auto` strategy by accuracy (app/evaluation/calibrate.py)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from app.evaluation.tune import TuneReport


def tune(
    pool: Annotated[str, typer.Option(help="pool to tune (its examples are the candidates)")],
    dev: Annotated[Path | None, typer.Option(
        help="dev set: GSM8K JSONL (gold after ####), PoT JSON list or SVAMP JSON; default: "
        "GSM8K train from the shared data")] = None,
    n: Annotated[int, typer.Option("--n", help="dev questions drawn from the file")] = 200,
    trials: Annotated[int, typer.Option(help="trials to run now (a resumed study adds these)")] = 30,
    seed: Annotated[int, typer.Option(help="seed of the dev sample and of the TPE sampler")] = 0,
    study: Annotated[str | None, typer.Option(
        help="study name (default select-<pool>); same name resumes")] = None,
    storage: Annotated[str | None, typer.Option(
        help="Optuna storage URL (default: beside the app database, see tune.py)")] = None,
    no_save: Annotated[bool, typer.Option("--no-save", help="do not store the best parameters "
                                          "on the pool")] = False,
    use_abs: Annotated[bool, typer.Option("--abs", help="compare abs(ans) (SVAMP)")] = False,
    holdout: Annotated[int, typer.Option(
        help="further train questions, never seen by the study: the best parameters are stored "
        "only when they beat the pool's current ones on these")] = 50,
) -> None:
    """Tune a pool's selection weights, epsilon and delta by PoT accuracy (Optuna TPE)."""
    from app.evaluation.tune import TuneOptions, run_tune
    from app.services import build_services

    options = TuneOptions(pool=pool, dev=dev, n=n, trials=trials, seed=seed, study=study,
                          storage=storage, save=not no_save, use_abs=use_abs, holdout=holdout)
    with build_services() as services:
        report = run_tune(services, options)
    print_report(report, saved=report.saved and not no_save, pool=pool)


def print_report(report: TuneReport, *, saved: bool, pool: str) -> None:
    print(f"\nhistory of study {report.study} ({report.trials} trials):")
    print(f"{'trial':>5} {'acc':>6} {'n_ex':>5} {'relev':>6} {'conc':>6} {'cmplx':>6} {'simil':>6} "
          f"{'eps':>8} {'delta':>6}")
    for h in report.history:
        w = h["weights"]
        value = "-" if h["value"] is None else f"{h['value']:.3f}"
        print(f"{h['trial']:>5} {value:>6} {h.get('mean_examples', 0):>5.2f} {w['relevance']:>6.3f} "
              f"{w['concept']:>6.3f} {w['complexity']:>6.3f} {w['similarity']:>6.3f} "
              f"{h['epsilon']:>8.5f} {h['delta']:>6.3f}")
    b = report.best_params
    print(f"\nbest PoT accuracy {report.best_value:.3f}: weights "
          + ", ".join(f"{k}={v:.3f}" for k, v in b["weights"].items())
          + f", epsilon={b['epsilon']:.5f}, delta={b['delta']:.3f}")
    if report.holdout:
        h = report.holdout
        print(f"held-out train questions ({h['questions']}): best {h['best_accuracy']:.3f} "
              f"({h['best_mean_examples']:.2f} examples), current {h['current_accuracy']:.3f} "
              f"({h['current_mean_examples']:.2f} examples)")
    if saved:
        print(f"stored on pool {pool}")
    elif report.holdout and not report.holdout["best_wins"]:
        print("not stored: the best does not beat the pool's current parameters on the "
              "held-out questions")
    else:
        print("not stored (--no-save)")


def calibrate(
    pool: Annotated[str, typer.Option(help="pool whose `auto` strategy to calibrate")],
    questions: Annotated[int, typer.Option(help="held-out GSM8K train questions to answer with "
                                           "every setting (the paired test needs enough)")] = 100,
    data_dir: Annotated[Path | None, typer.Option(help="default EXEMPLAR_DATA_DIR")] = None,
    out: Annotated[Path | None, typer.Option(
        help="report directory (default reports/math/<llm>/calibration-<pool>-n<N>); rerunning "
        "resumes it")] = None,
    prefix_cache: Annotated[str, typer.Option(help="on (as a user has it) or off")] = "on",
    allow_dirty: Annotated[bool, typer.Option(
        help="write the report from a checkout with uncommitted changes")] = False,
) -> None:
    """Calibrate a math pool for accuracy: fixed, all, top_k, mmr and Scheme 1 (a few epsilon,
    delta, with and without the LLM metrics) answer held-out train questions; the cheapest
    setting not worse than fixed by the paired test becomes the pool's `auto` strategy."""
    from app.commands.bench import _commit_or_exit
    from app.evaluation.calibrate import NotAMathPool, calibrate_math_pool
    from app.services import build_services

    if prefix_cache not in ("on", "off"):
        raise typer.BadParameter("on or off", param_hint="--prefix-cache")
    commit = _commit_or_exit(allow_dirty)
    with build_services() as services:
        try:
            choice = calibrate_math_pool(services, pool, questions=questions, commit=commit,
                                         data_dir=data_dir, out=out, prefix_cache=prefix_cache,
                                         say=lambda m: print(m, flush=True))
        except NotAMathPool as exc:
            raise typer.BadParameter(str(exc), param_hint="--pool") from None
    print(f"auto for {pool}: {choice['setting']}: {choice['why']}")
