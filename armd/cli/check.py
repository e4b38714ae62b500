"""The human summary ``armd check CONFIG`` prints for a valid arm description, and its collision report."""

from __future__ import annotations

import math

from armd.collision.contact_survey import SAMPLED_POSES, pair_names, pose_collision, survey_contacts
from armd.collision.model import CollisionModel
from armd.dynamixel.control_table import BAUD_RATES as BAUD_REGISTER
from armd.spec import ArmSpec, JointSpec, ServoSpec

BAUD_RATES = tuple(BAUD_REGISTER.values())
"""Every baud rate a config accepts."""

_HEADER = ("joint", "type", "lower", "upper", "max speed", "servos")


def approximate_reach(spec: ArmSpec) -> float:
    """Sum of the link offsets from the first joint to the tool [m]: an upper bound on reach."""
    offsets = [joint.origin.xyz for joint in spec.joints[1:]] + [spec.tool.origin.xyz]
    return sum(math.dist(xyz, (0.0, 0.0, 0.0)) for xyz in offsets)


def _servo_text(servo: ServoSpec) -> str:
    """``id model``, marked when mounted reversed (direction -1)."""
    reversed_mark = " reversed" if servo.direction < 0 else ""
    return f"{servo.id} {servo.model}{reversed_mark}"


def _joint_row(joint: JointSpec) -> tuple[str, ...]:
    """One table row: limits in degrees (revolute) or metres (prismatic), servo ids and models."""
    if joint.type == "prismatic":
        lower, upper = f"{joint.limits.lower:.3f} m", f"{joint.limits.upper:.3f} m"
        speed = f"{joint.limits.velocity:.3g} m/s"
    else:
        lower = f"{math.degrees(joint.limits.lower):.1f}°"
        upper = f"{math.degrees(joint.limits.upper):.1f}°"
        speed = f"{math.degrees(joint.limits.velocity):.0f}°/s"
    if not joint.servos:
        return (joint.name, joint.type, lower, upper, speed, "none (fk/ik only)")
    primary, *shadows = joint.servos
    servos = _servo_text(primary)
    if shadows:
        servos += " + shadow " + ", ".join(_servo_text(s) for s in shadows)
    return (joint.name, joint.type, lower, upper, speed, servos)


def _table(rows: list[tuple[str, ...]]) -> list[str]:
    """Rows as left-aligned text columns (numbers right-aligned)."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    numeric = {2, 3, 4}
    lines = []
    for row in rows:
        cells = [
            cell.rjust(w) if i in numeric else cell.ljust(w)
            for i, (cell, w) in enumerate(zip(row, widths, strict=True))
        ]
        lines.append("  ".join(cells).rstrip())
    return lines


def summarize(spec: ArmSpec) -> str:
    """A few lines a person reads to check a config: dof, joints, servos, poses, reach, bus."""
    lines = [
        f"{spec.name}: {spec.dof} DOF, from {spec.source}",
        f"base frame {spec.base!r}, tool frame {spec.tool.name!r} approaching along "
        f"{tuple(round(v, 3) for v in spec.tool.approach)}",
        "",
        *_table([_HEADER] + [_joint_row(joint) for joint in spec.joints]),
        "",
    ]
    if spec.gripper is not None:
        g = spec.gripper
        lines.append(
            f"gripper: servo {_servo_text(g.servo)}, width {g.closed_width * 1000:.0f}-"
            f"{g.open_width * 1000:.0f} mm"
        )
    lines.append("poses: " + ", ".join(["rest", *spec.poses]))
    lines.append(
        f"approximate reach: {approximate_reach(spec):.3f} m from the first joint "
        "(sum of the link offsets: an upper bound)"
    )
    lines.append(
        f"bus: {spec.bus.port} at {spec.bus.baudrate} baud, protocol {spec.bus.protocol:g}"
    )
    lines += _loop_rate_lines(spec)
    return "\n".join(lines)


def _loop_rate_lines(spec: ArmSpec) -> list[str]:
    """Which control rates each baud rate's wire carries, and whether the configured rate fits."""
    from armd.errors import ConfigError
    from armd.hal.bus_budget import cycle_bytes, max_loop_hz
    from armd.hal.sdk import SDK_BAUD_MAX

    try:
        size = cycle_bytes(spec)
    except ConfigError:
        return []  # the HAL refuses this config; it says why when the service starts
    rate = spec.controller.rate_hz
    lines = [f"control loop at {rate:g} Hz; one cycle is {size} bytes on the wire, so a baud rate carries "
             "(wire time alone; a USB adapter adds its latency to every read):"]
    for baud in BAUD_RATES:
        limit = max_loop_hz(spec, baud)
        verdict = "ok" if rate <= limit else "too slow for the configured rate"
        if baud > SDK_BAUD_MAX:
            verdict = "dynamixel-sdk cannot open this rate"
        mark = "  <- configured" if baud == spec.bus.baudrate else ""
        lines.append(f"  {baud:>9} baud: up to {limit:7.0f} Hz  {verdict}{mark}")
    return lines


def colliding_poses(spec: ArmSpec, model: CollisionModel) -> list[str]:
    """A sentence for each of the rest and named poses that comes closer than the margin."""
    named = {"rest pose": spec.rest, **{f"pose {name!r}": q for name, q in spec.poses.items()}}
    problems = []
    for label, q in named.items():
        collision = pose_collision(model, q) if q else None
        if collision is not None:
            problems.append(f"{spec.source}: {label} collides: {collision}")
    return problems


def collision_summary(spec: ArmSpec, model: CollisionModel) -> str:
    """Which checked pairs touch in every sampled pose (allow them?) and which in none."""
    if not model.pairs:
        return "collision: no shapes configured, nothing is checked"
    survey = survey_contacts(model)
    return "\n".join([
        f"collision: {len(model.pairs)} pairs checked over {SAMPLED_POSES} sampled poses "
        f"(margin {model.margin * 1000:g} mm)",
        f"  always in contact (candidates for collision.allow): {pair_names(survey.always)}",
        f"  never in contact: {pair_names(survey.never)}",
    ])
