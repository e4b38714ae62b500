"""The urdf2yaml and yaml2urdf verbs: output, notes on stderr, exit codes, and yaml2urdf → load_urdf at 1e-12."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from armd import load_arm
from armd.cli import urdf as urdf_commands
from armd.description.yaml_reader import load_spec
from tests.support.urdf_arms import OPEN_MANIPULATOR_X, PANDA

ROUND_TRIP_TOLERANCE = 1e-12


def run(*argv: str) -> int:
    """Parse and run one of the verbs as `armd` would."""
    parser = argparse.ArgumentParser(prog="armd")
    urdf_commands.register(parser.add_subparsers(dest="verb"))
    args = parser.parse_args(argv)
    return args.func(args)


def omx_args(*extra: str) -> list[str]:
    return ["urdf2yaml", str(OPEN_MANIPULATOR_X.path), "--base", "world", "--tip", "end_effector_link", *extra]


def test_urdf2yaml_prints_the_config_and_notes(capsys):
    assert run(*omx_args()) == 0
    out, err = capsys.readouterr()
    assert out.startswith("# open_manipulator_x: an armd arm config")
    assert "armd: note: mimic joint 'gripper_right_joint' (follows 'gripper_left_joint') is left out" in err
    assert "armd: note: servo mapping left for you: fill in each 'TODO servo' line" in err


def test_urdf2yaml_writes_a_file_that_loads(tmp_path, capsys):
    output = tmp_path / "omx.yaml"
    assert run(*omx_args("-o", str(output), "--servo-ids", "11", "12", "13", "14")) == 0
    out, err = capsys.readouterr()
    assert out == ""
    assert f"armd: wrote {output}" in err
    assert "TODO servo" not in err
    assert load_spec(output).dof == 4


def test_urdf2yaml_bad_link_is_a_usage_error(capsys):
    argv = ["urdf2yaml", str(PANDA.path), "--base", "panda_link0", "--tip", "panda_hnd"]
    assert run(*argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "armd: " in err and "tip link 'panda_hnd' not found; did you mean 'panda_hand'?" in err


def test_urdf2yaml_wrong_number_of_servo_ids_is_a_usage_error(capsys):
    assert run(*omx_args("--servo-ids", "1", "2")) == 2
    assert "armd: 2 servo ids for 4 joints" in capsys.readouterr().err


def test_urdf2yaml_unwritable_output_is_a_failure(tmp_path, capsys):
    assert run(*omx_args("-o", str(tmp_path / "missing" / "omx.yaml"))) == 1
    assert "cannot write" in capsys.readouterr().err


def test_urdf2yaml_requires_base_and_tip(capsys):
    with pytest.raises(SystemExit) as exit_:
        run("urdf2yaml", str(PANDA.path), "--base", "panda_link0")
    assert exit_.value.code == 2
    assert "--tip" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["openmanipulator_x", "wx250s"])
def test_yaml2urdf_of_a_bundled_config_imports_to_the_same_fk(name, tmp_path, capsys):
    output = tmp_path / f"{name}.urdf"
    assert run("yaml2urdf", name, "-o", str(output)) == 0
    arm = load_arm(name)
    again = load_arm(str(output), base=arm.spec.base, tip=arm.spec.tool.name)
    assert again.joint_names == arm.joint_names
    q = np.random.default_rng(3).uniform(arm.lower, arm.upper, size=(30, arm.dof))
    assert np.abs(arm.fk(q) - again.fk(q)).max() <= ROUND_TRIP_TOLERANCE


def test_yaml2urdf_to_stdout(capsys):
    assert run("yaml2urdf", "openmanipulator_x") == 0
    out, _ = capsys.readouterr()
    assert out.startswith('<?xml version="1.0"?>')
    assert '<robot name="openmanipulator_x">' in out


def test_yaml2urdf_bad_config_is_a_usage_error(tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\njoints: []\n")
    assert run("yaml2urdf", str(broken)) == 2
    assert f"armd: {broken}:" in capsys.readouterr().err
