"""urdf2yaml's YAML: the config loader reads it back to the URDF's FK (1e-12); the servo mapping is marked TODO."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import yaml

from armd import Arm
from armd.cli.check import summarize
from armd.description.exact_text import exact_text
from armd.description.urdf_reader import ACCELERATION_TIME, load_urdf
from armd.description.urdf_to_yaml import urdf_to_yaml, with_servos
from armd.description.yaml_reader import load_spec, resolve_config
from armd.description.yaml_writer import TODO_SERVO, spec_to_yaml
from tests.support.urdf_arms import CHAINS, OPEN_MANIPULATOR_X, URDF_DIR, UrdfChain

FK_TOLERANCE = 1e-12
CONFIGURATIONS = 30
SERVO_LINE = re.compile(r"^(\s*)# servo: \{id: \?, (.*)$", re.MULTILINE)


def write_yaml(tmp_path, chain: UrdfChain, **options) -> tuple[str, object]:
    """urdf2yaml's text of a chain, written to a file; returns the text and the path."""
    text = urdf_to_yaml(chain.path, base=chain.base, tip=chain.tip, **options)
    path = tmp_path / "arm.yaml"
    path.write_text(text)
    return text, path


def fill_in_servos(text: str, first_id: int = 1) -> str:
    """What the user does: give each commented-out servo line an id and uncomment it."""
    ids = iter(range(first_id, first_id + 100))
    return SERVO_LINE.sub(lambda m: f"{m.group(1)}servo: {{id: {next(ids)}, {m.group(2)}", text)


@pytest.mark.parametrize("chain", CHAINS, ids=str)
def test_config_of_the_urdf_has_the_urdfs_fk(chain: UrdfChain, tmp_path):
    urdf_spec = load_urdf(chain.path, base=chain.base, tip=chain.tip)
    _, path = write_yaml(tmp_path, chain, servo_ids=list(range(1, chain.dof + 1)))
    yaml_spec = load_spec(path)
    assert yaml_spec.joint_names == urdf_spec.joint_names
    assert [(j.type, j.origin, j.axis, j.limits) for j in yaml_spec.joints] == [
        (j.type, j.origin, j.axis, j.limits) for j in urdf_spec.joints
    ]
    assert (yaml_spec.base, yaml_spec.tool, yaml_spec.rest) == (urdf_spec.base, urdf_spec.tool, urdf_spec.rest)
    a, b = Arm(urdf_spec), Arm(yaml_spec)
    q = np.random.default_rng(len(str(chain))).uniform(a.lower, a.upper, size=(CONFIGURATIONS, a.dof))
    assert np.abs(a.fk(q) - b.fk(q)).max() <= FK_TOLERANCE


def test_without_servo_ids_the_config_loads_with_no_servos_and_marks_each_todo(tmp_path):
    text, path = write_yaml(tmp_path, OPEN_MANIPULATOR_X)
    spec = load_spec(path)
    assert all(joint.servos == () for joint in spec.joints)
    assert "none (fk/ik only)" in summarize(spec)
    assert text.count(f"# {TODO_SERVO}:") == 4 + 1  # one per joint and one in the header


def test_filling_in_the_todo_lines_gives_a_working_config(tmp_path):
    text, path = write_yaml(tmp_path, OPEN_MANIPULATOR_X)
    path.write_text(fill_in_servos(text, first_id=11))
    spec = load_spec(path)
    assert [j.servos[0].id for j in spec.joints] == [11, 12, 13, 14]
    assert {j.servos[0].model for j in spec.joints} == {"XM430-W350"}


def test_header_says_what_was_chosen(tmp_path):
    text, _ = write_yaml(tmp_path, OPEN_MANIPULATOR_X)
    header = text.split("\n\nname:")[0]
    assert f"acceleration limits: velocity / {ACCELERATION_TIME!r} s" in header
    assert "rest: every joint at 0, clipped into its limits" in header
    assert "mimic joint 'gripper_right_joint' (follows 'gripper_left_joint') is left out" in header
    assert "open_manipulator_x.urdf" in header and "world → end_effector_link" in header
    assert all(line.startswith("#") for line in header.splitlines())


