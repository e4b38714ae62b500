"""The motion check: a planned trajectory through the table is refused before it starts; free ones pass."""

from __future__ import annotations

import numpy as np
import pytest

from armd.arm import load_arm
from armd.errors import CollisionError
from armd.motion.collision_check import _first_refused, check_trajectory
from armd.motion.profile import plan_joint_move, scaled_limits


def test_a_joint_move_through_the_table_is_refused_with_pair_time_and_pose() -> None:
    arm = load_arm("openmanipulator_x")
    velocity, acceleration = scaled_limits(arm, 1.0)
    trajectory = plan_joint_move(arm.rest, np.array([0.0, 1.5, 1.4, 1.0]), velocity, acceleration)
    with pytest.raises(CollisionError) as refused:
        check_trajectory(arm, trajectory, "move_joints")
    data = refused.value.data
    assert refused.value.code == -32004 and "nothing moved" in str(refused.value)
    assert 0.0 < data["time"] < trajectory.duration and data["clearance"] < 0.0 and len(data["q"]) == 4


def test_a_free_joint_move_passes() -> None:
    arm = load_arm("openmanipulator_x")
    velocity, acceleration = scaled_limits(arm, 1.0)
    check_trajectory(arm, plan_joint_move(arm.rest, np.array([0.8, -1.05, 0.35, 0.7]), velocity, acceleration), "m")


def test_a_move_that_starts_in_collision_may_only_climb_out() -> None:
    assert _first_refused(np.array([0.01, 0.02, -0.001, 0.03])) == 2
    assert _first_refused(np.array([-0.02, -0.01, 0.0, 0.01])) is None  # climbs out
    assert _first_refused(np.array([-0.02, -0.03, 0.01])) == 1  # goes deeper first
    assert _first_refused(np.array([-0.02, 0.01, -0.01])) == 2  # out, then back in
