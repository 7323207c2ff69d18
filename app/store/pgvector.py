"""Question embeddings in a pgvector column, for top-K retrieval inside PostgreSQL.

The float32 blobs (`app/store/vectors.py`) stay the one copy every backend reads: SQLite and a
PostgreSQL without the `vector` extension select in numpy over a cached pool matrix. Where the
extension can be created, migration `0005_pgvector` adds `examples.question_vector
vector(D)` beside the blob, fills it, and indexes it with HNSW (cosine), so /v1/select fetches
only its K candidates with one query instead of reading the pool.

D is the dimension of the vectors already stored, else the one the migrating process passes in
(its encoder's: `exemplar migrate` reads it from the model's files), else DEFAULT_DIM. A row whose
vector has another dimension (another model) has NULL here, also after a reembed from a model
of the column's dimension; a pool with any such row is selected in numpy, as before.

The column is not mapped on `Example` (it does not exist on every backend); it is written right
after the blobs, in the same transaction (`write_question_vectors`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence

import numpy as np
from sqlalchemy import Connection, Engine, bindparam, column, table, text
from sqlalchemy.orm import Session

COLUMN = "question_vector"
INDEX = "ix_examples_question_vector_hnsw"
_BATCH = 2000
# The index's build parameters; pgvector's defaults are m 16, ef_construction 64. In a pool of
# near-copies (a seed's augmented examples lie closer to each other than to anything else) a
# few families fill the search's beam, and with the defaults and ef_search 200 whole families,
# the nearest among them too, were never reached (bench/selection.py --base 400 at 20k, 50
# copies per question: recall of the exact top 32 mean 0.84, worst 0). A better-linked graph
# (three times the build time) and ef_search 400 (the setting's default) find them.
HNSW_M = 32
DEFAULT_DIM = 384  # the bundled all-MiniLM-L6-v2's
HNSW_EF_CONSTRUCTION = 200
MAX_EF_SEARCH = 1000  # pgvector's bound on hnsw.ef_search; an index scan returns no more rows
# What the selection service asks of a pool once per version (`SelectionService.pool_stats`),
# answered from these rather than by reading every row of the pool (~6 KB each, vectors and all)
STATS_INDEXES = {
    "ix_examples_pool_complexity": "examples (pool_id, complexity)",
    "ix_examples_pool_unindexed": f"examples (pool_id) WHERE {COLUMN} IS NULL",
}

_dims: dict[str, int | None] = {}
_dims_lock = threading.Lock()


def vector_type(dim: int | None = None):
    from pgvector.sqlalchemy import Vector

    return Vector(dim)


def extension_available(conn: Connection) -> bool:
    if conn.dialect.name != "postgresql":
        return False
    return conn.execute(text("SELECT 1 FROM pg_available_extensions WHERE name = 'vector'")).first() is not None


def column_dim(conn: Connection) -> int | None:
    """The dimension of examples.question_vector, or None where there is no such column."""
    if conn.dialect.name != "postgresql":
        return None
    row = conn.execute(text(
        "SELECT a.atttypmod FROM pg_attribute a JOIN pg_type t ON t.oid = a.atttypid "
        "WHERE a.attrelid = to_regclass('examples') AND a.attname = :col AND NOT a.attisdropped "
        "AND t.typname = 'vector'"), {"col": COLUMN}).first()
    return None if row is None else int(row[0])


def indexed_dim(bind: Engine | Connection | Session) -> int | None:
    """`column_dim`, asked once per database URL in this process.

    The answer changes only when `exemplar migrate` adds the column; a process started before
    that keeps selecting in numpy until it restarts (correct, only slower).
    """
    if isinstance(bind, Session):
        bind = bind.get_bind()
    engine = bind.engine
    if engine.dialect.name != "postgresql":
        return None
    key = str(engine.url)
    with _dims_lock:
        if key in _dims:
            return _dims[key]
    with engine.connect() as conn:
        dim = column_dim(conn)
    with _dims_lock:
        _dims[key] = dim
    return dim


def forget_dims() -> None:
    """Ask the database again next time (after a migration in this process)."""
    with _dims_lock:
        _dims.clear()


def _update_vectors(dim: int):
    """UPDATE examples SET question_vector = :vec WHERE id = :row_id (executemany)."""
    examples = table("examples", column("id"), column(COLUMN, vector_type(dim)))
    return examples.update().where(examples.c.id == bindparam("row_id")).values(
        {COLUMN: bindparam("vec", type_=vector_type(dim))})


def write_question_vectors(session: Session, ids: list[int], vectors: np.ndarray) -> int:
    """Copy freshly written question vectors into the pgvector column (where it exists).

    Vectors of another dimension than the column's leave NULL there: a row reembedded with
    another model must not keep the old model's vector, which the index would rank the new
    model's queries against. Returns how many rows got a vector."""
    dim = indexed_dim(session)
    if dim is None or not ids:
        return 0
    if vectors.shape[1] != dim:
        session.execute(text(f"UPDATE examples SET {COLUMN} = NULL WHERE id = ANY(:ids) "
                             f"AND {COLUMN} IS NOT NULL"), {"ids": [int(i) for i in ids]})
        return 0
    session.execute(_update_vectors(dim), [{"row_id": int(i), "vec": np.asarray(v, dtype=np.float32)}
                           for i, v in zip(ids, vectors)])
    return len(ids)


