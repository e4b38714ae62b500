"""`armd check` samples the joint space for contacts and refuses rest and named poses that collide."""

from __future__ import annotations

from pathlib import Path

from armd.cli.main import main
from tests.support.configs import VALID, write

# The base and j2 (not neighbours) each get a ball around the same point: in contact in every pose.
TOUCHING = VALID.replace(
    "    shadows: [{id: 3, direction: -1}]\n",
    "    shadows: [{id: 3, direction: -1}]\n"
    "    collision:\n"
    "      - {type: sphere, center: [0, 0, 0], radius: 0.05}\n"
    "      - {type: capsule, from: [0, 0, 0.05], to: [0.1, 0, 0.05], radius: 0.01}\n",
) + (
    "base:\n"
    "  collision:\n"
    "    - {type: sphere, center: [0, 0, 0.3], radius: 0.05}\n"
    "workspace: {z_min: 0}\n"
)


def test_check_reports_sampled_contacts_of_the_bundled_arm(capsys) -> None:
    assert main(["check", "wx250s"]) == 0
    out = capsys.readouterr().out
    assert "pairs checked over 4096 sampled poses (margin 5 mm)" in out
    assert "always in contact (candidates for collision.allow): none" in out
    never = next(line for line in out.splitlines() if "never in contact" in line)
    assert "wrist_angle–ee_gripper_link" in never and "shoulder–wrist_angle" not in never


def test_a_pair_touching_in_every_pose_is_a_candidate_for_allow(tmp_path: Path, capsys) -> None:
    assert main(["check", str(write(tmp_path, TOUCHING))]) == 2  # ... and the rest pose collides
    captured = capsys.readouterr()
    assert "always in contact (candidates for collision.allow): base_link–j2" in captured.out
    assert "rest pose collides: base_link with j2" in captured.err


def test_allowing_the_pair_makes_the_config_pass(tmp_path: Path, capsys) -> None:
    allowed = TOUCHING + "collision: {allow: [[base_link, j2]]}\n"
    assert main(["check", str(write(tmp_path, allowed))]) == 0
    assert "collides" not in capsys.readouterr().err


def test_a_named_pose_through_the_floor_is_refused(tmp_path: Path, capsys) -> None:
    text = TOUCHING + "collision: {allow: [[base_link, j2]]}\nposes:\n  down: {j1: 0, j2: 1.5}\n"
    text = text.replace("origin: {xyz: [0, 0, 0.2], rpy: [0, 0, 0]}", "origin: {xyz: [0, 0, 0.0], rpy: [0, 0, 0]}")
    assert main(["check", str(write(tmp_path, text))]) == 2
    assert "pose 'down' collides: j2 with floor" in capsys.readouterr().err
