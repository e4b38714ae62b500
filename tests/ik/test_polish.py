"""The closest-approach polish: Newton's method with an exact Hessian, and what it costs per iteration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armd import Arm
from armd.ik.objective import Objective
from armd.ik.polish import _gradient, forward_hessian, polish
from armd.ik.target import make_target
from armd.spec import ArmSpec, ToolSpec
from tests.support.chains import prismatic, revolute, skewed_six
from tests.support.kinematic import kinematic_arm


def slider_arm() -> ArmSpec:
    """A waist, a prismatic lift and two tilted revolute joints: a chain whose Hessian mixes both kinds."""
    joints = (
        revolute("waist"),
        prismatic("lift", xyz=(0.05, 0.0, 0.1)),
        revolute("shoulder", xyz=(0.0, 0.0, 0.05), axis=(0.0, 1.0, 0.0), rpy=(0.1, 0.0, 0.2)),
        revolute("elbow", xyz=(0.2, 0.02, 0.0), axis=(0.0, 1.0, 0.0)),
    )
    return ArmSpec("slider", joints, tool=ToolSpec(), rest=(0.0, 0.1, 0.0, 0.0))


@pytest.mark.parametrize("arm", [kinematic_arm("wx250s"), Arm(skewed_six()), Arm(slider_arm())], ids=str)
def test_the_exact_hessian_of_a_position_target_is_the_difference_quotient_of_its_gradient(arm):
    rng = np.random.default_rng(5)
    limits = arm.model.limits(0.0)
    for _ in range(10):
        q = rng.uniform(arm.lower, arm.upper)
        objective = Objective(arm.chain, make_target(rng.normal(size=3)), arm.model.settings, limits, arm.rest)
        evaluation = objective.evaluate(q)
        exact = objective.task_hessian(evaluation)
        differences = forward_hessian(
            lambda x, o=objective: _gradient(o, o.evaluate(x), 0.0), q, _gradient(objective, evaluation, 0.0)
        )
        assert np.allclose(exact, differences, atol=1e-5 * np.abs(exact).max())


def test_a_position_target_out_of_reach_is_polished_without_differencing_the_gradient():
    # The Hessian came from dof differences of the gradient, dof more evaluations of the chain per
    # Newton step; the position's own is exact from the evaluation's Jacobian columns.
    arm = kinematic_arm("wx250s")
    model = arm.model
    target = make_target(model.base_point + np.array([0.6, 0.0, 0.8]) * model.reach * 1.5)
    objective = Objective(arm.chain, target, model.settings, model.limits(0.0), arm.rest)
    evaluations = 0
    evaluate = objective.evaluate

    def counted(q):
        nonlocal evaluations
        evaluations += 1
        return evaluate(q)

    objective.evaluate = counted
    attempt = polish(objective, arm.rest, 100, math.inf)
    assert attempt.iterations >= 3
    assert evaluations < attempt.iterations * arm.dof  # the differences alone took that many (and the line search more)
    stretched = np.linalg.norm(target.position - model.base_point) - attempt.evaluation.position_error
    assert stretched >= 0.97 * model.reach  # it converged: the arm reaches out toward the target
