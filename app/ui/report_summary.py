"""What the reports list says about each bench report, read from its report.md: the run's date
(the timestamp the bench wrote, not the file's time in this checkout), the LLM, and a headline:
the best strategy of its results table with its figure, or scheme1's cost against fixed."""

from __future__ import annotations

import re
from dataclasses import dataclass

_STAMP = re.compile(r"\b(\d{4}-\d{2}-\d{2})T(\d{2}:\d{2})(?::\d{2})?")
_DAY = re.compile(r"\b(\d{4}-\d{2}-\d{2})\b")
_LLM = re.compile(r"LLM \*\*([^*]+)\*\*")
_PERCENT = re.compile(r"(-?\d+(?:\.\d+)?)\s*%")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


@dataclass(frozen=True)
class ReportSummary:
    title: str
    date: str | None          # "2026-12-16 07:58" or "2026-12-16"; None: the report says none
    llm: str | None
    winner: str | None        # the strategy with the best figure
    headline: str | None      # e.g. "fixed 10.0 % accuracy (5 strategies)"


def _tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """Every pipe table: (header cells, body rows of cells)."""
    found, lines = [], text.splitlines()
    i = 0
    while i + 1 < len(lines):
        head, rule = lines[i].strip(), lines[i + 1].strip()
        if head.startswith("|") and re.fullmatch(r"\|?\s*:?-{3,}.*", rule):
            def cells(line):
                return [c.strip() for c in line.strip().strip("|").split("|")]
            body, j = [], i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                body.append(cells(lines[j]))
                j += 1
            found.append((cells(head), body))
            i = j
        else:
            i += 1
    return found


def summarize(text: str, folder: str = "") -> ReportSummary:
    """The list's line for one report.

    >>> s = summarize("# bench math: svamp\\n\\nLLM **gemma** at x; 2026-12-16T07:58:30.\\n\\n"
    ...               "| strategy | accuracy (95 % CI) | examples |\\n|---|---|---|\\n"
    ...               "| fixed | 10.0 % (5.5 % – 17.4 %) | 7 |\\n| scheme1 | 4.0 % (1 % – 9 %) | 2 |\\n")
    >>> s.date, s.llm, s.winner, s.headline
    ('2026-12-16 07:58', 'gemma', 'fixed', 'fixed: 10.0 % accuracy (best of 2)')
    >>> summarize("# r\\n\\n| variant | LLM s / fixed |\\n|---|---|\\n| fixed | 1.000 |\\n| scheme1 | 0.64 |\\n",
    ...           "solve_cost/m/2026-12-17-gsm8k").headline
    'scheme1: 0.64 × fixed’s LLM s'
    """
    title = next((line[2:].strip() for line in text.splitlines() if line.startswith("# ")), "")
    stamp = _STAMP.search(text)
    day = _DAY.search(folder)
    date = f"{stamp.group(1)} {stamp.group(2)}" if stamp else (day.group(1) if day else None)
    llm = _LLM.search(text)
    winner = headline = None
    for header, rows in _tables(text):
        if len(header) < 2 or header[0].lower() not in ("strategy", "variant") or not rows:
            continue
        measure = header[1].lower()
        if measure.startswith(("accuracy", "success")):
            scored = [(float(m.group(1)), row[0]) for row in rows
                      if len(row) > 1 and (m := _PERCENT.search(row[1]))]
            if scored:
                best, name = max(scored)
                winner = name
                ties = [n for v, n in scored if v == best]
                label = measure.split("(")[0].strip()
                headline = (f"{name}: {best:.1f} % {label} (best of {len(scored)})" if len(ties) == 1
                            else f"{', '.join(ties)}: {best:.1f} % {label} (tied, of {len(scored)})")
                break
        ratio = next((k for k, h in enumerate(header) if "/ fixed" in h), None)
        if ratio is not None:
            for row in rows:
                if row[0] != "fixed" and len(row) > ratio and (m := _NUMBER.search(row[ratio])):
                    winner = row[0]
                    headline = f"{row[0]}: {m.group(0)} × fixed’s {header[ratio].split('/')[0].strip()}"
                    break
            if headline:
                break
    return ReportSummary(title, date, llm.group(1) if llm else None, winner, headline)
