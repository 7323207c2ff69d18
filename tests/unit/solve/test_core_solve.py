"""The pure half of /v1/solve: failures, the retry decision, the follow-up prompt."""

from __future__ import annotations

from app.core.solve import (
    CHECK_FAILED,
    NO_ANS,
    episode_failure,
    follow_up_prompt,
    math_failure,
    should_retry,
)


def test_crash_timeout_and_missing_ans_are_failures_a_wrong_answer_is_not():
    crash = {"ans": None, "error": {"type": "ZeroDivisionError", "message": "division by zero", "line": 2}}
    assert math_failure(crash) == "ZeroDivisionError: division by zero (line 2)"
    timeout = {"ans": None, "error": {"type": "Timeout", "message": "ran past 5 s", "line": None}}
    assert math_failure(timeout) == "Timeout: ran past 5 s"
    assert math_failure({"ans": None, "error": None}) == NO_ANS
    assert math_failure({"ans": 7.0, "error": None, "correct": False}) is None
    assert math_failure({"ans": 0.0, "error": None}) is None


def test_an_episode_fails_on_error_or_a_failed_check_and_not_without_a_task():
    assert episode_failure({"success": False, "error": None}) == CHECK_FAILED
    assert episode_failure({"success": None, "error": None}) is None
    assert episode_failure({"success": True, "error": None}) is None
    assert episode_failure({"success": False, "error": {"type": "NameError", "message": "x", "line": 1}}) \
        == "NameError: x (line 1)"


def test_retries_count_the_tries_after_the_first():
    assert [should_retry("boom", n, 2) for n in (1, 2, 3)] == [True, True, False]
    assert not should_retry("boom", 1, 0)
    assert not should_retry(None, 1, 3)


def test_follow_up_continues_the_prompt_with_each_failure_as_comments():
    prompt = "Question: a?\n# Python code, return ans\n"
    two = follow_up_prompt(prompt, [("x = 1 / 0\n", "ZeroDivisionError: division by zero\nmore"),
                                    ("ans = y", "NameError: name 'y' is not defined")], "pot")
    assert two.startswith(prompt)
    assert two[len(prompt):] == ("x = 1 / 0\n# Error: ZeroDivisionError: division by zero | more\n"
                                 "# Fixed Python code, return ans\n"
                                 "ans = y\n# Error: NameError: name 'y' is not defined\n"
                                 "# Fixed Python code, return ans\n")
    assert "\n\n" not in two[len(prompt) - 1:]  # PoT's stop: the follow-up stays one block
    assert follow_up_prompt(prompt, [], "pot") == prompt


def test_cap_follow_up_starts_with_a_comment_and_long_errors_are_cut():
    prompt = "objects = ['red block']\n# pick up the red block.\n"
    out = follow_up_prompt(prompt, [("put_first_on_second('red block', x)", "E" * 1000)], "cap")
    added = out[len(prompt):].splitlines()
    assert added[0] == "put_first_on_second('red block', x)"
    assert added[1].startswith("# Error: EEE") and len(added[1]) < 320
    assert added[2] == "# Fixed code for the same instruction."
