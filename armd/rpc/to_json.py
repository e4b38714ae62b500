"""The contract's JSON for the controller's typed values: motion results, the state, the arm.

The one place where the socket API's result objects are built; NaN (a value the servos did not
give) becomes null here, so a client sees ``null`` wherever a per-joint or per-servo value is unknown.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from armd.arm import Arm
from armd.control.follow import FollowStatus
from armd.control.recovery import Recovery
from armd.control.results import ArmState, MotionResult
from armd.hal.interface import ServoReading
from armd.spec import BoxSpec, CapsuleSpec, ObstacleSpec


def number(value: float | None) -> float | None:
    """A JSON number: NaN, infinity and None become None."""
    return None if value is None or not math.isfinite(value) else float(value)


def numbers(values: np.ndarray | None) -> list[float | None] | None:
    """A JSON list of numbers with NaN as None (an absent array stays None)."""
    return None if values is None else [number(v) for v in np.asarray(values, dtype=float).tolist()]


def motion_result(result: MotionResult) -> dict[str, Any]:
    """A finished motion's result: its fields by name, arrays as lists."""
    shaped: dict[str, Any] = {}
    for field in dataclasses.fields(result):
        value = getattr(result, field.name)
        if isinstance(value, np.ndarray):
            shaped[field.name] = numbers(value)
        elif isinstance(value, float):
            shaped[field.name] = number(value)
        else:
            shaped[field.name] = value
    return shaped


def servo(reading: ServoReading) -> dict[str, Any]:
    """One servo's line of the state: id, joint, ok, temperature, voltage, current, load, hardware_error."""
    return {
        "id": reading.id,
        "joint": reading.joint,
        "ok": reading.ok,
        "temperature": number(reading.temperature),
        "voltage": number(reading.voltage),
        "current": number(reading.current),
        "load": number(reading.load),
        "hardware_error": reading.hardware_error,
    }


def state(snapshot: ArmState, *, gripper: bool) -> dict[str, Any]:
    """The ``state`` result (and the ``state`` notification's params); ``gripper_width`` only on an arm with one."""
    shaped: dict[str, Any] = {
        "state": snapshot.mode.value,
        "q": numbers(snapshot.q),
        "q_goal": numbers(snapshot.q_goal),
        "tool_position": numbers(snapshot.tool_position),
        "moving": snapshot.moving,
        "torque": snapshot.torque,
        "faults": [f.as_dict() for f in snapshot.faults],  # the same records a -32002 error carries
        "servos": [servo(r) for r in snapshot.servos],
        "loop_hz": number(snapshot.loop_hz),
        "loop_jitter_ms": number(snapshot.loop_jitter_ms),
        "teaching": list(snapshot.teaching),
        "time": number(snapshot.time),
        "limp": [s.as_dict() for s in snapshot.limp],
        "obstacles_version": snapshot.obstacles_version,
    }
    if gripper:
        shaped["gripper_width"] = number(snapshot.gripper_width)
    return shaped


def clear_result(recovery: Recovery | None, after: ArmState) -> dict[str, Any]:
    """The ``clear_faults`` result: whether no fault stays latched, the servos rebooted and holding again,
    the servos left limp (and why), and the state the arm is in now."""
    return {
        "cleared": not after.faults,
        "rebooted": [] if recovery is None else list(recovery.rebooted),
        "restored": [] if recovery is None else list(recovery.restored),
        "limp": [s.as_dict() for s in after.limp],
        "faults": [f.as_dict() for f in after.faults],
        "state": after.mode.value,
        "torque": after.torque,
    }


def arm_description(arm: Arm) -> dict[str, Any]:
    """The ``config`` result: the arm's spec as JSON (joints, limits, origins, tool, poses, gripper), plus dof."""
    description = dataclasses.asdict(arm.spec)
    description["dof"] = arm.dof
    description["joint_names"] = list(arm.joint_names)
    return description


def obstacle(entry: ObstacleSpec) -> dict[str, Any]:
    """A keep-out shape as the config writes it (and ``set_obstacles`` takes it): name, type and its fields [m]."""
    shape = entry.shape
    fields: dict[str, Any] = {"name": entry.name, "type": shape.kind}
    if isinstance(shape, BoxSpec):
        fields.update(center=list(shape.origin.xyz), size=list(shape.size), rpy=list(shape.origin.rpy))
    elif isinstance(shape, CapsuleSpec):
        fields.update({"from": list(shape.start), "to": list(shape.end), "radius": shape.radius})
    else:
        fields.update(center=list(shape.center), radius=shape.radius)
    return fields


def obstacles(version: int, run_time: tuple[ObstacleSpec, ...], keep_out: tuple[ObstacleSpec, ...]) -> dict[str, Any]:
    """The ``obstacles`` result: the run-time set (what ``set_obstacles`` replaces), its version, the config's own."""
    return {
        "obstacles": [obstacle(o) for o in run_time],
        "version": version,
        "keep_out": [obstacle(o) for o in keep_out],
    }


def follow_status(status: FollowStatus) -> dict[str, Any]:
    """The ``follow`` result: whether it follows, the leader's port, the joints, counts, and why it ended."""
    return {
        "following": status.following,
        "leader_port": status.leader_port,
        "joints": list(status.joints),
        "setpoints": status.setpoints,
        "clamped": status.clamped,
        "refused": status.refused,
        "ended": status.ended,
        "stopped": status.stopped,
    }
