"""The warm pool with real processes: answers, errors, limits, host calls, recovery."""

import os
import shutil
import threading
import time

import pytest

from app.sandbox import Sandbox, isolation_status


def test_program_answer_and_stdout(sandbox_pool):
    r = sandbox_pool.run("import math\nprint('root', math.sqrt(16))\nans = math.sqrt(16) + 1")
    assert r.error is None
    assert r.ans == 5.0
    assert r.stdout == "root 4.0\n"
    assert r.duration_ms >= 0


def test_error_has_type_message_and_line_in_the_program(sandbox_pool):
    r = sandbox_pool.run("a = 1\nb = 2\nc = undefined_name + a\n")
    assert r.error.type == "NameError"
    assert "undefined_name" in r.error.message
    assert r.error.line == 3


def test_error_line_points_into_the_program_not_the_library(sandbox_pool):
    r = sandbox_pool.run("import statistics\n\nans = statistics.mean([])\n")
    assert r.error.type == "StatisticsError"
    assert r.error.line == 3


def test_syntax_error_reports_its_line(sandbox_pool):
    r = sandbox_pool.run("x = 1\ny = (\n")
    assert r.error.type == "SyntaxError"
    assert r.error.line == 2


def test_program_without_ans_has_no_answer_and_no_error(sandbox_pool):
    r = sandbox_pool.run("x = 3")
    assert r.error is None and r.ans is None


def test_timeout_stops_the_program(sandbox_pool):
    r = sandbox_pool.run("while True:\n    pass\n", timeout_s=1)
    assert r.error.type == "Timeout"
    assert sandbox_pool.run("ans = 2").ans == 2.0


def test_every_program_gets_a_fresh_process(sandbox_pool):
    sandbox_pool.run("import math\nmath.leftover = 1\nans = 1")
    r = sandbox_pool.run("import math\nans = hasattr(math, 'leftover')")
    assert r.ans is False


@pytest.mark.parametrize("program", [
    "import random\nans = random.random()",
    "from random import randint\nans = randint(0, 10**12)",
    "import numpy as np\nans = float(np.random.random())",
])
def test_random_draws_differ_between_programs(sandbox_pool, program):
    # children skip the at-fork reseed; the import guard reseeds instead
    answers = {sandbox_pool.run(program).ans for _ in range(3)}
    assert None not in answers and len(answers) == 3


def test_a_seeded_program_stays_reproducible(sandbox_pool):
    program = "import random\nrandom.seed(7)\nans = random.random()"
    assert sandbox_pool.run(program).ans == sandbox_pool.run(program).ans


def test_numpy_and_sympy_answers_are_normalised(sandbox_pool):
    assert sandbox_pool.run("import numpy as np\nans = np.arange(5).sum()").ans == 10.0
    sympy = sandbox_pool.run("from sympy import symbols, solve\nx = symbols('x')\n"
                             "ans = solve(2 * x - 8, x)")
    assert sympy.error is None and sympy.ans == 4.0


def test_runs_from_many_threads_at_once(sandbox_pool):
    results = {}

    def worker(k):
        for j in range(5):
            results[(k, j)] = sandbox_pool.run(f"ans = {k} * 100 + {j}").ans

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == {(k, j): float(k * 100 + j) for k in range(6) for j in range(5)}


def test_isolation_status_reports_what_is_in_force(sandbox_pool):
    status = isolation_status(sandbox_pool)
    assert status["ok"] and status["started"]
    assert status["audit_hook"] is True
    if shutil.which("bwrap"):
        assert status["bubblewrap"] is True
        assert "net" in status["namespaces"] and "pid" in status["namespaces"]
    if status["seccomp"]:
        assert status["level"] in ("namespaces+seccomp", "seccomp")
    unstarted = isolation_status()
    assert unstarted["started"] is False and "level" in unstarted


def test_host_calls_are_answered_by_the_host_handler():
    calls = []

    def handler(name, args, kwargs):
        calls.append((name, args))
        if args[0] == "boom":
            raise ValueError("no such object")
        time.sleep(1.5)  # longer than the program's timeout: host time does not count
        return args[0].upper()

    with Sandbox("app.sandbox.example_profile:ROBOT_EXAMPLE", workers=1,
                     host_handler=handler) as pool:
        r = pool.run("ret_val = [parse_obj_name(o) for o in objects], table", timeout_s=1,
                     context={"objects": ["red block"]})
        assert r.error is None
        assert r.ans == [["RED BLOCK"], "wooden"]
        failed = pool.run("ret_val = parse_obj_name('boom')")
        assert failed.error.type == "HostCallError"
        assert "no such object" in failed.error.message
    assert calls == [("parse_obj_name", ["red block"]), ("parse_obj_name", ["boom"])]


def test_a_dead_warm_parent_is_replaced():
    with Sandbox(workers=1) as pool:
        first = pool._all[0]
        os.killpg(first.proc.pid, 9)
        first.proc.wait()
        r = pool.run("ans = 7")
        assert r.error is None and r.ans == 7.0
        assert pool.status()["workers_alive"] == 1


def test_close_ends_every_sandbox_process():
    pool = Sandbox(workers=2).start()
    procs = [w.proc for w in pool._all]
    pool.close()
    assert all(p.poll() is not None for p in procs)
    with pytest.raises(Exception):
        pool.run("ans = 1")
