"""Forward kinematics and the Jacobian: hand-computed poses, finite differences, batch = single."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.description.yaml_reader import bundled_configs
from armd.kinematics.traced import written_out
from armd.kinematics.transforms import rotation_log
from armd.spec import ArmSpec, Origin, ToolSpec
from tests.support.chains import planar_two_link, prismatic, revolute, skewed_six


def test_planar_two_link_matches_hand_computation():
    arm = Arm(planar_two_link(0.3, 0.2))
    q1, q2 = 0.4, -1.1
    pose = arm.fk([q1, q2])
    expected = [0.3 * math.cos(q1) + 0.2 * math.cos(q1 + q2), 0.3 * math.sin(q1) + 0.2 * math.sin(q1 + q2), 0.0]
    assert np.allclose(pose[:3, 3], expected)
    assert np.isclose(math.atan2(pose[1, 0], pose[0, 0]), q1 + q2)


def test_prismatic_joint_moves_along_its_rotated_axis():
    joints = (revolute("turn", axis=(0, 0, 1)), prismatic("slide", xyz=(0.1, 0, 0), axis=(1, 0, 0)))
    arm = Arm(ArmSpec("slider", joints, rest=(0.0, 0.0)))
    pose = arm.fk([math.pi / 2, 0.05])
    assert np.allclose(pose[:3, 3], [0.0, 0.15, 0.0])
    jac = arm.jacobian([math.pi / 2, 0.05])
    assert np.allclose(jac[:, 1], [0, 1, 0, 0, 0, 0])  # prismatic column: its axis, no rotation


def test_joint_frames_end_at_the_tool_and_start_at_the_base():
    arm = Arm(skewed_six())
    q = np.linspace(-0.5, 0.5, 6)
    frames = arm.joint_frames(q)
    assert frames.shape == (8, 4, 4)
    assert np.allclose(frames[0], np.eye(4))
    assert np.allclose(frames[-1], arm.fk(q))


def finite_difference_jacobian(arm: Arm, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of position, and of orientation through the rotation log."""
    jac = np.zeros((6, arm.dof))
    for i in range(arm.dof):
        dq = np.zeros(arm.dof)
        dq[i] = eps
        plus, minus = arm.fk(q + dq), arm.fk(q - dq)
        jac[:3, i] = (plus[:3, 3] - minus[:3, 3]) / (2 * eps)
        jac[3:, i] = rotation_log(plus[:3, :3] @ minus[:3, :3].T) / (2 * eps)
    return jac


@pytest.mark.parametrize("seed", range(10))
def test_jacobian_matches_finite_differences(seed):
    arm = Arm(skewed_six())
    q = np.random.default_rng(seed).uniform(arm.lower, arm.upper)
    assert np.allclose(arm.jacobian(q), finite_difference_jacobian(arm, q), atol=1e-6)


def test_batched_fk_and_jacobian_equal_per_configuration():
    arm = Arm(skewed_six())
    qs = np.random.default_rng(7).uniform(arm.lower, arm.upper, size=(50, arm.dof))
    assert np.allclose(arm.fk(qs), np.stack([arm.fk(q) for q in qs]))
    assert np.allclose(arm.jacobian(qs), np.stack([arm.jacobian(q) for q in qs]))


def test_single_configuration_fast_path_equals_batch_path():
    arm = Arm(ArmSpec("mixed", (*skewed_six().joints, prismatic("p", axis=(0, 1, 1))), tool=ToolSpec()))
    for q in np.random.default_rng(3).uniform(arm.lower, arm.upper, size=(20, arm.dof)):
        rotation, position, jac = arm.chain.pose_and_jacobian(q)
        pose = arm.fk(q)
        assert np.allclose(rotation, pose[:3, :3]) and np.allclose(position, pose[:3, 3])
        assert np.allclose(jac, arm.jacobian(q))


@pytest.mark.parametrize("bad", [[0.1], [[0.1, 0.2, 0.3]], [math.nan, 0.0], [0.0, math.inf]])
def test_bad_configurations_are_refused_naming_q(bad):
    with pytest.raises(ValueError, match="q:"):
        Arm(planar_two_link()).fk(bad)


@pytest.mark.parametrize("name", bundled_configs())
def test_jacobian_of_bundled_arms_matches_finite_differences(name):
    arm = load_arm(name)
    rng = np.random.default_rng(11)
    for q in rng.uniform(arm.lower, arm.upper, size=(20, arm.dof)):
        assert np.allclose(arm.jacobian(q), finite_difference_jacobian(arm, q), atol=1e-6)


@pytest.mark.parametrize("name", bundled_configs())
def test_batched_fk_of_bundled_arms_equals_per_configuration(name):
    arm = load_arm(name)
    qs = np.random.default_rng(5).uniform(arm.lower, arm.upper, size=(30, arm.dof))
    assert np.allclose(arm.fk(qs), np.stack([arm.fk(q) for q in qs]), atol=1e-12)


