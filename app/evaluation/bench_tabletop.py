"""`exemplar bench tabletop` (the paper's Table 3) run end to end: the bench pool, one `solve`
job per (strategy, trial) on the queue (run by this process's own worker, or by `exemplar
worker` processes), and the report in reports/tabletop/<llm>/<date>-<split>.../; running the
same options again resumes from trials.jsonl.

The command (app/commands/bench.py) checks the options, builds `Services` and prints; this
module does the work (`run_bench_tabletop`).
"""

from __future__ import annotations

import datetime as dt
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.services import Services

DECODING = "greedy, CaP stops (a line starting with # or objects = [)"


@dataclass(frozen=True)
class TabletopBenchOptions:
    """What `exemplar bench tabletop` was asked for (its options, checked)."""

    commit: str                          # the commit the report records (report.report_commit)
    split: str = "ua-ui"
    trials: int = 20
    strategies: Sequence[str] = ("fixed", "all", "scheme1")
    pool: str | None = None              # None: bench-tabletop, made on first use
    augment: bool = True
    pool_file: Path | None = None
    templates: Sequence[str] | None = None  # template ids of the split (None: all)
    instructions: str | None = None      # the option as given, for the report's settings
    workers: int = 1                     # 0: leave the queue to `exemplar worker` processes
    retries: int = 0
    reports: Path | None = None          # None: the reports root (report.reports_root)
    out: Path | None = None

    def specs(self) -> list[dict[str, Any]]:
        """The trials' task specs; ValueError for templates that are not of the split."""
        from app.evaluation.tabletop import trial_specs

        return trial_specs(self.split, self.trials, instructions=self.templates)


@dataclass
class TabletopBenchRun:
    """The report written (`result` as in result.json) and its directory."""

    result: dict[str, Any]
    path: Path


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_bench_tabletop(services: Services, options: TabletopBenchOptions, *,
                       say: Callable[[str], None] = _stderr, progress: bool = True,
                       poll_s: float = 1.0) -> TabletopBenchRun:
    """Table 3 on `options.split`: CaP-style robot code per strategy, judged by each task's
    check in the simulator; waits for every trial's job. `services.settings.worker.concurrency`
    should be at least `options.workers`."""
    from tqdm import tqdm

    from app.evaluation import bench_pool, report
    from app.evaluation import tabletop as tt
    from app.jobs.states import TERMINAL_STATES, JobState
    from app.jobs.worker import Worker
    from app.services import migrate_database
    from app.solve.jobs import SOLVE_KIND, enqueue_solve
    from app.solve.schemas import SolveIn

    o = options
    strategies = list(o.strategies)
    specs = o.specs()
    started = time.monotonic()
    settings = services.settings
    migrate_database(settings)
    pool_name = o.pool or "bench-tabletop"
    pool_info = (bench_pool.ensure_tabletop_pool(services, pool_name, augment=o.augment,
                                                 pool_file=o.pool_file, log=say)
                 if o.pool is None else {"pool": pool_name})
    llm = services.llm.get()
    path = o.out or report.report_dir(o.reports or report.reports_root(settings), "tabletop", llm.model,
                                      tag=f"{o.split}-trials{o.trials}" + (f"-retries{o.retries}" if o.retries else ""))
    exported = bench_pool.export_pool(services, pool_name, path / "pool.jsonl")
    log = tt.TrialLog(path / "trials.jsonl")
    jobs, done = log.load()
    todo = tt.pending(specs, strategies, done)
    queue = services.queue
    for s, spec in todo:
        key = (s, spec["template"], spec["seed"])
        job = queue.get(jobs[key]) if key in jobs else None
        if job is None or job["status"] in (JobState.FAILED, JobState.CANCELLED):
            jobs[key] = enqueue_solve(queue, SolveIn(pool=pool_name, task=spec, strategy=s,
                                                     retries=o.retries), settings)
            log.queued(s, spec, jobs[key])
    say(f"bench tabletop {o.split}: {len(specs)} trials x {len(strategies)} strategies "
        f"({len(todo)} to run), pool {pool_name} ({exported} examples), LLM {llm.model}; "
        f"report in {path}")
    worker = None
    thread = None
    if o.workers and todo:
        from app.job_kinds import register_job_kinds

        register_job_kinds()
        worker = Worker(queue, concurrency=o.workers, services=services, kinds=[SOLVE_KIND],
                        lease_s=settings.worker.lease_s, poll_s=0.2)
        thread = threading.Thread(target=worker.run, name="bench-worker", daemon=True)
        thread.start()
    bar = tqdm(total=len(specs) * len(strategies), initial=len(specs) * len(strategies) - len(todo),
               unit="trial", desc=f"tabletop {o.split}", file=sys.stderr, dynamic_ncols=True,
               disable=not progress)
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
                time.sleep(poll_s)
    finally:
        bar.close()
        if worker is not None and thread is not None:
            worker.request_stop()
            thread.join(timeout=60)
    results = {s: [done[(s, spec["template"], spec["seed"])] for spec in specs] for s in strategies}
    summary = tt.summarise_all(results)
    paired = tt.paired_against(results, "fixed") if "fixed" in strategies else {}
    result = {
        "bench": "tabletop", "summary": summary, "paired": paired,
        "conclusion": tt.conclusion(summary, paired, pool=pool_name, model=llm.model)
        if paired else "",
        "meta": {"split": o.split, "trials_per_instruction": o.trials, "pool": pool_name,
                 "pool_examples": exported, "pool_setup": pool_info,
                 "llm": report.portable_llm(llm.describe()), "retries": o.retries,
                 "commit": o.commit,
                 "date": dt.datetime.now().isoformat(timespec="seconds"),
                 "seconds": round(time.monotonic() - started, 1),
                 "settings": {"split": o.split, "trials": o.trials, "strategies": strategies,
                              "retries": o.retries, "prefix_cache": "on",
                              "loop_cut": bool(getattr(llm, "cut_loops", False)),
                              "instructions": o.instructions or "all",
                              "workers": o.workers, "tabletop_timeout_s": settings.tabletop.timeout_s,
                              "tabletop_max_actions": settings.tabletop.max_actions,
                              "decoding": DECODING,
                              "database": report.redact(settings.database.url).split(":", 1)[0]}},
        "notes": ["success: the task's check on the final poses; a crash (program error, "
                  "timeout, sandbox stop, a failed job) counts as a failure",
                  "each trial is one `solve` job (selection, generation, episode) on the queue"],
    }
    tt.write_tabletop_report(path, result)
    return TabletopBenchRun(result, path)
