"""prefer="known": the known good pose nearest the target is the pose preferred among its solutions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armd import Arm
from armd.ik import IKInputError
from armd.spec import IKSettings
from tests.support.chains import planar_two_link

ELBOW_UP = (0.2, 0.9)  # the planar arm's two families: elbow bent one way, or the other
ELBOW_DOWN = (1.2, -0.9)


def planar(prefer: str = "seed") -> Arm:
    spec = planar_two_link()
    return Arm(
        dataclasses.replace(
            spec, poses={"elbow_up": ELBOW_UP, "elbow_down": ELBOW_DOWN}, ik=IKSettings(prefer=prefer)
        )
    )


def near(arm: Arm, pose: tuple[float, float]) -> np.ndarray:
    """A target a little beside the tool position of ``pose``, which both families reach."""
    return arm.fk(np.add(pose, (0.05, -0.03)))[:3, 3]


@pytest.mark.parametrize(("pose", "sign"), [(ELBOW_UP, 1.0), (ELBOW_DOWN, -1.0)])
def test_a_target_near_a_known_pose_gets_that_pose_s_family(pose, sign):
    arm = planar()
    result = arm.ik(near(arm, pose), prefer="known")
    assert result.success
    assert np.sign(result.q[1]) == sign


def test_prefer_seed_keeps_the_seed_s_family():
    arm = planar()
    result = arm.ik(near(arm, ELBOW_DOWN))  # the rest pose (the default seed) bends the elbow up
    assert result.success and result.q[1] > 0.0


def test_the_config_default_prefers_known_poses():
    arm = planar(prefer="known")
    assert arm.ik(near(arm, ELBOW_DOWN)).q[1] < 0.0
    assert arm.ik(near(arm, ELBOW_DOWN), prefer="seed").q[1] > 0.0


def test_the_caller_s_known_poses_replace_the_config_s():
    arm = planar()
    result = arm.ik(near(arm, ELBOW_UP), prefer="known", known=[np.array(ELBOW_UP) * (1.0, -1.0) + (0.9, 0.0)])
    assert result.success and result.q[1] < 0.0


def test_an_unknown_preference_is_refused():
    with pytest.raises(IKInputError, match="prefer: must be one of seed, known"):
        planar().ik([0.3, 0.1, 0.0], prefer="nearest")
