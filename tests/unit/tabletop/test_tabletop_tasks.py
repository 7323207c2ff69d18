"""Task suite: attribute filling, reproducibility, feasibility and the success checks (pure logic)."""

from __future__ import annotations

import numpy as np
import pytest

from app.tabletop.env import NAMED_PLACES
from app.tabletop.scene import MIN_SPACING_M, normalize_scene, sample_positions
from app.tabletop.tasks import (
    ATTRIBUTES,
    SEEN_TEMPLATES,
    TEMPLATES,
    UNSEEN_TEMPLATES,
    TaskError,
    check_success,
    make_task,
    template_id,
)


def test_fourteen_templates_eight_seen_six_unseen():
    assert len(SEEN_TEMPLATES) == 8 and len(UNSEEN_TEMPLATES) == 6
    assert template_id("SI1") == "pick_place" and template_id("UI6") == "line"


@pytest.mark.parametrize("template", list(TEMPLATES))
def test_task_is_reproducible_from_template_attributes_seed(template):
    assert make_task(template, seed=3) == make_task(template, seed=3)
    assert make_task(template, seed=3)["scene"] != make_task(template, seed=4)["scene"]


@pytest.mark.parametrize("template", list(TEMPLATES))
@pytest.mark.parametrize("split", ["seen", "unseen"])
def test_attributes_come_from_the_requested_split(template, split):
    for seed in range(5):
        task = make_task(template, seed=seed, split=split)
        for slot, value in task["attributes"].items():
            if slot in ("block", "bowl", "target"):
                assert value.split(" ")[0] in ATTRIBUTES["color"][split]
            else:
                assert value in ATTRIBUTES[slot][split]
        colors = {name.split(" ")[0] for name in task["objects"]}
        assert colors <= set(ATTRIBUTES["color"][split])


@pytest.mark.parametrize("template", list(TEMPLATES))
def test_sampled_scenes_keep_spacing_and_are_not_already_solved(template):
    for seed in range(10):
        task = make_task(template, seed=seed)
        xy = np.array([o["position"] for o in task["scene"]])
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy))
        assert d.min() >= MIN_SPACING_M - 1e-6
        initial = {o["name"]: (*o["position"], 0.02) for o in task["scene"]}
        assert not check_success(task, initial)
        assert task["query"] == f"objects = {task['objects']}\n# {task['instruction']}."


def test_explicit_attributes_are_kept_and_bad_ones_rejected():
    task = make_task("offset_from_bowl", {"block": "pink block", "magnitude": "a lot",
                                          "direction": "left", "bowl": "cyan bowl"}, seed=2)
    assert task["instruction"] == "pick up the pink block and place it a lot to the left of the cyan bowl"
    with pytest.raises(TaskError):
        make_task("line", {"line": "zigzag"})
    with pytest.raises(TaskError):
        make_task("no_such_template")
    with pytest.raises(TaskError):
        make_task("line", {"colour": "red"})


def test_referents_are_resolved_from_the_initial_state():
    for seed in range(10):
        task = make_task("direction_of_bowl", {"direction": "left"}, seed=seed)
        pos = {o["name"]: np.array(o["position"]) for o in task["scene"]}
        bowl = pos[task["attributes"]["bowl"]]
        left = [n for n in pos if n.endswith("block") and pos[n][0] < bowl[0]]
        assert left == [task["referents"]["block"]]
        task = make_task("nth_from_direction", {"nth": "second", "direction": "top"}, seed=seed)
        pos = {o["name"]: np.array(o["position"]) for o in task["scene"]}
        by_top = sorted((n for n in pos if n.endswith("block")), key=lambda n: -pos[n][1])
        assert task["referents"]["block"] == by_top[1]


def _task(template, attributes, referents):
    return {"template": template, "attributes": attributes, "referents": referents}


