"""A small load model for the simulated arm: gravity on its links, and a gripper that stalls on an object.

Gravity: each joint's servos must hold the torque that gravity puts about the joint's axis,

    τ_i = a_i · Σ_k (c_k − o_i) × m_k g = a_i · ((S_i − M_i o_i) × g)     over every mass k beyond joint i,

with a_i, o_i the joint's world axis and origin at the servos' present angles (the arm's own
forward kinematics), g = (0, 0, −9.81) m/s² in the base frame, M_i the mass beyond joint i and
S_i its first moment Σ m_k c_k (so one pass from the tool inward serves every joint). Each link
(the body a joint moves, up to the next joint) is one mass at one point of the joint's frame:
its ``inertial`` (mass and centre of mass, from the config or URDF ``<inertial>``) where the
description gives it, else the defaults: the joint's servos' own masses (``armd.dynamixel.models``)
at its origin, plus ``LINK_KG_PER_M`` per metre of the link's length (to the next joint's origin,
or to the tool) at its middle. The gripper servo's mass sits at the tool either way. A joint's
servos share its torque equally; each feels it in its own direction (calibration). The servo
turns the torque into current through its torque constant (stall torque / stall current), so
Present Current shows the load, a joint loaded beyond its current limit stalls, and sustained
current near the limit raises Overload (``armd.sim.servo``).

The torques are recomputed at most every ``REFRESH_S`` of simulated time, and only when a joint
has moved (an arm standing still costs nothing), by a walk of the chain on plain floats: for one
pose NumPy's per-call overhead would cost several times the arithmetic.

Gripper: ``place_object(width)`` puts an object of that width [m] between the fingers; the
gripper servo then cannot close past the angle of that width (the gripper's linear width ↔
angle map), so closing on it stalls there with its current at the limit: the grasp shows as
Present Current, and, held long enough at the limit, as Overload.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from armd.dynamixel.models import model_facts
from armd.dynamixel.units import joint_to_ticks, ticks_to_joint
from armd.kinematics.transforms import transform
from armd.sim.servo import SimServo
from armd.spec import ArmSpec, JointSpec

GRAVITY = np.array([0.0, 0.0, -9.81])
"""[m/s²] in the base frame (z up)."""
LINK_KG_PER_M = 0.25
"""Default mass of a link per metre of its length: aluminium brackets and cabling."""
REFRESH_S = 0.005
"""The torques are recomputed at most this often [s of simulated time]: gravity changes with the
pose, slowly next to the bus's packets, and the FK costs more than handling a packet."""


