"""`exemplar bench math` (the paper's Table 1) and `exemplar bench tabletop` (Table 3).

Each writes reports/<bench>/<llm>/<date>-<tag>/ (result.json, report.md, plots, the pool used,
per-question results); rerunning the same command resumes that directory.
"""

from __future__ import annotations

import datetime as dt
import sys
import time
from pathlib import Path
from typing import Annotated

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


def _commit_or_exit(allow_dirty: bool) -> str:
    from app.evaluation import report

    try:
        return report.report_commit(allow_dirty)
    except report.DirtyTree as exc:
        raise typer.BadParameter(str(exc), param_hint="--allow-dirty") from None


def calibrate_pool_for_accuracy(services, llm, pool: str, dataset: str, folder: Path, n: int, say, *,
                                out: Path, commit: str, prefix_cache: str = "on",
                                recalibrate: bool = False) -> dict:
    """The pool's `auto` choice: reused when the pool has one (unless `recalibrate`), else
    calibrated on `n` held-out GSM8K train questions (app/evaluation/calibrate.py), resumably in
    `out`."""
    from tqdm import tqdm

    from app.evaluation import calibrate as cal
    from app.evaluation.data import as_passage_question, load_train_questions
    from app.selection.auto import calibrated_choice

    base = services.selection
    with services.sessions() as session:
        info = base.pool_info(session, pool)
    choice = calibrated_choice(info.selection_params)
    if choice and not recalibrate:
        say(f"pool {pool}: auto calibrated before: {choice['setting']} ({choice['why']})")
        return choice
    questions = load_train_questions(dataset, folder, n=n, seed=1)
    if info.prompt_format == "pot_passage":
        questions = [as_passage_question(q) for q in questions]
    weights = {**base.defaults.as_dict()["weights"], **(info.selection_params.get("weights") or {})}
    source = (f"{n} GSM8K train questions (seed 1)" +
              (", split into passage and question as SVAMP's" if info.prompt_format == "pot_passage" else ""))
    bar = tqdm(total=0, desc=f"calibrate {pool}", unit="answer", file=sys.stderr, dynamic_ncols=True)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        cal.run_accuracy_calibration(services, _metered(llm, services, prefix_cache), pool, questions,
                                     out=out, source=source, commit=commit, model=llm.model,
                                     weights=weights, progress=progress)
    finally:
        bar.close()
    with services.sessions() as session:
        choice = calibrated_choice(base.pool_info(session, pool).selection_params)
    say(f"pool {pool}: auto calibrated: {choice['setting']} ({choice['why']}); report {out / 'report.md'}")
    return choice


def protocol_of(retries: int, samples: int, temperature: float | None) -> dict:
    """How each question is answered, as the report names it.

    >>> protocol_of(0, 1, None)["name"], protocol_of(2, 1, None)["name"], protocol_of(0, 5, None)["name"]
    ('one shot', 'retries=2', 'samples=5')
    """
    from app.core.solve import SAMPLE_TEMPERATURE

    parts = ([f"retries={retries}"] if retries else []) + ([f"samples={samples}"] if samples > 1 else [])
    temp = temperature if temperature is not None else (SAMPLE_TEMPERATURE if samples > 1 else 0.0)
    return {"name": ", ".join(parts) or "one shot", "tag": "-".join(p.replace("=", "") for p in parts) or "oneshot",
            "retries": retries, "samples": samples, "temperature": temp,
            "decoding": ("greedy (temperature 0)" if samples == 1 else
                         f"{samples} samples at temperature {temp:g} (seeds 0..{samples - 1}), majority "
                         "vote over the programs that ran, ties to the first") +
                        ", stop at a blank line, 256 tokens" +
                        (f"; a failed program goes back with its error, up to {retries} more tries"
                         if retries else "")}


