"""`exemplar augment` (augment a pool here, with a progress bar) and `exemplar bench augment`
(the paper's Table 2)."""

from __future__ import annotations

import json
import sys
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from app.augmentation.schemas import AugmentIn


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
    example_ids: Annotated[str | None, typer.Option(
        help="comma-separated example ids (default: every seed example)")] = None,
    stages: Annotated[str | None, typer.Option(
        help="comma-separated stages (default: all three)")] = None,
    iterations: Annotated[int | None, typer.Option(
        help="stage 3 iterations T (default: as POST /v1/augment)")] = None,
    retries: Annotated[int | None, typer.Option(
        help="retries per stage (default: as POST /v1/augment)")] = None,
    output: Annotated[Path | None, typer.Option("--output", "-o",
                                                   help="write the full report (JSON) here")] = None,
) -> None:
    """Augment a pool's examples with the LLM (three stages, consistency-checked).

    The options are POST /v1/augment's body (`AugmentIn`), checked the same way."""
    from tqdm import tqdm

    from app.augmentation.run import check_limits, run_augment
    from app.errors import InvalidInput
    from app.services import build_services

    request = _request(pool=pool, example_ids=_ints(example_ids, "--example-ids"),
                       stages=_ints(stages, "--stages"), iterations=iterations, retries=retries)
    with build_services() as services:
        try:
            check_limits(request, services.settings)
        except InvalidInput as exc:
            raise typer.BadParameter(exc.message, param_hint=_option(exc.field)) from None
        bar = tqdm(total=0, unit="example", desc=f"augment {pool}", file=sys.stderr)

        def progress(p: Mapping[str, Any]) -> None:
            bar.total = p["examples_total"]
            bar.n = p["examples_done"]
            bar.set_postfix(accepted=p["accepted"], rejected=p["rejected"], llm=p["llm_calls"])
            bar.refresh()

        try:
            result = run_augment(services, request, tag="cli:augment", progress=progress)
        finally:
            bar.close()
    counts = result.counts
    print(f"pool {pool}: {counts.accepted} accepted ({counts.created} new, "
          f"{counts.already_stored} already stored), {counts.rejected} rejected tries, "
          f"{counts.skipped} seeds skipped; yield {result.yield_}, "
          f"{counts.llm_calls} LLM calls")
    by_reason = Counter(r.reason for r in result.rejected)
    if by_reason:
        print("rejections: " + ", ".join(f"{k} {v}" for k, v in sorted(by_reason.items())))
    if output:
        output.write_text(json.dumps(result.as_json(), indent=2, ensure_ascii=False))
        print(f"wrote {output}")


def _request(**fields: Any) -> AugmentIn:
    """The options given, as the route's model (`AugmentIn`, which holds the defaults); a bad
    value names its option."""
    from pydantic import ValidationError

    from app.augmentation.schemas import AugmentIn

    try:
        return AugmentIn.model_validate({k: v for k, v in fields.items() if v is not None})
    except ValidationError as exc:
        error = exc.errors()[0]
        field = str(error["loc"][0]) if error["loc"] else None
        raise typer.BadParameter(error["msg"], param_hint=_option(field)) from None


def _option(field: str | None) -> str | None:
    return f"--{field.replace('_', '-')}" if field else None


def bench_augment(
    dataset: Annotated[str, typer.Option(help="the data set (svamp)")] = "svamp",
    limit: Annotated[int | None, typer.Option(help="first N SVAMP questions (default all)")] = None,
    iterations: Annotated[int, typer.Option(help="stage 3 iterations")] = 5,
    retries: Annotated[int, typer.Option(help="retries per stage")] = 2,
    data_dir: Annotated[Path | None, typer.Option(help="default EXEMPLAR_DATA_DIR")] = None,
    output: Annotated[Path | None, typer.Option("--output", "-o",
                                                   help="also write the results (JSON) here")] = None,
    reports: Annotated[Path | None, typer.Option(
        help="reports root (default EXEMPLAR_REPORTS_DIR: the checkout's reports/)")] = None,
    out: Annotated[Path | None, typer.Option(help="report directory")] = None,
) -> None:
    """Table 2: two-shot PoT accuracy with each stage's augmentations."""
    from app.evaluation.augment import AugmentBenchOptions, figures, run_bench_augment
    from app.services import build_services

    if dataset != "svamp":
        raise typer.BadParameter("only svamp", param_hint="--dataset")
    options = AugmentBenchOptions(dataset=dataset, limit=limit, iterations=iterations,
                                  retries=retries, data_dir=data_dir, reports=reports, out=out)
    with build_services() as services:
        run = run_bench_augment(services, options, log=lambda m: print(m, file=sys.stderr, flush=True))
    print(run.table)
    print(f"\nreport: {run.path / 'report.md'}")
    if output:
        output.write_text(json.dumps(figures(run.result), indent=2))
