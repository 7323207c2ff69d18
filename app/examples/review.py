"""The review loop: each example's review state, edits, bulk decisions and the history of every
change (who, when, what) in ``example_events``.

States: ``seed`` (a seed example), ``pending`` (augmented, nobody has looked), ``approved``,
``rejected``. Selection never uses a rejected example; a pool with ``require_approval`` uses
seed and approved ones only (`selectable_states`). Every write bumps the pool's version, so
the selection caches of every replica see it on their next request.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.context import current_key_id
from app.core.texts import embedded_text
from app.domains.checks import AnswerChecker
from app.embedders.loading import Embedder
from app.errors import Conflict, InvalidInput, NotFound
from app.examples.pool_embedding import claim_for_write
from app.examples.review_schemas import ExamplePatch, PoolPatch, ReviewIn
from app.store.models import Example, ExampleEvent, Pool
from app.store.pgvector import write_question_vectors
from app.store.vectors import to_blob

REVIEW_STATES = ("seed", "pending", "approved", "rejected")
SELECTABLE = ("seed", "approved", "pending")
SELECTABLE_WITH_APPROVAL = ("seed", "approved")


def initial_state(origin: str) -> str:
    """A seed example is ``seed``; anything else waits for review (``pending``)."""
    return "seed" if origin == "seed" else "pending"


def selectable_states(require_approval: bool) -> tuple[str, ...]:
    """The review states selection may use in a pool."""
    return SELECTABLE_WITH_APPROVAL if require_approval else SELECTABLE


def default_actor() -> str:
    """Who is writing, when the caller does not say: the request's (or job's) API key."""
    key = current_key_id.get()
    return f"key {key}" if key else "anonymous"


def record(session: Session, pool_id: int, example_id: int | None, action: str, *,
           actor: str | None = None, changes: dict[str, Any] | None = None,
           reason: str | None = None) -> None:
    session.add(ExampleEvent(pool_id=pool_id, example_id=example_id, action=action,
                             actor=(actor or default_actor())[:200], changes=changes or {},
                             reason=reason))


def record_created(session: Session, examples: Sequence[Example], actor: str | None) -> None:
    for example in examples:
        record(session, example.pool_id, example.id, "created", actor=actor,
               changes={"origin": {"from": None, "to": example.origin},
                        "review_state": {"from": None, "to": example.review_state}})


def events(session: Session, pool: Pool, example_id: int | None = None,
           limit: int = 500) -> list[ExampleEvent]:
    stmt = select(ExampleEvent).where(ExampleEvent.pool_id == pool.id)
    if example_id is not None:
        stmt = stmt.where(ExampleEvent.example_id == example_id)
    return list(session.scalars(stmt.order_by(ExampleEvent.id).limit(limit)).all())


def _check_state_change(example: Example, state: str) -> None:
    if state == "seed" and example.origin != "seed":
        raise InvalidInput("review_state 'seed' is for seed examples; an augmented example is "
                           "pending, approved or rejected", field="review_state")
    if state == "pending" and example.origin == "seed":
        raise InvalidInput("a seed example is not pending: it is seed, approved or rejected",
                           field="review_state")


def update_example(session: Session, pool: Pool, example: Example, patch: ExamplePatch, *,
                   embedder: Embedder, checker: AnswerChecker, actor: str | None = None) -> Example:
    """Apply ``patch``: re-embed on a new question/passage/answer, re-check on a new answer,
    expected_output or metadata (InvalidInput with the check's reason, nothing written),
    record the change. Conflict when the edit makes it a copy of another example."""
    from app.examples.store import bump_version, complexity_of, content_hash

    given = patch.model_fields_set - {"reason"}
    new: dict[str, Any] = {}
    if "question" in given and patch.question is not None:
        new["question"] = patch.question
    if "answer" in given and patch.answer is not None:
        new["answer"] = patch.answer
    if "passage" in given:
        new["passage"] = patch.passage or None
    if "metadata" in given:
        new["metadata"] = patch.metadata or {}
    if "expected_output" in given:
        new["expected_output"] = patch.expected_output
    if "review_state" in given and patch.review_state is not None:
        _check_state_change(example, patch.review_state)
        new["review_state"] = patch.review_state
    old = {"question": example.question, "answer": example.answer, "passage": example.passage,
           "metadata": example.meta or {}, "expected_output": example.expected_output,
           "review_state": example.review_state}
    changes = {k: {"from": old[k], "to": v} for k, v in new.items() if old[k] != v}
    if not changes:
        return example

    question = new.get("question", example.question)
    answer = new.get("answer", example.answer)
    passage = new.get("passage", example.passage)
    metadata = new.get("metadata", example.meta or {})
    expected = new.get("expected_output", example.expected_output)
    if changes.keys() & {"answer", "expected_output", "metadata"}:
        verdict = checker.check(pool, answer, expected_output=expected, metadata=metadata)
        if not verdict.ok:
            field = next(f for f in ("answer", "metadata", "expected_output") if f in changes)
            raise InvalidInput(f"the edited example fails the {pool.domain} pool's check: "
                               f"{verdict.reason}", field=field)
    if changes.keys() & {"question", "answer", "passage"}:
        digest = content_hash(question, answer, passage)
        other = session.scalar(select(Example.id).where(
            Example.pool_id == pool.id, Example.content_hash == digest, Example.id != example.id))
        if other is not None:
            raise Conflict(f"the edit makes example {example.id} a copy of example {other}",
                           field="question")
        claim_for_write(session, pool, embedder)
        vectors = embedder.encode([embedded_text(question, passage), answer])
        example.question_embedding = to_blob(vectors[0])
        example.answer_embedding = to_blob(vectors[1])
        example.embedding_model = embedder.name
        if changes.keys() & {"question", "passage"}:
            # the concepts were the LLM's reading of the old question
            example.concepts = None
            example.concepts_embedding = None
        example.content_hash = digest
        example.complexity = complexity_of(answer)
        example.question, example.answer, example.passage = question, answer, passage
    example.meta = metadata
    example.expected_output = expected
    if "review_state" in changes:
        example.review_state = new["review_state"]
    action = new["review_state"] if set(changes) == {"review_state"} else "edited"
    try:
        session.flush()
    except IntegrityError:
        session.rollback()
        raise Conflict("a concurrent edit made this example a copy of another; retry") from None
    if changes.keys() & {"question", "passage"}:
        write_question_vectors(session, [example.id], vectors[:1])
    record(session, pool.id, example.id, action, actor=actor, changes=_jsonable(changes),
           reason=patch.reason)
    bump_version(session, pool)
    return example


def review(session: Session, pool: Pool, decision: ReviewIn, *,
           actor: str | None = None) -> tuple[list[tuple[int, str, str]], list[int]]:
    """Set many examples' state at once: ([(id, previous, state)], unchanged ids). Seeds asked
    to be ``pending`` stay seeds. NotFound (nothing changed) when an id is not in the pool."""
    from app.examples.store import bump_version

    ids = list(dict.fromkeys(decision.ids))
    rows = {e.id: e for e in session.scalars(select(Example).where(
        Example.pool_id == pool.id, Example.id.in_(ids))).all()}
    missing = [i for i in ids if i not in rows]
    if missing:
        raise NotFound(f"example {missing[0]} is not in pool {pool.name!r}; nothing was changed",
                       field="ids")
    changed, unchanged = [], []
    for example_id in ids:
        example = rows[example_id]
        state = decision.state
        if state == "pending" and example.origin == "seed":
            state = "seed"
        if example.review_state == state:
            unchanged.append(example_id)
            continue
        changed.append((example_id, example.review_state, state))
        record(session, pool.id, example_id, state, actor=actor, reason=decision.reason,
               changes={"review_state": {"from": example.review_state, "to": state}})
        example.review_state = state
    if changed:
        bump_version(session, pool)
    return changed, unchanged


def update_pool(session: Session, pool: Pool, patch: PoolPatch) -> Pool:
    from app.examples.store import bump_version

    given = patch.model_fields_set
    if "require_approval" in given and patch.require_approval is not None \
            and patch.require_approval != pool.require_approval:
        pool.require_approval = patch.require_approval
        bump_version(session, pool)  # what selection may use changed
    if "description" in given:
        pool.description = patch.description
    session.flush()
    return pool


def _jsonable(changes: dict[str, Any]) -> dict[str, Any]:
    from app.sandbox.execution import jsonable_answer

    return jsonable_answer(changes)
