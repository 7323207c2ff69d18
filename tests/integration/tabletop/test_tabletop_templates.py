"""Hand-written correct programs for each of the 14 templates succeed on at least 9 of 10
seeded scenes (real PyBullet, in-process; the HTTP + worker version lives with the jobs tests)."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.tabletop.runner import run_episode
from app.tabletop.tasks import TEMPLATES, fill_program, make_task

# 140 simulated episodes: minutes on 2 cores (the fast tier runs the seed programs in
# tests/unit/tabletop/test_tabletop_seeds.py, and robot jobs through a worker in tests/integration/jobs)
pytestmark = pytest.mark.slow

PROGRAMS = Path(__file__).resolve().parents[2] / "data" / "tabletop_programs"


def correct_program(template: str, task: dict) -> str:
    return fill_program((PROGRAMS / f"{template}.py").read_text(), task)


@pytest.mark.parametrize("template", list(TEMPLATES))
def test_correct_program_succeeds_on_nine_of_ten_scenes(template):
    failures = []
    for seed in range(10):
        task = make_task(template, seed=seed)
        out = run_episode(correct_program(template, task), task=task, render_images=False)
        assert out["error"] is None, (seed, out["error"])
        if not out["success"]:
            failures.append((seed, task["instruction"]))
    assert len(failures) <= 1, failures
