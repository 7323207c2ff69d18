"""`exemplar bench math` (the paper's Table 1) run end to end: the bench pool, the `auto`
calibration, every strategy on every question through the solve service, and the report in
reports/math/<llm>/<date>-<tag>/ (result.json, report.md, plots, the pool used, per-question
results); running the same options again resumes that directory.

The command (app/commands/bench.py) checks the options, builds `Services` and prints; this
module does the work (`run_bench_math`).
"""

from __future__ import annotations

import datetime as dt
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.core import pot

if TYPE_CHECKING:
    from app.evaluation.data import MathQuestion
    from app.evaluation.math import QuestionResult, ResultLog
    from app.services import Services


@dataclass(frozen=True)
class MathBenchOptions:
    """What `exemplar bench math` was asked for (its options, checked)."""

    commit: str                      # the commit the report records (report.report_commit)
    dataset: str = "svamp"
    limit: int | None = None
    strategies: Sequence[str] = ("fixed", "auto")
    retries: int = 0
    samples: int = 1
    temperature: float | None = None
    pool: str | None = None          # None: bench-<dataset>, made on first use
    augment: bool = True
    augment_stages: Sequence[int] = (1, 2, 3)
    pool_file: Path | None = None
    prefix_cache: str = "on"         # "on" or "off"
    order: str = "question"
    calibrate: bool = True
    recalibrate: bool = False
    calibration_questions: int = 100
    calibration_out: Path | None = None
    data_dir: Path | None = None     # None: settings.paths.data_dir
    reports: Path | None = None      # None: the reports root (report.reports_root)
    out: Path | None = None


@dataclass
class MathBenchRun:
    """The report written (`result` as in result.json) and its directory."""

    result: dict[str, Any]
    path: Path


