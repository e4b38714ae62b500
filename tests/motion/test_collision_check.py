"""The motion check: a planned trajectory through the table is refused before it starts; free ones pass."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armd.arm import load_arm
from armd.errors import CollisionError
from armd.motion.collision_check import RESOLUTION, _first_refused, check_trajectory, collision_model, sample_times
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


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.lists(st.floats(-0.9, 0.9), min_size=4, max_size=4))
def test_no_sample_of_an_accepted_move_comes_closer_than_the_margin(fractions) -> None:
    arm = load_arm("openmanipulator_x")
    model = collision_model(arm)
    goal = np.where(np.array(fractions) >= 0.0, arm.upper, -arm.lower) * np.array(fractions)
    velocity, acceleration = scaled_limits(arm, 1.0)
    trajectory = plan_joint_move(arm.rest, goal, velocity, acceleration)
    try:
        check_trajectory(arm, trajectory, "move_joints")
    except CollisionError as refused:
        assert model.clearance(np.array([refused.data["q"]])).value[0] < 0.0
        return
    checked = sample_times(model, arm, trajectory.duration)
    assert model.clearance(trajectory.positions(checked)).value.min() >= 0.0
    finer = np.linspace(0.0, trajectory.duration, 4 * checked.size)
    assert model.clearance(trajectory.positions(finer)).value.min() >= -RESOLUTION  # never touches in between
