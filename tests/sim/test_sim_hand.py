"""``move ID ANGLE``: a hand turning a limp joint of the simulated arm, all its servos together."""

from __future__ import annotations

import math

import pytest

from armd.description.locate import resolve_config
from armd.description.yaml_reader import load_spec
from armd.dynamixel.control_table import DriveMode
from armd.dynamixel.units import joint_to_ticks
from armd.sim.hand import move_by_hand
from armd.sim.injection import MoveCommand, parse_command
from armd.sim.process import make_bus

SPEC = load_spec(resolve_config("wx250s"))


def test_move_commands_parse_in_radians_or_degrees_and_bad_ones_say_why() -> None:
    assert parse_command("move 2 0.5") == MoveCommand(2, 0.5)
    assert parse_command("move 4 -30deg") == MoveCommand(4, pytest.approx(math.radians(-30)))
    for bad, message in [("move all 1", "one servo's joint"), ("move 2 far", "angle must be a number"),
                         ("move 2 nan", "finite"), ("move 2", "expected")]:
        with pytest.raises(ValueError, match=message):
            parse_command(bad)


def test_a_hand_turns_a_joint_with_its_shadow_through_their_own_offsets_and_reverse_bits() -> None:
    bus = make_bus(SPEC)
    bus.servo(2).set("Homing Offset", 300)  # another tool's setting: the shaft is where it was
    move_by_hand(bus, SPEC, MoveCommand(3, math.radians(40)))  # the shadow's id turns the whole joint
    shoulder = SPEC.joints[1]
    primary, shadow = shoulder.servos
    assert bus.servo(2).get("Present Position") == joint_to_ticks(math.radians(40), primary) + 300
    assert bus.servo(3).get("Drive Mode") & DriveMode.REVERSE  # mounted mirrored: reads as its primary would
    assert bus.servo(3).get("Present Position") == -joint_to_ticks(math.radians(40), shadow)


def test_a_hand_turning_a_joint_past_the_seam_leaves_the_limp_servo_counting_turns() -> None:
    bus = make_bus(SPEC)
    waist = SPEC.joints[0].servos[0]
    move_by_hand(bus, SPEC, MoveCommand(1, math.radians(179)))
    move_by_hand(bus, SPEC, MoveCommand(1, math.radians(190)))  # further on: past tick 4095, not back to 0
    assert bus.servo(1).get("Present Position") == joint_to_ticks(math.radians(190), waist) > 4095


def test_a_hand_cannot_turn_a_joint_that_holds_torque() -> None:
    bus = make_bus(SPEC)
    bus.servo(5).set("Torque Enable", 1)
    with pytest.raises(RuntimeError, match="servo 5 has torque on"):
        move_by_hand(bus, SPEC, MoveCommand(4, 0.3))
    with pytest.raises(KeyError, match="no joint of wx250s has servo 42"):
        move_by_hand(bus, SPEC, MoveCommand(42, 0.3))
