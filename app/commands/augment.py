"""`exemplar augment` (augment a pool here, with a progress bar) and `exemplar bench augment`
(the paper's Table 2)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer


def _ints(text: str | None, option: str) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise typer.BadParameter(f"{text!r} is not a comma-separated list of integers",
                                 param_hint=option) from None


def augment(
    pool: Annotated[str, typer.Option(help="the pool to augment")],
    example_ids: Annotated[Optional[str], typer.Option(
        help="comma-separated example ids (default: every seed example)")] = None,
    stages: Annotated[str, typer.Option(help="comma-separated stages")] = "1,2,3",
    iterations: Annotated[int, typer.Option(help="stage 3 iterations T")] = 1,
    retries: Annotated[int, typer.Option(help="retries per stage")] = 2,
    output: Annotated[Optional[Path], typer.Option("--output", "-o",
                                                   help="write the full report (JSON) here")] = None,
) -> None:
    """Augment a pool's examples with the LLM (three stages, consistency-checked)."""
    from tqdm import tqdm

    from app.augmentation.adapters import LLMGenerator
    from app.augmentation.jobs import build_executor
    from app.augmentation.service import AugmentRequest, augment_pool
    from app.examples.service import get_pool
    from app.services import build_services

    stage_list = _ints(stages, "--stages") or []
    ids = _ints(example_ids, "--example-ids")
    with build_services() as services:
        settings = services.settings
        if any(s not in (1, 2, 3) for s in stage_list):
            raise typer.BadParameter("each stage is 1, 2 or 3", param_hint="--stages")
        if not 1 <= iterations <= settings.augment_max_iterations:
            raise typer.BadParameter(f"1..{settings.augment_max_iterations}",
                                     param_hint="--iterations")
        if not 0 <= retries <= settings.augment_max_retries:
            raise typer.BadParameter(f"0..{settings.augment_max_retries}", param_hint="--retries")
        request = AugmentRequest(pool=pool, example_ids=ids, stages=tuple(sorted(set(stage_list))),
                                 iterations=iterations, retries=retries,
                                 threshold=settings.augment_similarity_threshold,
                                 seed=settings.augment_seed)
        with services.sessions() as session:
            domain = get_pool(session, pool).domain
        bar = tqdm(total=0, unit="example", desc=f"augment {pool}", file=sys.stderr)

        def progress(p: dict) -> None:
            bar.total = p["examples_total"]
            bar.n = p["examples_done"]
            bar.set_postfix(accepted=p["accepted"], rejected=p["rejected"], llm=p["llm_calls"])
            bar.refresh()

        try:
            llm = services.llm.get()
            result = augment_pool(
                services.sessions, request, embedder=services.embedder, progress=progress,
                executor=build_executor(domain, services, tag="cli:augment"),
                generator=LLMGenerator(llm, temperature=settings.augment_temperature,
                                       seed=settings.augment_seed, tag="cli:augment"))
        finally:
            bar.close()
    counts = result["counts"]
    print(f"pool {pool}: {counts['accepted']} accepted ({counts['created']} new, "
          f"{counts['already_stored']} already stored), {counts['rejected']} rejected tries, "
          f"{counts['skipped']} seeds skipped; yield {result['yield']}, "
          f"{counts['llm_calls']} LLM calls")
    by_reason: dict[str, int] = {}
    for r in result["rejected"]:
        by_reason[r["reason"]] = by_reason.get(r["reason"], 0) + 1
    if by_reason:
        print("rejections: " + ", ".join(f"{k} {v}" for k, v in sorted(by_reason.items())))
    if output:
        output.write_text(json.dumps(result, indent=2, ensure_ascii=False))
        print(f"wrote {output}")


def bench_augment(
    dataset: Annotated[str, typer.Option(help="the data set (svamp)")] = "svamp",
    limit: Annotated[Optional[int], typer.Option(help="first N SVAMP questions (default all)")] = None,
    iterations: Annotated[int, typer.Option(help="stage 3 iterations")] = 5,
    retries: Annotated[int, typer.Option(help="retries per stage")] = 2,
    data_dir: Annotated[Optional[Path], typer.Option(help="default EXEMPLAR_DATA_DIR")] = None,
    output: Annotated[Optional[Path], typer.Option("--output", "-o",
                                                   help="also write the results (JSON) here")] = None,
    reports: Annotated[Optional[Path], typer.Option(help="reports root (default ./reports)")] = None,
    out: Annotated[Optional[Path], typer.Option(help="report directory")] = None,
) -> None:
    """Table 2: two-shot PoT accuracy with each stage's augmentations."""
    import datetime as dt
    import time

    from app.config import PROJECT_ROOT
    from app.evaluation import report as reporting
    from app.evaluation.augment import write_augment_report
    from app.augmentation.adapters import (AUGMENT_TEMPLATES, LLMGenerator, SandboxExecutor,
                                           template_demos)
    from app.evaluation.augment import format_table, run_augment_bench
    from app.services import build_services
    from app.store.migrate import upgrade

    if dataset != "svamp":
        raise typer.BadParameter("only svamp", param_hint="--dataset")
    with build_services() as services:
        settings = services.settings
        # The bench reads its seeds from the data set, not from pools; the database only keeps
        # the LLM cache and call accounting, so a fresh checkout's database is migrated.
        upgrade(settings.database_url)
        llm = services.llm.get()
        started = time.monotonic()
        result = run_augment_bench(
            data_dir=data_dir or Path(settings.data_dir), llm=llm, pool=services.math_pool,
            embed=services.embedder.encode,
            generator=LLMGenerator(llm, temperature=settings.augment_temperature,
                                   seed=settings.augment_seed, tag="bench:augment"),
            executor=SandboxExecutor(services.math_pool), limit=limit, iterations=iterations,
            retries=retries, threshold=settings.augment_similarity_threshold,
            seed=settings.augment_seed, log=lambda m: print(m, file=sys.stderr, flush=True),
            templates=AUGMENT_TEMPLATES, demos=template_demos(AUGMENT_TEMPLATES))
        folder = data_dir or Path(settings.data_dir)
        meta = {"dataset": dataset, "llm": llm.describe(), "commit": reporting.git_commit(),
                "date": dt.datetime.now().isoformat(timespec="seconds"),
                "seconds": round(time.monotonic() - started, 1),
                "settings": {"dataset": dataset, "limit": limit, "iterations": iterations,
                             "retries": retries, "data_dir": str(folder),
                             "similarity_threshold": settings.augment_similarity_threshold,
                             "temperature_of_retries": settings.augment_temperature,
                             "seed": settings.augment_seed,
                             "decoding": "greedy two-shot PoT, stop at a blank line, 256 tokens",
                             "database": reporting.redact(settings.database_url)}}
        path = out or reporting.report_dir(reports or PROJECT_ROOT / "reports", "augment", llm.model,
                                           tag=f"{dataset}" + (f"-limit{limit}" if limit else ""))
        write_augment_report(path, result, meta, format_table(result))
    print(format_table(result))
    print(f"\nreport: {path / 'report.md'}")
    if output:
        output.write_text(json.dumps({
            "questions": result.questions, "accuracy": result.accuracy,
            "accepted": result.accepted, "attempts": result.attempts,
            "augmentation_llm_calls": result.augmentation_llm_calls,
            "examples": result.examples}, indent=2))
