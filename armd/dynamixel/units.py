"""Conversions between SI joint quantities and Dynamixel register units, per servo calibration.

A servo's calibration (``armd.spec.ServoSpec``) says joint angle q = direction * (servo angle −
offset), where servo angle 0 is the centre tick; hence servo angle = direction * q + offset
(direction is ±1). Positions: 4096 ticks per turn, tick 2048 at servo angle 0. Velocities:
0.229 rpm per unit. Currents: amps per unit by model (``armd.dynamixel.models``); a model
without current sensing (XL430) reports Present Load in 0.1 % of its maximum output instead.
"""

from __future__ import annotations

import math

from armd.dynamixel.models import model_facts
from armd.spec import ServoSpec

TICKS_PER_TURN = 4096
CENTER_TICK = 2048
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_TURN

VELOCITY_UNIT_RPM = 0.229
RAD_S_PER_VELOCITY_UNIT = VELOCITY_UNIT_RPM * 2.0 * math.pi / 60.0

VOLTS_PER_UNIT = 0.1
"""Present Input Voltage and the voltage limits: 1 unit = 0.1 V."""

LOAD_FRACTION_PER_UNIT = 0.001
"""Present Load (XL430-W250): 1 unit = 0.1 % of the maximum output."""


def servo_angle_to_ticks(angle: float) -> int:
    """The position tick [pulse] of servo angle ``angle`` [rad], rounded to the nearest tick."""
    return CENTER_TICK + round(angle / RAD_PER_TICK)


def ticks_to_servo_angle(ticks: int | float) -> float:
    """The servo angle [rad] of position tick ``ticks``."""
    return (ticks - CENTER_TICK) * RAD_PER_TICK


def joint_to_servo_angle(q: float, servo: ServoSpec) -> float:
    """The servo angle [rad] at which ``servo`` puts its joint at ``q`` [rad]."""
    return servo.direction * q + servo.offset


def servo_angle_to_joint(angle: float, servo: ServoSpec) -> float:
    """The joint angle [rad] when ``servo`` stands at servo angle ``angle`` [rad]."""
    return servo.direction * (angle - servo.offset)


def joint_to_ticks(q: float, servo: ServoSpec) -> int:
    """The Goal/Present Position tick of ``servo`` for joint angle ``q`` [rad]."""
    return servo_angle_to_ticks(joint_to_servo_angle(q, servo))


def ticks_to_joint(ticks: int | float, servo: ServoSpec) -> float:
    """The joint angle [rad] of ``servo``'s position tick ``ticks``."""
    return servo_angle_to_joint(ticks_to_servo_angle(ticks), servo)


def joint_velocity_to_units(qd: float, servo: ServoSpec) -> int:
    """Joint speed ``qd`` [rad/s] in velocity units (0.229 rpm) of ``servo``, rounded."""
    return round(servo.direction * qd / RAD_S_PER_VELOCITY_UNIT)


def units_to_joint_velocity(units: int | float, servo: ServoSpec) -> float:
    """The joint speed [rad/s] of ``servo``'s velocity reading ``units``."""
    return servo.direction * units * RAD_S_PER_VELOCITY_UNIT


def velocity_to_units(speed: float) -> int:
    """Servo shaft speed [rad/s] in velocity units (0.229 rpm), rounded."""
    return round(speed / RAD_S_PER_VELOCITY_UNIT)


def units_to_velocity(units: int | float) -> float:
    """Servo shaft speed [rad/s] of a velocity register value."""
    return units * RAD_S_PER_VELOCITY_UNIT


def has_current_sensing(model: str) -> bool:
    """Whether ``model`` reports Present Current (else Present Load, as XL430-W250 does)."""
    return model_facts(model).has_current_sensing


def current_to_units(amps: float, model: str) -> int:
    """Current ``amps`` [A] in ``model``'s current units, rounded."""
    return round(amps / _amps_per_unit(model))


def units_to_current(units: int | float, model: str) -> float:
    """The current [A] of ``model``'s current register value ``units``."""
    return units * _amps_per_unit(model)


def units_to_load(units: int | float) -> float:
    """The load, as a fraction of maximum output (−1..1), of a Present Load value."""
    return units * LOAD_FRACTION_PER_UNIT


def _amps_per_unit(model: str) -> float:
    """Amps per current unit of ``model``; a clear error for models without current sensing."""
    amps = model_facts(model).amps_per_current_unit
    if amps is None:
        raise ValueError(f"{model} has no current sensing (it reports Present Load instead)")
    return amps
