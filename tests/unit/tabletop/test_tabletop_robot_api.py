"""The robot API on a real PyBullet scene: perception, pick and place, reset, renders."""

from __future__ import annotations

import numpy as np
import pytest

from app.tabletop.env import NAMED_PLACES
from app.tabletop.primitives import TabletopAPI
from app.tabletop.render import render_png
from app.tabletop.runner import run_episode

SCENE = [{"name": "red block", "position": [0.0, -0.4]},
         {"name": "blue bowl", "position": [0.15, -0.6]},
         {"name": "green block", "position": [-0.15, -0.6]}]


@pytest.fixture
def api(tabletop_env):
    tabletop_env.set_scene(SCENE)
    return TabletopAPI(tabletop_env, max_actions=20)


def test_perception_matches_cap(api):
    assert api.get_obj_names() == ["red block", "blue bowl", "green block"]
    assert np.allclose(api.get_obj_pos("red block"), [0.0, -0.4], atol=1e-3)
    assert np.allclose(api.get_obj_pos("the top left corner"), NAMED_PLACES["top left corner"])
    assert np.allclose(api.denormalize_xy([0, 0]), [-0.3, -0.8])
    assert np.allclose(api.denormalize_xy([1, 1]), [0.3, -0.2])
    bbox = api.get_bbox("red block")
    assert bbox.shape == (4,) and np.isclose(api.get_box_area(bbox), 0.04 * 0.04, rtol=0.05)
    assert api.is_obj_visible("blue bowl") and not api.is_obj_visible("pink bowl")
    assert len(api.get_color("red block")) == 4
    for name, pos in zip(("top left corner", "top right corner", "bottom right corner", "bottom left corner"),
                         api.get_corner_positions()):
        assert api.get_corner_name(pos) == name
    for name, pos in zip(("top side", "right side", "bottom side", "left side"), api.get_side_positions()):
        assert api.get_side_name(pos) == name
    pts = api.interpolate_pts_on_line(api.make_line([0, -0.5], [0.2, -0.5]), 3)
    assert np.allclose(pts, [[0, -0.5], [0.1, -0.5], [0.2, -0.5]])
    with pytest.raises(ValueError):
        api.get_obj_pos("purple block")


def test_put_first_on_second_stacks_and_fills_bowls(api, tabletop_env):
    api.put_first_on_second("red block", "blue bowl")
    api.put_first_on_second("green block", "red block")
    tabletop_env.settle()
    red, green, bowl = (tabletop_env.object_xyz(n) for n in ("red block", "green block", "blue bowl"))
    assert np.linalg.norm(red[:2] - bowl[:2]) < 0.02 and red[2] > 0.02
    assert np.linalg.norm(green[:2] - red[:2]) < 0.02 and green[2] > red[2] + 0.035
    assert [a["held"] for a in api.actions] == ["red block", "green block"]


def test_bowls_are_fixed_and_cannot_be_lifted(api, tabletop_env):
    api.put_first_on_second("blue bowl", "middle")
    assert api.actions[0]["held"] is None
    assert np.allclose(tabletop_env.object_xy("blue bowl"), [0.15, -0.6], atol=1e-4)


def test_reset_restores_the_initial_state(api, tabletop_env):
    api.put_first_on_second("red block", "top right corner")
    assert not np.allclose(tabletop_env.object_xy("red block"), [0.0, -0.4], atol=0.01)
    tabletop_env.reset()
    assert np.allclose(tabletop_env.object_xy("red block"), [0.0, -0.4], atol=1e-3)
    assert np.allclose(tabletop_env.tool_xyz(), [0.0, -0.5, 0.2], atol=0.01)


def test_every_named_place_is_reached_within_two_centimetres(api, tabletop_env):
    for place in ("top side", "top left corner", "bottom right corner", "bottom side", "left side"):
        tabletop_env.reset()
        api.put_first_on_second("red block", place)
        tabletop_env.settle()
        assert np.linalg.norm(tabletop_env.object_xy("red block") - NAMED_PLACES[place]) < 0.02, place


def test_render_is_a_small_png(tabletop_env):
    tabletop_env.set_scene(SCENE)
    png = render_png(tabletop_env)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and 1000 < len(png) < 200_000


def test_run_episode_reports_actions_poses_and_images():
    out = run_episode("put_first_on_second('red block', 'blue bowl')\nsay('done')",
                      scene={"objects": SCENE})
    assert out["error"] is None and out["success"] is None and out["said"] == ["done"]
    assert out["actions"][0]["name"] == "put_first_on_second" and out["actions"][0]["held"] == "red block"
    assert set(out["final_poses"]) == {"red block", "blue bowl", "green block"}
    assert set(out["images"]) == {"before", "after"}
    assert all(png.startswith(b"\x89PNG") for png in out["images"].values())


def test_run_episode_rejects_bad_scene_and_both_sources():
    from app.tabletop.runner import EpisodeInputError

    with pytest.raises(EpisodeInputError):
        run_episode("pass", scene={"objects": ["red cube"]})
    with pytest.raises(EpisodeInputError):
        run_episode("pass", scene={"objects": ["red block"]}, task={"template": "line"})
    with pytest.raises(EpisodeInputError):
        run_episode("pass", task={"template": "nope"})
