"""Robot programs are consistent when they leave the same seeded scenes in the same state:
real PyBullet in the tabletop sandbox, the same scenes for both programs."""

from __future__ import annotations

import numpy as np
import pytest

from app.augmentation.adapters import TabletopExecutor, scene_objects
from app.config import AugmentSettings
from app.core.augmentation import Item
from app.core.consistency import FINAL_STATE_MISMATCH, ORIGINAL_FAILED, check_robot

ITEM = Item("objects = ['red block', 'blue bowl', 'green bowl']\n# put the red block in the blue bowl",
            "put_first_on_second('red block', 'blue bowl')")
UNIT = np.array([1.0, 0.0], dtype=np.float32)
THRESHOLD = AugmentSettings.model_fields["similarity_threshold"].default


class NoChildLLM:
    def complete(self, *a, **k):
        raise AssertionError("these programs call no child program")


@pytest.fixture(scope="module")
def executor():
    from app.sandbox import Sandbox
    from app.tabletop.sandbox_profile import SPEC

    with Sandbox(SPEC, workers=1, timeout_s=90) as pool:
        yield TabletopExecutor(pool, NoChildLLM, timeout_s=60, max_actions=200,
                               scene_seeds=(0, 1))


def test_scene_objects_come_from_the_objects_line():
    assert scene_objects(ITEM) == ["red block", "blue bowl", "green bowl"]


def test_same_effect_by_other_steps_is_consistent_wrong_bowl_is_not(executor):
    original = executor.run(ITEM.answer, ITEM)
    assert all(o.ok for o in original) and len(original) == 2
    same = executor.run("target = 'blue bowl'\nblock = 'red block'\n"
                        "put_first_on_second(block, target)", ITEM)
    assert check_robot(original, same, UNIT, UNIT, threshold=THRESHOLD).consistent
    wrong = executor.run("put_first_on_second('red block', 'green bowl')", ITEM)
    verdict = check_robot(original, wrong, UNIT, UNIT, threshold=THRESHOLD)
    assert verdict.reason == FINAL_STATE_MISMATCH and "red block" in verdict.detail


def test_original_that_fails_in_its_scenes_is_reported(executor):
    broken = executor.run("put_first_on_second('red block', undefined_place)", ITEM)
    fine = executor.run(ITEM.answer, ITEM)
    verdict = check_robot(broken, fine, UNIT, UNIT, threshold=THRESHOLD)
    assert verdict.reason == ORIGINAL_FAILED and len(verdict.skipped_scenes) == 2
    assert "NameError" in verdict.skipped_scenes[0]["error"]
