"""Where a greedy completion has started to loop: small models, given few examples, often
repeat one line or one piece of a name until `max_tokens` runs out. The tokens after the
second copy change nothing but the bill, so a streamed completion is cut there.

Two kinds of loop:
- a suffix of the text made of at least `repeats` copies of one period (1 to `max_period`
  characters) and at least `min_span` characters long: short runs that code does write
  (`1000000`, a `# ====` rule, a list of zeros) stay below the span;
- counting: the last `shape_lines` complete lines share one shape (the line with its numbers
  blanked), line by line or every other line (`answer = answer + 1`, `+ 2`, `+ 3`, ...);
- enumerating: the last `shape_lines` complete lines assign, at one indent, right-hand sides of
  one shape to names that share a stem of `stem` characters (`first_record_cost = 10 * 0.88`,
  `second_record_cost = 10 * 0.88`, ...), or to names that grow (`cat_pet_count_dogs = 60`,
  `cat_pet_count_dogs_pets = 60`, ...). A question rarely names eight things alike.
"""

from __future__ import annotations

import re

REPEATS = 3
MIN_SPAN = 96
MAX_PERIOD = 160
SHAPE_LINES = 8
STEM = 8
_NUMBER = re.compile(r"\d+(?:\.\d+)?")
_ASSIGNMENT = re.compile(r"^(\s*)([A-Za-z_]\w*)\s*=\s*(\S.*)$")


def loop_start(text: str, *, repeats: int = REPEATS, min_span: int = MIN_SPAN,
               max_period: int = MAX_PERIOD) -> tuple[int, int] | None:
    """`(start, period)` of the loop that ends `text`, or None. The shortest period wins, and
    `start` is where its repetition begins (so `text[:start + period]` keeps one copy).

    >>> loop_start("a = 1\\n" + "cost_of_t-shirt = 36\\n" * 5)
    (5, 21)
    >>> text = "x = visit_by_day" + "_days" * 20
    >>> start, period = loop_start(text)
    >>> text[:start + period]
    'x = visit_by_day_days'
    >>> loop_start("n = 1000000000\\nans = n * 2\\n") is None
    True
    >>> loop_start("a = 1\\nb = 2\\nans = a + b\\n") is None
    True
    """
    n = len(text)
    if n < min_span:
        return None
    for period in range(1, min(max_period, n // repeats) + 1):
        # text[i + 1:] is the longest suffix with this period
        i = n - period - 1
        while i >= 0 and text[i] == text[i + period]:
            i -= 1
        if n - (i + 1) >= max(min_span, repeats * period):
            return i + 1, period
    return None


def _last_lines(text: str, lines: int) -> tuple[int, list[str]] | None:
    """(where the last complete line ends, the last `lines` complete lines), or None when
    there are fewer."""
    end = text.rfind("\n")
    tail = text[:end].split("\n")[-lines:] if end != -1 else []
    return (end, tail) if len(tail) == lines else None


def counting_end(text: str, *, lines: int = SHAPE_LINES) -> int | None:
    """Where the last complete line of a counting loop ends (the cut keeps what came before
    the line being written), or None.

    >>> text = "a = 1\\n" + "".join(f"answer = answer + {i}\\n" for i in range(1, 9)) + "answ"
    >>> text[:counting_end(text)].splitlines()[-1]
    'answer = answer + 8'
    >>> alternating = "".join(f"x = y {'+-'[i % 2]} {i}\\n" for i in range(8))
    >>> counting_end(alternating) == len(alternating)
    True
    >>> counting_end("".join(f"day{i} = {i}\\n" for i in range(1, 8))) is None  # 7 lines: code
    True
    """
    last = _last_lines(text, lines)
    if last is None:
        return None
    end, tail = last
    shapes = [_NUMBER.sub("#", line).strip() for line in tail]
    for period in (1, 2):
        run = shapes[-lines:]
        if all(run) and all(run[i] == run[i + period] for i in range(len(run) - period)):
            return end + 1
    return None


def common_stem(names: list[str]) -> int:
    """Length of the longest substring that every name holds.

    >>> common_stem(["first_record_cost", "second_record_cost", "third_record_cost"])
    12
    """
    shortest = min(names, key=len)
    best = 0
    for i in range(len(shortest)):
        j = i + best + 1
        while j <= len(shortest) and all(shortest[i:j] in n for n in names):
            best, j = j - i, j + 1
    return best


def enumeration_end(text: str, *, lines: int = SHAPE_LINES, stem: int = STEM) -> int | None:
    """Where the last complete line of an enumeration ends, or None.

    >>> names = ["first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth"]
    >>> text = "".join(f"{n}_record_cost = 10 * 0.88\\n" for n in names) + "ninth_rec"
    >>> text[:enumeration_end(text)].splitlines()[-1]
    'eighth_record_cost = 10 * 0.88'
    >>> enumeration_end("".join(f"{n}_price = {i}\\n" for i, n in enumerate(names)))  # stem 6
    >>> code = "".join(f"cost_of_{n} = {i}\\n" for i, n in enumerate(names[:7])) + "ans = 1\\n"
    >>> enumeration_end(code) is None
    True
    """
    last = _last_lines(text, lines)
    if last is None:
        return None
    end, tail = last
    found = [_ASSIGNMENT.match(line) for line in tail]
    if not all(found):
        return None
    if len({m.group(1) for m in found}) > 1:
        return None
    if len({_NUMBER.sub("#", m.group(3)).rstrip() for m in found}) > 1:
        return None
    return end + 1 if common_stem([m.group(2) for m in found]) >= stem else None


def find_loop(text: str) -> int | None:
    """Where to cut `text` because it loops, or None: after one copy of a repeated period
    (ending at a line break when the copy holds one), or after the last line of a counting
    loop or an enumeration.

    >>> text = "a = 1\\n" + "ans = a\\n" * 12
    >>> text[:find_loop(text)]
    'a = 1\\nans = a\\n'
    >>> find_loop("ok\\n") is None
    True
    """
    found = loop_start(text)
    if found is not None:
        start, period = found
        cut = start + period
        if "\n" in text[start:cut]:
            cut = text.index("\n", cut - 1) + 1
        return cut
    counted = counting_end(text)
    return counted if counted is not None else enumeration_end(text)


def cut_loop(text: str) -> str | None:
    """`text` cut where it loops (`find_loop`), or None when it does not."""
    cut = find_loop(text)
    return None if cut is None else text[:cut]
