"""The bundled Koch v1.1 leader and follower: valid for `armd check`, with the published servo ids and models."""

from __future__ import annotations

import pytest

from armd.cli.main import main
from armd.description.yaml_reader import load_spec, resolve_config

PUBLISHED_FOLLOWER = {  # jess-moss/koch-v1-1 bill of materials and LeRobot's Koch motor table
    1: "XL430-W250", 2: "XL430-W250", 3: "XL330-M288", 4: "XL330-M288", 5: "XL330-M288", 6: "XL330-M288",
}
JOINTS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")


@pytest.mark.parametrize("name", ["koch_leader", "koch_follower"])
def test_armd_check_passes(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", name]) == 0
    assert f"{name}: 5 DOF" in capsys.readouterr().out


def servo_models(name: str) -> dict[int, str]:
    """Servo id -> model of a bundled config, the gripper's included."""
    spec = load_spec(resolve_config(name))
    assert spec.gripper is not None
    servos = [servo for joint in spec.joints for servo in joint.servos] + [spec.gripper.servo]
    return {servo.id: servo.model for servo in servos}


def test_follower_and_leader_carry_the_published_ids_and_models() -> None:
    assert servo_models("koch_follower") == PUBLISHED_FOLLOWER
    assert servo_models("koch_leader") == {i: "XL330-M077" for i in range(1, 7)}
    for name in ("koch_leader", "koch_follower"):
        spec = load_spec(resolve_config(name))
        assert tuple(spec.joint_names) == JOINTS and spec.bus.baudrate == 1_000_000
