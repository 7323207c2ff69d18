"""The public data sets the benchmarks read, from `EXEMPLAR_DATA_DIR` (settings.paths.data_dir).

A missing file is a `DataFileMissing` naming the file and where it comes from, so a user can
fetch it. Layout and sources: ../shared/data/README.md.

    q = load_math_questions("svamp", Path("tests/data"))
    q[0].question, q[0].gold
    # -> ('How many ...', 12.0)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.errors import InvalidInput

SOURCES = {
    "gsm8k/test_pot.json": "TIGER-AI-Lab/Program-of-Thoughts, data/gsm8K.json (MIT)",
    "gsm8k/train.jsonl": "openai/grade-school-math, grade_school_math/data/train.jsonl (MIT)",
    "gsm8k/test.jsonl": "openai/grade-school-math, grade_school_math/data/test.jsonl (MIT)",
    "svamp/SVAMP.json": "TIGER-AI-Lab/Program-of-Thoughts, data/SVAMP.json (MIT)",
    "pot/gsm8k_prompts.jsonl": "the 9 few-shot examples of Program-of-Thoughts' run_gsm8k.py, "
                               "one JSON record {id, question, answer} a line",
    "pot/svamp_prompts.jsonl": "the 7 few-shot examples of Program-of-Thoughts' run_svamp.py, "
                               "one JSON record {id, passage, question, answer} a line",
    "pot/svamp_header.txt": "the instruction line of Program-of-Thoughts' run_svamp.py",
    "cap/sim_tabletop_ui.txt": "Code as Policies (google-research), the tabletop simulation prompt",
}
# The 9 PoT GSM8K exemplars are GSM8K test questions; the paper evaluates on the other 1,310.
POT_GSM8K_EXEMPLAR_INDICES = frozenset({0, 1, 2, 4, 5, 12, 19, 97, 1001})
DATASETS = ("gsm8k", "svamp")


class DataFileMissing(InvalidInput):
    """A benchmark file is not where EXEMPLAR_DATA_DIR says."""


@dataclass(frozen=True)
class MathQuestion:
    index: int            # position in the data set's file (a stable id for resuming)
    question: str
    gold: float
    passage: str | None = None


def data_file(data_dir: Path, relative: str) -> Path:
    path = Path(data_dir) / relative
    if not path.is_file():
        source = SOURCES.get(relative, "see ../shared/data/README.md")
        raise DataFileMissing(
            f"benchmark data file {path} is missing; it is {source}. Put it there or point "
            "EXEMPLAR_DATA_DIR (or --data-dir) at a folder that has it", field="data_dir")
    return path


def _check_dataset(dataset: str) -> None:
    if dataset not in DATASETS:
        raise InvalidInput(f"dataset must be one of {list(DATASETS)}, got {dataset!r}",
                           field="dataset")


def load_math_questions(dataset: str, data_dir: Path, limit: int | None = None) -> list[MathQuestion]:
    """PoT's test sets: GSM8K's 1,310 test questions that are not PoT's exemplars (from PoT's
    gsm8K.json), SVAMP's 1,000 (Body as passage); the first `limit` of them."""
    _check_dataset(dataset)
    if dataset == "gsm8k":
        rows = json.loads(data_file(data_dir, "gsm8k/test_pot.json").read_text(encoding="utf-8"))
        out = [MathQuestion(i, r["question"].strip(), float(r["answer"]))
               for i, r in enumerate(rows) if i not in POT_GSM8K_EXEMPLAR_INDICES]
    else:
        rows = json.loads(data_file(data_dir, "svamp/SVAMP.json").read_text(encoding="utf-8"))
        out = [MathQuestion(i, r["Question"].strip(), float(r["Answer"]), r["Body"].strip())
               for i, r in enumerate(rows)]
    return out[:limit] if limit else out


def load_pot_prompts(dataset: str, data_dir: Path) -> tuple[list[dict[str, Any]], str | None]:
    """PoT's few-shot examples as import records, and the pool header (SVAMP's instruction)."""
    _check_dataset(dataset)
    path = data_file(data_dir, f"pot/{dataset}_prompts.jsonl")
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip():
            r = json.loads(line)
            rec = {"question": r["question"], "answer": r["answer"],
                   "metadata": {"pot_id": r.get("id"), "source": "pot"}}
            if r.get("passage"):
                rec["passage"] = r["passage"]
            records.append(rec)
    header = None
    if dataset == "svamp":
        header = data_file(data_dir, "pot/svamp_header.txt").read_text(encoding="utf-8").strip()
    return records, header


def load_train_questions(dataset: str, data_dir: Path, *, n: int, seed: int = 0) -> list[MathQuestion]:
    """Held-out train questions for calibration and tuning (never test questions): `n` drawn
    with `seed` from GSM8K train (for SVAMP too: SVAMP has no train split of its own here)."""
    import random

    from app.evaluation.tune import parse_gsm8k_gold

    path = data_file(data_dir, "gsm8k/train.jsonl")
    rows = [json.loads(l) for l in path.read_text(encoding="utf-8").splitlines() if l.strip()]
    items = [MathQuestion(i, r["question"].strip(), g) for i, r in enumerate(rows)
             if (g := parse_gsm8k_gold(r["answer"])) is not None]
    if n < len(items):
        items = random.Random(seed).sample(items, n)
    return items


def as_passage_question(q: MathQuestion) -> MathQuestion:
    """A GSM8K question in SVAMP's shape: the sentences before the last as the passage, the last
    as the question (so a SVAMP pool's prompt format sees what it is made for).

    >>> as_passage_question(MathQuestion(0, "Ann has 3 pens. She buys 2 more. How many now?", 5.0)).passage
    'Ann has 3 pens. She buys 2 more.'
    """
    import re

    if q.passage:
        return q
    parts = re.split(r"(?<=[.!?])\s+(?=[A-Z0-9$])", q.question.strip())
    if len(parts) < 2:
        return q
    return MathQuestion(q.index, parts[-1], q.gold, " ".join(parts[:-1]))
