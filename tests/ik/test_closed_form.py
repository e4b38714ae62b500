"""The closed form for yaw-pitch-pitch arms with a spherical wrist: the detector, every branch, the choice."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.ik.closed_form import SphericalWrist, detect
from tests.support.chains import changed_joint, skewed_six
from tests.support.kinematic import kinematic_arm
from tests.support.urdf_arms import PANDA, UR5, UrdfChain

FK_TOLERANCE = 1e-9  # [m] and rotation-matrix entries


@cache
def wx250s() -> Arm:
    return kinematic_arm("wx250s")


def urdf_arm(chain: UrdfChain) -> Arm:
    from armd.description.urdf_reader import load_urdf

    return Arm(load_urdf(chain.path, base=chain.base, tip=chain.tip))


def test_the_bundled_wx250s_qualifies_and_the_others_do_not():
    assert wx250s().model.closed_form is not None
    assert not isinstance(load_arm("openmanipulator_x").model.closed_form, SphericalWrist)  # four joints
    assert Arm(skewed_six()).model.closed_form is None
    assert urdf_arm(UR5).model.closed_form is None  # its wrist axes do not meet
    assert urdf_arm(PANDA).model.closed_form is None  # seven joints


@pytest.mark.parametrize(
    "index, changes",
    [
        (1, {"xyz": (0.0, 1e-6, 0.03865)}),  # the shoulder 1 µm off the arm's plane
        (4, {"xyz": (0.075, 0.0, 1e-6)}),  # the wrist axes missing each other by 1 µm
        (5, {"xyz": (0.065, 1e-6, 0.0)}),
        (2, {"axis": (0.0, 1.0, 1e-6)}),  # the elbow tilted by 1 µrad: not parallel to the shoulder
        (1, {"axis": (0.0, 1.0, 1e-6)}),  # the shoulder 1 µrad off perpendicular to the yaw axis
    ],
)
def test_the_detector_rejects_near_misses(index, changes):
    near_miss = changed_joint(wx250s().spec, index, **changes)
    assert detect(Arm(near_miss).chain) is None


@pytest.mark.parametrize(
    "index, changes, elbow_sign",
    [
        (2, {"axis": (0.0, -1.0, 0.0)}, -1.0),  # the elbow turning the other way
        (1, {"rpy": (0.0, 0.0, 0.3)}, 1.0),  # the shoulder's frame turned about the yaw axis: the same skeleton
        (4, {"rpy": (0.4, 0.0, 0.0)}, 1.0),  # the wrist's middle axis turned about the forearm: still spherical
    ],
)
def test_variants_of_the_skeleton_qualify_and_their_branches_are_exact(index, changes, elbow_sign):
    arm = Arm(changed_joint(wx250s().spec, index, **changes))
    skeleton = arm.model.closed_form
    assert skeleton is not None and skeleton.elbow_sign == elbow_sign
    rng = np.random.default_rng(3)
    for pose in arm.fk(rng.uniform(arm.lower, arm.upper, size=(50, arm.dof))):
        branches = np.array(skeleton.branches(pose[:3, 3], pose[:3, :3], arm.rest))
        assert len(branches) == 8
        assert np.abs(arm.fk(branches) - pose).max() <= FK_TOLERANCE


def test_auto_answers_with_the_comfortable_branch_nearest_the_seed():
    arm = wx250s()
    skeleton = arm.model.closed_form
    weights = arm.model.distance_weights
    comfort = arm.model.comfort
    rng = np.random.default_rng(5)
    for q in rng.uniform(arm.lower, arm.upper, size=(30, arm.dof)):
        pose = arm.fk(q)
        seed = np.clip(q + rng.normal(0.0, 0.3, arm.dof), arm.lower, arm.upper)
        result = arm.ik(pose[:3, 3], pose[:3, :3], seed=seed)
        assert result.success and result.method == "closed_form"
        assert np.all(result.q >= arm.lower) and np.all(result.q <= arm.upper)
        distance = (result.q - seed) @ (weights * (result.q - seed))
        branches = [np.array(branch) for branch in skeleton.branches(pose[:3, 3], pose[:3, :3], seed)]
        within = [b for b in branches if np.all(b >= arm.lower) and np.all(b <= arm.upper)]
        comfortable = [b for b in within if np.all(b >= comfort.lower) and np.all(b <= comfort.upper)]
        assert result.comfortable == bool(comfortable)
        for branch in comfortable or within:
            assert distance <= (branch - seed) @ (weights * (branch - seed)) + 1e-12


def test_an_unreachable_pose_goes_to_the_numerical_solver():
    arm = wx250s()
    result = arm.ik([2.0, 0.0, 0.1], np.eye(3))
    assert not result.success and result.method == "lm"
