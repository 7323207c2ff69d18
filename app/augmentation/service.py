"""Augmenting a pool: seeds in, accepted examples stored (origin ``augmented``), a report out.

Each seed is augmented and its accepted examples committed before the next seed starts, so a
cancelled or crashed run keeps what it finished. A rerun is safe: the LLM calls are cached
(same prompts, same seeds, same answers) and `add_examples` refuses what the pool already holds,
so the same examples are reported again (``stored: "existing"``) rather than written twice.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.augmentation.adapters import AUGMENT_TEMPLATES, template_demos
from app.core.augmentation import AugmentEnv, Candidate, Item, augment_seed
from app.errors import InvalidInput
from app.examples.schemas import ExampleIn
from app.examples.service import add_examples, get_pool
from app.store.models import Example

MAX_TEXT_IN_RESULT = 600


@dataclass
class AugmentRequest:
    pool: str
    example_ids: Sequence[int] | None = None
    stages: Sequence[int] = (1, 2, 3)
    iterations: int = 1
    retries: int = 2
    threshold: float = 0.6
    seed: int = 0


@dataclass
class Seed:
    id: int
    item: Item


def load_seeds(session: Session, request: AugmentRequest) -> tuple[Any, list[Seed], list[Item]]:
    """The pool, the examples to augment (``example_ids``, else every seed example) and the
    references shown in prompts (the pool's seed examples)."""
    pool = get_pool(session, request.pool)
    rows = session.scalars(select(Example).where(Example.pool_id == pool.id)
                           .order_by(Example.id)).all()
    by_id = {r.id: r for r in rows}
    if request.example_ids:
        missing = [i for i in request.example_ids if i not in by_id]
        if missing:
            raise InvalidInput(f"example_ids: {missing[0]} is not an example of pool "
                               f"{pool.name!r}", field="example_ids")
        chosen = [by_id[i] for i in dict.fromkeys(request.example_ids)]
    else:
        chosen = [r for r in rows if r.origin == "seed"]
    references = [_item(r) for r in rows if r.origin == "seed"]
    return pool, [Seed(r.id, _item(r)) for r in chosen], references


def _item(row: Example) -> Item:
    return Item(row.question, row.answer, row.passage, row.expected_output)


@dataclass
class Progress:
    total: int
    done: int = 0
    accepted: int = 0
    rejected: int = 0
    skipped: int = 0
    llm_calls: int = 0

    def as_dict(self) -> dict[str, int]:
        return {"examples_done": self.done, "examples_total": self.total,
                "accepted": self.accepted, "rejected": self.rejected, "skipped": self.skipped,
                "llm_calls": self.llm_calls}


@dataclass
class AugmentResult:
    accepted: list[dict[str, Any]] = field(default_factory=list)
    rejected: list[dict[str, Any]] = field(default_factory=list)
    skipped: list[dict[str, Any]] = field(default_factory=list)
    attempts: int = 0
    llm_calls: int = 0


def augment_pool(
    sessions: sessionmaker,
    request: AugmentRequest,
    *,
    generator: Any,
    executor: Any,
    embedder: Any,
    progress: Callable[[Mapping[str, Any]], None] = lambda p: None,
    checkpoint: Callable[[], None] = lambda: None,
    templates: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Run the requested stages over the pool's seeds and store what passes; the job result."""
    with sessions() as session:
        pool, seeds, references = load_seeds(session, request)
        pool_id, domain = pool.id, pool.domain
    templates = templates or AUGMENT_TEMPLATES
    env = AugmentEnv(generator=generator, executor=executor, embed=embedder.encode,
                     references=references, retries=request.retries,
                     threshold=request.threshold, seed=request.seed, checkpoint=checkpoint,
                     use_abs=False, templates=templates, demos=template_demos(templates))
    counts = Progress(total=len(seeds))
    out = AugmentResult()
    progress(counts.as_dict())
    for seed in seeds:
        checkpoint()
        report = augment_seed(env, seed.item, stages=tuple(request.stages),
                              iterations=request.iterations)
        stored = store_accepted(sessions, pool_id, seed.id, report.accepted, embedder)
        out.accepted.extend(stored)
        out.rejected.extend({"seed_id": seed.id, **_clip(r.as_dict())} for r in report.rejected)
        if report.skipped:
            out.skipped.append({"seed_id": seed.id, "reason": report.skipped})
        out.attempts += report.attempts
        counts.done += 1
        counts.accepted += len(stored)
        counts.rejected += len(report.rejected)
        counts.skipped += bool(report.skipped)
        counts.llm_calls = env.llm_calls
        progress(counts.as_dict())
    out.llm_calls = env.llm_calls
    created = sum(1 for a in out.accepted if a["stored"] == "created")
    return {
        "pool": request.pool, "domain": domain, "stages": list(request.stages),
        "iterations": request.iterations, "retries": request.retries,
        "counts": {"seeds": len(seeds), "accepted": len(out.accepted), "created": created,
                   "already_stored": len(out.accepted) - created, "rejected": len(out.rejected),
                   "skipped": len(out.skipped), "attempts": out.attempts,
                   "llm_calls": out.llm_calls},
        "yield": round(len(out.accepted) / out.attempts, 4) if out.attempts else None,
        "llm_calls_per_accepted": round(out.llm_calls / len(out.accepted), 2)
        if out.accepted else None,
        "accepted": out.accepted, "rejected": out.rejected, "skipped": out.skipped,
    }


def store_accepted(sessions: sessionmaker, pool_id: int, seed_id: int,
                   accepted: Sequence[Candidate], embedder: Any) -> list[dict[str, Any]]:
    """Write one seed's accepted examples in order (a parent before its children), each with
    origin ``augmented``, parent, stage and iteration; one transaction per seed."""
    from app.store.models import Pool

    ids: list[int] = []
    out: list[dict[str, Any]] = []
    if not accepted:
        return out
    with sessions() as session:
        pool = session.get(Pool, pool_id)
        for candidate in accepted:
            parent_id = seed_id if candidate.source is None else ids[candidate.source]
            meta = {"augmentation": {"seed_id": seed_id, "attempt": candidate.attempt,
                                     "similarity": candidate.similarity}}
            if candidate.operation:
                meta["augmentation"]["operation"] = candidate.operation
            draft = ExampleIn(question=candidate.item.question, answer=candidate.item.answer,
                              passage=candidate.item.passage, metadata=meta, origin="augmented",
                              parent_id=parent_id, stage=candidate.stage,
                              iteration=candidate.iteration,
                              expected_output=_jsonable(candidate.item.output))
            result = add_examples(session, pool, [draft], embedder)
            if result.created:
                example_id, state = result.created[0].id, "created"
            else:
                example_id, state = result.duplicates[0][1], "existing"
            ids.append(example_id)
            out.append({"id": example_id, "parent_id": parent_id, "seed_id": seed_id,
                        "stage": candidate.stage, "iteration": candidate.iteration,
                        "question": candidate.item.question, "passage": candidate.item.passage,
                        "answer": candidate.item.answer,
                        "expected_output": _jsonable(candidate.item.output), "stored": state})
        session.commit()
    return out


def _jsonable(value: Any) -> Any:
    from app.sandbox.service import jsonable_answer

    return jsonable_answer(value)


def _clip(record: dict[str, Any]) -> dict[str, Any]:
    return {k: (v[:MAX_TEXT_IN_RESULT] if isinstance(v, str) else v) for k, v in record.items()}
