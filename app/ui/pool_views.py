"""The pool page's table: a page of a pool's examples, searched, filtered, sorted (lines,
consistency, date) and counted, with previous and next pages. The API pages by cursor in id
order (GET /v1/pools/{name}/examples); a person sorting a table wants numbered pages instead."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.store.models import Example, Pool

SortKey = Literal["id", "-id", "lines", "-lines", "consistency", "-consistency"]
SORTS: dict[str, str] = {"id": "oldest first", "-id": "newest first", "lines": "fewest lines",
                         "-lines": "most lines", "consistency": "least consistent",
                         "-consistency": "most consistent"}


def answer_lines(answer: str) -> int:
    """The one meaning of "lines" in the console: the program's lines (the paper's complexity
    counts its line breaks, one fewer).

    >>> answer_lines("ans = 3 + 2"), answer_lines("a = 1\\nb = 2\\nc = 3\\nans = a + b + c\\n")
    (1, 4)
    """
    return len(answer.strip("\n").splitlines()) if answer.strip() else 0


@dataclass(frozen=True)
class ExamplePage:
    rows: list[Example]
    total: int      # examples matching the search and filter
    page: int       # 1-based
    pages: int
    first: int      # 1-based position of the first row shown (0 when none)
    last: int


def examples_page(session: Session, pool: Pool, *, q: str = "", origin: str = "",
                  sort: SortKey = "id", page: int = 1, per_page: int = 50) -> ExamplePage:
    where = [Example.pool_id == pool.id]
    if origin:
        where.append(Example.origin == origin)
    if q:
        where.append(Example.question.icontains(q, autoescape=True))
    total = session.scalar(select(func.count()).select_from(Example).where(*where)) or 0
    pages = max(1, -(-total // per_page))
    page = min(max(1, page), pages)
    column = {"id": Example.id, "lines": Example.complexity,
              "consistency": Example.meta["augmentation"]["similarity"].as_float()}[sort.lstrip("-")]
    order = column.desc() if sort.startswith("-") else column.asc()
    stmt = select(Example).where(*where).order_by(order.nulls_last(), Example.id) \
        .offset((page - 1) * per_page).limit(per_page)
    rows = list(session.scalars(stmt).all())
    first = (page - 1) * per_page + 1 if rows else 0
    return ExamplePage(rows, int(total), page, pages, first, first + len(rows) - 1 if rows else 0)


def concept_coverage(session: Session, pool: Pool) -> tuple[int, int]:
    """(examples with concepts, examples) of `pool`: the concept metric is 0 for the others."""
    total = session.scalar(select(func.count()).select_from(Example)
                           .where(Example.pool_id == pool.id)) or 0
    with_concepts = session.scalar(select(func.count()).select_from(Example).where(
        Example.pool_id == pool.id, Example.concepts.is_not(None), Example.concepts != "")) or 0
    return int(with_concepts), int(total)