def backfill(conn: Connection, dim: int) -> int:
    """Fill question_vector from the blobs wherever it is NULL and the blob has `dim` floats."""
    from app.store.vectors import DTYPE

    stmt = _update_vectors(dim)
    done, last_id = 0, 0
    while True:
        rows = conn.execute(text(
            f"SELECT id, question_embedding FROM examples WHERE {COLUMN} IS NULL AND id > :last "
            "AND length(question_embedding) = :nbytes ORDER BY id LIMIT :n"),
            {"last": last_id, "nbytes": dim * DTYPE.itemsize, "n": _BATCH}).all()
        if not rows:
            return done
        conn.execute(stmt, [{"row_id": r.id, "vec": np.frombuffer(r.question_embedding, dtype=DTYPE)}
                            for r in rows])
        done += len(rows)
        last_id = rows[-1].id


def stored_dim(conn: Connection) -> int | None:
    """The dimension of the question vectors already in the database, if any."""
    from app.store.vectors import DTYPE

    nbytes = conn.execute(text("SELECT length(question_embedding) FROM examples LIMIT 1")).scalar()
    return None if nbytes is None else int(nbytes) // DTYPE.itemsize


def new_column_dim(conn: Connection, dim_of: Callable[[], int] | None) -> int:
    """The size a new vector column gets: that of the vectors already stored, else the
    caller's encoder's (`dim_of`, asked only now), else DEFAULT_DIM."""
    return stored_dim(conn) or (dim_of() if dim_of is not None else DEFAULT_DIM)


def install(conn: Connection, dim: int) -> bool:
    """Create the extension, the column, its contents and its HNSW index; False (and nothing
    changed) where the server has no pgvector or this role may not create it."""
    if not extension_available(conn):
        return False
    try:
        with conn.begin_nested():
            conn.execute(text("CREATE EXTENSION IF NOT EXISTS vector"))
    except Exception:  # noqa: BLE001 - e.g. not allowed for this role: stay on the numpy path
        return False
    conn.execute(text(f"ALTER TABLE examples ADD COLUMN IF NOT EXISTS {COLUMN} vector({int(dim)})"))
    backfill(conn, dim)
    create_index(conn)  # after the backfill: faster than growing it row by row
    create_stats_indexes(conn)
    forget_dims()
    return True


def create_index(conn: Connection, *, m: int = HNSW_M, ef_construction: int = HNSW_EF_CONSTRUCTION) -> None:
    conn.execute(text(f"CREATE INDEX IF NOT EXISTS {INDEX} ON examples USING hnsw "
                      f"({COLUMN} vector_cosine_ops) WITH (m = {int(m)}, "
                      f"ef_construction = {int(ef_construction)})"))


