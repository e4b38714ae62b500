"""Targets that only colliding poses meet: the answer is a collision-free pose, never a colliding one."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.ik.solve import BLOCKED_RESTARTS

BENCH_SEED = 2024  # bench/ik_bench.py's TARGET_SEED: its targets(arm, 40, ...) drew the issue's targets
BENCH_COUNT = 40


@cache
def wx250s() -> Arm:
    return load_arm("wx250s")


@cache
def colliding_targets() -> tuple[np.ndarray, ...]:
    """The bench's first 40 wx250s targets whose own configuration collides (seven of them), as the
    issue drew them: tool poses (4, 4) of seeded random configurations within the limits."""
    arm = wx250s()
    q = np.random.default_rng(BENCH_SEED).uniform(arm.lower, arm.upper, size=(BENCH_COUNT, arm.dof))
    colliding = arm.clearance.values(q) < 0.0
    return tuple(arm.fk(q[colliding]))


def assert_collision_free_or_refused(arm: Arm, found) -> None:
    """A success is collision-free; a failure blamed on a collision is a collision-free pose too."""
    assert arm.clearance.value(found.q) >= 0.0, (found.reason, found.pair, arm.clearance.pair(found.q))
    if found.reason == "collision":
        assert not found.success and found.pair is not None


def test_the_issue_draws_seven_colliding_targets() -> None:
    assert len(colliding_targets()) == 7


@pytest.mark.parametrize("max_iterations", [1, 3, 12])
def test_the_fifth_colliding_target_of_the_issue_never_gets_a_colliding_pose(max_iterations: int) -> None:
    # The issue's case was a solve cut short by the clock (a colliding pose, -36 mm, base_link/forearm_roll);
    # a small iteration budget cuts it short by counts, so the same end is reached on every machine.
    arm = wx250s()
    pose = colliding_targets()[4]
    found = arm.ik(pose[:3, 3], pose[:3, :3], max_iterations=max_iterations, time_limit=100.0)
    assert not found.success and found.reason == "collision"
    assert_collision_free_or_refused(arm, found)


def test_the_fifth_colliding_target_cut_short_by_the_clock_gets_a_collision_free_pose() -> None:
    arm = wx250s()
    pose = colliding_targets()[4]
    found = arm.ik(pose[:3, 3], pose[:3, :3], time_limit=0.1)
    assert_collision_free_or_refused(arm, found)


@pytest.mark.parametrize("kind", ["position", "pose", "axis"])
def test_every_colliding_target_gets_a_collision_free_answer_on_any_budget(kind: str) -> None:
    arm = wx250s()
    for pose in colliding_targets():
        rotation = pose[:3, :3] if kind == "pose" else None
        axis = pose[:3, :3] @ arm.chain.approach if kind == "axis" else None
        for max_iterations, restarts in ((1, 5), (2, 10), (3, 0)):
            found = arm.ik(
                pose[:3, 3], rotation, axis=axis, max_iterations=max_iterations, restarts=restarts, time_limit=100.0
            )
            assert_collision_free_or_refused(arm, found)


def test_a_target_whose_solutions_all_collide_stops_restarting_soon_after_the_first_collision() -> None:
    arm = wx250s()
    for pose in colliding_targets():
        found = arm.ik(pose[:3, 3], time_limit=100.0)
        if not found.success:
            assert found.reason == "collision" and found.restarts <= 2 * BLOCKED_RESTARTS
            assert found.restarts < arm.model.settings.restarts
