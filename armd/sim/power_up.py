"""Simulated servos for an arm description, as they would be found at power-up.

Every joint's servos and the gripper servo get their ID and model, the bus's baud rate, and
the rest pose (``spec.rest``, or 0 for every joint when the spec has none) as their shaft
position, converted through each servo's own calibration. A shadow (``follows`` set) gets
Secondary ID = the primary's ID, and Drive Mode's reverse bit when it is mounted the other way
round from its primary. Torque is off and everything else is at factory defaults (Return
Delay Time 250, that is 500 µs), as a freshly powered arm would be.
"""

from __future__ import annotations

from armd.dynamixel.control_table import DriveMode, baud_register_value
from armd.dynamixel.units import joint_to_ticks
from armd.sim.servo import SimServo
from armd.spec import ArmSpec, ServoSpec


def build_servos(spec: ArmSpec, **servo_options: object) -> list[SimServo]:
    """One powered-up ``SimServo`` per servo of ``spec`` (``servo_options`` go to SimServo)."""
    rest = spec.rest or (0.0,) * spec.dof
    if len(rest) != spec.dof:
        raise ValueError(f"{spec.source}: rest pose has {len(rest)} values for {spec.dof} joints")
    by_id: dict[int, ServoSpec] = {s.id: s for j in spec.joints for s in j.servos}
    placed: list[tuple[ServoSpec, float]] = [
        (servo, q) for joint, q in zip(spec.joints, rest, strict=True) for servo in joint.servos
    ]
    if spec.gripper is not None:
        by_id[spec.gripper.servo.id] = spec.gripper.servo
        placed.append((spec.gripper.servo, spec.gripper.open_angle))
    baud = baud_register_value(spec.bus.baudrate)
    servos = []
    for servo_spec, q in placed:
        servo = SimServo(servo_spec.model, servo_spec.id, **servo_options)  # type: ignore[arg-type]
        servo.set("Baud Rate", baud)
        if servo_spec.follows is not None:
            primary = by_id.get(servo_spec.follows)
            if primary is None:
                raise ValueError(f"{spec.source}: servo {servo_spec.id} follows unknown servo "
                                 f"{servo_spec.follows}")
            servo.set("Secondary ID", primary.id)
            if servo_spec.direction != primary.direction:
                servo.set("Drive Mode", servo.get("Drive Mode") | DriveMode.REVERSE)
        servo.set_shaft_position(joint_to_ticks(q, servo_spec))
        servos.append(servo)
    return servos
