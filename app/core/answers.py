"""Answer normalisation and comparison, compatible with Program-of-Thoughts' evaluation.

PoT turns whatever a program left in ``ans`` into a float (or a string, or a bool) with
``floatify_ans`` and counts it right when both numbers, rounded to the smaller of their decimal
precisions, are equal; for SVAMP it takes ``abs(ans)`` first.

>>> answers_match(18.000000001, 18.0)
True
>>> answers_match(12, 13.0)
False
>>> answers_match(-5, 5.0, use_abs=True)
True
>>> answers_match("Yes", True)
True
"""

from __future__ import annotations

import math
import re

TYPE_CHECKING = False  # typing stays out of the sandbox's warm parent
if TYPE_CHECKING:
    from typing import Any

Answer = float | str | bool | None

_DEFAULT_PRECISION = 5
_YES = frozenset({"yes", "true", "y", "correct"})
_NO = frozenset({"no", "false", "n", "incorrect"})
_NUMBER = re.compile(r"^[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?$")


def floatify_ans(ans: Any) -> Answer:
    """PoT's ``floatify_ans``: a dict gives its first value, a list its first item, a bool stays a
    bool, anything else becomes a float when ``float()`` takes it and a string otherwise.

    >>> floatify_ans([3, 4]), floatify_ans({"x": "7"}), floatify_ans("abc"), floatify_ans(None)
    (3.0, 7.0, 'abc', None)
    """
    if ans is None:
        return None
    if isinstance(ans, dict):
        if not ans:
            return None
        ans = next(iter(ans.values()))
    if isinstance(ans, bool):
        return ans
    if isinstance(ans, (list, tuple)):
        if not ans:
            return None
        ans = ans[0]
        if isinstance(ans, bool):
            return ans
    try:
        return float(ans)
    except Exception:
        try:
            return str(ans)
        except Exception:
            return None


def get_precision(value: float) -> int:
    """Digits after the decimal point in ``str(value)``; 5 when there is no point (as PoT)."""
    text = str(value)
    if "." in text:
        return len(text.split(".")[-1])
    return _DEFAULT_PRECISION


def as_bool(value: Any) -> bool | None:
    """True/False for a bool, 1/0 or a yes/no word; None for anything else."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        word = value.strip().strip(".!").lower()
        if word in _YES:
            return True
        if word in _NO:
            return False
    return None


def as_number(value: Any) -> float | None:
    """A float for a number or a numeric string ("1,000", "$5", "12.0"); None otherwise."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        text = value.strip().replace(",", "").lstrip("$").rstrip("%").strip()
        if _NUMBER.match(text):
            return float(text)
    return None


def numbers_match(
    predicted: float, gold: float, *, rel_tol: float | None = None, use_abs: bool = False
) -> bool:
    """PoT's rule: round both to the smaller decimal precision and compare; ``rel_tol`` also
    accepts relatively close values, ``use_abs`` compares ``abs(predicted)`` (SVAMP)."""
    if use_abs:
        predicted = abs(predicted)
    if math.isnan(predicted) or math.isnan(gold):
        return False
    if math.isinf(predicted) or math.isinf(gold):
        return predicted == gold
    if rel_tol is not None and math.isclose(predicted, gold, rel_tol=rel_tol):
        return True
    precision = min(get_precision(predicted), get_precision(gold))
    return round(predicted, precision) == round(gold, precision)


def answers_match(
    predicted: Any, gold: Any, *, rel_tol: float | None = None, use_abs: bool = False
) -> bool:
    """Whether a program's answer equals the gold answer (see the module docstring).

    Both sides are first normalised with :func:`floatify_ans`. A bool on either side compares as a
    bool (yes/no words count); numbers follow :func:`numbers_match`; other strings compare
    case-insensitively after stripping whitespace.
    """
    predicted, gold = floatify_ans(predicted), floatify_ans(gold)
    if predicted is None or gold is None:
        return False
    if isinstance(gold, bool) or isinstance(predicted, bool):
        p, g = as_bool(predicted), as_bool(gold)
        return p is not None and p == g
    p_num, g_num = as_number(predicted), as_number(gold)
    if p_num is not None and g_num is not None:
        return numbers_match(p_num, g_num, rel_tol=rel_tol, use_abs=use_abs)
    if isinstance(predicted, str) and isinstance(gold, str):
        return predicted.strip().lower() == gold.strip().lower()
    return False
