"""The 16 programs of CaP's sim_tabletop_ui prompt run unchanged in a matching scene, with a
deterministic child LLM. The integration twin (tests/integration/tabletop) uses the real one."""

from __future__ import annotations

import pytest

from app.config import get_settings
from app.tabletop.cap_format import parse_prompt_programs
from app.tabletop.runner import run_episode

SHARED_CAP = get_settings().paths.data_dir / "cap"


def cap_ui_programs() -> list[dict]:
    path = SHARED_CAP / "sim_tabletop_ui.txt"
    if not path.exists():
        return []
    return parse_prompt_programs(path.read_text())


PROGRAMS = cap_ui_programs()


def test_the_prompt_has_sixteen_programs():
    if not PROGRAMS:
        pytest.skip(f"{SHARED_CAP} is not there")
    assert len(PROGRAMS) == 16


@pytest.mark.parametrize("index", range(16))
def test_cap_ui_program_runs_without_error(index, cap_ui_child):
    if not PROGRAMS:
        pytest.skip(f"{SHARED_CAP} is not there")
    block = PROGRAMS[index]
    out = run_episode(block["code"], scene={"objects": block["objects"], "seed": index},
                      child_llm=cap_ui_child, render_images=False)
    assert out["error"] is None, (block["instruction"], out["error"])
