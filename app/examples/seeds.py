"""The built-in seed pools, shipped as JSONL under app/seeds/ and written by us."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.examples import store
from app.examples.schemas import PoolIn
from app.protocols import Encoder
from app.store.models import Pool

SEED_DIR = Path(__file__).resolve().parent.parent / "seeds"


@dataclass(frozen=True)
class SeedPool:
    name: str
    domain: str
    prompt_format: str
    file: str
    description: str
    header: str | None = None


BUILTIN_POOLS = (
    SeedPool("math", "math", "pot", "math.jsonl",
             "Program-of-Thought word problems: Python that sets `ans`."),
    SeedPool("tabletop", "tabletop", "cap", "tabletop.jsonl",
             "Code-as-Policies style programs for the simulated tabletop arm.",
             header="# Robot arm control in Python. Blocks and bowls lie on a table; "
                    "the code below each instruction carries it out.\nimport numpy as np"),
)


def load_builtin_seeds(session: Session, embedder: Encoder) -> dict[str, dict[str, int]]:
    """Create the built-in pools if missing and add their seeds; re-running adds nothing."""
    report: dict[str, dict[str, int]] = {}
    for seed in BUILTIN_POOLS:
        path = SEED_DIR / seed.file
        if not path.exists():
            continue
        pool = session.scalar(select(Pool).where(Pool.name == seed.name))
        if pool is None:
            pool = store.create_pool(session, PoolIn(
                name=seed.name, domain=seed.domain, prompt_format=seed.prompt_format,
                description=seed.description, prompt_header=seed.header))
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        drafts = store.drafts_from_records(records)
        result = store.add_examples(session, pool, drafts, embedder)
        report[seed.name] = {"created": len(result.created), "duplicates": len(result.duplicates)}
    return report