def bench_math(
    dataset: Annotated[str, typer.Option(help="gsm8k or svamp")] = "svamp",
    limit: Annotated[int | None, typer.Option(help="first N test questions (default all)")] = None,
    strategy: Annotated[str, typer.Option(
        help="comma-separated: fixed, auto (the pool's calibrated choice), all, top_k, mmr, "
        "scheme1 and the ablations scheme1-nollm, scheme1-noconcept, scheme1-nosimilarity")] = "fixed,auto",
    retries: Annotated[int, typer.Option(help="tries after the first when a program fails (0: PoT's "
                                         "one shot)", min=0, max=3)] = 0,
    samples: Annotated[int, typer.Option(help="self-consistency: programs sampled per question, "
                                         "majority vote (1: one greedy program)", min=1, max=10)] = 1,
    temperature: Annotated[float | None, typer.Option(
        help="sampling temperature with --samples > 1 (default 0.4, PoT's)")] = None,
    pool: Annotated[str | None, typer.Option(
        help="pool to select from (default bench-<dataset>: PoT's prompts + their augmentations, "
        "made on first use)")] = None,
    augment: Annotated[bool, typer.Option(help="augment the bench pool once if it has no "
                                          "augmented examples")] = True,
    augment_stages: Annotated[str, typer.Option(help="stages of that augmentation")] = "1,2,3",
    pool_file: Annotated[Path | None, typer.Option(
        help="build the bench pool from an earlier run's pool.jsonl instead (no augmentation), "
        "to repeat that run")] = None,
    prefix_cache: Annotated[str, typer.Option(
        help="on: the server reuses the previous prompt's prefix (llama.cpp, vLLM), as a user has "
        "it; off: every prompt is processed in full (the paper's setting)")] = "on",
    order: Annotated[str, typer.Option(
        help="question: each question by every strategy in turn; strategy: each strategy "
        "through all questions (with the prefix cache on, fixed and all then pay for their "
        "shared opening once, as a fixed-prompt deployment does)")] = "question",
    calibrate: Annotated[bool, typer.Option(
        help="with auto: calibrate the pool for accuracy on held-out GSM8K train questions once "
        "(stored on the pool; reused afterwards)")] = True,
    recalibrate: Annotated[bool, typer.Option(help="calibrate again even if the pool has a choice")] = False,
    calibration_questions: Annotated[int, typer.Option(help="train questions to calibrate on")] = 100,
    calibration_out: Annotated[Path | None, typer.Option(
        help="the calibration's report directory (default reports/math/<llm>/calibration-<pool>-n<N>)")] = None,
    allow_dirty: Annotated[bool, typer.Option(
        help="write the report from a checkout with uncommitted changes (recorded as +dirty)")] = False,
    data_dir: Annotated[Path | None, typer.Option(help="default EXEMPLAR_DATA_DIR")] = None,
    reports: Annotated[Path, typer.Option(help="reports root")] = DEFAULT_REPORTS,
    out: Annotated[Path | None, typer.Option(help="report directory (default "
                                                "reports/math/<llm>/<date>-<dataset>...)")] = None,
) -> None:
    """Table 1: PoT accuracy per selection strategy on GSM8K or SVAMP, with costs and paired
    comparisons against fixed; rerunning the same command resumes it."""
    from tqdm import tqdm

    from app.evaluation import bench_pool, report
    from app.evaluation.data import DATASETS, load_math_questions
    from app.evaluation.math import ORDERS, STRATEGIES, VARIANTS, ResultLog, run_math_bench
    from app.evaluation.solvers import math_solver
    from app.services import build_services, migrate_database

    if dataset not in DATASETS:
        raise typer.BadParameter(f"one of {list(DATASETS)}", param_hint="--dataset")
    if prefix_cache not in ("on", "off"):
        raise typer.BadParameter("on or off", param_hint="--prefix-cache")
    strategies = _names(strategy, set(STRATEGIES) | set(VARIANTS) | {"auto"}, "--strategy")
    if order not in ORDERS:
        raise typer.BadParameter(f"one of {list(ORDERS)}", param_hint="--order")
    if samples > 1 and temperature == 0:
        raise typer.BadParameter("samples > 1 needs a temperature > 0", param_hint="--temperature")
    commit = _commit_or_exit(allow_dirty)
    protocol = protocol_of(retries, samples, temperature)
    stages = [int(s) for s in augment_stages.split(",") if s.strip()]
    started = time.monotonic()
    with build_services() as services:
        settings = services.settings
        migrate_database(settings)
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
        auto = None
        auto_report = Path("-")
        if "auto" in strategies:
            cal_dir = calibration_out or (Path(reports) / "math" / report.slug(llm.model) /
                                          f"calibration-{report.slug(pool_name)}-n{calibration_questions}")
            if calibrate:
                auto = calibrate_pool_for_accuracy(
                    services, llm, pool_name, dataset, folder, calibration_questions, say,
                    out=cal_dir, commit=commit, prefix_cache=prefix_cache, recalibrate=recalibrate)
            else:
                from app.selection.auto import calibrated_choice

                with services.sessions() as session:
                    auto = calibrated_choice(services.selection.pool_info(session, pool_name).selection_params)
            auto_report = cal_dir / "report.md"
        tag = f"{dataset}" + (f"-limit{limit}" if limit else "") + f"-{protocol['tag']}"
        path = out or report.report_dir(reports, "math", llm.model, tag=tag)
        if auto is not None and auto_report.exists():  # a link from this report to the calibration's
            import os

            auto = {**auto, "report": os.path.relpath(auto_report.resolve(), Path(path).resolve())}
        exported = bench_pool.export_pool(services, pool_name, path / "pool.jsonl")
        say(f"bench math {dataset} ({protocol['name']}): {len(questions)} questions x "
            f"{len(strategies)} strategies, pool {pool_name} ({exported} examples), LLM {llm.model}; "
            f"report in {path}")
        solve = math_solver(services, pool_name, _metered(llm, services, prefix_cache),
                            use_abs=dataset == "svamp", retries=retries, samples=samples)
        log = ResultLog(path / "results.jsonl")
        with services.sessions() as session:
            pool_params = services.selection.pool_info(session, pool_name).selection_params
        meta = {
            "dataset": dataset, "pool": pool_name, "pool_examples": exported,
            "pool_setup": pool_info, "pool_selection_params": pool_params, "auto": auto,
            "protocol": protocol, "llm": report.portable_llm(llm.describe()), "commit": commit,
            "date": dt.datetime.now().isoformat(timespec="seconds"),
            "settings": {
                "dataset": dataset, "limit": limit, "strategies": strategies,
                "protocol": protocol["name"], "retries": retries, "samples": samples,
                "prefix_cache": prefix_cache, "loop_cut": bool(getattr(llm, "cut_loops", False)),
                "order": order, "data": ("svamp/SVAMP.json" if dataset == "svamp"
                                         else "gsm8k/test_pot.json") + " under EXEMPLAR_DATA_DIR",
                "decoding": protocol["decoding"],
                "program_timeout_s": 5.0, "scoring": "PoT (abs for SVAMP)",
                "selection_defaults": services.selection.defaults.as_dict(),
                "augment": augment, "augment_stages": stages, "calibrate": calibrate,
                "pool_file": report.relative(pool_file) if pool_file else None,
                "calibration_questions": calibration_questions,
                "database": report.redact(settings.database_url).split(":", 1)[0],
            },
        }
        bar = tqdm(total=len(questions) * len(strategies), unit="answer", desc=f"bench {dataset}",
                   file=sys.stderr, dynamic_ncols=True)
        right: dict[str, int] = {s: 0 for s in strategies}
        count = {"n": 0}

        def progress(done: int, total: int) -> None:
            bar.n = done
            bar.refresh()

        def on_result(r) -> None:
            right[r.strategy] += r.correct
            bar.set_postfix({s[:8]: right[s] for s in strategies}, refresh=False)
            count["n"] += 1
            if count["n"] % (10 * len(strategies)) == 0:
                _write_math(path, questions, strategies, log, meta, started, partial=True)

        try:
            run_math_bench(questions, strategies, solve, log=log, use_abs=dataset == "svamp",
                           progress=progress, on_result=on_result, order=order)
        finally:
            bar.close()
        result = _write_math(path, questions, strategies, log, meta, started, partial=False)
    print(report.math_markdown(result).split("\n## Settings")[0])
    print(f"\nreport: {path / 'report.md'}")


