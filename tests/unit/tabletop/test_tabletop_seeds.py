"""The 13 seed robot programs of the built-in `tabletop` pool run in a scene matching their
query, and those that are instances of a task template pass that template's success check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.tabletop.cap_format import parse_query
from app.tabletop.runner import run_episode
from app.tabletop.tasks import TEMPLATES, _resolve, check_success

REPO = Path(__file__).resolve().parents[3]
SEEDS = [json.loads(line) for line in (REPO / "app" / "seeds" / "tabletop.jsonl").read_text().splitlines()
         if line.strip()]
ANSWERS = json.loads((REPO / "tests" / "data" / "tabletop_programs" / "seed_child_answers.json").read_text())


def test_thirteen_seeds_in_cap_query_format():
    assert len(SEEDS) == 13
    for record in SEEDS:
        objects, instruction = parse_query(record["question"])
        assert objects and instruction and record["answer"].strip()
        assert "import" not in record["answer"] and "__" not in record["answer"]
        assert record["metadata"]["domain"] == "tabletop"


@pytest.mark.parametrize("index", range(13))
def test_seed_program_runs_in_a_matching_scene(index, scripted_child):
    record = SEEDS[index]
    objects, _ = parse_query(record["question"])
    template = record["metadata"].get("template")
    for seed in range(40):  # a scene where the instruction means something (not already done)
        scene = run_episode("pass", scene={"objects": objects, "seed": seed}, render_images=False)["scene"]
        xy = {o["name"]: np.array(o["position"]) for o in scene}
        if template is None:
            break
        task = {"template": template, "attributes": record["metadata"]["attributes"],
                "referents": _resolve(template, record["metadata"]["attributes"], xy)}
        if task["referents"] is not None and not check_success(task, {n: (*v, 0.02) for n, v in xy.items()}):
            break
    out = run_episode(record["answer"], scene={"objects": scene}, child_llm=scripted_child(ANSWERS),
                      render_images=False)
    assert out["error"] is None, out["error"]
    if template is not None:
        assert template in TEMPLATES
        assert check_success(task, out["final_poses"]), (record["question"], out["final_poses"])
