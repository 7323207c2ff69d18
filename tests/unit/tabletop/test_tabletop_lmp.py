"""Running robot programs: errors with lines, timeouts, the action cap, child programs, fgen."""

from __future__ import annotations

import ast

from app.tabletop.lmp import clean_completion, undefined_calls
from app.tabletop.runner import run_episode

SCENE = {"objects": [{"name": "red block", "position": [0.0, -0.4]},
                     {"name": "blue bowl", "position": [0.15, -0.6]}]}


def run(code, **kwargs):
    return run_episode(code, scene=SCENE, render_images=False, **kwargs)


def test_crash_reports_type_message_and_line():
    out = run("x = 1\n\ny = get_obj_pos('pink bowl')\n")
    assert out["error"]["type"] == "ValueError" and out["error"]["line"] == 3
    assert "pink bowl" in out["error"]["message"]
    out = run("x = (\n")
    assert out["error"]["type"] == "SyntaxError" and out["error"]["line"] == 1


def test_endless_loop_times_out_even_when_it_catches_exceptions():
    out = run("while True:\n    try:\n        pass\n    except Exception:\n        pass\n", timeout_s=0.3)
    assert out["error"]["type"] == "ProgramTimeout"


def test_action_cap_stops_the_program():
    out = run("for i in range(10):\n    point_gripper_to('middle')\n", max_actions=2)
    assert out["error"]["type"] == "RobotActionLimitExceeded" and len(out["actions"]) == 2


def test_child_program_answer_runs_in_the_robot_namespace():
    seen = []

    def child(role, prompt):
        seen.append((role, prompt))
        return "```python\nret_val = [n for n in get_obj_names() if 'block' in n][0]\n```\n# more"

    out = run("name = parse_obj_name('the only block', f'objects = {get_obj_names()}')\n"
              "put_first_on_second(name, 'blue bowl')\n", child_llm=child)
    assert out["error"] is None and out["actions"][0]["held"] == "red block"
    role, prompt = seen[0]
    assert role == "parse_obj_name"
    assert prompt.endswith("objects = ['red block', 'blue bowl']\n# the only block.")
    assert out["child_calls"][0]["code"].startswith("ret_val = ")


def test_transform_shape_pts_gets_its_keyword_arguments():
    out = run("pts = transform_shape_pts('move it right', shape_pts=np.array([[0.0, -0.5]]))\nsay(pts[0][0])",
              child_llm=lambda role, prompt: "new_shape_pts = shape_pts + [0.1, 0]")
    assert out["error"] is None and float(out["said"][0]) == 0.1


def test_undefined_function_is_generated_through_fgen():
    calls = []

    def child(role, prompt):
        calls.append(role)
        assert prompt.rstrip().endswith("# define function: n = count_blocks(get_obj_names()).")
        return "def count_blocks(names):\n    return len([x for x in names if 'block' in x])\n"

    out = run("n = count_blocks(get_obj_names())\nsay(n)", child_llm=child)
    assert out["error"] is None and out["said"] == ["1"] and calls == ["fgen"]


def test_child_call_without_an_llm_is_a_program_error():
    out = run("parse_position('the middle')")
    assert out["error"]["type"] == "ChildProgramError" and out["error"]["line"] == 1


def test_cap_import_lines_are_harmless():
    out = run("import numpy as np\nfrom env_utils import get_obj_pos\nsay(get_obj_pos('middle')[1])")
    assert out["error"] is None and out["said"] == ["-0.5"]


def test_clean_completion_stops_like_cap():
    assert clean_completion("\nx = 1\ny = 2\n# next\nz = 3") == "x = 1\ny = 2\n"
    assert clean_completion("x = 1\nobjects = ['a']\n") == "x = 1\n"


def test_undefined_calls_skips_defined_and_builtin_names():
    tree = ast.parse("def f(a):\n    return g(a)\nh = lambda v: v\nprint(len(f(1)), h(2), k(3))")
    assert [name for name, _ in undefined_calls(tree, {})] == ["g", "k"]
