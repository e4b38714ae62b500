"""IK on the URDF arms: seeded reachable targets are solved, within limits, to the configured tolerances."""

from __future__ import annotations

import numpy as np
import pytest

from armd import Arm
from armd.description.urdf_reader import load_urdf
from armd.kinematics.transforms import rotation_log
from tests.support.kinematic import without_collisions
from tests.support.urdf_arms import REAL_ARMS, UrdfChain

TARGETS = 8
FULL_POSE_DOF = 6  # arms with fewer joints are asked for a position and an approach axis


def reachable_targets(arm: Arm, seed: int) -> np.ndarray:
    """Tool poses (TARGETS, 4, 4) of seeded random configurations within the limits."""
    q = np.random.default_rng(seed).uniform(arm.lower, arm.upper, size=(TARGETS, arm.dof))
    return arm.fk(q)


@pytest.mark.parametrize("chain", REAL_ARMS, ids=str)
def test_ik_round_trip(chain: UrdfChain):
    arm = without_collisions(load_urdf(chain.path, base=chain.base, tip=chain.tip))  # the kinematics alone
    settings = arm.spec.ik
    for target in reachable_targets(arm, seed=chain.dof):
        position, rotation = target[:3, 3], target[:3, :3]
        if arm.dof >= FULL_POSE_DOF:
            result = arm.ik(position, rotation)
        else:
            result = arm.ik(position, axis=rotation @ arm.chain.approach)
        assert result.success, (chain, position)
        assert np.all(result.q >= arm.lower) and np.all(result.q <= arm.upper)
        reached = arm.fk(result.q)
        assert np.linalg.norm(reached[:3, 3] - position) <= settings.position_tolerance
        if arm.dof >= FULL_POSE_DOF:
            angle = np.linalg.norm(rotation_log(reached[:3, :3].T @ rotation))
        else:
            cosine = (reached[:3, :3] @ arm.chain.approach) @ (rotation @ arm.chain.approach)
            angle = np.arccos(np.clip(cosine, -1.0, 1.0))
        assert angle <= settings.rotation_tolerance


@pytest.mark.parametrize("chain", REAL_ARMS, ids=str)
def test_ik_is_deterministic(chain: UrdfChain):
    arm = without_collisions(load_urdf(chain.path, base=chain.base, tip=chain.tip))  # the kinematics alone
    target = reachable_targets(arm, seed=99)[0]
    first = arm.ik(target[:3, 3])
    second = arm.ik(target[:3, 3])
    assert np.array_equal(first.q, second.q)
