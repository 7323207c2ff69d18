"""`exemplar tune`: Bayesian optimisation of a pool's selection weights (app/evaluation/tune.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from app.store.db import redact_url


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
    from tqdm import tqdm

    from app.evaluation import tune as tuning
    from app.llm import prompts
    from app.selection.concepts import fill_example_concepts
    from app.selection.llm_features import LlmFeatureSource
    from app.selection.service import FORMAT_TEMPLATES, SelectionService, params_from_settings, resolve_params
    from app.services import build_services

    with build_services() as services:
        settings, sessions, embedder = services.settings, services.sessions, services.embedder
        tuning.refuse_test_questions(dev)
        dev_set, held_out = tuning.split_holdout(
            tuning.load_dev_set(str(dev) if dev else None, n=n + holdout, seed=seed), holdout)
        storage_url = storage or tuning.default_storage_url(settings.database.url)
        study_name = study or f"select-{pool}"
        llm = services.llm.get()
        features = LlmFeatureSource(llm, tag=f"tune:{study_name}")
        service = SelectionService(sessions, embedder, features,
                                   defaults=params_from_settings(settings))
        with sessions() as session:
            info = service.pool_info(session, pool)
            filled = fill_example_concepts(session, info.id, features, embedder)
            session.commit()
        if filled:
            print(f"concepts computed for {filled} examples of {pool}")
        template = prompts.load(FORMAT_TEMPLATES.get(info.prompt_format, info.prompt_format))
        current = resolve_params(service.defaults, info.selection_params, None)

        def solve(prompt: str) -> str:
            return llm.complete(prompt, role="code_generation", stop=template.stop,
                                max_tokens=template.max_tokens,
                                repeat_penalty=template.repeat_penalty,
                                tag=f"tune:{study_name}").text

        def run(code: str):
            result = services.math_pool.run(code)
            return None if result.error else result.ans

        for item in tqdm(dev_set, desc="question features", unit="q"):
            service.select(pool, item.question, passage=item.passage, strategy="scheme1")
        print(f"study {study_name} in {redact_url(storage_url)}; {len(dev_set)} dev questions, "
              f"LLM {llm.model}")
        report = tuning.tune(
            service, pool, dev_set, solve=solve, run=run, trials=trials,
            storage=tuning.make_storage(storage_url), study_name=study_name, seed=seed,
            use_abs=use_abs,
            save=None if no_save else tuning.save_best_on_pool(sessions, pool, study=study_name,
                                                               dev_size=len(dev_set)),
            enqueue_current={"weights": dict(zip(("relevance", "concept", "complexity",
                                                  "similarity"), current.weights)),
                             "epsilon": current.epsilon, "delta": current.delta},
            holdout=held_out,
        )
    print_report(report, saved=report.saved and not no_save, pool=pool)


def print_report(report, *, saved: bool, pool: str) -> None:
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
    from app.commands.bench import DEFAULT_REPORTS, _commit_or_exit, calibrate_pool_for_accuracy
    from app.evaluation import report
    from app.services import build_services

    if prefix_cache not in ("on", "off"):
        raise typer.BadParameter("on or off", param_hint="--prefix-cache")
    commit = _commit_or_exit(allow_dirty)
    with build_services() as services:
        with services.sessions() as session:
            info = services.selection.pool_info(session, pool)
        if info.domain != "math":
            raise typer.BadParameter(f"pool {pool} is a {info.domain} pool; calibration answers "
                                     "math train questions", param_hint="--pool")
        llm = services.llm.get()
        folder = Path(data_dir or services.settings.paths.data_dir)
        path = out or (DEFAULT_REPORTS / "math" / report.slug(llm.model) /
                       f"calibration-{report.slug(pool)}-n{questions}")
        choice = calibrate_pool_for_accuracy(
            services, llm, pool, "gsm8k", folder, questions, lambda m: print(m, flush=True),
            out=path, commit=commit, prefix_cache=prefix_cache, recalibrate=True)
    print(f"auto for {pool}: {choice['setting']}: {choice['why']}")
