"""The closed form for a yaw and three parallel pitches (and a wrist roll): detector, branches, choice."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.description.urdf_reader import load_urdf
from armd.ik.closed_form import PlanarPitches, detect
from armd.spec import ArmSpec
from tests.support.chains import (
    changed_joint,
    changed_tool,
    planar_two_link,
    skewed_six,
    without_comfort,
    yaw_pitches_roll,
)
from tests.support.kinematic import without_collisions
from tests.support.slsqp import slsqp_nearest
from tests.support.urdf_arms import PANDA, UR5

FK_TOLERANCE = 1e-9  # [m] and rotation-matrix entries
TARGETS = 40  # random reachable targets per check


@cache
def omx() -> Arm:
    # The nearness rule alone: without collision shapes, and without the comfortable ranges that outrank it.
    return without_collisions(without_comfort(load_arm("openmanipulator_x").spec))


@cache
def five() -> Arm:
    return Arm(yaw_pitches_roll())


def arm_of(name: str) -> Arm:
    return omx() if name == "omx" else five()


def random_targets(arm: Arm, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Configurations within the limits and their tool poses."""
    q = np.random.default_rng(seed).uniform(arm.lower, arm.upper, size=(count, arm.dof))
    return q, arm.fk(q)


def seeded_targets(arm: Arm, seed: int, spread: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(tool pose, seed) pairs: random configurations' poses, each seed its configuration plus N(0, spread)."""
    q, poses = random_targets(arm, TARGETS, seed)
    noise = np.random.default_rng(seed + 1).normal(0.0, spread, q.shape)
    return list(zip(poses, np.clip(q + noise, arm.lower, arm.upper), strict=True))


def weighted(arm: Arm, q: np.ndarray, seed: np.ndarray) -> float:
    return float((q - seed) @ (arm.model.distance_weights * (q - seed)))


def test_the_openmanipulator_x_and_a_five_dof_roll_arm_qualify_and_other_chains_do_not():
    assert isinstance(omx().model.closed_form, PlanarPitches) and omx().model.closed_form.roll is None
    assert isinstance(five().model.closed_form, PlanarPitches) and five().model.closed_form.roll is not None
    for spec in (skewed_six(), planar_two_link(), load_urdf(UR5.path, base=UR5.base, tip=UR5.tip)):
        assert detect(Arm(spec).chain) is None
    assert detect(Arm(load_urdf(PANDA.path, base=PANDA.base, tip=PANDA.tip)).chain) is None


def _near_misses() -> list[tuple[str, ArmSpec]]:
    omx_spec, five_spec = omx().spec, five().spec
    return [
        ("shoulder 1 µrad off square to the yaw", changed_joint(omx_spec, 1, axis=(0.0, 1.0, 1e-6))),
        ("elbow tilted 1 µrad", changed_joint(omx_spec, 2, axis=(0.0, 1.0, 1e-6))),
        ("wrist pitch tilted 1 µrad", changed_joint(omx_spec, 3, axis=(1e-6, 1.0, 0.0))),
        ("elbow 1 µm out of the plane", changed_joint(omx_spec, 2, xyz=(0.024, 1e-6, 0.128))),
        ("tool 1 µm out of the plane", changed_tool(omx_spec, (0.126, 1e-6, 0.0))),
        ("roll axis tilted 1 µrad out of square", changed_joint(five_spec, 4, axis=(1.0, 1e-6, 0.0))),
        ("tool 1 µm off the roll axis", changed_tool(five_spec, (0.1, 0.0, 1e-6))),
    ]


@pytest.mark.parametrize("name, spec", _near_misses(), ids=[name for name, _ in _near_misses()])
def test_the_detector_rejects_near_misses(name, spec):
    assert detect(Arm(spec).chain) is None


@pytest.mark.parametrize(
    "spec, signs",
    [
        (changed_joint(load_arm("openmanipulator_x").spec, 2, axis=(0.0, -1.0, 0.0)), (-1.0, 1.0)),
        (changed_joint(load_arm("openmanipulator_x").spec, 3, axis=(0.0, -1.0, 0.0)), (1.0, -1.0)),
        (changed_joint(load_arm("openmanipulator_x").spec, 1, rpy=(0.0, 0.0, 0.3)), (1.0, 1.0)),
        (changed_joint(yaw_pitches_roll(), 4, axis=(-1.0, 0.0, 0.0)), (1.0, 1.0)),
    ],
    ids=["elbow reversed", "wrist reversed", "shoulder frame turned about the yaw", "roll reversed"],
)
def test_variants_qualify_and_every_branch_of_a_pose_is_exact(spec, signs):
    arm = Arm(spec)
    skeleton = arm.model.closed_form
    assert isinstance(skeleton, PlanarPitches) and skeleton.signs == signs
    _q, poses = random_targets(arm, TARGETS, 3)
    for pose in poses:
        solutions = arm.model.closed_form.solutions(_pose_target(pose), arm.rest.tolist())
        # The elbow up and down; a roll also lets the arm reach over backwards (pitch π − φ, roll turned by π).
        assert len(solutions.branches) == (2 if arm.dof == 4 else 4) and not solutions.closest
        assert np.abs(arm.fk(np.array(solutions.branches)) - pose).max() <= FK_TOLERANCE


def _pose_target(pose: np.ndarray):
    from armd.ik.target import make_target

    return make_target(pose[:3, 3], pose[:3, :3])


@pytest.mark.parametrize("name", ["omx", "five"])
def test_a_reachable_pose_gets_the_branch_nearest_the_seed(name):
    arm = arm_of(name)
    for pose, seed in seeded_targets(arm, 7, 0.3):
        result = arm.ik(pose[:3, 3], pose[:3, :3], seed=seed)
        assert result.success and result.method == "closed_form"
        assert np.all(result.q >= arm.lower) and np.all(result.q <= arm.upper)
        branches = arm.model.closed_form.solutions(_pose_target(pose), seed.tolist()).branches
        for branch in np.array(branches):
            if np.all(branch >= arm.lower) and np.all(branch <= arm.upper):
                assert weighted(arm, result.q, seed) <= weighted(arm, branch, seed) + 1e-12


@pytest.mark.parametrize("name", ["omx", "five"])
def test_a_position_chooses_the_tool_pitch_nearest_the_seed(name):
    """The pitch is free: the answer is at least as near the seed as SLSQP's local optimum, and a roll stays."""
    arm = arm_of(name)
    for pose, seed in seeded_targets(arm, 8, 0.5):
        result = arm.ik(pose[:3, 3], seed=seed)
        assert result.success and result.method == "closed_form"
        reference = slsqp_nearest(arm, pose, "position", seed)
        if reference is not None:
            assert np.sqrt(weighted(arm, result.q, seed)) <= np.sqrt(weighted(arm, reference, seed)) + 1e-3
        if arm.dof == 5:
            assert result.q[4] == pytest.approx(seed[4], abs=1e-9)


def test_a_pose_the_four_dof_arm_cannot_take_meets_the_position_and_turns_as_close_as_it_goes():
    """The closed form's closest pitch, against the numerical end-game (position first, orientation then)."""
    arm = omx()
    _q, poses = random_targets(arm, TARGETS, 12)
    rng = np.random.default_rng(13)
    compared = 0
    for pose in poses:
        tilted = pose[:3, :3] @ _rotation_about_x(rng.uniform(0.2, 1.0))  # a roll the arm does not have
        result = arm.ik(pose[:3, 3], tilted)
        assert not result.success and result.method == "closed_form"
        assert result.position_error <= 1e-9
        numerical = arm.ik(pose[:3, 3], tilted, method="lm")
        if numerical.position_error <= arm.spec.ik.position_tolerance:  # (a busy machine's time cap may cut it short)
            compared += 1
            assert result.rotation_error <= numerical.rotation_error + 1e-6
    assert compared > 0


def _rotation_about_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@pytest.mark.parametrize("name", ["omx", "five"])
def test_an_approach_axis_in_the_arms_plane_is_met_in_closed_form(name):
    arm = arm_of(name)
    _q, poses = random_targets(arm, TARGETS, 14)
    for pose in poses:
        result = arm.ik(pose[:3, 3], axis=pose[:3, :3] @ arm.chain.approach)
        assert result.success and result.method == "closed_form"
    down = arm.ik([0.15, 0.05, 0.05], axis=(0.0, 0.0, -1.0))
    assert down.success and down.method == "closed_form"


def test_a_position_out_of_reach_goes_to_the_numerical_solver():
    result = omx().ik([1.0, 0.0, 0.1])
    assert not result.success and result.method == "lm"
