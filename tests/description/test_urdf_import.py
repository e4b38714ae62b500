"""URDF import on real arms: FK agrees with ikpy, joints and limits as the file says, notes on what was left out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.description.urdf_reader import ACCELERATION_TIME, compose, load_urdf, read_urdf
from armd.kinematics.transforms import transform
from armd.spec import Origin
from tests.support.urdf_arms import CHAINS, OPEN_MANIPULATOR_X, PANDA, UR5, URDF_DIR, IkpyReference, UrdfChain

FK_TOLERANCE = 1e-9  # against ikpy, an independent implementation
CONFIGURATIONS = 40


def random_configurations(arm: Arm, seed: int, count: int = CONFIGURATIONS) -> np.ndarray:
    """Seeded uniform configurations within the arm's limits."""
    return np.random.default_rng(seed).uniform(arm.lower, arm.upper, size=(count, arm.dof))


@pytest.mark.parametrize("chain", CHAINS, ids=str)
def test_fk_matches_ikpy(chain: UrdfChain):
    arm = Arm(load_urdf(chain.path, base=chain.base, tip=chain.tip))
    reference = IkpyReference(chain)
    assert arm.dof == chain.dof
    q = random_configurations(arm, seed=sum(map(ord, str(chain))))
    q[0] = 0.0
    poses = arm.fk(q)
    for qi, pose in zip(q, poses, strict=True):
        assert np.allclose(pose, reference.fk(qi), rtol=0.0, atol=FK_TOLERANCE), qi


def test_load_arm_reads_a_urdf_path():
    arm = load_arm(str(PANDA.path), base=PANDA.base, tip=PANDA.tip)
    assert arm.dof == 7
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))


def test_panda_joints_limits_and_tool_are_the_files():
    spec = load_urdf(PANDA.path, base=PANDA.base, tip=PANDA.tip)
    joint4 = spec.joints[3]
    assert (joint4.type, joint4.axis) == ("revolute", (0.0, 0.0, 1.0))
    assert joint4.origin == Origin((0.0825, 0.0, 0.0), (1.5707963267948966, 0.0, 0.0))
    assert (joint4.limits.lower, joint4.limits.upper, joint4.limits.velocity) == (-3.0718, -0.0698, 2.175)
    assert joint4.limits.acceleration == pytest.approx(2.175 / ACCELERATION_TIME)
    assert spec.name == "panda"
    assert spec.base == "panda_link0"
    assert spec.tool.name == "panda_hand_tcp"
    assert spec.tool.approach == (0.0, 0.0, 1.0)  # the hand's TCP sits out along its z axis
    assert spec.source == str(PANDA.path)


def test_rest_is_zero_clipped_into_the_limits():
    spec = load_urdf(PANDA.path, base=PANDA.base, tip=PANDA.tip)
    assert spec.rest == (0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0)


def test_ur5_tool0_approach_is_its_z_axis_despite_the_truncated_pi():
    spec = load_urdf(UR5.path, base=UR5.base, tip=UR5.tip)
    assert spec.tool.approach == (0.0, 0.0, 1.0)


def test_fixed_joints_are_folded_into_the_next_origin_and_the_tool():
    imported = read_urdf(URDF_DIR / "mixed_chain.urdf", base="world", tip="tcp")
    spec = imported.spec
    assert spec.joint_names == ("spin", "shoulder", "slide", "wrist")
    assert spec.base_origin == Origin()
    assert "world_to_mount" in imported.joint_notes["spin"][0]
    assert "bracket, bracket2" in imported.joint_notes["shoulder"][0]
    assert "d_to_flange, flange_to_tcp" in imported.tool_notes[0]
    expected_tool = transform((0.04, 0, 0), (0, math.pi / 2, 0)) @ transform((0, 0, 0.06), (0, 0, 0.5))
    tool = spec.tool.origin
    assert np.allclose(transform(tool.xyz, tool.rpy), expected_tool, atol=1e-15)


def test_an_origin_alone_is_kept_exactly():
    spec = load_urdf(OPEN_MANIPULATOR_X.path, base=OPEN_MANIPULATOR_X.base, tip=OPEN_MANIPULATOR_X.tip)
    assert [j.origin.xyz for j in spec.joints] == [
        (0.012, 0.0, 0.017),
        (0.0, 0.0, 0.0595),
        (0.024, 0.0, 0.128),
        (0.124, 0.0, 0.0),
    ]
    assert spec.tool.origin == Origin((0.126, 0.0, 0.0))


def test_compose_multiplies_origins_and_skips_identities():
    a, b = Origin((0.1, 0.2, 0.3), (0.3, -0.2, 1.0)), Origin((0.0, -0.1, 0.05), (-1.0, 0.5, 0.1))
    assert compose([Origin(), a, Origin()]) is a
    product = compose([a, b])
    assert np.allclose(
        transform(product.xyz, product.rpy), transform(a.xyz, a.rpy) @ transform(b.xyz, b.rpy), atol=1e-15
    )
    assert compose([]) == Origin()


def test_continuous_becomes_revolute_over_one_turn():
    imported = read_urdf(URDF_DIR / "mixed_chain.urdf", base="world", tip="tcp")
    spin = imported.spec.joints[0]
    assert spin.type == "revolute"
    assert (spin.limits.lower, spin.limits.upper, spin.limits.velocity) == (-math.pi, math.pi, 3.0)
    assert any("continuous" in note for note in imported.joint_notes["spin"])


def test_prismatic_joint_keeps_its_type_and_range():
    spec = load_urdf(URDF_DIR / "mixed_chain.urdf", base="world", tip="tcp")
    slide = spec.joints[2]
    assert (slide.type, slide.limits.lower, slide.limits.upper, slide.limits.velocity) == ("prismatic", 0.0, 0.15, 0.1)


def test_axis_is_normalised(tmp_path):
    text = (URDF_DIR / "mixed_chain.urdf").read_text().replace('<axis xyz="0 0.6 0.8"/>', '<axis xyz="0 1.2 1.6"/>')
    scaled = tmp_path / "scaled.urdf"
    scaled.write_text(text)
    wrist = load_urdf(scaled, base="world", tip="tcp").joints[3]
    assert np.allclose(wrist.axis, (0.0, 0.6, 0.8), rtol=0, atol=1e-15)


def test_missing_axis_is_the_urdf_default_x(tmp_path):
    text = (
        (URDF_DIR / "mixed_chain.urdf")
        .read_text()
        .replace('<axis xyz="0 1 0"/>\n    <limit effort="2"', '<limit effort="2"')
    )
    path = tmp_path / "no_axis.urdf"
    path.write_text(text)
    assert load_urdf(path, base="world", tip="tcp").joints[1].axis == (1.0, 0.0, 0.0)


def test_mimic_and_branching_joints_are_reported():
    imported = read_urdf(OPEN_MANIPULATOR_X.path, base=OPEN_MANIPULATOR_X.base, tip=OPEN_MANIPULATOR_X.tip)
    notes = "\n".join(imported.notes)
    assert "mimic joint 'gripper_right_joint' (follows 'gripper_left_joint') is left out" in notes
    assert "prismatic joint 'gripper_left_joint' branches off the chain at 'link5'" in notes
    assert all(name.startswith("joint") for name in imported.spec.joint_names)


def test_load_urdf_logs_the_notes(caplog):
    with caplog.at_level("INFO", logger="armd.description.urdf_reader"):
        load_urdf(PANDA.path, base=PANDA.base, tip=PANDA.tip)
    assert "mimic joint 'panda_finger_joint2'" in caplog.text
