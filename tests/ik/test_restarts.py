"""Restarts that do not repeat work: a full pose the seed's attempt misses restarts from the pooled
configurations whose tool pose lies nearest it, not from the random ones in their fixed order."""

from __future__ import annotations

import numpy as np

from armd import load_arm
from tests.support.urdf_arms import PANDA


def test_full_poses_from_the_middle_of_the_limits_need_few_restarts_on_a_7_dof_arm():
    arm = load_arm(str(PANDA.path), base=PANDA.base, tip=PANDA.tip)
    poses = arm.fk(np.random.default_rng(7).uniform(arm.lower, arm.upper, size=(100, arm.dof)))
    mid = (arm.lower + arm.upper) / 2.0
    answers = [arm.ik(pose[:3, 3], pose[:3, :3], seed=mid, constraints=()) for pose in poses]
    assert all(answer.success for answer in answers)
    restarts = [answer.restarts for answer in answers]
    assert sum(restarts) <= 40 and max(restarts) <= 8  # from the spread starts alone: 52 in all, 15 for one pose
