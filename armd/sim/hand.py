"""A person's hand on a limp simulated arm: ``move ID ANGLE`` turns a whole joint, as a hand turns it.

A hand turns the joint, not one servo: every servo of the joint that servo ID belongs to (the
primary and its shadows), or the gripper servo, turns its shaft to the tick where the simulator's
own config puts joint angle ANGLE, along the joint's travel (a joint taken from -170 to +175 deg
turns 345 deg, not 15 deg the other way). Each servo then reports it through its own Homing Offset
and Drive Mode, and, being limp, counts turns: a joint turned across a servo's 0/4095 seam reads
past 4095 or below 0, as a real one does.
"""

from __future__ import annotations

from armd.dynamixel.units import joint_to_ticks
from armd.sim.bus import SimBus
from armd.sim.injection import MoveCommand
from armd.spec import ArmSpec, ServoSpec


def joint_servos(spec: ArmSpec, dxl_id: int) -> tuple[ServoSpec, ...]:
    """The servos turned together with servo ``dxl_id``: its joint's, or the gripper's; KeyError if none."""
    for joint in spec.joints:
        if any(servo.id == dxl_id for servo in joint.servos):
            return joint.servos
    if spec.gripper is not None and spec.gripper.servo.id == dxl_id:
        return (spec.gripper.servo,)
    raise KeyError(f"no joint of {spec.name} has servo {dxl_id}")


def move_by_hand(bus: SimBus, spec: ArmSpec, command: MoveCommand) -> None:
    """Turn the limp joint of servo ``command.target`` to ``command.angle``; RuntimeError if a servo holds torque."""
    servos = joint_servos(spec, command.target)
    with bus.lock:
        held = [servo.id for servo in servos if bus.servo(servo.id).torque_on]
        if held:
            raise RuntimeError(f"servo {held[0]} has torque on: a hand cannot turn its joint")
        for servo in servos:
            bus.servo(servo.id).turn_shaft_by_hand(joint_to_ticks(command.angle, servo))
