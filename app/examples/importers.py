"""Parsers for the file shapes a pool can be imported from. Pure: text in, drafts out.

Shapes:
- ``jsonl``: one ``{question, answer, passage?, metadata?, ...}`` object a line. The PoT GSM8K
  (``{id, question, answer}``) and SVAMP (``{id, passage, question, answer}``) prompt records are
  this shape; keys other than the known ones go into ``metadata`` (``id`` as ``source_id``).
- ``cap``: a Code-as-Policies prompt: an optional preamble (comments, imports), then blocks of
  ``objects = [...]`` / ``# instruction.`` / code lines.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

KNOWN_KEYS = {"question", "answer", "passage", "metadata", "origin", "expected_output",
              "parent_id", "stage", "iteration"}
FORMATS = ("auto", "jsonl", "json", "cap")


class ImportFormatError(ValueError):
    """The file is not in the named shape; the message says where and what to fix."""


class TooManyRecords(ImportFormatError):
    """The file holds more records than the import may take (found before all are parsed)."""


def _too_many(max_records: int) -> TooManyRecords:
    return TooManyRecords(f"the file holds more than {max_records:,} records, the most one import "
                          "takes")


@dataclass
class ParsedFile:
    records: list[dict[str, Any]]
    header: str | None = None
    format: str = "jsonl"
    warnings: list[str] = field(default_factory=list)
    # each record's place in the file ("line 3", "item 0"), for per-record reports
    where: list[str] = field(default_factory=list)


def detect_format(text: str) -> str:
    stripped = text.lstrip()
    if stripped.startswith("["):
        return "json"
    if stripped.startswith("{"):
        return "jsonl"
    if re.search(r"^objects\s*=\s*\[", text, flags=re.M):
        return "cap"
    raise ImportFormatError(
        "could not tell the file's shape: expected JSONL ({question, answer} objects, one a "
        "line), a JSON list of such objects, or a CaP prompt (blocks starting 'objects = [...]'); "
        "pass ?format=jsonl|json|cap to say which"
    )


def parse(text: str, fmt: str = "auto", *, max_records: int | None = None) -> ParsedFile:
    """The records (and CaP preamble) of `text`; past `max_records` records, TooManyRecords
    before the rest is parsed."""
    if fmt not in FORMATS:
        raise ImportFormatError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if not text.strip():
        raise ImportFormatError("the file is empty")
    if fmt == "auto":
        fmt = detect_format(text)
    if fmt == "jsonl":
        return ParsedFile(parse_jsonl(text, max_records=max_records), format="jsonl",
                          where=[f"line {n}" for n, line in enumerate(text.splitlines(), start=1)
                                 if line.strip()])
    if fmt == "json":
        records = parse_json_list(text, max_records=max_records)
        return ParsedFile(records, format="json", where=[f"item {i}" for i in range(len(records))])
    header, records = parse_cap(text)
    if max_records is not None and len(records) > max_records:
        raise _too_many(max_records)
    starts = [i + 1 for i, line in enumerate(text.splitlines()) if _OBJECTS_LINE.match(line.strip())]
    return ParsedFile(records, header=header, format="cap", where=[f"line {n}" for n in starts])


def _record_from_object(obj: Any, where: str) -> dict[str, Any]:
    if not isinstance(obj, dict):
        raise ImportFormatError(f"{where}: expected a JSON object, got {type(obj).__name__}")
    missing = [k for k in ("question", "answer") if not isinstance(obj.get(k), str)]
    if missing:
        raise ImportFormatError(
            f"{where}: needs string field(s) {', '.join(missing)} (got keys: "
            f"{', '.join(sorted(obj)) or 'none'})"
        )
    record = {k: obj[k] for k in KNOWN_KEYS if k in obj}
    if not isinstance(record.get("metadata") or {}, dict):
        raise ImportFormatError(f"{where}: 'metadata' must be an object")
    meta = dict(record.get("metadata") or {})
    for key, value in obj.items():
        if key in KNOWN_KEYS:
            continue
        meta["source_id" if key == "id" else key] = value
    record["metadata"] = meta
    return record


def _lines(text: str) -> Iterator[str]:
    """The lines of `text` one at a time (``splitlines`` would copy a whole file of them)."""
    start = 0
    while start < len(text):
        end = text.find("\n", start)
        if end < 0:
            end = len(text)
        yield text[start:end].rstrip("\r")
        start = end + 1


def parse_jsonl(text: str, *, max_records: int | None = None) -> list[dict[str, Any]]:
    records: list[dict[str, Any]] = []
    for lineno, line in enumerate(_lines(text), start=1):
        if not line.strip():
            continue
        if max_records is not None and len(records) >= max_records:
            raise _too_many(max_records)
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ImportFormatError(f"line {lineno}: not valid JSON ({exc.msg})") from None
        except RecursionError:
            raise ImportFormatError(f"line {lineno}: the JSON nests too deep") from None
        records.append(_record_from_object(obj, f"line {lineno}"))
    if not records:
        raise ImportFormatError("no records found")
    return records


def parse_json_list(text: str, *, max_records: int | None = None) -> list[dict[str, Any]]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ImportFormatError(f"not valid JSON at line {exc.lineno}: {exc.msg}") from None
    except RecursionError:
        raise ImportFormatError("the JSON nests too deep") from None
    if not isinstance(data, list) or not data:
        raise ImportFormatError("expected a non-empty JSON list of {question, answer} objects")
    if max_records is not None and len(data) > max_records:
        raise _too_many(max_records)
    return [_record_from_object(obj, f"item {i}") for i, obj in enumerate(data)]


_OBJECTS_LINE = re.compile(r"^objects\s*=\s*\[.*\]\s*$")


def parse_cap(text: str) -> tuple[str | None, list[dict[str, Any]]]:
    """Split a CaP prompt into (preamble, examples). Each example's question is the context
    line plus the instruction comment; its answer is the code that follows."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if _OBJECTS_LINE.match(line.strip())]
    if not starts:
        raise ImportFormatError("no 'objects = [...]' line found: not a CaP prompt")
    header = "\n".join(lines[: starts[0]]).strip() or None
    records = []
    for n, start in enumerate(starts):
        end = starts[n + 1] if n + 1 < len(starts) else len(lines)
        block = lines[start:end]
        while block and not block[-1].strip():
            block.pop()
        if len(block) < 2 or not block[1].lstrip().startswith("#"):
            raise ImportFormatError(
                f"line {start + 2}: after 'objects = [...]' expected a '# instruction.' line"
            )
        code = "\n".join(block[2:]).strip("\n")
        if not code.strip():
            raise ImportFormatError(f"line {start + 3}: the example has no code after its "
                                    "instruction")
        records.append({
            "question": f"{block[0].strip()}\n{block[1].strip()}",
            "answer": code,
            "metadata": {"instruction": block[1].strip().lstrip("#").strip()},
        })
    return header, records
