"""The nearest solution: among a redundant target's solutions the one nearest the seed, weighted."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from armd import Arm
from armd.ik import IKInputError, solve
from tests.support.kinematic import kinematic_arm
from tests.support.slsqp import slsqp_nearest

SLACK = 1e-3  # [rad] armd's weighted distance may exceed SLSQP's local optimum by this much


@cache
def wx250s() -> Arm:
    return kinematic_arm("wx250s")  # arbitrary targets, some through the table: the kinematics alone


def weighted_distance(arm: Arm, q: np.ndarray, q_ref: np.ndarray) -> float:
    offset = q - q_ref
    return float(np.sqrt(offset @ (arm.model.distance_weights * offset)))


@pytest.mark.parametrize("position", [(-0.3, 0.2, 0.1), (0.0, 0.3, 0.1)])
def test_the_forearm_stays_untwisted_for_the_readme_targets(position):
    """`armd ik -0.3 0.2 0.1` and `armd ik 0 0.3 0.1` once answered a forearm roll of 105° and 72°."""
    arm = wx250s()
    result = arm.ik(position)
    roll = arm.joint_names.index("forearm_roll")
    assert result.success
    assert abs(result.q[roll] - arm.rest[roll]) <= math.radians(1.0)


def test_the_rolls_are_the_joints_along_their_links():
    arm = wx250s()
    rolls = [name for name, weight in zip(arm.joint_names, arm.model.distance_weights, strict=True) if weight > 1.0]
    assert rolls == ["forearm_roll", "wrist_rotate"]


def test_the_answer_is_as_near_the_seed_as_slsqps_local_optimum():
    arm = wx250s()
    rng = np.random.default_rng(13)
    compared = 0
    for q in rng.uniform(arm.lower, arm.upper, size=(30, arm.dof)):
        position = arm.fk(q)[:3, 3]
        seed = np.clip(q + rng.normal(0.0, 0.6, arm.dof), arm.lower, arm.upper)
        reference = slsqp_nearest(arm, arm.fk(q), "position", seed)
        result = arm.ik(position, seed=seed)
        assert result.success
        if reference is not None:
            compared += 1
            assert weighted_distance(arm, result.q, seed) <= weighted_distance(arm, reference, seed) + SLACK
    assert compared >= 20


class KeepWaistBelow:
    """A caller's inequality: waist ≤ bound (as a clearance would be: value ≥ 0 where allowed)."""

    def __init__(self, bound: float) -> None:
        self.bound = bound

    def value(self, q: np.ndarray) -> float:
        return self.bound - float(q[0])

    def gradient(self, q: np.ndarray) -> np.ndarray:
        gradient = np.zeros(q.size)
        gradient[0] = -1.0
        return gradient


def test_a_caller_constraint_is_kept_while_sliding_to_the_nearest():
    """Unconstrained the waist ends at 146°; held below 140°, the slide stops at that bound."""
    arm = wx250s()
    free = arm.ik((-0.3, 0.2, 0.1))
    bound = math.radians(140.0)
    held = solve(arm.model, (-0.3, 0.2, 0.1), constraints=[KeepWaistBelow(bound)])
    assert free.q[0] > bound
    assert held.success and held.q[0] <= bound + 1e-12
    assert weighted_distance(arm, held.q, arm.rest) >= weighted_distance(arm, free.q, arm.rest)


def test_bad_input_is_a_typed_error_naming_the_argument():
    with pytest.raises(IKInputError) as raised:
        wx250s().ik((0.2, 0.0), seed=None)
    assert raised.value.argument == "position" and isinstance(raised.value, ValueError)
    with pytest.raises(IKInputError) as raised:
        wx250s().ik_batch(np.zeros((2, 3)), seeds=np.zeros((2, 5)))
    assert raised.value.argument == "seeds"
