"""`exemplar bench math` (the paper's Table 1), `exemplar bench tabletop` (Table 3) and
`exemplar bench table` (the README's results table).

Each bench writes reports/<bench>/<llm>/<date>-<tag>/ (result.json, report.md, plots, the pool
used, per-question results); rerunning the same command resumes that directory. The commands
check their options and print; the benches run in app/evaluation/bench_math.py and
bench_tabletop.py.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Annotated

import typer

from app.core import pot

REPORTS_HELP = "reports root (default EXEMPLAR_REPORTS_DIR: the checkout's reports/)"


def _names(text: str, allowed: Collection[str], option: str) -> list[str]:
    names = [p.strip() for p in text.split(",") if p.strip()]
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise typer.BadParameter(f"choose from {sorted(allowed)}; got {bad or text!r}",
                                 param_hint=option)
    return list(dict.fromkeys(names))


def _commit_or_exit(allow_dirty: bool) -> str:
    from app.evaluation import report

    try:
        return report.report_commit(allow_dirty)
    except report.DirtyTree as exc:
        raise typer.BadParameter(str(exc), param_hint="--allow-dirty") from None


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
        help=f"sampling temperature with --samples > 1 (default {pot.SAMPLE_TEMPERATURE:g}, PoT's)")] = None,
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
    reports: Annotated[Path | None, typer.Option(help=REPORTS_HELP)] = None,
    out: Annotated[Path | None, typer.Option(help="report directory (default "
                                                "reports/math/<llm>/<date>-<dataset>...)")] = None,
) -> None:
    """Table 1: PoT accuracy per selection strategy on GSM8K or SVAMP, with costs and paired
    comparisons against fixed; rerunning the same command resumes it."""
    from app.evaluation import report
    from app.evaluation.bench_math import MathBenchOptions, run_bench_math
    from app.evaluation.data import DATASETS
    from app.evaluation.math import ORDERS, STRATEGIES, VARIANTS
    from app.services import build_services

    if dataset not in DATASETS:
        raise typer.BadParameter(f"one of {list(DATASETS)}", param_hint="--dataset")
    if prefix_cache not in ("on", "off"):
        raise typer.BadParameter("on or off", param_hint="--prefix-cache")
    strategies = _names(strategy, set(STRATEGIES) | set(VARIANTS) | {"auto"}, "--strategy")
    if order not in ORDERS:
        raise typer.BadParameter(f"one of {list(ORDERS)}", param_hint="--order")
    if samples > 1 and temperature == 0:
        raise typer.BadParameter("samples > 1 needs a temperature > 0", param_hint="--temperature")
    options = MathBenchOptions(
        commit=_commit_or_exit(allow_dirty), dataset=dataset, limit=limit, strategies=strategies,
        retries=retries, samples=samples, temperature=temperature, pool=pool, augment=augment,
        augment_stages=[int(s) for s in augment_stages.split(",") if s.strip()],
        pool_file=pool_file, prefix_cache=prefix_cache, order=order, calibrate=calibrate,
        recalibrate=recalibrate, calibration_questions=calibration_questions,
        calibration_out=calibration_out, data_dir=data_dir, reports=reports, out=out)
    with build_services() as services:
        run = run_bench_math(services, options)
    print(report.math_markdown(run.result).split("\n## Settings")[0])
    print(f"\nreport: {run.path / 'report.md'}")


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
    reports: Annotated[Path | None, typer.Option(help=REPORTS_HELP)] = None,
    out: Annotated[Path | None, typer.Option(help="report directory")] = None,
) -> None:
    """Table 3: CaP-style robot code per strategy, judged by each task's check in the simulator."""
    from app.config import get_settings
    from app.core.selection import STRATEGIES
    from app.evaluation import tabletop as tt
    from app.evaluation.bench_tabletop import TabletopBenchOptions, run_bench_tabletop
    from app.services import build_services

    if split not in tt.SPLITS:
        raise typer.BadParameter(f"one of {list(tt.SPLITS)}", param_hint="--split")
    if trials < 1 or workers < 0:
        raise typer.BadParameter("trials >= 1 and workers >= 0")
    strategies = _names(strategy, set(STRATEGIES) | {"auto"}, "--strategy")
    commit = _commit_or_exit(allow_dirty)
    options = TabletopBenchOptions(
        commit=commit, split=split, trials=trials, strategies=strategies, pool=pool,
        augment=augment, pool_file=pool_file, templates=_templates(instructions),
        instructions=instructions, workers=workers, retries=retries, reports=reports, out=out)
    try:
        options.specs()
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--instructions") from None
    settings = get_settings().override(worker={"concurrency": max(1, workers)})
    with build_services(settings) as services:
        run = run_bench_tabletop(services, options)
    print(tt.tabletop_markdown(run.result).split("\n## Settings")[0])
    print(f"\nreport: {run.path / 'report.md'}")


def bench_table(
    reports: Annotated[Path | None, typer.Option(help=REPORTS_HELP)] = None,
    glob: Annotated[str, typer.Option(help="report directories to include")] = "accuracy-*",
) -> None:
    """The README's results table (markdown) from the committed math and tabletop reports."""
    from app.config import get_settings
    from app.evaluation.report import reports_root, results_table

    print(results_table(reports or reports_root(get_settings()), glob=glob), end="")
