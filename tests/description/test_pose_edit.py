"""Saving and deleting named poses in a config's text: one entry changes, every other byte stays."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from armd.description.locate import bundled_dir
from armd.description.pose_edit import check_pose_name, pose_flow, unified_diff, with_pose, without_pose
from armd.description.yaml_reader import load_spec
from tests.support.configs import VALID, write

NAMES = ("j1", "j2")
REVOLUTE = (True, True)


def test_a_pose_is_written_in_degrees_without_noise() -> None:
    assert pose_flow(NAMES, (math.radians(12.5), math.radians(-20.004)), REVOLUTE) == "{j1: 12.5deg, j2: -20deg}"
    assert pose_flow(("slide", "j"), (0.0123456, -1e-9), (False, True)) == "{slide: 0.01235, j: 0deg}"


def test_a_pose_without_a_measured_value_is_refused() -> None:
    with pytest.raises(ValueError, match="joint j2: no measured position"):
        pose_flow(NAMES, (0.0, float("nan")), REVOLUTE)


def test_saving_into_a_file_without_poses_adds_the_section(tmp_path: Path) -> None:
    new = with_pose(VALID, "arm.yaml", "pick", "{j1: 10deg, j2: 20deg}")
    assert new.startswith(VALID) and new.endswith("\nposes:\n  pick: {j1: 10deg, j2: 20deg}\n")
    assert load_spec(write(tmp_path, new)).poses["pick"] == pytest.approx((math.radians(10), math.radians(20)))


def test_saving_a_new_pose_in_a_block_section_keeps_comments_and_order(tmp_path: Path) -> None:
    text = VALID + "poses:\n  # where the camera looks\n  look: {j1: 0, j2: 0.5}  # keep\n\n# the end\n"
    new = with_pose(text, "arm.yaml", "pick", "{j1: 10deg, j2: 20deg}")
    assert new == VALID + (
        "poses:\n  # where the camera looks\n  look: {j1: 0, j2: 0.5}  # keep\n  pick: {j1: 10deg, j2: 20deg}\n"
        "\n# the end\n"
    )
    assert list(load_spec(write(tmp_path, new)).poses) == ["look", "pick"]


def test_saving_an_existing_pose_replaces_only_its_value() -> None:
    text = VALID + "poses:\n  look: {j1: 0, j2: 0.5}  # keep\n  pick: {j1: 1, j2: 1}\n"
    new = with_pose(text, "arm.yaml", "look", "{j1: 5deg, j2: 6deg}")
    assert new == VALID + "poses:\n  look: {j1: 5deg, j2: 6deg}  # keep\n  pick: {j1: 1, j2: 1}\n"


@pytest.mark.parametrize(
    ("section", "expected"),
    [
        ("poses: {look: {j1: 0, j2: 0.5}}\n", "poses: {look: {j1: 0, j2: 0.5}, pick: {j1: 1deg, j2: 2deg}}\n"),
        ("poses: {}\n", "poses: {pick: {j1: 1deg, j2: 2deg}}\n"),
        ("poses:\n", "poses: {pick: {j1: 1deg, j2: 2deg}}\n"),
    ],
    ids=["flow", "empty-flow", "empty"],
)
def test_saving_into_flow_and_empty_sections(tmp_path: Path, section: str, expected: str) -> None:
    new = with_pose(VALID + section, "arm.yaml", "pick", "{j1: 1deg, j2: 2deg}")
    assert new == VALID + expected
    assert "pick" in load_spec(write(tmp_path, new)).poses


def test_deleting_a_pose_removes_its_line_only() -> None:
    text = VALID + "poses:\n  look: {j1: 0, j2: 0.5}  # keep\n  pick: {j1: 1, j2: 1}\n# tail\n"
    assert without_pose(text, "arm.yaml", "look") == VALID + "poses:\n  pick: {j1: 1, j2: 1}\n# tail\n"


def test_deleting_the_last_pose_leaves_an_empty_section_that_loads(tmp_path: Path) -> None:
    new = without_pose(VALID + "poses:\n  look: {j1: 0, j2: 0.5}\n", "arm.yaml", "look")
    assert load_spec(write(tmp_path, new)).poses == {}


def test_deleting_from_a_flow_section() -> None:
    text = VALID + "poses: {a: {j1: 0, j2: 0}, b: {j1: 1, j2: 1}}\n"
    assert without_pose(text, "arm.yaml", "a") == VALID + "poses: {b: {j1: 1, j2: 1}}\n"


def test_deleting_an_unknown_pose_lists_the_poses() -> None:
    with pytest.raises(ValueError, match=r"no pose 'nope' in arm.yaml \(poses: look\)"):
        without_pose(VALID + "poses:\n  look: {j1: 0, j2: 0.5}\n", "arm.yaml", "nope")


@pytest.mark.parametrize("name", ["rest", "", "9lives", "a b", "x" * 65])
def test_bad_pose_names_are_refused(name: str) -> None:
    with pytest.raises(ValueError, match="pose name"):
        check_pose_name(name)


def test_saving_into_a_bundled_config_changes_one_line() -> None:
    text = (bundled_dir() / "wx250s.yaml").read_text()
    new = with_pose(text, "wx250s.yaml", "pick", "{waist: 1deg}")
    changed = [line for line in unified_diff(text, new, "wx250s.yaml").splitlines() if line[:1] in "+-"]
    assert changed == ["--- wx250s.yaml", "+++ wx250s.yaml (new)", "+  pick: {waist: 1deg}"]
