"""The closed forms as an oracle: every branch meets its target exactly, and the numerical solver agrees.

On seeded random reachable targets (the tool poses of random configurations within the limits)
of the bundled wx250s and OpenMANIPULATOR-X and of a 5-DOF roll arm: every branch a closed form
returns satisfies FK to FK_TOLERANCE, and wherever it says a solution exists within the limits
the numerical solver (``lm`` with its restarts) finds one too. The suite checks the branches of
10,000 full poses per arm (1,000 positions on the 4-DOF arm, whose branches sample a family) and
the numerical solver on NUMERICAL_TARGETS of them (2,000 poses of the 5-DOF test arm);
``python bench/ik_bench.py --oracle-only`` runs the numerical check on all 10,000.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from armd import Arm
from armd.ik.closed_form.choice import ranked
from armd.ik.objective import Objective
from armd.ik.target import make_target
from tests.support.chains import yaw_pitches_roll
from tests.support.kinematic import kinematic_arm

FK_TOLERANCE = 1e-9  # [m] and rotation-matrix entries
NUMERICAL_TARGETS = 100  # targets per row the numerical solver must also solve (the bench does all)
ROWS = [("wx250s", "pose", 10_000), ("openmanipulator_x", "pose", 10_000), ("openmanipulator_x", "position", 1_000)]
ROWS += [("yaw_pitches_roll", "pose", 2_000)]


@cache
def arm_named(name: str) -> Arm:
    return Arm(yaw_pitches_roll()) if name == "yaw_pitches_roll" else kinematic_arm(name)


def _branches(arm: Arm, kind: str, pose: np.ndarray) -> np.ndarray:
    """The closed form's branches (n, dof) for one target (a full pose, or its position alone)."""
    target = make_target(pose[:3, 3], pose[:3, :3] if kind == "pose" else None)
    return np.array(arm.model.closed_form.solutions(target, arm.rest.tolist()).branches).reshape(-1, arm.dof)


@pytest.mark.parametrize("name, kind, count", ROWS)
def test_every_branch_meets_its_target_and_the_numerical_solver_agrees(name, kind, count):
    arm = arm_named(name)
    rng = np.random.default_rng(20_261_217)
    poses = arm.fk(rng.uniform(arm.lower, arm.upper, size=(count, arm.dof)))
    branches = [_branches(arm, kind, pose) for pose in poses]
    assert min(len(found) for found in branches) >= 1  # the configuration each came from is one
    reached = arm.fk(np.concatenate(branches))  # every branch by FK, in one call
    wanted = np.repeat(poses, [len(found) for found in branches], axis=0)
    error = reached - wanted if kind == "pose" else reached[:, :3, 3] - wanted[:, :3, 3]
    assert np.abs(error).max() <= FK_TOLERANCE
    for pose in poses[:NUMERICAL_TARGETS]:
        target = make_target(pose[:3, 3], pose[:3, :3] if kind == "pose" else None)
        objective = Objective(arm.chain, target, arm.model.settings, arm.model.limits(0.0), arm.rest)
        solutions = arm.model.closed_form.solutions(target, arm.rest.tolist())
        assert ranked(solutions, objective, arm.model.distance_weights)  # one within the limits: it came from one
        assert arm.ik(pose[:3, 3], target.rotation, method="lm").success