def test_continuous_joint_is_written_with_its_limits_and_a_note(tmp_path):
    text, _ = write_yaml(tmp_path, UrdfChain("mixed_chain.urdf", "world", "tcp", 4))
    spin = text.split("- name: spin")[0].rsplit("joints:", 1)[1]
    assert "continuous in the URDF: limited here to one servo turn, [-pi, pi]" in spin
    assert "limits: {lower: -3.141592653589793, upper: 3.141592653589793" in text


def test_servo_ids_are_written_with_a_warning_to_calibrate(tmp_path):
    text, path = write_yaml(tmp_path, OPEN_MANIPULATOR_X, servo_ids=[11, 12, 13, 14], servo_model="XL430-W250")
    assert "CHECK servos: ids 11, 12, 13, 14" in text
    assert TODO_SERVO not in text
    assert [j.servos[0].model for j in load_spec(path).joints] == ["XL430-W250"] * 4


@pytest.mark.parametrize(
    ("ids", "model", "message"),
    [
        ([1, 2, 3], "XM430-W350", "3 servo ids for 4 joints (joint1, joint2, joint3, joint4)"),
        ([1, 2, 3, 253], "XM430-W350", "servo ids must be in 0..252, got 253"),
        ([1, 2, 2, 3], "XM430-W350", "servo ids must differ, got 1, 2, 2, 3"),
        ([1, 2, 3, 4], "MX-28", "unknown servo model 'MX-28'; known: XM430-W350"),
    ],
)
def test_bad_servo_ids_or_model_are_refused(ids, model, message):
    spec = load_urdf(OPEN_MANIPULATOR_X.path, base=OPEN_MANIPULATOR_X.base, tip=OPEN_MANIPULATOR_X.tip)
    with pytest.raises(ValueError, match=re.escape(message)):
        with_servos(spec, ids, model)


@pytest.mark.parametrize("name", ["wx250s", "openmanipulator_x"])
def test_bundled_config_written_back_reads_the_same(name, tmp_path):
    spec = load_spec(resolve_config(name))
    path = tmp_path / "again.yaml"
    path.write_text(spec_to_yaml(spec, header=["written back"]))
    again = load_spec(path)
    assert again.joints == spec.joints  # servos and shadows included
    assert (again.name, again.base, again.base_origin, again.tool) == (
        spec.name,
        spec.base,
        spec.base_origin,
        spec.tool,
    )
    assert (again.rest, again.poses) == (spec.rest, spec.poses)


@pytest.mark.parametrize("name", ["yes", "Off", "null", "1st_joint", "a b", "x: y", "-j", "ünï", 'q"uote'])
def test_awkward_names_read_back_as_written(name):
    spec = load_urdf(OPEN_MANIPULATOR_X.path, base=OPEN_MANIPULATOR_X.base, tip=OPEN_MANIPULATOR_X.tip)
    spec = dataclasses.replace(spec, name=name)
    assert yaml.safe_load(spec_to_yaml(spec))["name"] == name


@pytest.mark.parametrize("value", [1e-05, -2.5e-12, 1e22, 0.1 + 0.2, -0.0, 3.0, 1 / 3])
def test_numbers_are_written_exactly_and_read_as_numbers(value):
    text = exact_text(value)
    assert yaml.safe_load(text) == value
    assert isinstance(yaml.safe_load(text), float)
    assert not text.startswith("-0.0")


def test_urdf_dir_fixture_files_all_have_a_source_comment():
    for path in URDF_DIR.glob("*.urdf"):
        assert "<!-- Fixture for armd's tests" in path.read_text()[:400], path.name