def test_line_checks_horizontal_vertical_and_diagonal_with_abs():
    horizontal = {"a block": (-0.1, -0.5, 0.02), "b block": (0.0, -0.51, 0.02), "c block": (0.1, -0.49, 0.02)}
    assert check_success(_task("line", {"line": "horizontal"}, {}), horizontal)
    assert not check_success(_task("line", {"line": "vertical"}, {}), horizontal)
    falling = {"a block": (-0.1, -0.4, 0.02), "b block": (0.0, -0.5, 0.02), "c block": (0.1, -0.6, 0.02)}
    assert check_success(_task("line", {"line": "diagonal"}, {}), falling)
    v_shape = {"a block": (-0.1, -0.4, 0.02), "b block": (0.0, -0.5, 0.02), "c block": (0.1, -0.4, 0.02)}
    assert not check_success(_task("line", {"line": "diagonal"}, {}), v_shape)
    stacked = {"a block": (0.0, -0.5, 0.02), "b block": (0.0, -0.5, 0.06), "c block": (0.0, -0.5, 0.1)}
    assert not check_success(_task("line", {"line": "vertical"}, {}), stacked)


def test_on_top_of_thresholds_for_blocks_bowls_and_places():
    task = _task("pick_place", {}, {"block": "red block", "target": "blue block"})
    assert check_success(task, {"red block": (0.03, -0.5, 0.06), "blue block": (0.0, -0.5, 0.02)})
    assert not check_success(task, {"red block": (0.05, -0.5, 0.06), "blue block": (0.0, -0.5, 0.02)})
    assert not check_success(task, {"red block": (0.0, -0.5, 0.02), "blue block": (0.0, -0.5, 0.06)})
    task = _task("pick_place", {}, {"block": "red block", "target": "blue bowl"})
    assert check_success(task, {"red block": (0.055, -0.5, 0.03), "blue bowl": (0.0, -0.5, 0.0)})
    corner = NAMED_PLACES["top left corner"]
    task = _task("stack_on_place", {"place": "top left corner"}, {"place": "top left corner"})
    assert check_success(task, {"a block": (*corner, 0.02), "b block": (corner[0] + 0.04, corner[1], 0.06)})
    assert not check_success(task, {"a block": (*corner, 0.02), "b block": (corner[0] + 0.055, corner[1], 0.02)})


def test_different_corners_and_mismatched_bowls():
    c = [NAMED_PLACES[n] for n in ("top left corner", "top right corner", "bottom left corner", "bottom right corner")]
    task = _task("different_corners", {}, {})
    assert check_success(task, {f"{k} block": (*c[i], 0.02) for i, k in enumerate("abcd")})
    assert not check_success(task, {f"{k} block": (*c[min(i, 2)], 0.02) for i, k in enumerate("abcd")})
    task = _task("mismatched_bowls", {}, {})
    bowls = {"red bowl": (0.0, -0.4, 0.0), "blue bowl": (0.15, -0.4, 0.0)}
    good = {**bowls, "red block": (0.15, -0.4, 0.03), "blue block": (0.0, -0.4, 0.03)}
    same = {**bowls, "red block": (0.0, -0.4, 0.03), "blue block": (0.15, -0.4, 0.03)}
    assert check_success(task, good) and not check_success(task, same)


def test_offset_magnitude_splits_at_a_third_of_the_workspace():
    task = _task("offset_from_bowl", {"direction": "right", "magnitude": "a little"},
                 {"block": "red block", "bowl": "blue bowl"})
    assert check_success(task, {"red block": (0.1, -0.5, 0.02), "blue bowl": (0.0, -0.5, 0.0)})
    assert not check_success(task, {"red block": (0.25, -0.5, 0.02), "blue bowl": (0.0, -0.5, 0.0)})
    assert not check_success(task, {"red block": (-0.1, -0.5, 0.02), "blue bowl": (0.0, -0.5, 0.0)})
    task["attributes"]["magnitude"] = "a lot"
    assert check_success(task, {"red block": (0.25, -0.5, 0.02), "blue bowl": (0.0, -0.5, 0.0)})


def test_sampler_is_seeded_and_normalize_accepts_names_or_positions():
    a = sample_positions(6, np.random.default_rng(7))
    assert a == sample_positions(6, np.random.default_rng(7))
    scene = normalize_scene({"objects": ["red block", {"name": "blue bowl", "position": [0.1, -0.4]}], "seed": 1})
    assert scene[1]["position"] == [0.1, -0.4] and len(scene[0]["position"]) == 2
    with pytest.raises(ValueError):
        normalize_scene({"objects": ["red cube"]})
    with pytest.raises(ValueError):
        normalize_scene({"objects": ["red block", "red block"]})
