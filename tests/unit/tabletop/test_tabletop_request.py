"""The tabletop branch of /v1/execute (and the `tabletop` job's payload): pure validation."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from app.tabletop.schemas import TabletopExecuteIn


def test_tabletop_request_takes_scene_or_task_not_both():
    TabletopExecuteIn(code="say('hi')", scene={"objects": ["red block"]})
    TabletopExecuteIn(code="say('hi')", task={"template": "stack all the blocks", "seed": 1})
    with pytest.raises(ValidationError, match="either `scene` or `task`"):
        TabletopExecuteIn(code="x", scene={}, task={})
    with pytest.raises(ValidationError):
        TabletopExecuteIn(code="")
    with pytest.raises(ValidationError):
        TabletopExecuteIn(code="x", speed=3)
