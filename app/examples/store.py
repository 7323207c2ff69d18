"""The example store's service layer: every write computes embeddings and complexity once;
reads never embed."""

from __future__ import annotations

import base64
import hashlib
import json
import math
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError
from sqlalchemy import delete, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from app.config import get_settings
from app.core.texts import embedded_text
from app.domains.checks import AnswerChecker
from app.errors import Conflict, ExemplarError, InvalidInput, NotFound, TooLarge
from app.examples import importers, review
from app.examples.limits import ContentLimits
from app.examples.pool_embedding import claim_for_write
from app.examples.schemas import (
    DEFAULT_FORMAT,
    EmbeddingInfo,
    ExampleIn,
    ExampleOut,
    PoolIn,
    PoolOut,
)
from app.protocols import Encoder
from app.store.db import session_scope
from app.store.models import Example, Pool
from app.store.pgvector import write_question_vectors
from app.store.vectors import from_blob, to_blob

_SURROGATE = re.compile("[\ud800-\udfff]")


def content_hash(question: str, answer: str, passage: str | None) -> str:
    parts = (question.strip(), answer.strip(), (passage or "").strip())
    return hashlib.sha256("\x00".join(parts).encode("utf-8")).hexdigest()


def complexity_of(answer: str) -> int:
    """The paper's complexity: the number of line breaks in the answer."""
    return answer.strip("\n").count("\n")


# --- pools -----------------------------------------------------------------------------------

def pool_out(session: Session, pool: Pool) -> PoolOut:
    states = dict(session.execute(select(Example.review_state, func.count()).where(
        Example.pool_id == pool.id).group_by(Example.review_state)).all())
    return _pool_out(pool, sum(states.values()), states)


def _pool_out(pool: Pool, count: int, states: dict[str, int] | None = None) -> PoolOut:
    return PoolOut(name=pool.name, domain=pool.domain, prompt_format=pool.prompt_format,
                   description=pool.description, prompt_header=pool.prompt_header,
                   selection_params=pool.selection_params or {}, example_count=count,
                   embedding_model=pool.embedding_model, embedding_dim=pool.embedding_dim,
                   created_at=pool.created_at, require_approval=bool(pool.require_approval),
                   answer_check=pool.answer_check, review_counts=dict(states or {}))


def create_pool(session: Session, spec: PoolIn) -> Pool:
    if session.scalar(select(Pool.id).where(Pool.name == spec.name)) is not None:
        raise Conflict(f"pool {spec.name!r} already exists; pick another name or DELETE it first",
                       field="name")
    pool = Pool(name=spec.name, domain=spec.domain,
                prompt_format=spec.prompt_format or DEFAULT_FORMAT[spec.domain],
                description=spec.description, prompt_header=spec.prompt_header,
                selection_params=spec.selection_params, version=0,
                require_approval=spec.require_approval, answer_check=spec.answer_check)
    session.add(pool)
    try:
        session.flush()
    except IntegrityError:
        session.rollback()
        raise Conflict(f"pool {spec.name!r} already exists", field="name") from None
    return pool


def list_pools(session: Session) -> list[PoolOut]:
    states: dict[int, dict[str, int]] = {}
    for pool_id, state, count in session.execute(
            select(Example.pool_id, Example.review_state, func.count())
            .group_by(Example.pool_id, Example.review_state)).all():
        states.setdefault(pool_id, {})[state] = count
    pools = session.scalars(select(Pool).order_by(Pool.name)).all()
    return [_pool_out(p, sum(states.get(p.id, {}).values()), states.get(p.id)) for p in pools]


def origin_counts(session: Session) -> dict[str, dict[str, int]]:
    """{pool name: {origin: examples}} for every pool that has examples."""
    rows = session.execute(select(Pool.name, Example.origin, func.count())
                           .join(Example, Example.pool_id == Pool.id)
                           .group_by(Pool.name, Example.origin)).all()
    counts: dict[str, dict[str, int]] = {}
    for name, origin, count in rows:
        counts.setdefault(name, {})[origin] = count
    return counts


