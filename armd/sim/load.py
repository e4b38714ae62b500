"""A small load model for the simulated arm: gravity on its links, and a gripper that stalls on an object.

Gravity: each joint's servos must hold the torque that gravity puts about the joint's axis,

    τ_i = a_i · Σ_k (c_k − o_i) × m_k g          over every mass k beyond joint i,

with a_i, o_i the joint's world axis and origin at the servos' present angles (the arm's own
forward kinematics), g = (0, 0, −9.81) m/s² in the base frame. The masses, until the arm
description carries them: every servo's own mass (``armd.dynamixel.models``) at its joint's
origin, and each link (joint origin to the next joint's origin, or to the tool) as
``LINK_KG_PER_M`` per metre of its length at its middle, plus the gripper servo at the tool.
A joint's servos share its torque equally; each feels it in its own direction (calibration).
The servo turns the torque into current through its torque constant (stall torque / stall
current), so Present Current shows the load, a joint loaded beyond its current limit stalls,
and sustained current near the limit raises Overload (``armd.sim.servo``).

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
from armd.kinematics.chain import Chain
from armd.sim.servo import SimServo
from armd.spec import ArmSpec

GRAVITY = np.array([0.0, 0.0, -9.81])
"""[m/s²] in the base frame (z up)."""
LINK_KG_PER_M = 0.25
"""Default mass of a link per metre of its length: aluminium brackets and cabling."""
REFRESH_S = 0.005
"""The torques are recomputed at most this often [s of simulated time]: gravity changes with the
pose, slowly next to the bus's packets, and the FK costs more than handling a packet."""


class ArmLoad:
    """Gravity torques and the gripper's object for the simulated servos of ``spec``."""

    def __init__(self, spec: ArmSpec, servos: Sequence[SimServo]) -> None:
        self.spec = spec
        self.chain = Chain(spec)
        by_id = {servo.id: servo for servo in servos}
        self._joint_servos = [[(s, by_id[s.id]) for s in joint.servos if s.id in by_id] for joint in spec.joints]
        self._gripper = None
        if spec.gripper is not None and spec.gripper.servo.id in by_id:
            self._gripper = (spec.gripper, by_id[spec.gripper.servo.id])
        masses = [sum(model_facts(s.model).mass_kg for s in joint.servos) for joint in spec.joints]
        self._servo_masses = np.array(masses)
        self._tool_mass = model_facts(spec.gripper.servo.model).mass_kg if spec.gripper is not None else 0.0
        self.object_width: float | None = None
        self._applied_at = -math.inf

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
        pose = self.chain.pose(q[None, :])
        axes, origins, tool = pose.joint_axes[0], pose.joint_origins[0], pose.position[0]
        ends = np.vstack([origins[1:], tool[None, :]])
        centres = np.vstack([(origins + ends) / 2.0, origins, tool[None, :]])
        lengths = np.linalg.norm(ends - origins, axis=1)
        masses = np.concatenate([LINK_KG_PER_M * lengths, self._servo_masses, [self._tool_mass]])
        owners = np.concatenate([np.arange(self.chain.dof), np.arange(self.chain.dof), [self.chain.dof]])
        torques = np.zeros(self.chain.dof)
        for i in range(self.chain.dof):
            if not self.chain.revolute[i]:
                continue
            beyond = owners >= i
            levers = centres[beyond] - origins[i]
            forces = masses[beyond, None] * GRAVITY
            torques[i] = axes[i] @ np.cross(levers, forces).sum(axis=0)
        return torques

    def apply(self, now: float) -> None:
        """Set every joint servo's ``load_torque`` from the arm's pose, if ``REFRESH_S`` has passed since."""
        if now - self._applied_at < REFRESH_S:
            return
        self._applied_at = now
        q = np.array([ticks_to_joint(servos[0][1].position, servos[0][0]) if servos else 0.0
                      for servos in self._joint_servos])
        torques = self.joint_torques(q)
        for torque, servos in zip(torques, self._joint_servos, strict=True):
            for servo_spec, servo in servos:
                servo.load_torque = servo_spec.direction * torque / len(servos)
