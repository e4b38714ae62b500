"""Turning a limp joint of a simulated arm by hand, as a person would (primary and shadows together)."""

from __future__ import annotations

import numpy as np

from armd.arm import Arm
from tests.support.sim_arm import SimArm

TICK = 2 * np.pi / 4096  # one Dynamixel X position tick [rad]


def signed_register(sim: SimArm, servo_id: int, register: str) -> int:
    """A simulated servo's register value, as a signed 32-bit number."""
    value = sim.servo(servo_id).get(register)
    return value - (1 << 32) if value >= 1 << 31 else value


def turn_by_hand(sim: SimArm, arm: Arm, joint: int, delta: float) -> None:
    """Turn joint ``joint`` by ``delta`` [rad]: each of its servos (torque off) by the same angle in its own ticks."""
    spec = arm.spec.joints[joint]
    for servo in spec.servos:
        present = signed_register(sim, servo.id, "Present Position")
        sim.servo(servo.id).move_by_hand(present + spec.servos[0].direction * delta / TICK)
