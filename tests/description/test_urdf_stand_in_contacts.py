"""A URDF import allows the pairs only its mesh stand-ins keep in contact, and says how its rest pose collides."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from armd import load_arm
from armd.cli.main import main
from armd.collision.contact_survey import SAMPLED_POSES
from armd.description.urdf_reader import read_urdf
from armd.description.urdf_to_yaml import urdf_to_yaml
from armd.description.yaml_reader import load_spec
from tests.support.urdf_arms import PANDA, UR5

PANDA_STAND_IN_PAIRS = (
    ("panda_link0", "panda_joint2"), ("panda_joint2", "panda_joint4"), ("panda_joint4", "panda_joint6"),
)

# base and j2's link meet at j1's origin: j1's link has length zero (like the Panda's joint1 and joint2)
FOLDED = """<?xml version="1.0"?>
<robot name="folded">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2" effort="1"/></joint>
  <link name="l1"/>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="2" effort="1"/></joint>
  <link name="l2"><collision><origin xyz="0 0 0.1"/><geometry>GEOMETRY</geometry></collision></link>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0 0 0.2"/></joint>
  <link name="tip"/>
</robot>
"""


def _folded(tmp_path: Path, geometry: str) -> Path:
    path = tmp_path / "folded.urdf"
    path.write_text(FOLDED.replace("GEOMETRY", geometry))
    return path


def test_the_panda_loaded_from_its_urdf_has_free_configurations_and_warns_once_naming_the_allowed_pairs(
    caplog: pytest.LogCaptureFixture,
) -> None:
    with caplog.at_level(logging.WARNING, logger="armd.description.urdf_reader"):
        arm = load_arm(PANDA.path, base=PANDA.base, tip=PANDA.tip)
    assert arm.spec.collision.allow == PANDA_STAND_IN_PAIRS
    q = np.random.default_rng(7).uniform(arm.lower, arm.upper, (2000, arm.dof))
    assert (arm.clearance.values(q) >= 0.0).mean() > 0.5  # before: negative in every one (-85 mm at best)
    allowed = [r.getMessage() for r in caplog.records if "allowed" in r.getMessage()]
    assert len(allowed) == 1
    assert all(f"{a}–{b}" in allowed[0] for a, b in PANDA_STAND_IN_PAIRS)
    assert f"in contact in every one of {SAMPLED_POSES} sampled poses because of the mesh stand-ins" in allowed[0]


def test_a_reachable_collision_free_panda_target_is_solved() -> None:
    arm = load_arm(PANDA.path, base=PANDA.base, tip=PANDA.tip)
    q = np.random.default_rng(3).uniform(arm.lower, arm.upper, (200, arm.dof))
    free = q[arm.clearance.values(q) >= 0.0][:5]
    assert len(free) == 5
    for target in arm.fk(free):
        result = arm.ik(target[:3, 3], rotation=target[:3, :3])
        assert result.success, result.reason  # before: "collision" after every restart


def test_urdf2yaml_writes_the_allowed_pairs_with_why_and_the_config_reads_them_back(tmp_path: Path) -> None:
    text = urdf_to_yaml(PANDA.path, base=PANDA.base, tip=PANDA.tip)
    section = text[text.index("\ncollision:\n"):]
    assert f"# in contact in every one of {SAMPLED_POSES} sampled poses because of the mesh stand-ins" in section
    path = tmp_path / "panda.yaml"
    path.write_text(text)
    assert load_spec(path).collision.allow == PANDA_STAND_IN_PAIRS


def test_check_of_the_converted_panda_finds_no_pair_always_in_contact_the_same_sampler(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "panda.yaml"
    path.write_text(urdf_to_yaml(PANDA.path, base=PANDA.base, tip=PANDA.tip))
    main(["check", str(path)])
    assert "always in contact (candidates for collision.allow): none" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("geometry", "allowed"),
    [('<mesh filename="package://folded/l2.stl"/>', True), ('<cylinder radius="0.03" length="0.2"/>', False)],
    ids=["mesh stand-in: allowed", "the URDF's own cylinder: kept"],
)
def test_a_pair_always_in_contact_is_allowed_only_for_a_stand_in(tmp_path: Path, geometry: str, allowed: bool) -> None:
    imported = read_urdf(_folded(tmp_path, geometry), base="base", tip="tip")
    pair = ("base", "j2")
    assert (pair in imported.spec.collision.allow) is allowed
    assert (pair in imported.contacts.kept) is not allowed
    (warning,) = [w for w in imported.contacts.warnings() if "base–j2" in w]
    assert ("mesh stand-ins" in warning) is allowed and ("fix the shapes, or allow the pair" in warning) is not allowed


def test_the_ur5_rest_pose_touches_the_floor_for_real_and_the_import_says_so(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="armd.description.urdf_reader"):
        arm = load_arm(UR5.path, base=UR5.base, tip=UR5.tip)
    spec = arm.spec
    wrist_3 = arm.chain.unrolled.frames(np.array([spec.rest]))[spec.joint_names.index("wrist_3_joint") + 1, 2, 3, 0]
    assert wrist_3 < 0.0  # the joint itself hangs below the base frame at rest: not the stand-in's radius
    assert spec.collision.allow == ()
    (rest,) = [r.getMessage() for r in caplog.records if "rest pose" in r.getMessage()]
    assert "collides: wrist_2_joint with floor" in rest and "choose a collision-free rest pose" in rest
    assert "collides: wrist_2_joint with floor" in urdf_to_yaml(UR5.path, base=UR5.base, tip=UR5.tip)
