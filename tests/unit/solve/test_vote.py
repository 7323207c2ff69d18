"""PoT's self-consistency vote: crashed samples have no vote, equal answers (by PoT's rule)
count together, a tie goes to the answer that came first."""

from __future__ import annotations

from app.core.solve import majority_vote


def test_the_largest_group_wins_and_crashed_samples_do_not_vote():
    winner, groups = majority_vote([None, 12.0, 13.0, 13.0000000001, None])
    assert winner == 2
    assert groups == [(2, [2, 3]), (1, [1])]


def test_a_tie_goes_to_the_answer_that_came_first():
    winner, groups = majority_vote([None, 13.0, 12.0, 12.0, None, 13.0, "abc"])
    assert winner == 1 and [g[1] for g in groups] == [[1, 5], [2, 3], [6]]
    assert majority_vote([7.0, 8.0])[0] == 0


def test_no_sample_ran_means_no_winner():
    assert majority_vote([None, None, None]) == (None, [])
    assert majority_vote([]) == (None, [])
