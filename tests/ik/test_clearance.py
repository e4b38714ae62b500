"""Clearance as an IK constraint: a successful answer is free of contact, a blocked one names the pair."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.collision.model import FLOOR

RESTARTS = 8  # restarts per solve here: enough to find a free pose, few enough for a quick test


@cache
def wx250s() -> Arm:
    return load_arm("wx250s")


@cache
def near_contact_targets(count: int) -> np.ndarray:
    """Tool positions of seeded random poses near the table (tool below 8 cm) or folded onto the arm itself:
    where the nearest solutions often collide."""
    arm = wx250s()
    rng = np.random.default_rng(31)
    q = rng.uniform(arm.lower, arm.upper, (4000, arm.dof))
    positions = arm.fk(q)[:, :3, 3]
    close = arm.clearance.values(q) < 0.02
    chosen = positions[(positions[:, 2] < 0.08) | close]
    return chosen[:count]


def test_a_successful_answer_is_collision_free_near_the_table_and_the_arm() -> None:
    arm = wx250s()
    targets = near_contact_targets(60)
    colliding_without = 0
    successes = 0
    for position in targets:
        found = arm.ik(position, restarts=RESTARTS)
        if found.success:
            successes += 1
            assert arm.clearance.value(found.q) >= 0.0, position
        plain = arm.ik(position, restarts=RESTARTS, constraints=())
        colliding_without += plain.success and arm.clearance.value(plain.q) < 0.0
    assert successes >= 20 and colliding_without >= 5  # the check can fail: plain answers do collide here


@pytest.mark.parametrize("method", ["lm", "jt", "ccd", "scipy"])
def test_every_method_keeps_the_clearance(method: str) -> None:
    arm = wx250s()
    for position in near_contact_targets(12):
        found = arm.ik(position, method=method, restarts=RESTARTS)
        if found.success:
            assert arm.clearance.value(found.q) >= 0.0, (method, position)
        else:
            assert arm.clearance.value(found.q) >= 0.0 or found.reason == "collision"


def test_a_target_only_colliding_poses_meet_gives_the_closest_free_pose_and_the_pair() -> None:
    arm = wx250s()
    found = arm.ik((0.3, 0.0, -0.1), restarts=RESTARTS)  # under the table
    assert not found.success and found.reason == "collision" and found.pair is not None and found.pair[1] == FLOOR
    assert arm.clearance.value(found.q) >= 0.0
    assert found.position_error > 0.1  # the tool stays above the table: 10 cm and more from the target


def test_a_free_target_far_from_contact_is_answered_as_without_the_constraint() -> None:
    arm = wx250s()
    with_clearance = arm.ik((0.3, 0.0, 0.2))
    plain = arm.ik((0.3, 0.0, 0.2), constraints=())
    assert with_clearance.success and with_clearance.reason is None
    np.testing.assert_array_equal(with_clearance.q, plain.q)


def test_batch_answers_keep_the_clearance() -> None:
    arm = wx250s()
    targets = near_contact_targets(40)
    found = arm.ik_batch(targets)
    plain = arm.ik_batch(targets, constraints=())
    assert np.all(arm.clearance.values(found.q[found.success]) >= 0.0)
    assert np.any(arm.clearance.values(plain.q[plain.success]) < 0.0)  # the check can fail
    assert found.success.sum() >= 0.5 * len(targets)
