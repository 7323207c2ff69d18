"""Intervals and sums for benchmark reports (pure: stdlib + numpy).

>>> lo, hi = wilson_interval(8, 10)
>>> round(lo, 3), round(hi, 3)
(0.49, 0.943)
>>> wilson_interval(0, 0)
(0.0, 0.0)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or n
    successes, which matters at the small n and low accuracies of a tiny model.
    """
    if n <= 0:
        return 0.0, 0.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_interval(values: Sequence[float], *, resamples: int = 2000, seed: int = 0,
                       level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of `values` (examples, tokens, seconds).

    >>> bootstrap_interval([3.0, 3.0, 3.0])
    (3.0, 3.0)
    """
    data = np.asarray(values, dtype=np.float64)
    if data.size == 0:
        return 0.0, 0.0
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, data.size, size=(resamples, data.size))].mean(axis=1)
    tail = (1 - level) / 2 * 100
    return float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def paired_difference_interval(a: Sequence[float], b: Sequence[float], *, resamples: int = 2000,
                               seed: int = 0) -> tuple[float, float, float]:
    """Mean of a - b over paired questions and its 95 % bootstrap interval.

    >>> paired_difference_interval([1, 1, 0, 1], [1, 0, 0, 1])[0]
    0.25
    """
    diff = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    if diff.size == 0:
        return 0.0, 0.0, 0.0
    lo, hi = bootstrap_interval(diff, resamples=resamples, seed=seed)
    return float(diff.mean()), lo, hi


def mean(values: Sequence[float]) -> float:
    return float(sum(values) / len(values)) if values else 0.0


def ratio(a: float, b: float) -> float | None:
    """a / b, None when b is 0."""
    return None if not b else a / b


# --- paired comparisons (the same questions answered two ways) ---------------------------------

def binomial_tail(k: int, n: int) -> float:
    """P(X <= k) for X ~ Binomial(n, 1/2).

    >>> binomial_tail(0, 3), binomial_tail(3, 3)
    (0.125, 1.0)
    """
    if n <= 0:
        return 1.0
    k = min(max(k, -1), n)
    return min(1.0, sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


def discordant(a: Sequence[bool], b: Sequence[bool]) -> tuple[int, int]:
    """(questions only a answers right, questions only b answers right).

    >>> discordant([True, True, False, False], [True, False, True, False])
    (1, 1)
    """
    if len(a) != len(b):
        raise ValueError(f"paired results need the same questions: {len(a)} against {len(b)}")
    only_a = sum(1 for x, y in zip(a, b) if x and not y)
    only_b = sum(1 for x, y in zip(a, b) if y and not x)
    return only_a, only_b


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> float:
    """Two-sided exact McNemar p-value (the binomial test on the discordant pairs) that a and b
    answer the same share of the questions right; 1.0 when they never disagree.

    >>> round(mcnemar_exact([True] * 10 + [False] * 10, [False] * 10 + [False] * 10), 4)
    0.002
    >>> mcnemar_exact([True, False], [True, False])
    1.0
    """
    only_a, only_b = discordant(a, b)
    n = only_a + only_b
    return min(1.0, 2 * binomial_tail(min(only_a, only_b), n)) if n else 1.0


def mcnemar_worse(a: Sequence[bool], b: Sequence[bool]) -> float:
    """One-sided exact McNemar p-value that a is worse than b (small: a loses questions b wins
    more often than chance allows).

    >>> round(mcnemar_worse([False] * 6, [True] * 6), 4)
    0.0156
    >>> mcnemar_worse([True] * 6, [False] * 6)
    1.0
    """
    only_a, only_b = discordant(a, b)
    return binomial_tail(only_a, only_a + only_b)


def detectable(correct: int, alpha: float = 0.05) -> bool:
    """Whether a dev set on which the baseline answers `correct` questions right can tell, by
    the one-sided exact McNemar test at `alpha`, a setting that loses half of them (and wins
    none back) from noise. Below that a 'not worse' verdict means nothing.

    >>> detectable(8), detectable(10)
    (False, True)
    """
    lost = correct // 2
    return lost > 0 and binomial_tail(0, lost) < alpha


def paired_comparison(a: Sequence[bool], b: Sequence[bool], *, resamples: int = 2000,
                      seed: int = 0) -> dict[str, float | int]:
    """a against b on the same questions: the accuracy difference in points with its paired
    bootstrap 95 % interval, the discordant counts and the exact McNemar p-value.

    >>> c = paired_comparison([True, True, False, True], [True, False, False, True])
    >>> c["difference_points"], c["only_a"], c["only_b"], c["mcnemar_p"]
    (25.0, 1, 0, 1.0)
    """
    diff, lo, hi = paired_difference_interval([float(x) for x in a], [float(y) for y in b],
                                              resamples=resamples, seed=seed)
    only_a, only_b = discordant(a, b)
    return {"questions": len(a), "difference_points": round(100 * diff, 1),
            "ci95_points": [round(100 * lo, 1), round(100 * hi, 1)],
            "only_a": only_a, "only_b": only_b, "mcnemar_p": round(mcnemar_exact(a, b), 4)}