def _write_math(path: Path, questions, strategies, log, meta: dict, started: float, *,
                partial: bool) -> dict:
    """The report from what results.jsonl holds: the questions every strategy has answered
    (paired), marked partial while the run goes on."""
    from app.evaluation import report
    from app.evaluation.math import conclusion, paired_against, summarise

    done = log.load()
    complete = [q for q in questions if all((s, q.index) in done for s in strategies)]
    results = {s: [done[(s, q.index)] for q in complete] for s in strategies}
    summary = {s: summarise(rows) for s, rows in results.items()}
    paired = paired_against(results, "fixed") if "fixed" in strategies else {}
    line = (conclusion(summary, paired, baseline="fixed", pool=meta["pool"], model=meta["llm"]["model"])
            if paired and complete else "")
    auto = meta.get("auto")
    if line and auto and "auto" in strategies:
        line += (f" `auto` ran `{auto.get('setting')}`, the pool's calibrated choice"
                 + (f" ([calibration]({auto['report']}))" if auto.get("report") else "") + ".")
    if complete and not paired:
        only = ", ".join(f"`{s}` {100 * summary[s]['accuracy']:.1f} %" for s in strategies)
        line = (f"**No comparison here**: only {only} ran on these {len(complete)} questions; "
                "a run with fixed and another strategy compares them question by question.")
    recommended = line.split("`")[1] if line.startswith("**Use `") else None
    result = {
        "bench": "math", "questions": len(complete), "summary": summary, "baseline": "fixed",
        "paired": paired, "conclusion": line, "recommended": recommended,
        "partial": (f"{len(complete)} of {len(questions)} questions answered by every strategy so "
                    "far; rerun the same command to resume") if partial or len(complete) < len(questions) else None,
        "meta": {**meta, "seconds": round(time.monotonic() - started, 1)},
        "notes": [
            "accuracy interval: Wilson 95 %; paired comparisons: the same questions both sides, "
            "paired bootstrap 95 % interval of the difference, exact McNemar test",
            "verdict against fixed: better = McNemar p < 0.05 and ahead; worse = one-sided "
            "McNemar p < 0.05 or more than 2 points behind; else not worse",
            "LLM seconds: the concept and rough-answer calls (features) and every generation "
            "(retries, samples); a call the LLM cache answered is charged what its original call took",
            "tokens/question: every call's prompt and completion tokens, as the server counted them",
            "failures: the reported answer's program crashed, timed out or set no `ans`",
            f"the LLM's prefix cache is {meta['settings']['prefix_cache']} and its loop cut "
            f"{'on' if meta['settings']['loop_cut'] else 'off'}, as a user of the service has them",
        ],
    }
    if complete:
        report.write_math_report(path, result)
    return result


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
    pool: Annotated[str | None, typer.Option(
        help="pool (default bench-tabletop: our 13 seeds + their stage-1 and stage-2 "
        "augmentations, made on first use)")] = None,
    augment: Annotated[bool, typer.Option(help="augment the bench pool once (stages 1, 2)")] = True,
    pool_file: Annotated[Path | None, typer.Option(
        help="build the bench pool from an earlier run's pool.jsonl instead (no augmentation), "
        "to repeat that run")] = None,
    instructions: Annotated[str | None, typer.Option(
        help="comma-separated templates of the split to run (ids or aliases UI1..UI6, SI1..SI8; "
        "default all)")] = None,
    workers: Annotated[int, typer.Option(
        help="solve jobs run at once by this command's own worker (0: leave the queue to "
        "`exemplar worker` processes)")] = 1,
    retries: Annotated[int, typer.Option(help="tries after the first when a program crashes or "
                                         "fails the task's check", min=0, max=3)] = 0,
    allow_dirty: Annotated[bool, typer.Option(
        help="write the report from a checkout with uncommitted changes (recorded as +dirty)")] = False,
    reports: Annotated[Path, typer.Option(help="reports root")] = DEFAULT_REPORTS,
    out: Annotated[Path | None, typer.Option(help="report directory")] = None,
) -> None:
    """Table 3: CaP-style robot code per strategy, judged by each task's check in the simulator."""
    import threading

    from tqdm import tqdm

    from app.config import get_settings
    from app.core.selection import STRATEGIES
    from app.evaluation import bench_pool, report
    from app.evaluation import tabletop as tt
    from app.jobs.states import TERMINAL_STATES
    from app.jobs.worker import Worker
    from app.services import build_services, migrate_database
    from app.solve.jobs import SOLVE_KIND, enqueue_solve
    from app.solve.schemas import SolveIn

    if split not in tt.SPLITS:
        raise typer.BadParameter(f"one of {list(tt.SPLITS)}", param_hint="--split")
    if trials < 1 or workers < 0:
        raise typer.BadParameter("trials >= 1 and workers >= 0")
    strategies = _names(strategy, set(STRATEGIES) | {"auto"}, "--strategy")
    commit = _commit_or_exit(allow_dirty)
    try:
        specs = tt.trial_specs(split, trials, instructions=_templates(instructions))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--instructions") from None
    started = time.monotonic()
    settings = get_settings().model_copy(update={"worker_concurrency": max(1, workers)})
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    with build_services(settings) as services:
        migrate_database(settings)
        pool_name = pool or "bench-tabletop"
        pool_info = (bench_pool.ensure_tabletop_pool(services, pool_name, augment=augment,
                                                     pool_file=pool_file, log=say)
                     if pool is None else {"pool": pool_name})
        llm = services.llm.get()
        path = out or report.report_dir(reports, "tabletop", llm.model,
                                        tag=f"{split}-trials{trials}" + (f"-retries{retries}" if retries else ""))
        exported = bench_pool.export_pool(services, pool_name, path / "pool.jsonl")
        log = tt.TrialLog(path / "trials.jsonl")
        jobs, done = log.load()
        todo = tt.pending(specs, strategies, done)
        queue = services.queue
        for s, spec in todo:
            key = (s, spec["template"], spec["seed"])
            job = queue.get(jobs[key]) if key in jobs else None
            if job is None or job["status"] in ("failed", "cancelled"):
                jobs[key] = enqueue_solve(queue, SolveIn(pool=pool_name, task=spec, strategy=s,
                                                         retries=retries), settings)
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
                    if job and job["status"] in TERMINAL_STATES:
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
        paired = tt.paired_against(results, "fixed") if "fixed" in strategies else {}
        result = {
            "bench": "tabletop", "summary": summary, "paired": paired,
            "conclusion": tt.conclusion(summary, paired, pool=pool_name, model=llm.model)
            if paired else "",
            "meta": {"split": split, "trials_per_instruction": trials, "pool": pool_name,
                     "pool_examples": exported, "pool_setup": pool_info,
                     "llm": report.portable_llm(llm.describe()), "retries": retries,
                     "commit": commit,
                     "date": dt.datetime.now().isoformat(timespec="seconds"),
                     "seconds": round(time.monotonic() - started, 1),
                     "settings": {"split": split, "trials": trials, "strategies": strategies,
                                  "retries": retries, "prefix_cache": "on",
                                  "loop_cut": bool(getattr(llm, "cut_loops", False)),
                                  "instructions": instructions or "all",
                                  "workers": workers, "tabletop_timeout_s": settings.tabletop_timeout_s,
                                  "tabletop_max_actions": settings.tabletop_max_actions,
                                  "decoding": "greedy, CaP stops (a line starting with # or objects = [)",
                                  "database": report.redact(settings.database_url).split(":", 1)[0]}},
            "notes": ["success: the task's check on the final poses; a crash (program error, "
                      "timeout, sandbox stop, a failed job) counts as a failure",
                      "each trial is one `solve` job (selection, generation, episode) on the queue"],
        }
        tt.write_tabletop_report(path, result)
    print(tt.tabletop_markdown(result).split("\n## Settings")[0])
    print(f"\nreport: {path / 'report.md'}")


def bench_table(
    reports: Annotated[Path, typer.Option(help="reports root")] = DEFAULT_REPORTS,
    glob: Annotated[str, typer.Option(help="report directories to include")] = "accuracy-*",
) -> None:
    """The README's results table (markdown) from the committed math and tabletop reports."""
    from app.evaluation.report import results_table

    print(results_table(reports, glob=glob), end="")