def create_stats_indexes(conn: Connection) -> None:
    for name, spec in STATS_INDEXES.items():
        conn.execute(text(f"CREATE INDEX IF NOT EXISTS {name} ON {spec}"))


POOL_STATS = ("SELECT (SELECT count(*) FROM examples WHERE pool_id = :pool), "
              f"NOT EXISTS (SELECT 1 FROM examples WHERE pool_id = :pool AND {COLUMN} IS NULL), "
              "(SELECT min(complexity) FROM examples WHERE pool_id = :pool), "
              "(SELECT max(complexity) FROM examples WHERE pool_id = :pool)")
# Only the examples in the review states selection may use (app/examples/review.py)
_IN_STATES = " AND review_state IN :states"
POOL_STATS_IN_STATES = POOL_STATS.replace("pool_id = :pool", "pool_id = :pool" + _IN_STATES)


def pool_stats(session: Session, pool_id: int,
               states: Sequence[str] | None = None) -> tuple[int, bool, int, int]:
    """(examples, whether every one has a question_vector, min and max complexity) of a pool,
    from the pool's index entries (STATS_INDEXES) rather than its rows; with `states`, of its
    examples in those review states."""
    if states is None:
        row = session.execute(text(POOL_STATS), {"pool": pool_id}).one()
    else:
        row = session.execute(text(POOL_STATS_IN_STATES).bindparams(
            bindparam("states", expanding=True)), {"pool": pool_id, "states": list(states)}).one()
    return int(row[0]), bool(row[1]), int(row[2] or 0), int(row[3] or 0)


def index_options(conn: Connection) -> dict[str, str]:
    """The HNSW index's storage parameters ({"m": "32", ...}); {} without the index."""
    row = conn.execute(text("SELECT reloptions FROM pg_class WHERE oid = to_regclass(:index)"),
                       {"index": INDEX}).first()
    return dict(opt.split("=", 1) for opt in (row[0] or [])) if row else {}


def nearest_ids(session: Session, pool_id: int, query: np.ndarray, k: int, *, ef_search: int,
                states: Sequence[str] | None = None) -> list[int]:
    """The ids of the pool's k examples nearest `query` by cosine, nearest first.

    Through the HNSW index where the planner takes it: approximate, with recall set by
    `ef_search`, and equal distances in no set order (a second sort key would stop the planner
    from using the index), so callers ask for a few more than they keep and rank those
    themselves. The index walk filters by pool after it finds ef_search neighbours, so a pool
    that is a small part of the table can come back short: then the exact scan answers, as it
    does at once for k above what one index scan can return (MAX_EF_SEARCH). With `states`,
    only examples in those review states count (the same filter, the same fallback).
    """
    q = np.asarray(query, dtype=np.float32)
    sql = nearest_statement(indexed_dim(session), states=states is not None)
    params = {"pool": pool_id, "q": q, "k": int(k)}
    if states is not None:
        params["states"] = list(states)
    ids: list[int] = []
    if k <= MAX_EF_SEARCH:
        session.execute(text(f"SET LOCAL hnsw.ef_search = {min(max(int(ef_search), int(k)), MAX_EF_SEARCH)}"))
        ids = list(session.execute(sql, params).scalars())
    if len(ids) < k:
        session.execute(text("SET LOCAL enable_indexscan = off"))
        ids = list(session.execute(sql, params).scalars())
        session.execute(text("SET LOCAL enable_indexscan = on"))
    return ids


def nearest_statement(dim: int | None, prefix: str = "", *, states: bool = False):
    """The candidate query (`prefix` = "EXPLAIN " shows its plan); binds :pool, :q and :k, and
    with `states` the list :states of review states to keep."""
    where = _IN_STATES if states else ""
    stmt = text(f"{prefix}SELECT id FROM examples WHERE pool_id = :pool AND {COLUMN} IS NOT NULL"
                f"{where} ORDER BY {COLUMN} <=> :q LIMIT :k")
    binds = [bindparam("q", type_=vector_type(dim))]
    if states:
        binds.append(bindparam("states", expanding=True))
    return stmt.bindparams(*binds)
