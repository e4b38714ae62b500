"""Targets beyond the chain's reach are known to be unreachable before any restart is spent."""

from __future__ import annotations

import numpy as np
import pytest

import armd.ik.model
from armd import load_arm
from tests.support.chains import changed_joint
from tests.support.kinematic import kinematic_arm, without_collisions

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
    monkeypatch.setattr(armd.ik.model, "UNREACHABLE_AGREEING", 0)
    for target, answer in zip(targets, early, strict=True):
        full = arm.ik(target)
        assert not answer.success and answer.restarts <= 5 < full.restarts
        assert answer.position_error <= full.position_error + CLOSEST_SLACK


def unreachable_targets(arm, count: int, seed: int) -> np.ndarray:
    """Positions 5 % to 100 % beyond the arm's reach bound in seeded random directions."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return arm.model.base_point + directions * arm.model.reach * rng.uniform(1.05, 2.0, size=(count, 1))


@pytest.mark.parametrize("name", ["wx250s", "openmanipulator_x"])
def test_restarts_agreeing_on_the_closest_pose_end_the_search_as_close_as_all_the_restarts(name, monkeypatch):
    arm = kinematic_arm(name)
    targets = unreachable_targets(arm, 20, 3)
    early = [arm.ik(target) for target in targets]
    monkeypatch.setattr(armd.ik.model, "UNREACHABLE_AGREEING", 0)
    without_agreement = [arm.ik(target) for target in targets]
    monkeypatch.setattr(armd.ik.model, "UNREACHABLE_RESTARTS", arm.model.settings.restarts)
    full = [arm.ik(target) for target in targets]

    def as_close(answers) -> int:
        return sum(a.position_error <= f.position_error + CLOSEST_SLACK for a, f in zip(answers, full, strict=True))

    assert as_close(early) >= as_close(without_agreement) >= 18
    same_point = sum(
        np.linalg.norm(arm.fk(a.q)[:3, 3] - arm.fk(f.q)[:3, 3]) <= CLOSEST_SLACK
        for a, f in zip(early, full, strict=True)
        if a.position_error <= f.position_error + CLOSEST_SLACK
    )
    assert same_point >= 16  # the same closest tool point (but where the closest approach is not unique)
    assert sum(a.restarts < w.restarts for a, w in zip(early, without_agreement, strict=True)) >= 1  # it acts


def test_a_position_beyond_the_reach_bound_is_refused_by_the_bound_alone() -> None:
    arm = kinematic_arm("wx250s")
    model = arm.model
    direction = np.array([0.6, 0.0, 0.8])
    assert model.out_of_reach(model.base_point + direction * model.reach * 1.001)
    assert not model.out_of_reach(model.base_point + direction * model.reach * 0.999)
    assert model.restarts_for(model.base_point + direction * model.reach * 1.5, 50) == (
        armd.ik.model.UNREACHABLE_RESTARTS,
        armd.ik.model.UNREACHABLE_AGREEING,
    )
    assert model.restarts_for(model.base_point + direction * model.reach * 0.5, 50) == (50, 0)


def test_a_position_nearer_the_shoulder_than_the_inner_reach_bound_is_refused_and_the_bound_holds() -> None:
    spec = kinematic_arm("wx250s").spec
    long_arm = without_collisions(changed_joint(spec, 2, xyz=(0.05, 0.0, 1.0)))  # a 1 m upper arm, the rest short
    model = long_arm.model
    assert model.inner_reach > 0.3
    q = np.random.default_rng(2).uniform(long_arm.lower, long_arm.upper, size=(5000, long_arm.dof))
    distances = np.linalg.norm(long_arm.fk(q)[:, :3, 3] - model.base_point, axis=1)
    assert distances.min() >= model.inner_reach
    assert distances.min() <= 1.1 * model.inner_reach  # and it is not a loose one
    inside = model.base_point + np.array([0.0, 0.0, 0.5 * model.inner_reach])
    assert model.out_of_reach(inside)
    answer = long_arm.ik(inside)
    assert not answer.success and answer.restarts <= armd.ik.model.UNREACHABLE_RESTARTS
    assert load_arm("wx250s").model.inner_reach == 0.0  # the bundled arms fold onto the shoulder


def test_out_of_reach_targets_start_from_poses_already_pointing_at_them(monkeypatch):
    # The Koch arm's waist turns ±110°: a target behind it is closest leaning back over the base,
    # a basin few random starts find; the pooled poses whose tool lies nearest the target start in it.
    arm = kinematic_arm("koch_follower")
    targets = unreachable_targets(arm, 20, 0)
    early = [arm.ik(target) for target in targets]
    monkeypatch.setattr(armd.ik.model, "POOLED_STARTS", 0)
    monkeypatch.setattr(armd.ik.model, "UNREACHABLE_RESTARTS", arm.model.settings.restarts)
    monkeypatch.setattr(armd.ik.model, "UNREACHABLE_AGREEING", 0)
    full = [arm.ik(target) for target in targets]  # every restart, from the named and random starts alone
    as_close = sum(a.position_error <= f.position_error + CLOSEST_SLACK for a, f in zip(early, full, strict=True))
    assert as_close >= 19
    assert all(answer.restarts <= armd.ik.model.UNREACHABLE_RESTARTS for answer in early)
