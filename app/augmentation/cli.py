"""``exemplar augment`` (augment a pool here, with a progress bar) and ``exemplar bench augment``
(the paper's Table 2). Loaded by app.cli's plugin list; importing it also registers the job
kind ``augment`` for ``exemplar worker``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import app.augmentation  # noqa: F401 - registers the `augment` job handler
from app.cli import COMMANDS, command


def _ints(text: str) -> list[int]:
    try:
        return [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of integers")


def _augment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pool", required=True, help="the pool to augment")
    p.add_argument("--example-ids", type=_ints, default=None,
                   help="comma-separated example ids (default: every seed example)")
    p.add_argument("--stages", type=_ints, default=[1, 2, 3], help="default 1,2,3")
    p.add_argument("--iterations", type=int, default=1, help="stage 3 iterations T (default 1)")
    p.add_argument("--retries", type=int, default=2, help="retries per stage (default 2)")
    p.add_argument("--output", "-o", default=None, help="write the full report (JSON) here")


@command("augment", "augment a pool's examples with the LLM (three stages, consistency-checked)",
         _augment_args)
def augment(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.augmentation.adapters import LLMGenerator
    from app.augmentation.jobs import build_executor
    from app.augmentation.service import AugmentRequest, augment_pool
    from app.config import get_settings
    from app.embeddings import get_embedder
    from app.examples.service import get_pool
    from app.llm import open_llm
    from app.store.db import make_engine, make_sessionmaker

    settings = get_settings()
    if any(s not in (1, 2, 3) for s in args.stages):
        raise SystemExit("--stages: each stage is 1, 2 or 3")
    if not 1 <= args.iterations <= settings.augment_max_iterations:
        raise SystemExit(f"--iterations: 1..{settings.augment_max_iterations}")
    if not 0 <= args.retries <= settings.augment_max_retries:
        raise SystemExit(f"--retries: 0..{settings.augment_max_retries}")
    engine = make_engine(settings.database_url)
    sessions = make_sessionmaker(engine)
    request = AugmentRequest(pool=args.pool, example_ids=args.example_ids,
                             stages=tuple(sorted(set(args.stages))), iterations=args.iterations,
                             retries=args.retries, threshold=settings.augment_similarity_threshold,
                             seed=settings.augment_seed)
    with sessions() as session:
        domain = get_pool(session, args.pool).domain
    embedder = get_embedder(settings.embedding_model, batch_size=settings.embedding_batch_size)
    bar = tqdm(total=0, unit="example", desc=f"augment {args.pool}", file=sys.stderr)

    def progress(p: dict) -> None:
        bar.total = p["examples_total"]
        bar.n = p["examples_done"]
        bar.set_postfix(accepted=p["accepted"], rejected=p["rejected"], llm=p["llm_calls"])
        bar.refresh()

    try:
        with open_llm(settings, session_factory=sessions) as llm:
            executor = build_executor(domain, settings, llm, tag="cli:augment")
            result = augment_pool(
                sessions, request, embedder=embedder, executor=executor, progress=progress,
                generator=LLMGenerator(llm, temperature=settings.augment_temperature,
                                       seed=settings.augment_seed, tag="cli:augment"))
    finally:
        bar.close()
        engine.dispose()
    counts = result["counts"]
    print(f"pool {args.pool}: {counts['accepted']} accepted ({counts['created']} new, "
          f"{counts['already_stored']} already stored), {counts['rejected']} rejected tries, "
          f"{counts['skipped']} seeds skipped; yield {result['yield']}, "
          f"{counts['llm_calls']} LLM calls")
    by_reason: dict[str, int] = {}
    for r in result["rejected"]:
        by_reason[r["reason"]] = by_reason.get(r["reason"], 0) + 1
    if by_reason:
        print("rejections: " + ", ".join(f"{k} {v}" for k, v in sorted(by_reason.items())))
    if args.output:
        Path(args.output).write_text(json.dumps(result, indent=2, ensure_ascii=False))
        print(f"wrote {args.output}")
    return 0


# --- exemplar bench augment ------------------------------------------------------------------

def _bench_augment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dataset", choices=["svamp"], default="svamp")
    p.add_argument("--limit", type=int, default=None, help="first N SVAMP questions (default all)")
    p.add_argument("--iterations", type=int, default=5, help="stage 3 iterations (default 5)")
    p.add_argument("--retries", type=int, default=2, help="retries per stage (default 2)")
    p.add_argument("--data-dir", default=None, help="default EXEMPLAR_DATA_DIR")
    p.add_argument("--output", "-o", default=None, help="also write the results (JSON) here")


def bench_augment(args: argparse.Namespace) -> int:
    from app.augmentation.adapters import (AUGMENT_TEMPLATES, LLMGenerator, SandboxExecutor,
                                           template_demos)
    from app.config import get_settings
    from app.embeddings import get_embedder
    from app.evaluation.augment import format_table, run_augment_bench
    from app.llm import open_llm
    from app.sandbox.service import make_pool
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade

    settings = get_settings()
    data_dir = Path(args.data_dir) if args.data_dir else Path(settings.data_dir)
    # The bench reads its seeds from the data set, not from pools; the database only keeps the
    # LLM cache and call accounting, so a fresh checkout's database is migrated, not required.
    upgrade(settings.database_url)
    engine = make_engine(settings.database_url)
    pool = make_pool(settings)
    embedder = get_embedder(settings.embedding_model, batch_size=settings.embedding_batch_size)
    try:
        with open_llm(settings, session_factory=make_sessionmaker(engine)) as llm:
            result = run_augment_bench(
                data_dir=data_dir, llm=llm, pool=pool, embed=embedder.encode,
                generator=LLMGenerator(llm, temperature=settings.augment_temperature,
                                       seed=settings.augment_seed, tag="bench:augment"),
                executor=SandboxExecutor(pool), limit=args.limit, iterations=args.iterations,
                retries=args.retries, threshold=settings.augment_similarity_threshold,
                seed=settings.augment_seed, log=lambda m: print(m, file=sys.stderr, flush=True),
                templates=AUGMENT_TEMPLATES, demos=template_demos(AUGMENT_TEMPLATES))
    finally:
        pool.close()
        engine.dispose()
    print(format_table(result))
    if args.output:
        Path(args.output).write_text(json.dumps({
            "questions": result.questions, "accuracy": result.accuracy,
            "accepted": result.accepted, "attempts": result.attempts,
            "augmentation_llm_calls": result.augmentation_llm_calls,
            "examples": result.examples}, indent=2))
    return 0


def _install_bench() -> None:
    """Add ``augment`` to ``exemplar bench``: as a new subcommand of another package's
    ``bench`` when there is one (its own targets keep working), else as ``bench`` itself."""
    existing = COMMANDS.get("bench")
    if existing is None:
        def configure(p: argparse.ArgumentParser) -> None:
            sub = p.add_subparsers(dest="bench_target", required=True)
            target = sub.add_parser("augment", help="Table 2: two-shot PoT with augmentations")
            _bench_augment_args(target)

        command("bench", "paper-table benchmarks", configure)(bench_augment)
        return
    their_fn, their_configure, help_text = existing

    def configure(p: argparse.ArgumentParser) -> None:
        their_configure(p)
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]  # noqa: SLF001
        if not subs:
            return
        target = subs[0].add_parser("augment", help="Table 2: two-shot PoT with augmentations")
        _bench_augment_args(target)
        target.set_defaults(_bench_augment=True)

    def dispatch(args: argparse.Namespace) -> int:
        if getattr(args, "_bench_augment", False):
            return bench_augment(args)
        return their_fn(args)

    COMMANDS["bench"] = (dispatch, configure, help_text)
    if not any(name == "bench-augment" for name in COMMANDS):
        command("bench-augment", "Table 2: two-shot PoT with augmentations",
                _bench_augment_args)(bench_augment)


_install_bench()
