"""Link masses: ``inertial`` under a joint in the YAML, URDF ``<inertial>`` on import, both written back."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from armd.description.urdf_reader import load_urdf, read_urdf
from armd.description.urdf_writer import spec_to_urdf
from armd.description.yaml_reader import load_spec
from armd.description.yaml_writer import spec_to_yaml
from armd.errors import ConfigError
from armd.spec import Inertial
from tests.support.chains import skewed_six
from tests.support.configs import VALID, write
from tests.support.urdf_arms import URDF_TEXTS

J1_SERVO = "    servo: {id: 1, model: XM430-W350, offset: 10deg}\n"
TWO_JOINTS = (URDF_TEXTS / "two_joints.urdf").read_text()


def with_inertial(text: str) -> str:
    """VALID with ``text`` as j1's inertial."""
    assert VALID.count(J1_SERVO) == 1
    return VALID.replace(J1_SERVO, f"{J1_SERVO}    inertial: {text}\n")


def problems_of(path: Path) -> list[str]:
    """The problems load_spec reports for an invalid file."""
    with pytest.raises(ConfigError) as caught:
        load_spec(path)
    return caught.value.problems


def test_a_joint_s_inertial_is_its_link_s_mass_and_centre_of_mass(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, with_inertial("{mass: 0.3, com: [0.1, 0, -0.02]}")))
    assert spec.joints[0].inertial == Inertial(0.3, (0.1, 0.0, -0.02))
    assert spec.joints[1].inertial is None


def test_the_centre_of_mass_defaults_to_the_joint_s_origin(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, with_inertial("{mass: 0.3}")))
    assert spec.joints[0].inertial == Inertial(0.3, (0.0, 0.0, 0.0))


@pytest.mark.parametrize(("written", "message"), [
    ("{mass: 0, com: [0, 0, 0]}", "joints[0].inertial.mass: must be positive (got 0)"),
    ("{mass: -1.5}", "joints[0].inertial.mass: must be positive (got -1.5)"),
    ("{com: [0, 0, 0]}", "joints[0].inertial.mass: missing (this key is required)"),
    ("{mass: 0.2, com: [0, 0]}", "joints[0].inertial.com: must have 3 elements"),
    ("{mass: 0.2, centre: [0, 0, 0]}", "joints[0].inertial.centre: unknown key"),
])
def test_a_bad_inertial_is_reported_with_its_file_and_line(tmp_path: Path, written: str, message: str) -> None:
    text = with_inertial(written)
    path = write(tmp_path, text)
    line = text.splitlines().index(f"    inertial: {written}") + 1
    problems = problems_of(path)
    assert any(p.startswith(f"{path}:{line}:") and message in p for p in problems), problems


def test_the_yaml_writer_writes_the_inertial_back(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, with_inertial("{mass: 0.3, com: [0.1, 0, -0.02]}")))
    again = load_spec(write(tmp_path, spec_to_yaml(spec), name="again.yaml"))
    assert [j.inertial for j in again.joints] == [j.inertial for j in spec.joints]


def test_a_urdf_round_trip_keeps_the_masses(tmp_path: Path) -> None:
    spec = skewed_six()
    joints = list(spec.joints)
    joints[1] = dataclasses.replace(joints[1], inertial=Inertial(0.25, (0.03, -0.01, 0.125)))
    joints[4] = dataclasses.replace(joints[4], inertial=Inertial(0.1))
    spec = dataclasses.replace(spec, joints=tuple(joints))
    path = tmp_path / "arm.urdf"
    path.write_text(spec_to_urdf(spec))
    again = load_urdf(path, base=spec.base, tip=spec.tool.name)
    assert [j.inertial for j in again.joints] == [j.inertial for j in spec.joints]


def inertial_link(name: str, mass: str, xyz: str) -> str:
    """A URDF link with an <inertial> of ``mass`` at ``xyz``."""
    return (f'<link name="{name}"><inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>')


def test_links_fixed_below_a_joint_are_part_of_its_mass(tmp_path: Path) -> None:
    text = TWO_JOINTS.replace('<link name="lower"/>', inertial_link("lower", "0.3", "0.05 0 0"))
    text = text.replace('<link name="hand"/>', inertial_link("hand", "0.1", "0.02 0 0.01"))
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    spec = load_urdf(path, base="base", tip="hand")
    shoulder, elbow = spec.joints
    assert shoulder.inertial is None  # "upper" has no <inertial>: the load model's defaults apply
    assert elbow.inertial is not None
    assert elbow.inertial.mass == pytest.approx(0.4)
    # the hand sits 0.1 m along x behind the fixed wrist: (0.3 * 0.05 + 0.1 * 0.12) / 0.4
    assert elbow.inertial.com == pytest.approx((0.0675, 0.0, 0.0025))


def test_a_negative_urdf_mass_is_reported_with_its_line(tmp_path: Path) -> None:
    text = TWO_JOINTS.replace('<link name="lower"/>', inertial_link("lower", "-0.3", "0 0 0"))
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        read_urdf(path, base="base", tip="hand")
    assert f"{path}:5:" in str(caught.value) and "a mass cannot be negative" in str(caught.value)
