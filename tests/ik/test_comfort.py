"""Comfortable ranges: preferred among solutions, reported when only an uncomfortable one exists,
and kept by the closest approach to an unreachable target unless leaving them gains a millimetre."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.ik.objective import COMFORT_GAIN, Objective
from armd.ik.target import make_target
from tests.support.chains import planar_two_link, with_comfort

L1, L2 = 0.3, 0.2  # the planar arm's links [m]: it reaches 0.5 m


def planar(elbow: tuple[float, float]) -> Arm:
    return Arm(with_comfort(planar_two_link(L1, L2), elbow=elbow))


def tool_at(elbow: float, shoulder: float = 0.0) -> list[float]:
    """Where the planar arm's tool is with these joint values (z = 0)."""
    x = L1 * math.cos(shoulder) + L2 * math.cos(shoulder + elbow)
    y = L1 * math.sin(shoulder) + L2 * math.sin(shoulder + elbow)
    return [x, y, 0.0]


def test_the_comfortable_solution_wins_over_the_nearer_uncomfortable_one():
    arm = planar(elbow=(0.0, math.pi))
    # Elbow +1 and elbow −1 both reach the target; the seed sits by the elbow −1 one.
    target = tool_at(1.0)
    seed = [0.9, -0.9]
    free = Arm(planar_two_link(L1, L2)).ik(target, seed=seed)
    assert free.success and free.q[1] < 0.0  # without comfort: the solution nearest the seed
    result = arm.ik(target, seed=seed)
    assert result.success and result.comfortable and result.uncomfortable == ()
    assert result.q[1] == pytest.approx(1.0, abs=1e-3)


def test_a_target_reachable_only_outside_comfort_succeeds_and_names_the_joints():
    arm = planar(elbow=(-1.0, 1.0))
    result = arm.ik(tool_at(2.5))  # |elbow| = 2.5 rad is the only way there
    assert result.success
    assert not result.comfortable and result.uncomfortable == ("elbow",)
    assert abs(result.q[1]) == pytest.approx(2.5, abs=1e-3)


@pytest.mark.parametrize(("bend", "comfortable"), [(0.05, True), (0.3, False)])
def test_the_closest_pose_stays_comfortable_unless_leaving_comfort_gains_a_millimetre(bend, comfortable):
    """The straight arm is closest to a point 2 cm beyond reach. Bending the elbow 0.05 rad costs
    0.15 mm of reach (within the millimetre: comfort wins), 0.3 rad costs 5.4 mm (it does not)."""
    arm = planar(elbow=(bend, math.pi))
    target = [0.52, 0.0, 0.0]
    result = arm.ik(target)
    assert not result.success
    straight = 0.52 - (L1 + L2)
    assert result.comfortable == comfortable
    if comfortable:
        assert result.q[1] >= bend - 1e-9
        assert result.position_error <= straight + 1e-3
    else:
        assert result.uncomfortable == ("elbow",)
        assert result.position_error == pytest.approx(straight, abs=1e-6)


def test_the_soft_comfort_term_is_zero_inside_and_grows_outside():
    arm = planar(elbow=(0.0, 1.0))
    objective = Objective(
        arm.chain, make_target([0.4, 0.0, 0.0], None, None), arm.model.settings, arm.model.limits(0.0),
        q_ref=np.zeros(2), comfort=arm.model.comfort,
    )  # fmt: skip
    weight = 1.0
    inside = objective.soft_cost(np.array([0.0, 0.5]), weight)
    outside = objective.soft_cost(np.array([0.0, 1.5]), weight)
    assert inside == pytest.approx(0.5 * 0.25)
    assert outside == pytest.approx(0.5 * (1.5**2 + COMFORT_GAIN * 0.5**2))


def test_the_bundled_wx250s_answers_the_readme_targets_comfortably():
    arm = load_arm("wx250s")
    for target in ([-0.3, 0.2, 0.1], [0.0, 0.3, 0.1], [0.35, 0.0, 0.25]):
        result = arm.ik(target)
        assert result.success and result.comfortable, (target, np.degrees(result.q))
