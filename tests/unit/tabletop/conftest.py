"""One real PyBullet scene for the tabletop unit tests (building it takes about a second)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.config import get_settings

REPO = Path(__file__).resolve().parents[3]
PROGRAMS = REPO / "tests" / "data" / "tabletop_programs"
SHARED_CAP = get_settings().paths.data_dir / "cap"


@pytest.fixture(scope="session")
def tabletop_env():
    from app.tabletop.runner import preload

    return preload()


class ScriptedChild:
    """A deterministic child LLM: answers each (role, query) from a table, records the calls."""

    def __init__(self, answers: dict[str, dict[str, str]]):
        self.answers = answers
        self.calls: list[tuple[str, str]] = []

    def __call__(self, role: str, prompt: str) -> str:
        query = prompt.rstrip().splitlines()[-1].lstrip("#").strip().rstrip(".")
        if role == "fgen":
            query = query.removeprefix("define function:").strip()
        self.calls.append((role, query))
        try:
            return self.answers[role][query] + "\n# the next example\n"
        except KeyError:
            raise AssertionError(f"unexpected child call {role}({query!r})") from None


@pytest.fixture
def cap_ui_child():
    return ScriptedChild(json.loads((PROGRAMS / "cap_ui_child_answers.json").read_text()))


@pytest.fixture
def scripted_child():
    """The ScriptedChild class, to build a child LLM from an answer table."""
    return ScriptedChild
