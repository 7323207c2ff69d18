"""`exemplar bench math` (the paper's Table 1) and `exemplar bench tabletop` (Table 3).

Each writes reports/<bench>/<llm>/<date>-<tag>/ (result.json, report.md, plots, the pool used,
per-question results); rerunning the same command resumes that directory.
"""

from __future__ import annotations

import datetime as dt
import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from app.config import PROJECT_ROOT

DEFAULT_REPORTS = PROJECT_ROOT / "reports"


def _names(text: str, allowed, option: str) -> list[str]:
    names = [p.strip() for p in text.split(",") if p.strip()]
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise typer.BadParameter(f"choose from {sorted(allowed)}; got {bad or text!r}",
                                 param_hint=option)
    return list(dict.fromkeys(names))


def _metered(llm, services, prefix_cache: str):
    from app.evaluation.solvers import MeteredLLM

    return MeteredLLM(llm, sessions=services.sessions, reuse_prefix=prefix_cache == "on")


def _calibrate_pool(services, llm, pool: str, dataset: str, folder: Path, n: int, say,
                    *, prefix_cache: str = "on"):
    """Calibrate Scheme 1 on the pool once (skipped when its selection_params say it was):
    epsilon and delta for the paper's share of examples within 45 % of the fixed prompt's
    tokens, and whether the LLM metrics answer more train questions right than they cost."""
    from tqdm import tqdm

    from app.evaluation import calibrate as cal
    from app.evaluation.data import load_train_questions
    from app.evaluation.math import score
    from app.evaluation.solvers import math_solver
    from app.selection.llm_features import LlmFeatureSource
    from app.selection.service import SelectionService

    base = services.selection
    with services.sessions() as session:
        info = base.pool_info(session, pool)
    if "calibration" in info.selection_params:
        say(f"pool {pool}: Scheme 1 calibrated before: {info.selection_params['calibration']}")
        return {"reused": info.selection_params["calibration"],
                "epsilon": info.selection_params.get("epsilon"),
                "delta": info.selection_params.get("delta"),
                "weights": info.selection_params.get("weights")}
    with services.sessions() as session:
        seeds = session.scalar(select_count_seeds(info.id))
    target = cal.PAPER_FRACTION.get(dataset, cal.DEFAULT_FRACTION) * seeds
    questions = load_train_questions(dataset, folder, n=n, seed=0)
    metered = _metered(llm, services, prefix_cache)
    service = SelectionService(base.sessions, base.embedder,
                               LlmFeatureSource(metered, tag="bench:calibrate"), defaults=base.defaults)
    solver = math_solver(services, pool, metered, use_abs=False, tag="bench:calibrate")
    weights = {**base.defaults.as_dict()["weights"], **(info.selection_params.get("weights") or {})}
    bar = tqdm(total=0, desc=f"calibrate {pool}", unit="question", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    def solve(q, overrides):
        return score(solver(q, "scheme1", overrides), use_abs=False)  # GSM8K train questions

    try:
        result = cal.calibrate_metrics(service, solve, pool, questions, target=target,
                                       token_share=cal.TOKEN_SHARE, weights=weights,
                                       progress=progress)
    finally:
        bar.close()
    cal.store_calibration(services.sessions, pool, result, f"{n} GSM8K train questions (seed 0)")
    base.invalidate()
    say(f"pool {pool}: Scheme 1 calibrated: epsilon {result['epsilon']}, delta {result['delta']}, "
        f"{result['mean_examples']} examples on average (target {result['target_examples']}), "
        f"{result['chosen']}: {result['why']}")
    return result


def select_count_seeds(pool_id: int):
    from sqlalchemy import func, select

    from app.store.models import Example

    return select(func.count()).where(Example.pool_id == pool_id, Example.origin == "seed")


def bench_math(
    dataset: Annotated[str, typer.Option(help="gsm8k or svamp")] = "svamp",
    limit: Annotated[Optional[int], typer.Option(help="first N test questions (default all)")] = None,
    strategy: Annotated[str, typer.Option(
        help="comma-separated: fixed, all, top_k, mmr, scheme1 and the ablations "
        "scheme1-nollm, scheme1-noconcept, scheme1-nosimilarity")] = "fixed,all,top_k,mmr,scheme1",
    pool: Annotated[Optional[str], typer.Option(
        help="pool to select from (default bench-<dataset>: PoT's prompts + their augmentations, "
        "made on first use)")] = None,
    augment: Annotated[bool, typer.Option(help="augment the bench pool once if it has no "
                                          "augmented examples")] = True,
    augment_stages: Annotated[str, typer.Option(help="stages of that augmentation")] = "1,2,3",
    pool_file: Annotated[Optional[Path], typer.Option(
        help="build the bench pool from an earlier run's pool.jsonl instead (no augmentation), "
        "to repeat that run")] = None,
    prefix_cache: Annotated[str, typer.Option(
        help="on: the server reuses the previous prompt's prefix (llama.cpp, vLLM); off: every "
        "prompt is processed in full (the paper's setting)")] = "on",
    order: Annotated[str, typer.Option(
        help="question: each question by every strategy in turn; strategy: each strategy "
        "through all questions (with the prefix cache on, fixed and all then pay for their "
        "shared opening once, as a fixed-prompt deployment does)")] = "question",
    calibrate: Annotated[bool, typer.Option(
        help="calibrate Scheme 1's epsilon and delta on held-out GSM8K train questions once per "
        "pool (stored in its selection_params), so it keeps the paper's share of examples")] = True,
    calibration_questions: Annotated[int, typer.Option(help="train questions to calibrate on")] = 20,
    data_dir: Annotated[Optional[Path], typer.Option(help="default EXEMPLAR_DATA_DIR")] = None,
    reports: Annotated[Path, typer.Option(help="reports root")] = DEFAULT_REPORTS,
    out: Annotated[Optional[Path], typer.Option(help="report directory (default "
                                                "reports/math/<llm>/<date>-<dataset>...)")] = None,
) -> None:
    """Table 1: PoT accuracy per selection strategy on GSM8K or SVAMP, with costs."""
    from tqdm import tqdm

    from app.evaluation import bench_pool, report
    from app.evaluation.data import DATASETS, load_math_questions
    from app.evaluation.math import (ORDERS, STRATEGIES, VARIANTS, ResultLog, compare, run_math_bench,
                                     strategy_spec, summarise)
    from app.evaluation.solvers import math_solver
    from app.services import build_services
    from app.store.migrate import upgrade

    if dataset not in DATASETS:
        raise typer.BadParameter(f"one of {list(DATASETS)}", param_hint="--dataset")
    if prefix_cache not in ("on", "off"):
        raise typer.BadParameter("on or off", param_hint="--prefix-cache")
    strategies = _names(strategy, set(STRATEGIES) | set(VARIANTS), "--strategy")
    if order not in ORDERS:
        raise typer.BadParameter(f"one of {list(ORDERS)}", param_hint="--order")
    stages = [int(s) for s in augment_stages.split(",") if s.strip()]
    started = time.monotonic()
    with build_services() as services:
        settings = services.settings
        upgrade(settings.database_url)
        folder = Path(data_dir or settings.data_dir)
        questions = load_math_questions(dataset, folder, limit)
        say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
        pool_name = pool or f"bench-{dataset}"
        if pool is None:
            pool_info = bench_pool.ensure_math_pool(services, dataset, pool_name, folder,
                                                    augment=augment, stages=stages,
                                                    pool_file=pool_file, log=say)
        else:
            pool_info = {"pool": pool_name, "counts": None, "augmentation": None}
        llm = services.llm.get()
        calibration = None
        if calibrate and "scheme1" in {strategy_spec(n)[0] for n in strategies}:
            calibration = _calibrate_pool(services, llm, pool_name, dataset, folder,
                                          calibration_questions, say, prefix_cache=prefix_cache)
        tag = f"{dataset}" + (f"-limit{limit}" if limit else "") + f"-prefix-{prefix_cache}"
        path = out or report.report_dir(reports, "math", llm.model, tag=tag)
        exported = bench_pool.export_pool(services, pool_name, path / "pool.jsonl")
        say(f"bench math {dataset}: {len(questions)} questions x {len(strategies)} strategies, "
            f"pool {pool_name} ({exported} examples), LLM {llm.model}; report in {path}")
        solve = math_solver(services, pool_name, _metered(llm, services, prefix_cache),
                            use_abs=dataset == "svamp")
        bar = tqdm(total=len(questions) * len(strategies), unit="answer", desc=f"bench {dataset}",
                   file=sys.stderr, dynamic_ncols=True)
        right: dict[str, int] = {s: 0 for s in strategies}

        def progress(done: int, total: int) -> None:
            bar.n = done
            bar.refresh()

        def on_result(r) -> None:
            right[r.strategy] += r.correct
            bar.set_postfix({s[:8]: right[s] for s in strategies}, refresh=False)

        try:
            results = run_math_bench(questions, strategies, solve, log=ResultLog(path / "results.jsonl"),
                                     use_abs=dataset == "svamp", progress=progress,
                                     on_result=on_result, order=order)
        finally:
            bar.close()
        summary = {s: summarise(rows) for s, rows in results.items()}
        with services.sessions() as session:
            pool_params = services.selection.pool_info(session, pool_name).selection_params
        result = {
            "bench": "math", "questions": len(questions), "summary": summary,
            "comparison": compare(summary, "scheme1", "fixed"),
            "meta": {
                "dataset": dataset, "pool": pool_name, "pool_examples": exported,
                "pool_setup": pool_info, "pool_selection_params": pool_params,
                "calibration": calibration,
                "llm": llm.describe(), "commit": report.git_commit(),
                "date": dt.datetime.now().isoformat(timespec="seconds"),
                "seconds": round(time.monotonic() - started, 1),
                "settings": {
                    "dataset": dataset, "limit": limit, "strategies": strategies,
                    "prefix_cache": prefix_cache, "order": order, "data_dir": str(folder),
                    "decoding": "greedy (temperature 0), stop at a blank line, 256 tokens",
                    "program_timeout_s": 5.0, "scoring": "PoT (abs for SVAMP)",
                    "selection_defaults": services.selection.defaults.as_dict(),
                    "augment": augment, "augment_stages": stages, "calibrate": calibrate,
                    "pool_file": str(pool_file) if pool_file else None,
                    "calibration_questions": calibration_questions,
                    "database": report.redact(settings.database_url),
                },
            },
            "notes": [
                "LLM seconds: the concept and rough-answer calls (features) and the program's "
                "generation; a call the LLM cache answered is charged what its original call took",
                "accuracy interval: Wilson 95 %; examples/tokens intervals: bootstrap 95 %",
                ("strategies run question by question, one after another, so with the prefix "
                 "cache on a strategy's prompt mostly follows another strategy's (only `all` "
                 "shares `fixed`'s opening examples): seconds here are close to prefix-off for "
                 "every strategy" if order == "question" else
                 "each strategy runs through all questions before the next, so with the prefix "
                 "cache on fixed and all pay for their fixed opening once (as a fixed-prompt "
                 "deployment does) and the selecting strategies for what they change")
                + "; bench/solve_cost.py measures scheme1 against fixed with the prefix cache off "
                "and on, each strategy's questions in a row",
                "top_k and mmr take max_examples (8) examples",
            ],
        }
        report.write_math_report(path, result)
    print(report.math_markdown(result).split("\n## Settings")[0])
    print(f"\nreport: {path / 'report.md'}")


def _templates(text: str | None) -> list[str] | None:
    from app.tabletop.tasks import TaskError, template_id

    if not text:
        return None
    try:
        return [template_id(t.strip()) for t in text.split(",") if t.strip()]
    except TaskError as exc:
        raise typer.BadParameter(str(exc), param_hint="--instructions") from None


def bench_tabletop(
    split: Annotated[str, typer.Option(help="ua-ui (Table 3), sa-si or ua-si")] = "ua-ui",
    trials: Annotated[int, typer.Option(help="scenes per instruction")] = 20,
    strategy: Annotated[str, typer.Option(
        help="comma-separated strategies: fixed is the 13 seed programs (the paper's 'all 13 "
        "prompts'), all the whole pool (seeds and augmentations), scheme1 selects from the "
        "pool")] = "fixed,all,scheme1",
    pool: Annotated[Optional[str], typer.Option(
        help="pool (default bench-tabletop: our 13 seeds + their stage-1 and stage-2 "
        "augmentations, made on first use)")] = None,
    augment: Annotated[bool, typer.Option(help="augment the bench pool once (stages 1, 2)")] = True,
    pool_file: Annotated[Optional[Path], typer.Option(
        help="build the bench pool from an earlier run's pool.jsonl instead (no augmentation), "
        "to repeat that run")] = None,
    instructions: Annotated[Optional[str], typer.Option(
        help="comma-separated templates of the split to run (ids or aliases UI1..UI6, SI1..SI8; "
        "default all)")] = None,
    workers: Annotated[int, typer.Option(
        help="solve jobs run at once by this command's own worker (0: leave the queue to "
        "`exemplar worker` processes)")] = 1,
    reports: Annotated[Path, typer.Option(help="reports root")] = DEFAULT_REPORTS,
    out: Annotated[Optional[Path], typer.Option(help="report directory")] = None,
) -> None:
    """Table 3: CaP-style robot code per strategy, judged by each task's check in the simulator."""
    import threading

    from tqdm import tqdm

    from app.config import get_settings
    from app.core.selection import STRATEGIES
    from app.evaluation import bench_pool, report
    from app.evaluation import tabletop as tt
    from app.jobs.queue import TERMINAL_STATUSES
    from app.jobs.worker import Worker
    from app.services import build_services
    from app.solve.jobs import SOLVE_KIND, enqueue_solve
    from app.solve.schemas import SolveIn
    from app.store.migrate import upgrade

    if split not in tt.SPLITS:
        raise typer.BadParameter(f"one of {list(tt.SPLITS)}", param_hint="--split")
    if trials < 1 or workers < 0:
        raise typer.BadParameter("trials >= 1 and workers >= 0")
    strategies = _names(strategy, set(STRATEGIES), "--strategy")
    try:
        specs = tt.trial_specs(split, trials, instructions=_templates(instructions))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--instructions") from None
    started = time.monotonic()
    settings = get_settings().model_copy(update={"worker_concurrency": max(1, workers)})
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    with build_services(settings) as services:
        upgrade(settings.database_url)
        pool_name = pool or "bench-tabletop"
        pool_info = (bench_pool.ensure_tabletop_pool(services, pool_name, augment=augment,
                                                     pool_file=pool_file, log=say)
                     if pool is None else {"pool": pool_name})
        llm = services.llm.get()
        path = out or report.report_dir(reports, "tabletop", llm.model,
                                        tag=f"{split}-trials{trials}")
        exported = bench_pool.export_pool(services, pool_name, path / "pool.jsonl")
        log = tt.TrialLog(path / "trials.jsonl")
        jobs, done = log.load()
        todo = tt.pending(specs, strategies, done)
        queue = services.queue
        for s, spec in todo:
            key = (s, spec["template"], spec["seed"])
            job = queue.get(jobs[key]) if key in jobs else None
            if job is None or job["status"] in ("failed", "cancelled"):
                jobs[key] = enqueue_solve(queue, SolveIn(pool=pool_name, task=spec, strategy=s),
                                          settings)
                log.queued(s, spec, jobs[key])
        say(f"bench tabletop {split}: {len(specs)} trials x {len(strategies)} strategies "
            f"({len(todo)} to run), pool {pool_name} ({exported} examples), LLM {llm.model}; "
            f"report in {path}")
        worker = None
        if workers and todo:
            from app.job_kinds import register_job_kinds

            register_job_kinds()
            worker = Worker(queue, concurrency=workers, services=services, kinds=[SOLVE_KIND],
                            lease_s=settings.worker_lease_s, poll_s=0.2)
            thread = threading.Thread(target=worker.run, name="bench-worker", daemon=True)
            thread.start()
        bar = tqdm(total=len(specs) * len(strategies), initial=len(specs) * len(strategies) - len(todo),
                   unit="trial", desc=f"tabletop {split}", file=sys.stderr, dynamic_ncols=True)
        try:
            waiting = list(todo)
            while waiting:
                still = []
                for s, spec in waiting:
                    job = queue.get(jobs[(s, spec["template"], spec["seed"])])
                    if job and job["status"] in TERMINAL_STATUSES:
                        trial = tt.trial_from_job(s, spec, job)
                        done[(s, spec["template"], spec["seed"])] = trial
                        log.finished(trial)
                        bar.update(1)
                    else:
                        still.append((s, spec))
                waiting = still
                if waiting:
                    time.sleep(1.0)
        finally:
            bar.close()
            if worker is not None:
                worker.request_stop()
                thread.join(timeout=60)
        results = {s: [done[(s, spec["template"], spec["seed"])] for spec in specs] for s in strategies}
        summary = tt.summarise_all(results)
        result = {
            "bench": "tabletop", "summary": summary,
            "meta": {"split": split, "trials_per_instruction": trials, "pool": pool_name,
                     "pool_examples": exported, "pool_setup": pool_info, "llm": llm.describe(),
                     "commit": report.git_commit(),
                     "date": dt.datetime.now().isoformat(timespec="seconds"),
                     "seconds": round(time.monotonic() - started, 1),
                     "settings": {"split": split, "trials": trials, "strategies": strategies,
                                  "instructions": instructions or "all",
                                  "workers": workers, "tabletop_timeout_s": settings.tabletop_timeout_s,
                                  "tabletop_max_actions": settings.tabletop_max_actions,
                                  "decoding": "greedy, CaP stops (a line starting with # or objects = [)",
                                  "database": report.redact(settings.database_url)}},
            "notes": ["success: the task's check on the final poses; a crash (program error, "
                      "timeout, sandbox stop, a failed job) counts as a failure",
                      "each trial is one `solve` job (selection, generation, episode) on the queue"],
        }
        tt.write_tabletop_report(path, result)
    print(tt.tabletop_markdown(result).split("\n## Settings")[0])
    print(f"\nreport: {path / 'report.md'}")
