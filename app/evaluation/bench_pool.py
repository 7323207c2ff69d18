"""The pools the benches run on, made once and kept, so a run can be repeated.

`bench-gsm8k` / `bench-svamp`: PoT's few-shot prompts (imported from the data dir) plus their
augmentations from `exemplar augment` (the paper's setting), run once when the pool has no
augmented examples. `bench-tabletop`: our 13 CaP-style seeds plus their stage-1 and stage-2
augmentations. The pool used is exported (JSONL that `import` reads back) into the report.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import func, select

from app.evaluation.data import load_pot_prompts
from app.examples import store as examples
from app.examples.schemas import PoolIn
from app.store.models import Example, Pool

if TYPE_CHECKING:
    from app.services import Services

PROMPT_FORMATS = {"gsm8k": "pot", "svamp": "pot_passage"}
TABLETOP_SEEDS = Path(__file__).resolve().parent.parent / "seeds" / "tabletop.jsonl"
TABLETOP_HEADER_POOL = "tabletop"  # the built-in seed pool whose header the bench pool copies


def read_pool_file(path: Path) -> list[dict[str, Any]]:
    """The records of a pool export (JSONL), as `add_examples` takes them: an augmented
    example keeps its origin, stage and expected output, not the exporting pool's ids."""
    import json

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"pool file {path} does not exist (a bench report's pool.jsonl)")
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            record = json.loads(line)
            meta = {k: v for k, v in (record.get("metadata") or {}).items()
                    if k not in ("exported_id", "exported_parent_id")}
            records.append({**record, "metadata": meta})
    return records


def pool_counts(session, pool_id: int) -> dict[str, int]:
    rows = session.execute(select(Example.origin, func.count()).where(Example.pool_id == pool_id)
                           .group_by(Example.origin)).all()
    return {origin: int(n) for origin, n in rows}


def _ensure_pool(session, name: str, domain: str, prompt_format: str, header: str | None) -> Pool:
    pool = session.scalar(select(Pool).where(Pool.name == name))
    if pool is None:
        pool = examples.create_pool(session, PoolIn(
            name=name, domain=domain, prompt_format=prompt_format, prompt_header=header,
            description=f"benchmark pool ({domain}): seeds and their augmentations"))
    return pool


def ensure_math_pool(services: Services, dataset: str, name: str, data_dir: Path, *,
                     augment: bool = True, stages: Sequence[int] = (1, 2, 3), iterations: int = 1,
                     retries: int = 1, pool_file: Path | None = None,
                     log: Callable[[str], None] = print) -> dict[str, Any]:
    """Create (or reuse) the math bench pool: PoT's prompts, then one augmentation run; or,
    with `pool_file`, the examples an earlier run exported (its `pool.jsonl`), to repeat it."""
    records, header = load_pot_prompts(dataset, data_dir)
    if pool_file is not None:
        records = read_pool_file(pool_file)
        augment = False
    with services.sessions() as session:
        pool = _ensure_pool(session, name, "math", PROMPT_FORMATS[dataset], header)
        added = examples.add_examples(session, pool, examples.drafts_from_records(records),
                                      services.embedder)
        session.commit()
        pool_id = pool.id
        counts = pool_counts(session, pool_id)
    if added.created:
        log(f"pool {name}: imported {len(added.created)} PoT prompts")
    report = None
    if augment and not counts.get("augmented"):
        report = _augment(services, name, "math", stages, iterations, retries, log)
        with services.sessions() as session:
            counts = pool_counts(session, pool_id)
    return {"pool": name, "counts": counts, "augmentation": _brief(report)}


def ensure_tabletop_pool(services: Services, name: str, *, augment: bool = True,
                         stages: Sequence[int] = (1, 2), retries: int = 1,
                         pool_file: Path | None = None,
                         log: Callable[[str], None] = print) -> dict[str, Any]:
    """Create (or reuse) the tabletop bench pool: our 13 seeds, then stages 1 and 2 (or the
    examples of an earlier run's `pool.jsonl`)."""
    from app.examples.seeds import BUILTIN_POOLS

    header = next(p.header for p in BUILTIN_POOLS if p.name == TABLETOP_HEADER_POOL)
    records = read_pool_file(TABLETOP_SEEDS)
    if pool_file is not None:
        records = read_pool_file(pool_file)
        augment = False
    with services.sessions() as session:
        pool = _ensure_pool(session, name, "tabletop", "cap", header)
        examples.add_examples(session, pool, examples.drafts_from_records(records), services.embedder)
        session.commit()
        pool_id = pool.id
        counts = pool_counts(session, pool_id)
    report = None
    if augment and not counts.get("augmented"):
        report = _augment(services, name, "tabletop", stages, 1, retries, log)
        with services.sessions() as session:
            counts = pool_counts(session, pool_id)
    return {"pool": name, "counts": counts, "augmentation": _brief(report)}


def _augment(services: Services, pool: str, domain: str, stages: Sequence[int], iterations: int,
             retries: int, log: Callable[[str], None]) -> dict[str, Any]:
    """One augmentation run over the pool's seeds, as `exemplar augment` and the job run it."""
    from app.augmentation.run import run_augment
    from app.augmentation.schemas import AugmentIn

    request = AugmentIn(pool=pool, stages=sorted(set(stages)), iterations=iterations,
                        retries=retries)
    log(f"pool {pool}: augmenting its {domain} seeds (stages {request.stages}, retries {retries}); "
        "this runs once, later runs reuse the stored examples")

    def progress(p) -> None:
        log(f"  augment {pool}: {p['examples_done']}/{p['examples_total']} seeds, "
            f"{p['accepted']} accepted, {p['rejected']} rejected, {p['llm_calls']} LLM calls")

    result = run_augment(services, request, tag=f"bench:augment:{pool}", progress=progress)
    return result.model_dump(mode="json", by_alias=True)


def _brief(report: dict[str, Any] | None) -> dict[str, Any] | None:
    if report is None:
        return None
    by_stage: dict[int, int] = {}
    for a in report["accepted"]:
        by_stage[a["stage"]] = by_stage.get(a["stage"], 0) + 1
    return {"stages": report["stages"], "counts": report["counts"], "yield": report["yield"],
            "accepted_by_stage": by_stage}


def export_pool(services: Services, name: str, path: Path) -> int:
    """Write the pool as JSONL (what `POST /v1/pools/{name}/import` reads back); lines written."""
    n = 0
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with services.sessions() as session, Path(path).open("w", encoding="utf-8") as fh:
        pool = examples.get_pool(session, name)
        for line in examples.iter_export(session, pool):
            fh.write(line)
            n += 1
    return n
