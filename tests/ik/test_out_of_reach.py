"""Targets beyond the chain's reach are known to be unreachable before any restart is spent."""

from __future__ import annotations

import numpy as np
import pytest

import armd.ik.model
from armd import load_arm
from tests.support.kinematic import kinematic_arm

CLOSEST_SLACK = 1e-3  # [m] the early answer may be this much farther from the target than the full search's


@pytest.mark.parametrize("name", ["wx250s", "openmanipulator_x"])
def test_the_reach_bound_holds_for_every_configuration(name):
    arm = load_arm(name)
    q = np.random.default_rng(1).uniform(arm.lower, arm.upper, size=(5000, arm.dof))
    distances = np.linalg.norm(arm.fk(q)[:, :3, 3] - arm.model.base_point, axis=1)
    assert distances.max() <= arm.model.reach
    assert distances.max() >= 0.9 * arm.model.reach  # and it is not a loose one


@pytest.mark.parametrize("name", ["wx250s", "openmanipulator_x"])
def test_out_of_reach_targets_spend_few_restarts_and_lose_no_closeness(name, monkeypatch):
    arm = kinematic_arm(name)  # targets in every direction, some under the table: the kinematics alone
    model = arm.model
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(20, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    targets = model.base_point + directions * model.reach * rng.uniform(1.05, 2.0, size=(20, 1))
    early = [arm.ik(target) for target in targets]
    monkeypatch.setattr(armd.ik.model, "UNREACHABLE_RESTARTS", model.settings.restarts)
    for target, answer in zip(targets, early, strict=True):
        full = arm.ik(target)
        assert not answer.success and answer.restarts <= 5 < full.restarts
        assert answer.position_error <= full.position_error + CLOSEST_SLACK
