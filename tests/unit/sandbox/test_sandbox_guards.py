"""The Python-level guards of the child and the seccomp filter assembly (pure logic)."""

import ast
import struct

import pytest

from app.sandbox import protocol, seccomp
from app.sandbox.runner import (
    BoundedOutput,
    SandboxViolation,
    _OutputLimit,
    blocked_name_in_code,
    blocked_name_line,
    find_blocked_name,
    make_builtins,
)


def test_blocked_names_are_found_with_their_line():
    tree = ast.parse("x = 1\ny = ().__class__\n")
    assert find_blocked_name(tree) == ("__class__", 2)
    assert find_blocked_name(ast.parse("g.gi_frame")) == ("gi_frame", 1)
    assert find_blocked_name(ast.parse("__builtins__['open']")) == ("__builtins__", 1)


def test_ordinary_dunders_stay_allowed():
    code = "class A:\n    def __init__(self):\n        super().__init__()\nif __name__ == '__main__':\n    pass\n"
    assert find_blocked_name(ast.parse(code)) is None


@pytest.mark.parametrize("source, name", [
    ("y = ().__class__", "__class__"),
    ("def f(g):\n    return g.gi_frame\n", "gi_frame"),
    ("__builtins__['open']", "__builtins__"),
    ("class A:\n    def m(self):\n        return [x.__subclasses__ for x in []]\n", "__subclasses__"),
    ("lambda: (lambda: ().__mro__)", "__mro__"),
    ("def f():\n    f_globals = 1\n", "f_globals"),
])
def test_compiled_programs_show_the_same_blocked_names(source, name):
    assert blocked_name_in_code(compile(source, "<program>", "exec")) == name
    found = find_blocked_name(ast.parse(source))
    assert found is not None and found[0] == name


def test_compiled_check_allows_ordinary_dunders_and_super():
    code = "class A:\n    def __init__(self):\n        super().__init__()\nif __name__ == '__main__':\n    pass\n"
    assert blocked_name_in_code(compile(code, "<program>", "exec")) is None


def test_blocked_name_line_points_at_the_first_use():
    assert blocked_name_line("x = 1\n\ny = x.__class__\n", "__class__") == 3
    assert blocked_name_line("x = (", "__class__") is None


def test_import_allow_list_names_what_is_allowed():
    table = make_builtins(frozenset({"math"}))
    assert table["__import__"]("math").sqrt(4) == 2
    with pytest.raises(ImportError, match="import of 'os' is not allowed.*allowed: math"):
        table["__import__"]("os")
    with pytest.raises(ImportError):
        table["__import__"]("math", level=1)


def test_getattr_refuses_escape_names_and_open_is_gone():
    table = make_builtins(frozenset())
    with pytest.raises(SandboxViolation):
        table["getattr"]((), "__class__")
    assert table["getattr"]("ab", "upper")() == "AB"
    with pytest.raises(SandboxViolation, match="open"):
        table["open"]("/etc/passwd")


def test_bounded_output_keeps_the_limit_and_stops_past_it():
    out = BoundedOutput(5, "stdout")
    out.write("abc")
    with pytest.raises(_OutputLimit):
        out.write("defg")
    assert out.getvalue() == "abcde"
    assert out.overflowed


def test_seccomp_filter_is_whole_instructions_and_embeds_the_pid():
    program = seccomp.build_filter(4242)
    assert len(program) % 8 == 0 and 10 < len(program) // 8 < 4096
    ks = [struct.unpack_from("<HBBI", program, i)[3] for i in range(0, len(program), 8)]
    assert 4242 in ks
    assert 0xC000003E in ks  # the architecture check comes first
    last_code, _, _, last_k = struct.unpack_from("<HBBI", program, len(program) - 8)
    assert (last_code, last_k) == (0x06, 0x7FFF0000)  # default: allow


def test_frames_round_trip_and_reject_oversized(tmp_path):
    import os

    r, w = os.pipe()
    try:
        protocol.send(w, {"op": "run", "code": "ans = 1"})
        assert protocol.Reader(r).recv() == {"op": "run", "code": "ans = 1"}
        os.write(w, struct.pack(">I", 100) + b"{}")
        with pytest.raises(protocol.ProtocolError):
            protocol.Reader(r, max_frame_bytes=10).recv()
    finally:
        os.close(r)
        os.close(w)


def _nested(depth: int) -> list:
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


@pytest.mark.parametrize("frame", [
    {"op": "result", "stdout": "", "stderr": "", "error": "not a dict"},
    {"op": "result", "stdout": ["not", "text"], "stderr": ""},
    {"op": "result", "stdout": "", "stderr": "", "duration_ms": "soon"},
    {"op": "result", "stdout": "", "stderr": "", "ans": {"a": object()}},
    {"op": "result", "stdout": "", "stderr": "", "ans": _nested(100)},
])
def test_a_malformed_result_frame_is_refused_by_the_host(frame):
    from app.sandbox.host import BadResult, parse_result

    with pytest.raises(BadResult):
        parse_result(frame, max_output_chars=100, elapsed_ms=5.0)


def test_the_host_caps_output_and_normalises_the_answer():
    from app.core.answers import floatify_ans
    from app.sandbox.host import parse_result

    result = parse_result({"op": "result", "ans": {"x": ["  42 ", 1]}, "stdout": "hi\n",
                           "stderr": "", "extra": 1, "duration_ms": 1e9,
                           "error": None}, max_output_chars=100, elapsed_ms=5.0,
                          normalize=floatify_ans)
    assert (result.ans, result.stdout, result.duration_ms) == (42.0, "hi\n", 5.0)
    flood = parse_result({"op": "result", "ans": 1, "stdout": "x" * 101, "stderr": "",
                          "error": None}, max_output_chars=100, elapsed_ms=5.0)
    assert flood.error.type == "OutputLimitExceeded" and flood.ans is None
    assert flood.stdout == "x" * 100
    odd = parse_result({"op": "result", "ans": [float("nan"), float("-inf"), "y" * 20_000],
                        "stdout": "", "stderr": "",
                        "error": {"type": "NameError", "message": "x", "line": "2"}},
                       max_output_chars=100, elapsed_ms=5.0)
    assert (odd.error.type, odd.error.line, odd.ans) == ("NameError", None, None)
    ok = parse_result({"op": "result", "ans": [float("nan"), float("-inf"), "y" * 20_000],
                       "stdout": "", "stderr": "", "error": None},
                      max_output_chars=100, elapsed_ms=5.0)
    assert ok.ans[:2] == ["nan", "-inf"] and len(ok.ans[2]) == 10_000
