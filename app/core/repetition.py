"""Where a greedy completion has started to loop: small models, given few examples, often
repeat one line or one piece of a name until `max_tokens` runs out. The tokens after the
second copy change nothing but the bill, so a streamed completion is cut there.

A loop is a suffix of the text made of at least `repeats` copies of one period (1 to
`max_period` characters) and at least `min_span` characters long: short runs that code does
write (`1000000`, a `# ====` rule, a list of zeros) stay below the span.
"""

from __future__ import annotations

REPEATS = 3
MIN_SPAN = 96
MAX_PERIOD = 160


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


def cut_loop(text: str, **kwargs: int) -> str | None:
    """`text` with its looping tail reduced to one copy of the period, or None when it does
    not loop. The cut ends at a line break when the copy holds one (a whole line is kept).

    >>> cut_loop("a = 1\\n" + "ans = a\\n" * 12)
    'a = 1\\nans = a\\n'
    >>> cut_loop("ok\\n") is None
    True
    """
    found = loop_start(text, **kwargs)
    if found is None:
        return None
    start, period = found
    cut = start + period
    if "\n" in text[start:cut]:
        cut = text.index("\n", cut - 1) + 1
    return text[:cut]