def get_pool(session: Session, name: str) -> Pool:
    pool = session.scalar(select(Pool).where(Pool.name == name))
    if pool is None:
        raise NotFound(f"pool {name!r} not found; create it with POST /v1/pools or list them with "
                       "GET /v1/pools", field="name")
    return pool


def delete_pool(session: Session, name: str) -> None:
    pool = get_pool(session, name)
    session.execute(delete(Example).where(Example.pool_id == pool.id))
    session.delete(pool)


def bump_version(session: Session, pool: Pool) -> None:
    session.execute(update(Pool).where(Pool.id == pool.id).values(version=Pool.version + 1))


# --- examples --------------------------------------------------------------------------------

@dataclass
class AddResult:
    created: list[Example]
    duplicates: list[tuple[int, int | None]]  # (index in batch, existing id or None)


def add_examples(session: Session, pool: Pool, items: Sequence[ExampleIn],
                 embedder: Encoder, *, actor: str | None = None) -> AddResult:
    """Insert a batch atomically. Same question+answer(+passage) already in the pool, or twice
    in the batch, is reported as a duplicate and not written again. Seeds are stored as review
    state ``seed``, anything else ``pending``; each creation is recorded (`review.record`)
    as `actor`'s (default: the request's key)."""
    hashes = [content_hash(i.question, i.answer, i.passage) for i in items]
    existing = dict(session.execute(
        select(Example.content_hash, Example.id).where(
            Example.pool_id == pool.id, Example.content_hash.in_(set(hashes)))).all())
    parent_ids = {i.parent_id for i in items if i.parent_id is not None}
    if parent_ids:
        found = set(session.scalars(select(Example.id).where(
            Example.pool_id == pool.id, Example.id.in_(parent_ids))).all())
        missing = sorted(parent_ids - found)
        if missing:
            raise InvalidInput(f"parent_id {missing[0]} is not an example of pool "
                               f"{pool.name!r}", field="parent_id")

    seen: set[str] = set()
    fresh: list[tuple[int, ExampleIn, str]] = []
    duplicates: list[tuple[int, int | None]] = []
    for index, (item, digest) in enumerate(zip(items, hashes)):
        if digest in existing:
            duplicates.append((index, existing[digest]))
        elif digest in seen:
            duplicates.append((index, None))
        else:
            seen.add(digest)
            fresh.append((index, item, digest))

    if not fresh:
        return AddResult([], duplicates)

    claim_for_write(session, pool, embedder)
    texts = [embedded_text(i.question, i.passage) for _, i, _ in fresh]
    texts += [i.answer for _, i, _ in fresh]
    vectors = embedder.encode(texts)
    n = len(fresh)
    rows = []
    for k, (_, item, digest) in enumerate(fresh):
        rows.append(Example(
            pool_id=pool.id, question=item.question, answer=item.answer, passage=item.passage,
            meta=item.metadata, expected_output=item.expected_output, origin=item.origin,
            parent_id=item.parent_id, stage=item.stage, iteration=item.iteration,
            complexity=complexity_of(item.answer),
            question_embedding=to_blob(vectors[k]), answer_embedding=to_blob(vectors[n + k]),
            embedding_model=embedder.name, content_hash=digest,
            review_state=review.initial_state(item.origin),
        ))
    session.add_all(rows)
    try:
        session.flush()
    except IntegrityError as exc:
        # A concurrent writer inserted one of these between our check and our insert.
        session.rollback()
        raise Conflict("a concurrent request added some of these examples; retry the batch "
                       "(duplicates are then reported, not written)") from exc
    write_question_vectors(session, [r.id for r in rows], vectors[:n])
    review.record_created(session, rows, actor)
    bump_version(session, pool)
    return AddResult(rows, duplicates)


def example_out(example: Example, pool_name: str, *, with_vectors: bool = False) -> ExampleOut:
    q = from_blob(example.question_embedding)
    info = EmbeddingInfo(model=example.embedding_model, dim=int(q.shape[0]))
    if with_vectors:
        info.question = q.tolist()
        info.answer = from_blob(example.answer_embedding).tolist()
    return ExampleOut(
        id=example.id, pool=pool_name, question=example.question, answer=example.answer,
        passage=example.passage, metadata=example.meta or {}, origin=example.origin,
        parent_id=example.parent_id, stage=example.stage, iteration=example.iteration,
        complexity=example.complexity, concepts=example.concepts,
        expected_output=example.expected_output, embedding=info, created_at=example.created_at,
        review_state=example.review_state,
    )