def link_masses(spec: ArmSpec) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's link as (mass [kg] (dof,), first moment Σ m·c [kg·m] (dof, 3) in the joint's frame).

    The gripper servo's mass at the tool is counted in the last joint's link.
    """
    masses = np.zeros(spec.dof)
    moments = np.zeros((spec.dof, 3))
    for i, joint in enumerate(spec.joints):
        end = spec.joints[i + 1].origin.xyz if i + 1 < spec.dof else spec.tool.origin.xyz
        masses[i], moments[i] = _link_mass(joint, np.asarray(end, dtype=float))
    if spec.gripper is not None and spec.dof:
        gripper_kg = model_facts(spec.gripper.servo.model).mass_kg
        masses[-1] += gripper_kg
        moments[-1] += gripper_kg * np.asarray(spec.tool.origin.xyz, dtype=float)
    return masses, moments


def _link_mass(joint: JointSpec, end: np.ndarray) -> tuple[float, np.ndarray]:
    """(mass, first moment in the joint's frame) of the link ``joint`` moves, whose far end is at ``end``."""
    if joint.inertial is not None:
        return joint.inertial.mass, joint.inertial.mass * np.asarray(joint.inertial.com, dtype=float)
    servos_kg = sum(model_facts(s.model).mass_kg for s in joint.servos)
    bracket_kg = LINK_KG_PER_M * float(np.linalg.norm(end))
    return servos_kg + bracket_kg, bracket_kg * end / 2.0


class ArmLoad:
    """Gravity torques and the gripper's object for the simulated servos of ``spec``."""

    def __init__(self, spec: ArmSpec, servos: Sequence[SimServo]) -> None:
        self.spec = spec
        by_id = {servo.id: servo for servo in servos}
        self._joint_servos = [[(s, by_id[s.id]) for s in joint.servos if s.id in by_id] for joint in spec.joints]
        self._gripper = None
        if spec.gripper is not None and spec.gripper.servo.id in by_id:
            self._gripper = (spec.gripper, by_id[spec.gripper.servo.id])
        masses, moments = link_masses(spec)
        self._links = [(float(m), *(float(v) for v in h)) for m, h in zip(masses, moments, strict=True)]
        self._beyond = [float(m) for m in np.cumsum(masses[::-1])[::-1]]
        """The mass beyond each joint (its own link's included)."""
        self._base = _rotation_and_position(transform(spec.base_origin.xyz, spec.base_origin.rpy))
        self._joints = [
            (*_rotation_and_position(transform(j.origin.xyz, j.origin.rpy)), _unit(j.axis), j.type == "revolute")
            for j in spec.joints
        ]
        self.object_width: float | None = None
        self._applied_at = -math.inf
        self._applied_q: list[float] | None = None

    def place_object(self, width: float | None) -> None:
        """Put an object of ``width`` [m] between the gripper's fingers (None takes it away)."""
        if self._gripper is None:
            raise ValueError(f"{self.spec.name} has no gripper to hold an object")
        if width is not None and width <= 0.0:
            raise ValueError(f"an object's width must be positive, got {width} m")
        self.object_width = width
        gripper, servo = self._gripper
        if width is None:
            servo.obstacle = None
            return
        span = gripper.open_width - gripper.closed_width
        fraction = (width - gripper.closed_width) / span
        angle = gripper.closed_angle + fraction * (gripper.open_angle - gripper.closed_angle)
        closing = np.sign(joint_to_ticks(gripper.closed_angle, gripper.servo) - joint_to_ticks(angle, gripper.servo))
        servo.obstacle = (float(joint_to_ticks(angle, gripper.servo)), int(closing))

    def joint_torques(self, q: np.ndarray) -> np.ndarray:
        """The torque gravity puts about each joint's axis at ``q`` [N·m] (dof,)."""
        gx, gy, gz = (float(v) for v in GRAVITY)
        frames = self._frames([float(v) for v in q])
        torques = [0.0] * len(frames)
        sx = sy = sz = 0.0  # first moment of the masses beyond the joint [kg·m], world frame
        for i in range(len(frames) - 1, -1, -1):
            (r00, r01, r02, r10, r11, r12, r20, r21, r22), (px, py, pz), (ax, ay, az) = frames[i]
            mass, hx, hy, hz = self._links[i]
            sx += mass * px + r00 * hx + r01 * hy + r02 * hz
            sy += mass * py + r10 * hx + r11 * hy + r12 * hz
            sz += mass * pz + r20 * hx + r21 * hy + r22 * hz
            if not self._joints[i][3]:
                continue
            beyond = self._beyond[i]
            lx, ly, lz = sx - beyond * px, sy - beyond * py, sz - beyond * pz
            torques[i] = ax * (ly * gz - lz * gy) + ay * (lz * gx - lx * gz) + az * (lx * gy - ly * gx)
        return np.array(torques)

    def _frames(self, q: list[float]) -> list[tuple[Rotation, Vector, Vector]]:
        """Each joint's world frame after its motion at ``q``: (rotation, origin, world axis)."""
        rotation, (px, py, pz) = self._base
        frames = []
        for (constant, (ox, oy, oz), axis, revolute), value in zip(self._joints, q, strict=True):
            px, py, pz = _turn(rotation, (ox, oy, oz), (px, py, pz))
            rotation = _product(rotation, constant)
            if revolute:
                rotation = _product(rotation, _rodrigues(axis, value))
            world_axis = _turn(rotation, axis, (0.0, 0.0, 0.0))
            if not revolute:
                px, py, pz = px + world_axis[0] * value, py + world_axis[1] * value, pz + world_axis[2] * value
            frames.append((rotation, (px, py, pz), world_axis))
        return frames

    def apply(self, now: float) -> None:
        """Set every joint servo's ``load_torque`` from the pose, if ``REFRESH_S`` has passed and a joint moved."""
        if now - self._applied_at < REFRESH_S:
            return
        self._applied_at = now
        q = [ticks_to_joint(servos[0][1].position, servos[0][0]) if servos else 0.0 for servos in self._joint_servos]
        if q == self._applied_q:
            return
        self._applied_q = q
        torques = self.joint_torques(np.array(q))
        for torque, servos in zip(torques, self._joint_servos, strict=True):
            for servo_spec, servo in servos:
                servo.load_torque = servo_spec.direction * float(torque) / len(servos)


Rotation = tuple[float, float, float, float, float, float, float, float, float]
"""A 3×3 rotation as nine floats, row by row."""
Vector = tuple[float, float, float]


def _rotation_and_position(matrix: np.ndarray) -> tuple[Rotation, Vector]:
    """A 4×4 homogeneous transform as (rotation, translation) floats."""
    r = [float(v) for v in matrix[:3, :3].ravel()]
    return (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]), (
        float(matrix[0, 3]), float(matrix[1, 3]), float(matrix[2, 3]))


def _unit(axis: tuple[float, float, float]) -> Vector:
    """``axis`` scaled to length 1."""
    x, y, z = (float(v) for v in np.asarray(axis, dtype=float) / np.linalg.norm(axis))
    return x, y, z


def _turn(r: Rotation, v: Vector, plus: Vector) -> Vector:
    """``plus + r · v``."""
    x, y, z = v
    return (plus[0] + r[0] * x + r[1] * y + r[2] * z,
            plus[1] + r[3] * x + r[4] * y + r[5] * z,
            plus[2] + r[6] * x + r[7] * y + r[8] * z)


def _product(a: Rotation, b: Rotation) -> Rotation:
    """The product ``a · b`` of two rotations."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return (a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21, a00 * b02 + a01 * b12 + a02 * b22,
            a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21, a10 * b02 + a11 * b12 + a12 * b22,
            a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21, a20 * b02 + a21 * b12 + a22 * b22)


def _rodrigues(axis: Vector, angle: float) -> Rotation:
    """The rotation by ``angle`` about the unit ``axis``: I + sin K + (1 − cos) K²."""
    x, y, z = axis
    s, c = math.sin(angle), math.cos(angle)
    v = 1.0 - c
    return (c + v * x * x, v * x * y - s * z, v * x * z + s * y,
            v * x * y + s * z, c + v * y * y, v * y * z - s * x,
            v * x * z - s * y, v * y * z + s * x, c + v * z * z)
