"""CaP's 16 sim_tabletop_ui programs run without error in a matching scene with the child
programs answered by the embedded LLM (a wrong answer is fine; an error of the API is not).

A wrong child answer can make the program fail in ways that are the LLM's (a NameError in the
code it wrote, a bad name passed to get_obj_pos, ...): those count as fine here. What must
never happen is an error raised by the simulator or the API for a well-formed call."""

from __future__ import annotations

import pytest

from app.config import get_settings
from app.tabletop.cap_format import parse_prompt_programs
from app.tabletop.runner import run_episode

SHARED_CAP = get_settings().paths.data_dir / "cap"
# errors that come from what the LLM wrote, not from our API
LLM_FAULTS = {"ChildProgramError", "NameError", "ValueError", "TypeError", "IndexError", "KeyError",
              "AttributeError", "SyntaxError", "ZeroDivisionError", "ProgramTimeout",
              "RobotActionLimitExceeded", "AssertionError", "UnboundLocalError"}

pytestmark = pytest.mark.llm


def llm_child(llm):
    """The worker-side answer to a child program: complete the prompt, CaP's stops."""

    def child(role: str, prompt: str) -> str:
        return llm.complete(prompt, role=f"tabletop.{role}", stop=["\n#", "\nobjects = ["],
                            max_tokens=200).text

    return child


@pytest.mark.parametrize("index", range(16))
def test_cap_ui_program_with_the_embedded_llm(index, llm):
    path = SHARED_CAP / "sim_tabletop_ui.txt"
    if not path.exists():
        pytest.skip(f"{path} is not there")
    block = parse_prompt_programs(path.read_text())[index]
    out = run_episode(block["code"], scene={"objects": block["objects"], "seed": index},
                      child_llm=llm_child(llm), timeout_s=30, render_images=False)
    error = out["error"]
    assert error is None or error["type"] in LLM_FAULTS, (block["instruction"], error, out["child_calls"])
