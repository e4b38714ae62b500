"""ArmSpec → a commented YAML config in armd's format, as ``armd urdf2yaml`` writes it for the user to finish.

It writes the arm's sections — name, base, joints (with servos where the spec has them), tool,
rest and named poses — with every number in full (so the FK of the file equals the spec's), and
comments where the caller has something to say. A joint without a servo gets a commented-out
servo line marked ``TODO servo``: armd cannot drive that joint until the user fills it in, and a
guessed bus id could move the wrong servo. IK, gripper and bus settings are not written: their
defaults apply, and the bus defaults are shown in a comment.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence

from armd.description.exact_text import exact_text
from armd.spec import (
    DEFAULT_COLLISION_MARGIN,
    ArmSpec,
    BusSpec,
    CapsuleSpec,
    CollisionSpec,
    JointSpec,
    Origin,
    ServoSpec,
    Shape,
    SphereSpec,
)

TODO_SERVO = "TODO servo"
DEFAULT_SERVO_MODEL = "XM430-W350"  # the servo of the OpenMANIPULATOR-X and many Dynamixel builds
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_./-]*")
_YAML_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null", "~"}  # plain words YAML 1.1 reads as values


def spec_to_yaml(
    spec: ArmSpec,
    *,
    header: Sequence[str] = (),
    joint_notes: Mapping[str, Sequence[str]] | None = None,
    tool_notes: Sequence[str] = (),
    allow_notes: Sequence[str] = (),
) -> str:
    """The YAML text of an arm; ``header`` lines open the file as comments, notes go beside their section
    (``allow_notes`` above ``collision.allow``)."""
    joint_notes = joint_notes or {}
    lines = [*_comments(header, ""), *([""] if header else []), f"name: {_text(spec.name)}"]
    shapes = spec.collision.shapes
    base = [("name", _text(spec.base)), ("origin", _origin(spec.base_origin))]
    lines += [*_section("base", base, shapes.get(spec.base, ())), "", "joints:"]
    for joint in spec.joints:
        lines += [*_joint(joint, joint_notes.get(joint.name, ())), *_collision(shapes.get(joint.name, ()), "    ")]
    lines += ["", *_comments(tool_notes, "")]
    tool = [
        ("name", _text(spec.tool.name)),
        ("origin", _origin(spec.tool.origin)),
        ("approach", _vector(spec.tool.approach)),
    ]
    lines += _section("tool", tool, shapes.get(spec.tool.name, ()))
    lines += ["", f"rest: {_pose(spec, spec.rest)}"]
    if spec.poses:
        lines += ["", "poses:", *(f"  {_text(name)}: {_pose(spec, q)}" for name, q in spec.poses.items())]
    lines += _collision_settings(spec.collision, allow_notes)
    bus = BusSpec()
    lines += ["", f"# bus: {{port: {bus.port}, baudrate: {bus.baudrate}, protocol: {exact_text(bus.protocol)}}}"]
    return "\n".join(lines) + "\n"


def _joint(joint: JointSpec, notes: Sequence[str]) -> list[str]:
    """One joint's list item, its notes as comments above it."""
    limits = joint.limits
    limit_text = ", ".join(
        f"{key}: {exact_text(value)}"
        for key, value in (
            ("lower", limits.lower),
            ("upper", limits.upper),
            ("velocity", limits.velocity),
            ("acceleration", limits.acceleration),
        )
    )
    lines = [
        *_comments(notes, "  "),
        f"  - name: {_text(joint.name)}",
        f"    type: {joint.type}",
        f"    origin: {_origin(joint.origin)}",
        f"    axis: {_vector(joint.axis)}",
        f"    limits: {{{limit_text}}}",
    ]
    if joint.comfort is not None:
        lower, upper = exact_text(joint.comfort.lower), exact_text(joint.comfort.upper)
        lines.append(f"    comfort: {{lower: {lower}, upper: {upper}}}")
    if joint.inertial is not None:
        lines.append(f"    inertial: {{mass: {exact_text(joint.inertial.mass)}, com: {_vector(joint.inertial.com)}}}")
    primary = [s for s in joint.servos if s.follows is None]
    shadows = [s for s in joint.servos if s.follows is not None]
    if not primary:
        return [
            *lines,
            f"    # {TODO_SERVO}: this joint's servo (bus id, model, offset = servo angle at joint zero,",
            "    # direction = 1 or -1), then remove the '# ' below; armd drives no servo until it is set.",
            f"    # servo: {{id: ?, model: {DEFAULT_SERVO_MODEL}, offset: 0deg, direction: 1}}",
        ]
    lines.append(f"    servo: {_servo(primary[0])}")
    if shadows:
        lines.append(f"    shadows: [{', '.join(_servo(s) for s in shadows)}]")
    return lines