def encode_cursor(last_id: int) -> str:
    return base64.urlsafe_b64encode(json.dumps({"after": last_id}).encode()).decode().rstrip("=")


def decode_cursor(cursor: str) -> int:
    try:
        padded = cursor + "=" * (-len(cursor) % 4)
        value = json.loads(base64.urlsafe_b64decode(padded.encode()))["after"]
        if not isinstance(value, int):
            raise ValueError
        return value
    except Exception:  # noqa: BLE001 - any garbage is the client's
        raise InvalidInput("cursor is not one this service issued; pass the next_cursor of the "
                           "previous page, or omit it for the first page", field="cursor") from None


def parse_metadata_filters(pairs: Sequence[str]) -> dict[str, str]:
    filters = {}
    for pair in pairs:
        key, sep, value = pair.partition(":")
        if not sep or not key:
            raise InvalidInput(f"metadata filter {pair!r} must look like key:value",
                               field="metadata")
        filters[key] = value
    return filters


def list_examples(session: Session, pool: Pool, *, origin: str | None = None,
                  metadata: dict[str, str] | None = None, cursor: str | None = None,
                  limit: int = 50, q: str | None = None,
                  review_state: str | None = None) -> tuple[list[Example], str | None]:
    """A page of the pool's examples in id order; `q` keeps those whose question contains it
    (case-insensitive, taken literally: % and _ match themselves)."""
    stmt = select(Example).where(Example.pool_id == pool.id)
    if origin:
        stmt = stmt.where(Example.origin == origin)
    if review_state:
        stmt = stmt.where(Example.review_state == review_state)
    if q:
        stmt = stmt.where(Example.question.icontains(q, autoescape=True))
    for key, value in (metadata or {}).items():
        stmt = stmt.where(Example.meta[key].as_string() == value)
    if cursor:
        stmt = stmt.where(Example.id > decode_cursor(cursor))
    rows = list(session.scalars(stmt.order_by(Example.id).limit(limit + 1)).all())
    next_cursor = encode_cursor(rows[limit - 1].id) if len(rows) > limit else None
    return rows[:limit], next_cursor


def get_example(session: Session, pool: Pool, example_id: int) -> Example:
    example = session.scalar(select(Example).where(
        Example.pool_id == pool.id, Example.id == example_id))
    if example is None:
        raise NotFound(f"example {example_id} not found in pool {pool.name!r}", field="example_id")
    return example


@dataclass
class LineageNode:
    example: Example
    children: list[LineageNode]


def lineage(session: Session, pool: Pool, example: Example, *, max_nodes: int = 2000) -> LineageNode:
    """The augmentation tree `example` belongs to: from its seed (the root of its parent chain)
    down through every descendant (stage 1 rephrasings, stage 2 answers, stage 3 iterations),
    children in id order. Stops adding nodes after `max_nodes` (a pool grown without bound)."""
    root, seen = example, {example.id}
    while root.parent_id is not None and root.parent_id not in seen:
        parent = session.get(Example, root.parent_id)
        if parent is None or parent.pool_id != pool.id:
            break
        seen.add(parent.id)
        root = parent
    top = LineageNode(root, [])
    level, count = [top], 1
    while level and count < max_nodes:
        by_id = {node.example.id: node for node in level}
        rows = session.scalars(select(Example).where(
            Example.pool_id == pool.id, Example.parent_id.in_(list(by_id)))
            .order_by(Example.id).limit(max_nodes - count)).all()
        level = []
        for row in rows:
            node = LineageNode(row, [])
            by_id[row.parent_id].children.append(node)
            level.append(node)
        count += len(rows)
    return top


def delete_example(session: Session, pool: Pool, example_id: int) -> None:
    example = get_example(session, pool, example_id)
    review.record(session, pool.id, example.id, "deleted",
                  changes={"question": {"from": example.question, "to": None},
                           "answer": {"from": example.answer, "to": None}})
    session.delete(example)
    bump_version(session, pool)