def protocol_of(retries: int, samples: int, temperature: float | None) -> dict[str, Any]:
    """How each question is answered, as the report names it.

    >>> protocol_of(0, 1, None)["name"], protocol_of(2, 1, None)["name"], protocol_of(0, 5, None)["name"]
    ('one shot', 'retries=2', 'samples=5')
    """
    parts = ([f"retries={retries}"] if retries else []) + ([f"samples={samples}"] if samples > 1 else [])
    return {"name": ", ".join(parts) or "one shot", "tag": "-".join(p.replace("=", "") for p in parts) or "oneshot",
            "retries": retries, "samples": samples, "temperature": pot.temperature(samples, temperature),
            "decoding": pot.decoding(samples, temperature, retries)}


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_bench_math(services: Services, options: MathBenchOptions, *,
                   say: Callable[[str], None] = _stderr, progress: bool = True) -> MathBenchRun:
    """Table 1 on `options.dataset`: PoT accuracy per strategy with costs and paired
    comparisons against fixed; resumes the report directory's results.jsonl. `say` gets the
    progress lines (stderr by default); `progress` draws a bar on stderr."""
    from tqdm import tqdm

    from app.evaluation import bench_pool, report
    from app.evaluation.calibrate import calibrate_pool_for_accuracy, calibration_dir
    from app.evaluation.data import load_math_questions
    from app.evaluation.math import ResultLog, run_math_bench
    from app.evaluation.solvers import math_solver, metered_llm
    from app.selection.auto import calibrated_choice
    from app.services import migrate_database

    o = options
    strategies = list(o.strategies)
    protocol = protocol_of(o.retries, o.samples, o.temperature)
    stages = list(o.augment_stages)
    started = time.monotonic()
    settings = services.settings
    migrate_database(settings)
    folder = Path(o.data_dir or settings.paths.data_dir)
    reports = o.reports or report.reports_root(settings)
    questions = load_math_questions(o.dataset, folder, o.limit)
    pool_name = o.pool or f"bench-{o.dataset}"
    if o.pool is None:
        pool_info = bench_pool.ensure_math_pool(services, o.dataset, pool_name, folder,
                                                augment=o.augment, stages=stages,
                                                pool_file=o.pool_file, log=say)
    else:
        pool_info = {"pool": pool_name, "counts": None, "augmentation": None}
    llm = services.llm.get()
    auto = None
    auto_report = Path("-")
    if "auto" in strategies:
        cal_dir = o.calibration_out or calibration_dir(reports, llm.model, pool_name,
                                                       o.calibration_questions)
        if o.calibrate:
            auto = calibrate_pool_for_accuracy(
                services, llm, pool_name, o.dataset, folder, o.calibration_questions, say,
                out=cal_dir, commit=o.commit, prefix_cache=o.prefix_cache,
                recalibrate=o.recalibrate, progress=progress)
        else:
            with services.sessions() as session:
                auto = calibrated_choice(services.selection.pool_info(session, pool_name).selection_params)
        auto_report = cal_dir / "report.md"
    tag = f"{o.dataset}" + (f"-limit{o.limit}" if o.limit else "") + f"-{protocol['tag']}"
    path = o.out or report.report_dir(reports, "math", llm.model, tag=tag)
    if auto is not None and auto_report.exists():  # a link from this report to the calibration's
        auto = {**auto, "report": os.path.relpath(auto_report.resolve(), Path(path).resolve())}
    exported = bench_pool.export_pool(services, pool_name, path / "pool.jsonl")
    say(f"bench math {o.dataset} ({protocol['name']}): {len(questions)} questions x "
        f"{len(strategies)} strategies, pool {pool_name} ({exported} examples), LLM {llm.model}; "
        f"report in {path}")
    solve = math_solver(services, pool_name, metered_llm(llm, services, o.prefix_cache),
                        use_abs=o.dataset == "svamp", retries=o.retries, samples=o.samples)
    log = ResultLog(path / "results.jsonl")
    with services.sessions() as session:
        pool_params = services.selection.pool_info(session, pool_name).selection_params
    meta = {
        "dataset": o.dataset, "pool": pool_name, "pool_examples": exported,
        "pool_setup": pool_info, "pool_selection_params": pool_params, "auto": auto,
        "protocol": protocol, "llm": report.portable_llm(llm.describe()), "commit": o.commit,
        "date": dt.datetime.now().isoformat(timespec="seconds"),
        "settings": {
            "dataset": o.dataset, "limit": o.limit, "strategies": strategies,
            "protocol": protocol["name"], "retries": o.retries, "samples": o.samples,
            "prefix_cache": o.prefix_cache, "loop_cut": bool(getattr(llm, "cut_loops", False)),
            "order": o.order, "data": ("svamp/SVAMP.json" if o.dataset == "svamp"
                                       else "gsm8k/test_pot.json") + " under EXEMPLAR_DATA_DIR",
            "decoding": protocol["decoding"],
            "program_timeout_s": pot.TIMEOUT_S, "scoring": pot.SCORING,
            "selection_defaults": services.selection.defaults.as_dict(),
            "augment": o.augment, "augment_stages": stages, "calibrate": o.calibrate,
            "pool_file": report.relative(o.pool_file) if o.pool_file else None,
            "calibration_questions": o.calibration_questions,
            "database": report.redact(settings.database.url).split(":", 1)[0],
        },
    }
    bar = tqdm(total=len(questions) * len(strategies), unit="answer", desc=f"bench {o.dataset}",
               file=sys.stderr, dynamic_ncols=True, disable=not progress)
    right: dict[str, int] = {s: 0 for s in strategies}
    count = {"n": 0}

    def on_progress(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    def on_result(r: QuestionResult) -> None:
        right[r.strategy] += r.correct
        bar.set_postfix({s[:8]: right[s] for s in strategies}, refresh=False)
        count["n"] += 1
        if count["n"] % (10 * len(strategies)) == 0:
            write_math_result(path, questions, strategies, log, meta, started, partial=True)

    try:
        run_math_bench(questions, strategies, solve, log=log, use_abs=o.dataset == "svamp",
                       progress=on_progress, on_result=on_result, order=o.order)
    finally:
        bar.close()
    result = write_math_result(path, questions, strategies, log, meta, started, partial=False)
    return MathBenchRun(result, path)


def write_math_result(path: Path, questions: Sequence[MathQuestion], strategies: Sequence[str],
                      log: ResultLog, meta: dict[str, Any], started: float, *,
                      partial: bool) -> dict[str, Any]:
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
