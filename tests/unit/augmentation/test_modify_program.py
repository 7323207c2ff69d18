"""Stage 3's answer modification: one more + - * / step whose output is known exactly."""

import random

import pytest

from app.core.augmentation import modify_program

PROGRAMS = [
    ("apples = 30\ngiven = 12\nans = apples - given", 18),
    ("price = 8\ntickets = 5\nans = price * tickets", 40),
    ("x = 7.5\nans = x * 2\nans = ans + 1", 16.0),
    ("total = 3\nans = total / 4", 0.75),
]


@pytest.mark.parametrize("program,output", PROGRAMS)
def test_modified_program_computes_the_announced_output(program, output):
    for seed in range(40):
        new, expected, op = modify_program(program, output, random.Random(seed), step=1)
        namespace = {}
        exec(new, namespace)
        assert namespace["ans"] == pytest.approx(expected)
        assert f"{op['name']} = {op['operand']}" in new
        assert new.startswith(program.rsplit("\n", 1)[0])


def test_integer_outputs_stay_whole_under_division_and_subtraction():
    for seed in range(60):
        _, expected, op = modify_program("ans = 42", 42, random.Random(seed))
        if op["op"] in "/-":
            assert float(expected).is_integer() and expected > 0


def test_names_do_not_clash_with_the_program():
    program = "extra = 1\nsubtotal = 2\nans = extra + subtotal"
    for seed in range(20):
        new, _, op = modify_program(program, 3, random.Random(seed), step=2)
        assert op["name"] not in ("extra",) or op["op"] != "+"
        assert "subtotal_2 = extra + subtotal" in new


@pytest.mark.parametrize("output", ["seven", None, True, float("nan")])
def test_non_numeric_outputs_are_not_modified(output):
    assert modify_program("ans = 'seven'", output, random.Random(0)) is None
