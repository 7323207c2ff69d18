"""Calibration for accuracy on constructed dev results: the paired statistics, and a pool where
fewer examples lose accuracy keeps more; fixed is kept when nothing cheaper qualifies or when
the dev set is too weak for the test."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from app.core.stats import detectable, mcnemar_exact, mcnemar_worse, paired_comparison
from app.evaluation.calibrate import (
    Outcome,
    Setting,
    calibrate_accuracy,
    choose_setting,
    settings_grid,
)


def test_mcnemar_exact_matches_the_binomial_test_on_the_discordant_pairs():
    # 10 questions only a gets right, 2 only b: two-sided 2 * P(X <= 2 | n=12, 1/2) = 2 * 79/4096
    a = [True] * 10 + [False] * 2 + [True] * 5 + [False] * 3
    b = [False] * 10 + [True] * 2 + [True] * 5 + [False] * 3
    assert mcnemar_exact(a, b) == pytest.approx(2 * 79 / 4096)
    assert mcnemar_worse(b, a) == pytest.approx(79 / 4096)  # b loses 10, wins 2
    assert mcnemar_worse(a, b) == pytest.approx(1 - 13 / 4096)  # P(X <= 10 | n=12)
    c = paired_comparison(b, a)
    assert c["difference_points"] == -40.0 and c["only_a"] == 2 and c["only_b"] == 10
    lo, hi = c["ci95_points"]
    assert lo < -40.0 < hi < 0
    with pytest.raises(ValueError):
        mcnemar_exact([True], [True, False])


def _answers(right: set[int], n: int = 100) -> tuple[bool, ...]:
    return tuple(i in right for i in range(n))


def test_fewer_examples_that_lose_accuracy_are_not_chosen_the_cheapest_that_keep_it_is():
    fixed_right = set(range(30))
    outcomes = {
        "fixed": Outcome(_answers(fixed_right), tokens=760, examples=7),
        # two examples: loses 14 of fixed's 30, wins 1 back; by far the cheapest
        "scheme1 two": Outcome(_answers(set(range(14, 31))), tokens=290, examples=2),
        # four examples: loses 2, wins 1: the same accuracy within noise, cheaper than fixed
        "scheme1 four": Outcome(_answers(set(range(2, 31))), tokens=450, examples=4),
        # all: as accurate, dearer
        "all": Outcome(_answers(fixed_right | {40}), tokens=1300, examples=13),
    }
    choice = choose_setting(outcomes)
    assert choice["chosen"] == "scheme1 four"
    rows = choice["settings"]
    assert not rows["scheme1 two"]["qualifies"] and rows["scheme1 two"]["vs_baseline"]["mcnemar_p_worse"] < 0.05
    assert rows["scheme1 four"]["qualifies"] and rows["all"]["qualifies"]
    assert "0.59x fixed's tokens" in choice["why"] and "-1.0 points" in choice["why"]
    assert choice["test_has_power"] and choice["questions"] == 100


def test_a_cheaper_setting_more_than_the_margin_behind_is_worse_even_when_mcnemar_is_not_sure():
    outcomes = {"fixed": Outcome(_answers(set(range(20))), tokens=700),
                # 4 lost, 0 won: one-sided p = 1/16 > 0.05, but 4 points behind
                "cheap": Outcome(_answers(set(range(4, 20))), tokens=300)}
    choice = choose_setting(outcomes)
    assert choice["chosen"] == "fixed" and not choice["settings"]["cheap"]["qualifies"]
    assert "none of the 1 cheaper settings is not worse" in choice["why"]


def test_a_dev_set_too_weak_for_the_test_keeps_fixed_and_says_so():
    assert not detectable(9) and detectable(10)
    outcomes = {"fixed": Outcome(_answers({0, 1, 2, 3}), tokens=700),
                "cheap": Outcome(_answers({0, 1, 2, 3}), tokens=300)}
    choice = choose_setting(outcomes)
    assert choice["chosen"] == "fixed" and not choice["test_has_power"]
    assert "too few for a paired test" in choice["why"] and "4/100" in choice["why"]


@dataclass
class Answer:
    correct: bool
    examples: int
    total_tokens: int
    llm_seconds: float = 1.0
    prompt_tokens: int = 0
    completion_tokens: int = 0


def test_calibration_over_the_grid_keeps_more_examples_when_fewer_lose_accuracy():
    """A constructed pool: a question is answered right only when the prompt has at least 4
    examples (and then on 60 % of the questions); each setting's examples are what its knobs
    would select from such a pool."""
    grid = settings_grid({"relevance": 1.0, "concept": 0.5, "complexity": 0.1, "similarity": 0.5})
    examples = {"fixed": 7, "all": 13}
    for s in grid:
        if s.strategy in ("top_k", "mmr"):
            examples[s.name] = s.overrides["max_examples"]
        elif s.strategy == "scheme1":  # a larger epsilon stops earlier: fewer examples
            examples[s.name] = 2 if s.overrides["epsilon"] >= 0.05 else 5
    questions = list(range(60))

    def answer(q: int, s: Setting) -> Answer:
        k = examples[s.name]
        return Answer(correct=k >= 4 and q % 5 < 3, examples=k, total_tokens=100 * k + 50)

    choice = calibrate_accuracy(grid, questions, answer)
    chosen = choice["chosen"]
    assert examples[chosen] >= 4, choice["why"]
    assert examples[chosen] == 5 and choice["strategy"] in ("top_k", "mmr", "scheme1")
    assert all(not choice["settings"][s.name]["qualifies"] for s in grid if examples[s.name] < 4)
    assert choice["settings"][chosen]["tokens"] < choice["settings"]["fixed"]["tokens"]
    assert choice["overrides"] == next(s.overrides for s in grid if s.name == chosen)
