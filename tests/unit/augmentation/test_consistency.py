"""Consistency checking: outputs first (PoT comparison), then step similarity; robot scenes."""

import numpy as np
import pytest

from app.config import AugmentSettings
from app.core.consistency import (
    CANDIDATE_FAILED,
    FINAL_STATE_MISMATCH,
    ORIGINAL_FAILED,
    OUTPUT_MISMATCH,
    STEPS_DISSIMILAR,
    TASK_CHECK_MISMATCH,
    RunOutcome,
    check_program,
    check_robot,
    cosine,
)

SAME = np.array([1.0, 0.0, 0.0], dtype=np.float32)
NEAR = np.array([0.9, 0.1, 0.0], dtype=np.float32)
FAR = np.array([0.0, 1.0, 0.0], dtype=np.float32)
# the service's threshold (app/config.py is the one place it is written)
THRESHOLD = AugmentSettings.model_fields["similarity_threshold"].default


def test_equal_outputs_and_similar_steps_are_consistent():
    verdict = check_program(RunOutcome(ans=18), RunOutcome(ans=18.0000000001), SAME, NEAR,
                            threshold=THRESHOLD)
    assert verdict.consistent and verdict.similarity == pytest.approx(cosine(SAME, NEAR))


def test_different_output_is_inconsistent_whatever_the_steps():
    verdict = check_program(RunOutcome(ans=12), RunOutcome(ans=13), SAME, SAME,
                            threshold=THRESHOLD)
    assert (verdict.consistent, verdict.reason) == (False, OUTPUT_MISMATCH)
    assert "13" in verdict.detail and "12" in verdict.detail


def test_failed_candidate_is_inconsistent():
    verdict = check_program(RunOutcome(ans=5), RunOutcome(error="NameError: x"), SAME, SAME,
                            threshold=THRESHOLD)
    assert verdict.reason == CANDIDATE_FAILED


def test_same_output_from_dissimilar_steps_is_rejected_below_threshold():
    verdict = check_program(RunOutcome(ans=5), RunOutcome(ans=5), SAME, FAR, threshold=0.5)
    assert (verdict.consistent, verdict.reason) == (False, STEPS_DISSIMILAR)
    assert check_program(RunOutcome(ans=5), RunOutcome(ans=5), SAME, FAR, threshold=-1).consistent


def test_failing_original_is_reported_not_compared():
    verdict = check_program(RunOutcome(error="ZeroDivisionError"), RunOutcome(ans=1), SAME, SAME,
                            threshold=THRESHOLD)
    assert verdict.reason == ORIGINAL_FAILED


def test_use_abs_compares_magnitudes_as_pot_svamp():
    assert check_program(RunOutcome(ans=5), RunOutcome(ans=-5), SAME, SAME, use_abs=True,
                         threshold=THRESHOLD).consistent


def _robot(x: float, success=None, error=None):
    return RunOutcome(final_positions={"red block": [x, 0.0, 0.02], "blue bowl": [0.1, 0.1, 0]},
                      success=success, error=error)


def test_robot_same_final_state_in_every_scene_is_consistent():
    verdict = check_robot([_robot(0.1), _robot(0.2)], [_robot(0.11), _robot(0.2)], SAME, SAME,
                          threshold=THRESHOLD)
    assert verdict.consistent


def test_robot_object_left_elsewhere_is_final_state_mismatch():
    verdict = check_robot([_robot(0.1)], [_robot(0.3)], SAME, SAME, threshold=THRESHOLD)
    assert verdict.reason == FINAL_STATE_MISMATCH and "red block" in verdict.detail


def test_robot_task_check_must_agree():
    verdict = check_robot([_robot(0.1, success=True)], [_robot(0.1, success=False)], SAME, SAME,
                          threshold=THRESHOLD)
    assert verdict.reason == TASK_CHECK_MISMATCH


def test_robot_scene_where_original_fails_is_skipped_and_reported():
    original = [_robot(0.1, error="ChildProgramError: x"), _robot(0.2)]
    candidate = [_robot(0.9), _robot(0.2)]
    verdict = check_robot(original, candidate, SAME, SAME, threshold=THRESHOLD)
    assert verdict.consistent
    assert verdict.skipped_scenes == [{"scene": 0, "error": "ChildProgramError: x"}]


def test_robot_original_failing_everywhere_is_original_failed():
    verdict = check_robot([_robot(0, error="E")], [_robot(0)], SAME, SAME, threshold=THRESHOLD)
    assert verdict.reason == ORIGINAL_FAILED and not verdict.consistent
