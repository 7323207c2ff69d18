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
    prefix_cache: Annotated[str, typer.Option(
        help="on: the server reuses the previous prompt's prefix (llama.cpp, vLLM); off: every "
        "prompt is processed in full (the paper's setting)")] = "on",
    data_dir: Annotated[Optional[Path], typer.Option(help="default EXEMPLAR_DATA_DIR")] = None,
    reports: Annotated[Path, typer.Option(help="reports root")] = DEFAULT_REPORTS,
    out: Annotated[Optional[Path], typer.Option(help="report directory (default "
                                                "reports/math/<llm>/<date>-<dataset>...)")] = None,
) -> None:
    """Table 1: PoT accuracy per selection strategy on GSM8K or SVAMP, with costs."""
    from tqdm import tqdm

    from app.evaluation import bench_pool, report
    from app.evaluation.data import DATASETS, load_math_questions
    from app.evaluation.math import STRATEGIES, VARIANTS, ResultLog, compare, run_math_bench, summarise
    from app.evaluation.solvers import math_solver
    from app.services import build_services
    from app.store.migrate import upgrade

    if dataset not in DATASETS:
        raise typer.BadParameter(f"one of {list(DATASETS)}", param_hint="--dataset")
    if prefix_cache not in ("on", "off"):
        raise typer.BadParameter("on or off", param_hint="--prefix-cache")
    strategies = _names(strategy, set(STRATEGIES) | set(VARIANTS), "--strategy")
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
                                                    augment=augment, stages=stages, log=say)
        else:
            pool_info = {"pool": pool_name, "counts": None, "augmentation": None}
        llm = services.llm.get()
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
                                     on_result=on_result)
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
                "llm": llm.describe(), "commit": report.git_commit(),
                "date": dt.datetime.now().isoformat(timespec="seconds"),
                "seconds": round(time.monotonic() - started, 1),
                "settings": {
                    "dataset": dataset, "limit": limit, "strategies": strategies,
                    "prefix_cache": prefix_cache, "data_dir": str(folder),
                    "decoding": "greedy (temperature 0), stop at a blank line, 256 tokens",
                    "program_timeout_s": 5.0, "scoring": "PoT (abs for SVAMP)",
                    "selection_defaults": services.selection.defaults.as_dict(),
                    "augment": augment, "augment_stages": stages,
                    "database": report.redact(settings.database_url),
                },
            },
            "notes": [
                "LLM seconds: the concept and rough-answer calls (features) and the program's "
                "generation; a call the LLM cache answered is charged what its original call took",
                "accuracy interval: Wilson 95 %; examples/tokens intervals: bootstrap 95 %",
            ],
        }
        report.write_math_report(path, result)
    print(report.math_markdown(result).split("\n## Settings")[0])
    print(f"\nreport: {path / 'report.md'}")
