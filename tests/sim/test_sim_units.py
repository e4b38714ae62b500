"""Joint ⇄ register unit conversions shared by the HAL and the simulator."""

from __future__ import annotations

import math

import pytest

from armd.dynamixel import units
from armd.spec import ServoSpec

PLAIN = ServoSpec(1, "XM430-W350")
FLIPPED = ServoSpec(2, "XM430-W350", offset=0.2, direction=-1)


def test_centre_tick_is_servo_angle_zero_and_a_turn_is_4096_ticks() -> None:
    assert units.joint_to_ticks(0.0, PLAIN) == 2048
    assert units.joint_to_ticks(math.pi / 2, PLAIN) == 3072
    assert units.joint_to_ticks(-math.pi, PLAIN) == 0


def test_direction_and_offset_follow_the_spec_convention() -> None:
    q = 0.5
    servo_angle = FLIPPED.direction * q + FLIPPED.offset
    assert units.joint_to_servo_angle(q, FLIPPED) == pytest.approx(servo_angle)
    assert units.servo_angle_to_joint(servo_angle, FLIPPED) == pytest.approx(q)
    ticks = units.joint_to_ticks(q, FLIPPED)
    assert ticks == 2048 + round(servo_angle * 4096 / (2 * math.pi))
    assert units.ticks_to_joint(ticks, FLIPPED) == pytest.approx(q, abs=units.RAD_PER_TICK)


def test_velocity_units_are_0229_rpm() -> None:
    one_rpm = 2 * math.pi / 60
    assert units.velocity_to_units(0.229 * one_rpm) == 1
    assert units.units_to_velocity(100) == pytest.approx(22.9 * one_rpm)
    assert units.joint_velocity_to_units(1.0, FLIPPED) == -units.velocity_to_units(1.0)
    assert units.units_to_joint_velocity(-10, FLIPPED) == pytest.approx(units.units_to_velocity(10))


def test_current_units_per_model_and_load_for_xl430() -> None:
    assert units.current_to_units(2.69, "XM430-W350") == 1000
    assert units.units_to_current(1750, "XL330-M288") == pytest.approx(1.75)
    assert not units.has_current_sensing("XL430-W250")
    assert units.units_to_load(-500) == pytest.approx(-0.5)
    with pytest.raises(ValueError, match="XL430-W250 has no current sensing"):
        units.current_to_units(1.0, "XL430-W250")