def export_lines(session: Session, sessions: sessionmaker[Session], name: str) -> Iterator[str]:
    """`iter_export` of the pool `name` (NotFound now, before the first line) read in a session
    of its own from `sessions`: the lines are streamed after the request's session closed."""
    pool_id = get_pool(session, name).id

    def lines() -> Iterator[str]:
        with session_scope(sessions) as s:
            pool = s.get(Pool, pool_id)
            if pool is not None:  # deleted in between: an empty export
                yield from iter_export(s, pool)

    return lines()


def iter_export(session: Session, pool: Pool, batch: int = 500) -> Iterator[str]:
    """JSONL lines that `import` reads back unchanged (embeddings are recomputed on import)."""
    last = 0
    while True:
        rows = session.scalars(select(Example).where(
            Example.pool_id == pool.id, Example.id > last).order_by(Example.id).limit(batch)).all()
        if not rows:
            return
        for e in rows:
            record: dict[str, Any] = {"question": e.question, "answer": e.answer}
            if e.passage is not None:
                record["passage"] = e.passage
            record.update(metadata=e.meta or {}, origin=e.origin)
            if e.stage is not None:
                record.update(stage=e.stage, iteration=e.iteration)
            if e.expected_output is not None:
                record["expected_output"] = e.expected_output
            record["metadata"] = {**record["metadata"], "exported_id": e.id,
                                  **({"exported_parent_id": e.parent_id} if e.parent_id else {})}
            yield json_line(record)
        last = rows[-1].id


