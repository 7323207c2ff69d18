"""PoT-compatible answer normalisation and comparison (app/core/answers.py)."""

import math

import pytest

from app.core.answers import answers_match, floatify_ans, get_precision, numbers_match


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        (None, None), (3, 3.0), ("4.5", 4.5), ("abc", "abc"), ([7, 8], 7.0), ((), None),
        ({"x": 2}, 2.0), ({}, None), (True, True), ([False], False), (["a"], "a"),
    ],
)
def test_floatify_ans_follows_pot(raw, expected):
    assert floatify_ans(raw) == expected


def test_floatify_ans_accepts_numpy_and_fractions():
    import fractions

    import numpy as np

    assert floatify_ans(np.float64(2.5)) == 2.5
    assert floatify_ans(np.int64(3)) == 3.0
    assert floatify_ans(fractions.Fraction(1, 4)) == 0.25


def test_precision_counts_decimals_and_defaults_to_five():
    assert get_precision(13.0) == 1
    assert get_precision(0.125) == 3
    assert get_precision(1e-07) == 5


def test_rounding_to_the_smaller_precision_accepts_float_noise():
    assert answers_match(18.000000001, 18.0)
    assert answers_match(0.30000000000000004, 0.3)
    assert answers_match(70000.0, 70000)


def test_lemon_tree_answer_twelve_is_not_thirteen():
    assert not answers_match(12.0, 13.0)


def test_relative_tolerance_is_optional():
    assert not answers_match(100.4, 100.0)
    assert answers_match(100.4, 100.0, rel_tol=0.01)


def test_svamp_compares_absolute_value():
    assert not answers_match(-5.0, 5.0)
    assert answers_match(-5.0, 5.0, use_abs=True)


@pytest.mark.parametrize(
    ("predicted", "gold", "same"),
    [(True, True, True), ("yes", True, True), ("No", False, True), (1, True, True),
     (True, "yes", True), (False, True, False), ("maybe", True, False)],
)
def test_bools_and_yes_no_compare_as_bools(predicted, gold, same):
    assert answers_match(predicted, gold) is same


def test_numeric_strings_and_plain_strings():
    assert answers_match("1,000", 1000.0)
    assert answers_match("$5", 5)
    assert answers_match(" Paris ", "paris")
    assert not answers_match("abc", 3.0)


def test_missing_or_non_finite_answers_never_match():
    assert not answers_match(None, 3.0)
    assert not numbers_match(math.nan, math.nan)
    assert numbers_match(math.inf, math.inf)
    assert not numbers_match(math.inf, 1e308)
