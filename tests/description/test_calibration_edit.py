"""A calibration written into config text: values replaced or added, flow or block, comments kept."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from armd.description.calibration_edit import with_calibration, with_values
from armd.description.yaml_reader import load_spec
from armd.errors import ConfigError
from tests.support.configs import VALID, write

BLOCK = """\
name: block_arm   # a comment that stays
joints:
  - name: j1
    type: revolute
    origin: {xyz: [0, 0, 0.1]}
    axis: [0, 0, 1]
    limits:
      lower: -1.0   # written by hand
      upper: 1.0
      velocity: 2.0
      acceleration: 5.0
    servo:
      id: 1
      model: XM430-W350
tool: {origin: {xyz: [0.1, 0, 0]}}
rest: {j1: 0}
"""


def calibrated(text: str, tmp_path: Path) -> tuple[str, object]:
    """The text with every servo and limit changed, and the spec it then loads as."""
    spec = load_spec(write(tmp_path, text))
    joints = []
    for index, joint in enumerate(spec.joints):
        servos = tuple(replace(s, offset=s.offset + math.radians(11.11 * (index + 1)), direction=-s.direction)
                       for s in joint.servos)
        limits = replace(joint.limits, lower=joint.limits.lower + 0.1, upper=joint.limits.upper - 0.1)
        joints.append(replace(joint, servos=servos, limits=limits))
    new = replace(spec, joints=tuple(joints))
    text = with_calibration(text, "arm.yaml", new)
    return text, new


@pytest.mark.parametrize("text", [VALID, BLOCK], ids=["flow", "block"])
def test_every_servo_and_limit_is_written_and_the_rest_kept(text: str, tmp_path: Path) -> None:
    new_text, wanted = calibrated(text, tmp_path)
    loaded = load_spec(write(tmp_path, new_text, "new.yaml"))
    for got, want in zip(loaded.joints, wanted.joints, strict=True):  # type: ignore[attr-defined]
        assert got.limits.lower == pytest.approx(want.limits.lower, abs=1e-4)
        assert got.limits.upper == pytest.approx(want.limits.upper, abs=1e-4)
        for servo, wanted_servo in zip(got.servos, want.servos, strict=True):
            assert servo.direction == wanted_servo.direction
            assert servo.offset == pytest.approx(wanted_servo.offset, abs=math.radians(0.005))
    kept = [line for line in text.splitlines() if "servo" not in line and "lower" not in line
            and "upper" not in line and "limits" not in line and "shadows" not in line]
    assert [line for line in new_text.splitlines() if line in kept] == kept


def test_values_are_replaced_in_place_and_added_at_the_end_of_a_flow_mapping() -> None:
    text = "joints:\n  - servo: {id: 1, offset: 0.2}  # mine\n"
    new = with_values(text, "a.yaml", ("joints", 0, "servo"), {"offset": "5deg", "direction": "-1"})
    assert new == "joints:\n  - servo: {id: 1, offset: 5deg, direction: -1}  # mine\n"


def test_a_missing_mapping_is_named() -> None:
    with pytest.raises(ConfigError, match=r"a.yaml: joints\[1\]: expected a mapping"):
        with_values("joints:\n  - servo: {id: 1}\n", "a.yaml", ("joints", 1, "servo"), {"offset": "0"})