def _every_kind() -> Arm:
    """Negative coordinate axes, a skew revolute axis, tilted origins, a prismatic joint, a tilted tool:
    every short cut of the entry-wise walk."""
    joints = (
        revolute("a", axis=(0, 0, -1)),
        revolute("b", xyz=(0.0, 0.02, 0.1), axis=(0, -1, 0)),
        revolute("c", xyz=(0.2, 0.0, 0.0), axis=(0.0, 0.6, 0.8), rpy=(0.2, -0.1, 0.3)),
        prismatic("d", xyz=(0.05, 0.0, 0.0), axis=(-1, 0, 0), lower=-0.1, upper=0.1),
        revolute("e", xyz=(0.1, 0.0, 0.01), axis=(-1, 0, 0), rpy=(0.0, 0.4, 0.0)),
    )
    return Arm(ArmSpec("kinds", joints, tool=ToolSpec(origin=Origin((0.04, 0.01, 0.0), (0.1, 0.2, -0.3)))))


def test_unrolled_chain_agrees_with_the_layered_fk_for_every_joint_kind():
    # Every short cut of the entry-wise walk against the general batch path.
    arm = _every_kind()
    qs = np.random.default_rng(8).uniform(arm.lower, arm.upper, size=(25, arm.dof))
    pose = arm.chain.pose(qs)
    rotations, positions, jacobians = arm.chain.unrolled.pose_and_jacobian_batch(qs)
    assert np.allclose(rotations, pose.rotation) and np.allclose(positions, pose.position)
    assert np.allclose(jacobians, arm.chain.jacobian_of(pose))
    for q, rotation, position, jacobian in zip(qs, rotations, positions, jacobians, strict=True):
        for single, batched in zip(arm.chain.pose_and_jacobian(q), (rotation, position, jacobian), strict=True):
            assert np.allclose(single, batched)
    # The batch's frames (walked on column blocks) are the floats' walk to the bit, NaN where it has NaN.
    qs[3, 2] = np.nan
    frames = arm.chain.unrolled.frames(qs)
    finite = [k for k in range(len(qs)) if k != 3]
    entries = [np.array(arm.chain.unrolled.frame_entries(qs[k].tolist())).reshape(-1, 3, 4) for k in finite]
    np.testing.assert_array_equal(frames[..., finite], np.stack(entries, axis=-1))
    assert np.isnan(frames[-1, :, :, 3]).any() and np.isfinite(frames[:3, :, :, 3]).all()
    np.testing.assert_allclose(frames[:, :, :, 0], arm.joint_frames(qs[0])[:, :3], atol=1e-12)


def test_origins_offset_along_one_axis_place_every_frame_as_the_layered_fk():
    # The walk's short cut for an offset along one axis (x, y or z, either sign, with and without a tilted
    # origin, before a revolute or a prismatic joint) against the layered chain, for the floats and a batch.
    joints = (
        revolute("x", xyz=(0.1, 0.0, 0.0), axis=(0, 0, 1)),
        revolute("y", xyz=(0.0, -0.07, 0.0), axis=(0, 1, 0), rpy=(0.3, 0.0, -0.2)),
        revolute("z", xyz=(0.0, 0.0, 0.12), axis=(1, 0, 0)),
        prismatic("slide", xyz=(0.0, 0.05, 0.0), axis=(0, 0, 1), lower=-0.1, upper=0.1),
        revolute("skew", xyz=(-0.04, 0.0, 0.0), axis=(0.0, 0.6, 0.8)),
        revolute("none", axis=(0, 1, 0)),
    )
    arm = Arm(ArmSpec("offsets", joints, tool=ToolSpec(origin=Origin((0.0, 0.0, 0.03)))))
    qs = np.random.default_rng(9).uniform(arm.lower, arm.upper, size=(20, arm.dof))
    layered = arm.chain.joint_frames(qs)[:, :, :3, :]  # (N, frames, 3, 4)
    assert np.allclose(arm.chain.unrolled.frames(qs).transpose(3, 0, 1, 2), layered, atol=1e-12)
    for q, expected in zip(qs, layered, strict=True):
        entries = np.array(arm.chain.unrolled.frame_entries(q.tolist())).reshape(-1, 3, 4)
        assert np.allclose(entries, expected, atol=1e-12)


def test_the_written_out_walk_equals_the_float_walk_for_every_joint_kind():
    # frame_entries is the walk traced once (armd.kinematics.traced): the chain of every short cut, and a toy walk.
    arm = _every_kind()
    qs = np.random.default_rng(10).uniform(arm.lower, arm.upper, size=(25, arm.dof))
    layered = arm.chain.joint_frames(qs)[:, :, :3, :]
    for q, expected in zip(qs, layered, strict=True):
        entries = np.array(arm.chain.unrolled.frame_entries(q.tolist())).reshape(-1, 3, 4)
        assert np.allclose(entries, expected, atol=1e-12)

    def walk(values, sin, cos):
        x, y = values
        return [(x * 0.0 + y, 1.0 * x - 2.0, sin(x) * cos(y) + 0.0, 3.0), (0.5 - y * x, 2.0 * (x - 0.0))]

    written = written_out(walk, 2)
    for x, y in np.random.default_rng(11).normal(size=(20, 2)).tolist():
        assert written([x, y]) == walk([x, y], math.sin, math.cos)
