"""The domain checks with a stand-in sandbox (what the pool returned for a program)."""

from __future__ import annotations

from types import SimpleNamespace

from app.domains.checks import run_math, run_python, values_equal, with_tests


class Pool:
    """Answers each program with a scripted result and records what it was asked to run."""

    def __init__(self, *results):
        self.results = list(results)
        self.ran: list[str] = []

    def run(self, code, *, timeout_s=None):
        self.ran.append(code)
        return self.results.pop(0)


def ok(ans):
    return SimpleNamespace(ans=ans, error=None)


def failed(kind, message, line):
    return SimpleNamespace(ans=None, error=SimpleNamespace(type=kind, message=message, line=line))


def test_math_needs_a_program_that_parses_runs_and_sets_ans():
    assert run_math(Pool(), "Natalia sold 48/2 = 24 clips.\n#### 72").reason.startswith(
        "SyntaxError")
    assert run_math(Pool(ok(None)), "x = 1").reason.startswith("NoAnswer")
    assert run_math(Pool(failed("NameError", "name 'y' is not defined", 2)),
                    "x = 1\nans = y").reason == "NameError: name 'y' is not defined (line 2)"
    assert run_math(Pool(ok(4.0)), "ans = 4").ok


def test_python_by_ans_compares_the_whole_value():
    pool = Pool(ok([1, 9]), ok([1, 2]))
    wrong = run_python(pool, "ans = [1, 9]", answer_check="ans", expected=[1, 2], tests=None)
    assert not wrong.ok and wrong.reason == "WrongAnswer: ans is [1, 9], expected_output is [1, 2]"
    assert run_python(pool, "ans = [1, 2]", answer_check="ans", expected=[1, 2], tests=None).ok
    missing = run_python(Pool(), "ans = 1", answer_check="ans", expected=None, tests=None)
    assert "expected_output" in missing.reason


def test_python_by_tests_runs_them_after_the_program_and_names_their_line():
    program = "def f(x):\n    return x\nans = f(1)"
    code, start = with_tests(program, "assert f(2) == 2\nassert f(3) == 4")
    assert code.splitlines()[start - 1] == "assert f(2) == 2"
    pool = Pool(failed("AssertionError", "", start + 1))
    verdict = run_python(pool, program, answer_check="tests", expected=None,
                         tests="assert f(2) == 2\nassert f(3) == 4")
    assert pool.ran == [code]
    assert verdict.reason == "tests failed: AssertionError:  (line 2 of the tests)"
    crash = run_python(Pool(failed("ZeroDivisionError", "division by zero", 3)), program,
                       answer_check="tests", expected=None, tests="assert True")
    assert crash.reason == "ZeroDivisionError: division by zero (line 3)"
    assert "do not parse" in run_python(Pool(), program, answer_check="tests", expected=None,
                                        tests="assert (").reason


def test_values_equal():
    assert values_equal({"a": [1, 2.0000000001]}, {"a": [1.0, 2]})
    assert not values_equal({"a": 1}, {"a": 1, "b": 2})
    assert not values_equal("1", 1) and not values_equal(False, 0) and not values_equal(None, 0)
    assert not values_equal(float("nan"), float("nan"))