def json_line(record: dict[str, Any]) -> str:
    """One JSONL line, always JSON: a row stored before values were checked (NaN, Infinity, a
    lone surrogate) is written with those values as null and U+FFFD, not as `NaN`."""
    try:
        line = json.dumps(record, ensure_ascii=False, allow_nan=False)
        line.encode("utf-8")
    except ValueError:  # UnicodeEncodeError is one too
        line = json.dumps(_json_safe(record), ensure_ascii=False, allow_nan=False)
    return line + "\n"


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, str):
        return _SURROGATE.sub("\ufffd", value)
    if isinstance(value, dict):
        return {_json_safe(str(k)): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def drafts_from_records(records: list[dict[str, Any]],
                        limits: ContentLimits | None = None) -> list[ExampleIn]:
    """Validate imported records with the same rules as the API (held to `limits` when given);
    the first bad one fails the whole import, naming the record and the field."""
    context = limits.context() if limits is not None else None
    drafts = []
    for index, record in enumerate(records):
        record = {k: v for k, v in record.items() if k != "parent_id"}
        try:
            drafts.append(ExampleIn.model_validate(record, context=context))
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            raise InvalidInput(f"record {index + 1}: {loc}: {err['msg']}", field=loc) from None
    return drafts


@dataclass
class ImportResult:
    format: str
    records: int
    created: int
    duplicates: int
    header_set: bool
    rejected: list[dict[str, str]] = field(default_factory=list)
    dry_run: bool = False


def decode_import(raw: bytes, max_bytes: int) -> str:
    """An uploaded import file as text: at most `max_bytes`, UTF-8 (a BOM is dropped), no NUL."""
    if len(raw) > max_bytes:
        raise TooLarge(f"import file is {len(raw):,} bytes; the limit is {max_bytes:,} "
                       "(EXEMPLAR_MAX_IMPORT_BYTES)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"import file is not UTF-8 text (byte {exc.start}); re-encode it",
                           field="file") from None
    if "\x00" in text:
        raise InvalidInput(f"import file has a NUL character (at {text.index(chr(0))}); it must "
                           "be text", field="file")
    return text


class ImportStopped(ExemplarError):
    """An import stopped between two batches: the client went away (the batches written stay;
    importing the file again reports them as duplicates)."""

    status_code = 400


def import_text(session: Session, pool: Pool, text: str, fmt: str,
                embedder: Encoder, batch_limit: int, *, checker: AnswerChecker | None = None,
                dry_run: bool = False, max_records: int | None = None,
                timeout_s: float | None = None, batch_examples: int | None = None,
                stopped: Callable[[], bool] | None = None) -> ImportResult:
    """Parse and validate the whole file (the first bad record fails it before anything is
    written). With `checker`, each record's answer must pass the pool's domain check
    (`app.domains.checks`): those that fail are reported with their place in the file and the
    reason, and not stored. `dry_run`: the same report, nothing written (created and
    duplicates count what would be). Then write it in batches of `batch_examples`, each
    embedded first and committed on its own: the database's write lock is held for one batch's
    inserts at a time, never for the whole file or while the encoder runs. Between batches the
    import stops when `stopped()` says so (the client went away) or after `timeout_s` (413).
    Limits not given are the settings' (EXEMPLAR_MAX_IMPORT_RECORDS, EXEMPLAR_IMPORT_TIMEOUT_S,
    EXEMPLAR_IMPORT_BATCH_EXAMPLES)."""
    settings = get_settings()
    max_records = max_records or settings.limits.max_import_records
    deadline = time.monotonic() + (timeout_s or settings.limits.import_timeout_s)
    batch = max(1, min(batch_limit, batch_examples or settings.limits.import_batch_examples))
    try:
        parsed = importers.parse(text, fmt, max_records=max_records)
    except importers.TooManyRecords as exc:
        raise TooLarge(f"import file: {exc} (EXEMPLAR_MAX_IMPORT_RECORDS): split it") from None
    except importers.ImportFormatError as exc:
        raise InvalidInput(f"import file: {exc}", field="file") from None
    drafts = drafts_from_records(parsed.records, ContentLimits.of(settings))
    rejected: list[dict[str, str]] = []
    if checker is not None:
        kept = []
        for index, draft in enumerate(drafts):
            verdict = checker.check(pool, draft.answer, expected_output=draft.expected_output,
                                    metadata=draft.metadata)
            if verdict.ok:
                kept.append(draft)
            else:
                where = parsed.where[index] if index < len(parsed.where) else f"record {index + 1}"
                rejected.append({"where": where, "question": draft.question[:300],
                                 "reason": verdict.reason or "failed"})
        drafts = kept
    if dry_run:
        created, duplicates = would_add(session, pool, drafts)
        return ImportResult(parsed.format, len(parsed.records), created, duplicates,
                            bool(parsed.header and not pool.prompt_header), rejected, True)
    # The pool's encoder is recorded in a transaction of its own, so that no batch below holds
    # the write lock while it embeds.
    claim_for_write(session, pool, embedder)
    session.commit()
    created = duplicates = 0
    for start in range(0, len(drafts), batch):
        if start:
            written = f"{start:,} of {len(drafts):,} records were written"
            limit_s = timeout_s or settings.limits.import_timeout_s
            if stopped is not None and stopped():
                raise ImportStopped(f"the client went away; the import stopped: {written}")
            if time.monotonic() > deadline:
                raise TooLarge(f"the import took longer than {limit_s:g} s "
                               f"(EXEMPLAR_IMPORT_TIMEOUT_S) and stopped: {written}. Import the "
                               "rest (a file sent again reports the written records as "
                               "duplicates), or split the file")
        result = add_examples(session, pool, drafts[start:start + batch], embedder)
        session.commit()
        created += len(result.created)
        duplicates += len(result.duplicates)
    header_set = False
    if parsed.header and not pool.prompt_header:
        pool.prompt_header = parsed.header
        header_set = True
    return ImportResult(parsed.format, len(parsed.records), created, duplicates, header_set,
                        rejected)


def would_add(session: Session, pool: Pool, drafts: Sequence[ExampleIn]) -> tuple[int, int]:
    """(new, duplicate) counts `add_examples` would report for `drafts`, without writing."""
    hashes = [content_hash(d.question, d.answer, d.passage) for d in drafts]
    existing = set(session.scalars(select(Example.content_hash).where(
        Example.pool_id == pool.id, Example.content_hash.in_(set(hashes)))).all())
    fresh = {h for h in hashes if h not in existing}
    return len(fresh), len(hashes) - len(fresh)
