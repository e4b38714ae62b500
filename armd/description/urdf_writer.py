"""ArmSpec → URDF text, so an armd arm can be shown in any URDF viewer (RViz, urdf-viz, online viewers).

The URDF has one link per frame of the chain — the base, a link after each joint, the tool — with
the joints' origins, axes and limits exactly as in the spec (numbers written in full), so importing
it again with ``base=spec.base, tip=spec.tool.name`` gives the same FK. A mounting offset
(``base_origin``) becomes a fixed joint after the base. The visuals are plain cylinders: one along
each segment from a frame to the next, and a short, thicker one along each joint's axis. Collision
shapes become <collision> elements of their link: spheres and boxes as they are, a capsule (which
URDF lacks) as its cylinder and the two end spheres, whose union it is. A joint's ``inertial``
becomes the <inertial> of the link after it (a point mass: zero inertia tensor).
What URDF cannot say (acceleration limits, servos) is written as XML comments beside the joint.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import numpy as np

from armd.description.exact_text import exact_text
from armd.kinematics.transforms import matrix_to_rpy
from armd.spec import ArmSpec, BoxSpec, CapsuleSpec, Inertial, JointSpec, Origin, Shape

SEGMENT_RADIUS = 0.012  # m: the cylinders between frames, thin enough for a desktop arm
JOINT_RADIUS = 0.018  # m: the cylinder marking a joint's axis
JOINT_LENGTH = 0.04  # m: its length along the axis
MIN_SEGMENT = 1e-6  # m: frames closer than this get no cylinder between them
PARALLEL_SINE = 1e-12  # a direction this close to ±z needs no rotation axis
EFFORT = 0.0  # URDF requires an effort limit; armd knows none, and viewers ignore it
SEGMENT_COLOR = "0.62 0.64 0.68 1"
JOINT_COLOR = "0.95 0.55 0.15 1"
INDENT = "  "


def spec_to_urdf(spec: ArmSpec) -> str:
    """The URDF document of an arm: links, joints with limits, cylinder visuals, servo notes as comments."""
    names = _LinkNames(spec)
    lines = [
        '<?xml version="1.0"?>',
        _comment(
            f"{spec.name}: written by armd from {spec.source}; import with base={spec.base}, tip={spec.tool.name}"
        ),
        f"<robot name={quoteattr(spec.name)}>",
        f'{INDENT}<material name="armd_segment"><color rgba="{SEGMENT_COLOR}"/></material>',
        f'{INDENT}<material name="armd_joint"><color rgba="{JOINT_COLOR}"/></material>',
    ]
    first_origin = spec.joints[0].origin.xyz
    parent = spec.base
    if spec.base_origin != Origin():
        lines += _link(spec.base, spec.base_origin.xyz, shapes=_shapes(spec, spec.base))
        lines += _fixed_joint(f"{spec.base}_mount", spec.base, names.mount, spec.base_origin)
        parent = names.mount
    base_shapes = _shapes(spec, spec.base) if parent == spec.base else ()
    lines += _link(parent, first_origin, shapes=base_shapes)
    for index, joint in enumerate(spec.joints):
        child = names.after[index]
        following = spec.joints[index + 1].origin.xyz if index + 1 < spec.dof else spec.tool.origin.xyz
        lines += _moving_joint(joint, parent, child)
        lines += _link(child, following, joint.axis, shapes=_shapes(spec, joint.name), inertial=joint.inertial)
        parent = child
    lines += _fixed_joint(f"{spec.tool.name}_joint", parent, spec.tool.name, spec.tool.origin)
    lines += [*_link(spec.tool.name, (0.0, 0.0, 0.0), shapes=_shapes(spec, spec.tool.name)), "</robot>", ""]
    return "\n".join(lines)


class _LinkNames:
    """Unique link names: the base, its mount (if any), one after each joint, and the tool."""

    def __init__(self, spec: ArmSpec) -> None:
        taken = {spec.base, spec.tool.name}
        self.mount = self._unique(f"{spec.base}_mount", taken)
        self.after = [self._unique(f"{joint.name}_link", taken) for joint in spec.joints]

    @staticmethod
    def _unique(name: str, taken: set[str]) -> str:
        """``name``, or ``name_2``, ``name_3``, ... if taken; the result is then taken too."""
        candidate, number = name, 1
        while candidate in taken:
            number += 1
            candidate = f"{name}_{number}"
        taken.add(candidate)
        return candidate


def _moving_joint(joint: JointSpec, parent: str, child: str) -> list[str]:
    """A revolute or prismatic joint with its limits, and comments on what URDF cannot hold."""
    limits = joint.limits
    unit = "m/s²" if joint.type == "prismatic" else "rad/s²"
    notes = [f"acceleration limit {exact_text(limits.acceleration)} {unit}"]
    for servo in joint.servos:
        role = "servo" if servo.follows is None else f"shadow servo (follows id {servo.follows})"
        notes.append(
            f"{role} id {servo.id}, {servo.model}, offset {exact_text(servo.offset)} rad, direction {servo.direction}"
        )
    return [
        f"{INDENT}<joint name={quoteattr(joint.name)} type={quoteattr(joint.type)}>",
        f"{INDENT * 2}{_comment('; '.join(notes))}",
        f"{INDENT * 2}<parent link={quoteattr(parent)}/>",
        f"{INDENT * 2}<child link={quoteattr(child)}/>",
        f"{INDENT * 2}{_origin(joint.origin)}",
        f'{INDENT * 2}<axis xyz="{_vector(joint.axis)}"/>',
        f'{INDENT * 2}<limit lower="{exact_text(limits.lower)}" upper="{exact_text(limits.upper)}" '
        f'velocity="{exact_text(limits.velocity)}" effort="{exact_text(EFFORT)}"/>',
        f"{INDENT}</joint>",
    ]


def _fixed_joint(name: str, parent: str, child: str, origin: Origin) -> list[str]:
    """A fixed joint placing ``child`` at ``origin`` in ``parent``."""
    return [
        f'{INDENT}<joint name={quoteattr(name)} type="fixed">',
        f"{INDENT * 2}<parent link={quoteattr(parent)}/>",
        f"{INDENT * 2}<child link={quoteattr(child)}/>",
        f"{INDENT * 2}{_origin(origin)}",
        f"{INDENT}</joint>",
    ]


def _shapes(spec: ArmSpec, body: str) -> tuple[Shape, ...]:
    """The collision shapes of one body of the arm (none when it has none)."""
    return spec.collision.shapes.get(body, ())


def _link(
    name: str,
    towards: tuple[float, float, float],
    axis: tuple[float, float, float] | None = None,
    shapes: tuple[Shape, ...] = (),
    inertial: Inertial | None = None,
) -> list[str]:
    """A link whose visuals are a cylinder to the next frame at ``towards`` and one along a joint ``axis``.

    ``inertial`` becomes its <inertial>: a point mass, so the inertia tensor is written as zero.
    """
    elements = [] if inertial is None else _inertial(inertial)
    if axis is not None:
        elements.append(_cylinder(np.zeros(3), np.asarray(axis, dtype=float), JOINT_LENGTH, JOINT_RADIUS, "armd_joint"))
    offset = np.asarray(towards, dtype=float)
    length = float(np.linalg.norm(offset))
    if length > MIN_SEGMENT:
        elements.append(_cylinder(offset / 2.0, offset, length, SEGMENT_RADIUS, "armd_segment"))
    elements += [element for shape in shapes for element in _collision(shape)]
    if not elements:
        return [f"{INDENT}<link name={quoteattr(name)}/>"]
    return [f"{INDENT}<link name={quoteattr(name)}>", *elements, f"{INDENT}</link>"]


def _inertial(inertial: Inertial) -> list[str]:
    """The <inertial> element of a point mass at the centre of mass."""
    return [
        f"{INDENT * 2}<inertial>",
        f'{INDENT * 3}<origin xyz="{_vector(inertial.com)}" rpy="0 0 0"/>',
        f'{INDENT * 3}<mass value="{exact_text(inertial.mass)}"/>',
        f'{INDENT * 3}<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>',
        f"{INDENT * 2}</inertial>",
    ]


def _along(centre: np.ndarray, direction: np.ndarray) -> str:
    """The <origin> of a cylinder centred at ``centre`` with its axis along ``direction``."""
    rpy = matrix_to_rpy(_z_onto(direction / np.linalg.norm(direction)))
    return _origin(Origin(tuple(float(c) for c in centre), rpy))  # type: ignore[arg-type]


def _cylinder_geometry(length: float, radius: float) -> str:
    """A <geometry> cylinder."""
    return f'<geometry><cylinder radius="{exact_text(radius)}" length="{exact_text(length)}"/></geometry>'


def _cylinder(centre: np.ndarray, direction: np.ndarray, length: float, radius: float, material: str) -> str:
    """One <visual> cylinder centred at ``centre`` with its axis along ``direction``."""
    geometry = _cylinder_geometry(length, radius)
    return f'{INDENT * 2}<visual>{_along(centre, direction)}{geometry}<material name="{material}"/></visual>'


def _collision(shape: Shape) -> list[str]:
    """The <collision> elements of one shape (a capsule: its cylinder and its two end spheres)."""
    if isinstance(shape, BoxSpec):
        size = f'<geometry><box size="{_vector(shape.size)}"/></geometry>'
        return [f"{INDENT * 2}<collision>{_origin(shape.origin)}{size}</collision>"]
    if isinstance(shape, CapsuleSpec):
        start, end = np.asarray(shape.start, dtype=float), np.asarray(shape.end, dtype=float)
        ends = [shape.start, shape.end]
        length = float(np.linalg.norm(end - start))
    else:
        ends, length = [shape.center], 0.0
    elements = [
        f"{INDENT * 2}<collision>{_origin(Origin(point))}"
        f'<geometry><sphere radius="{exact_text(shape.radius)}"/></geometry></collision>'
        for point in (ends if length > 0.0 else ends[:1])
    ]
    if length > 0.0:
        cylinder = _cylinder_geometry(length, shape.radius)
        elements.insert(0, f"{INDENT * 2}{_comment('armd capsule: this cylinder and the two spheres after it')}")
        elements.insert(1, f"{INDENT * 2}<collision>{_along((start + end) / 2.0, end - start)}{cylinder}</collision>")
    return elements


def _z_onto(direction: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis (a URDF cylinder's axis) onto the unit vector ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    cross = np.cross(z, direction)
    sine, cosine = float(np.linalg.norm(cross)), float(direction @ z)
    if sine < PARALLEL_SINE:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    k = cross / sine
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    angle = math.atan2(sine, cosine)
    return np.eye(3) + math.sin(angle) * skew + (1.0 - math.cos(angle)) * skew @ skew


def _origin(origin: Origin) -> str:
    """An <origin> element with every digit of the numbers."""
    return f'<origin xyz="{_vector(origin.xyz)}" rpy="{_vector(origin.rpy)}"/>'


def _vector(values: tuple[float, ...]) -> str:
    """Numbers separated by spaces, each written in full."""
    return " ".join(exact_text(v) for v in values)


def _comment(text: str) -> str:
    """An XML comment; ``--`` may not appear inside one, so it is broken up."""
    return f"<!-- {text.replace('--', '- -')} -->"