def _section(key: str, fields: Sequence[tuple[str, str]], shapes: Sequence[Shape]) -> list[str]:
    """A top-level section: one flow mapping, or a block when it has collision shapes to list."""
    if not shapes:
        return [f"{key}: {{{', '.join(f'{name}: {value}' for name, value in fields)}}}"]
    return [f"{key}:", *(f"  {name}: {value}" for name, value in fields), *_collision(shapes, "  ")]


def _collision(shapes: Sequence[Shape], indent: str) -> list[str]:
    """A ``collision:`` list of shapes, each a flow mapping as the reader takes it."""
    if not shapes:
        return []
    items = []
    for shape in shapes:
        if isinstance(shape, CapsuleSpec):
            ends = f"from: {_vector(shape.start)}, to: {_vector(shape.end)}"
            text = f"type: capsule, {ends}, radius: {exact_text(shape.radius)}"
        elif isinstance(shape, SphereSpec):
            text = f"type: sphere, center: {_vector(shape.center)}, radius: {exact_text(shape.radius)}"
        else:
            placed = f"center: {_vector(shape.origin.xyz)}, rpy: {_vector(shape.origin.rpy)}"
            text = f"type: box, {placed}, size: {_vector(shape.size)}"
        items.append(f"{indent}  - {{{text}}}")
    return [f"{indent}collision:", *items]


def _collision_settings(collision: CollisionSpec, allow_notes: Sequence[str]) -> list[str]:
    """The top-level ``collision:`` section (margin when not the default, allowed pairs), or nothing."""
    lines = []
    if collision.margin != DEFAULT_COLLISION_MARGIN:
        lines.append(f"  margin: {exact_text(collision.margin)}")
    if collision.allow:
        pairs = (f"    - [{_text(a)}, {_text(b)}]" for a, b in collision.allow)
        lines += [*_comments(allow_notes, "  "), "  allow:", *pairs]
    return ["", "collision:", *lines] if lines else []


def _servo(servo: ServoSpec) -> str:
    """A servo's flow mapping: id, model, offset [rad], direction."""
    offset = exact_text(servo.offset)
    return f"{{id: {servo.id}, model: {_text(servo.model)}, offset: {offset}, direction: {servo.direction}}}"


def _pose(spec: ArmSpec, q: Sequence[float]) -> str:
    """A pose as a flow mapping of joint name → value, in joint order."""
    return "{" + ", ".join(f"{_text(name)}: {exact_text(v)}" for name, v in zip(spec.joint_names, q, strict=True)) + "}"


def _origin(origin: Origin) -> str:
    """An origin's flow mapping, numbers in full."""
    return f"{{xyz: {_vector(origin.xyz)}, rpy: {_vector(origin.rpy)}}}"


def _vector(values: Iterable[float]) -> str:
    """A flow sequence of numbers in full."""
    return "[" + ", ".join(exact_text(v) for v in values) + "]"


def _text(value: str) -> str:
    """A string as a YAML scalar: plain when that reads back as the same string, else double-quoted."""
    if _PLAIN.fullmatch(value) and value.lower() not in _YAML_WORDS:
        return value
    return json.dumps(value)


def _comments(lines: Iterable[str], indent: str) -> list[str]:
    """Comment lines; an empty line gives a bare ``#``."""
    return [f"{indent}# {line}".rstrip() for text in lines for line in (text.splitlines() or [""])]
