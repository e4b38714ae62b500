"""Closed-form IK for a yaw, two parallel pitches and a spherical wrist (the 6-DOF WidowX/ViperX family).

The 6-DOF WidowX/ViperX family (the bundled wx250s) is such an arm: joint 1 turns about a
vertical axis, joints 2 and 3 about parallel axes across it, with the shoulder, elbow and wrist
centre in one plane through the yaw axis; the axes of joints 4, 5 and 6 meet in one point, the
wrist centre W. Then a full pose splits in two small problems:

* W is fixed in the tool frame, so the target gives it: W = p + R w_tool. The yaw points the arm's
  plane at W (or away from it, reaching over backwards: two branches), and in that plane the
  shoulder and elbow are a two-link arm with two elbow branches (the law of cosines, written
  with complex numbers: a pitch rotation is a multiplication by e^{iθ}).
* The wrist's three rotations must make up what the first three leave: Q = (E₁E₂E₃)ᵀ R R₀ᵀ =
  E₄E₅E₆ (product of exponentials, each E_i a rotation about joint i's axis at the zero pose).
  Paden–Kahan subproblems solve it: two branches for joints 4 and 5 (from where the sixth axis
  must point), then joint 6.

``detect_spherical`` says from the chain's axes and offsets (at GEOMETRY_TOLERANCE) whether an
arm qualifies; ``armd.ik.closed_form.choice`` picks among the branches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armd.ik.closed_form.geometry import (
    GEOMETRY_TOLERANCE,
    ArmPlane,
    Rotation,
    Vector,
    apply,
    cross,
    dot,
    line_distance,
    parallel,
    turn_angle,
    turned_back,
    two_link,
    vector,
)
from armd.ik.closed_form.solutions import Solutions
from armd.ik.target import POSE, Target
from armd.kinematics.chain import Chain


@dataclass(frozen=True)
class SphericalWrist:
    """The skeleton's constants, from the chain at the zero pose (see the module doc)."""

    axes: tuple[Vector, ...]  # the six joint axes at the zero pose, base frame
    plane: ArmPlane  # the arm's plane at the zero pose
    shoulder: complex  # the shoulder point in the plane, x − i z from the plane's base
    upper_arm: complex  # shoulder → elbow in the plane
    forearm: complex  # elbow → wrist centre in the plane
    elbow_sign: float  # +1 when joint 3 turns the same way as joint 2 about the pitch axis, else −1
    wrist_in_tool: Vector  # W in the tool frame
    tool_rotation: np.ndarray  # the tool's rotation at the zero pose, R₀
    roll_reference: Vector  # a unit vector across the sixth axis, to read its angle by

    def solutions(self, target: Target, seed: list[float]) -> Solutions | None:
        """Every branch of a full pose; None for the other target kinds (the numerical path)."""
        if target.kind != POSE:
            return None
        assert target.rotation is not None  # a POSE target has one
        return Solutions(self.branches(target.position, target.rotation, seed))

    def branches(self, position: np.ndarray, rotation: np.ndarray, seed: list[float]) -> list[list[float]]:
        """Every solution (up to 8) of the pose, angles in (−π, π]; singular joints take the seed's value."""
        a1, a2, a6 = self.axes[0], self.axes[1], self.axes[5]
        total: Rotation = tuple((rotation @ self.tool_rotation.T).ravel().tolist())
        px, py, pz = position.tolist()
        tx, ty, tz = apply(tuple(rotation.ravel().tolist()), self.wrist_in_tool)
        sixth, reference = apply(total, a6), apply(total, self.roll_reference)  # R R₀ᵀ of both
        solutions: list[list[float]] = []
        for q1, point in self.plane.yaws((px + tx, py + ty, pz + tz), seed[0]):
            sixth_yawed, reference_yawed = turned_back(a1, q1, sixth), turned_back(a1, q1, reference)
            for q2, q3 in two_link(self.upper_arm, self.forearm, point - self.shoulder, self.elbow_sign):
                # E₂E₃ is one rotation about the pitch axis, by q2 + q3 (q2 − q3 when joint 3's axis is reversed).
                pitch = q2 + self.elbow_sign * q3
                pointing, wanted = turned_back(a2, pitch, sixth_yawed), turned_back(a2, pitch, reference_yawed)
                solutions.extend([q1, q2, q3, *wrist] for wrist in self._wrist(pointing, wanted, seed))
        return solutions

    def _wrist(self, pointing: Vector, wanted: Vector, seed: list[float]) -> list[tuple[float, float, float]]:
        """The wrist's branches (q4, q5, q6) with E₄E₅E₆ a6 = ``pointing`` and E₄E₅E₆ r = ``wanted``
        (r the roll reference): Q = (E₁E₂E₃)ᵀ R R₀ᵀ applied to both."""
        _, _, _, a4, a5, a6 = self.axes
        normal = cross(a4, a5)
        gram, sixth = dot(a4, a5), dot(a5, a6)
        along = dot(a4, pointing)
        determinant = 1.0 - gram * gram
        alpha = (along - gram * sixth) / determinant
        beta = (sixth - gram * along) / determinant
        squared = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * gram) / dot(normal, normal)
        if squared < -GEOMETRY_TOLERANCE:
            return []
        gamma = math.sqrt(max(0.0, squared))
        reference = self.roll_reference
        found = []
        for sign in (1.0, -1.0) if gamma > 0.0 else (1.0,):
            g = sign * gamma
            middle = (  # E₅ a6 = E₄ᵀ pointing
                alpha * a4[0] + beta * a5[0] + g * normal[0],
                alpha * a4[1] + beta * a5[1] + g * normal[1],
                alpha * a4[2] + beta * a5[2] + g * normal[2],
            )
            q4 = turn_angle(a4, middle, pointing, seed[3])
            q5 = turn_angle(a5, a6, middle, seed[4])
            # E₆ r = (E₄E₅)ᵀ E₄E₅E₆ r for the reference r across the sixth axis.
            turned = turned_back(a5, q5, turned_back(a4, q4, wanted))
            found.append((q4, q5, turn_angle(a6, reference, turned, seed[5])))
        return found


def detect_spherical(chain: Chain) -> SphericalWrist | None:
    """The chain as a yaw-pitch-pitch arm with a spherical wrist, or None when it is not exactly one
    (all revolute, axes and offsets to GEOMETRY_TOLERANCE)."""
    if chain.dof != 6 or not chain.revolute.all():
        return None
    zero = chain.pose(np.zeros((1, 6)))
    axes, origins = zero.joint_axes[0], zero.joint_origins[0]
    a1, a2, a3, a4, a5, a6 = axes
    plane = ArmPlane.of(origins[0], a1, a2)
    if plane is None or not parallel(a2, a3) or parallel(a4, a5) or parallel(a5, a6):
        return None
    # The wrist centre: the point of axis 4 nearest axis 5; every wrist axis must pass through it.
    normal = np.cross(a4, a5)
    offset = origins[4] - origins[3]
    along = float(np.cross(offset, a5).dot(normal)) / float(normal.dot(normal))
    centre = origins[3] + along * a4
    if any(line_distance(centre, origins[i], axes[i]) > GEOMETRY_TOLERANCE for i in (3, 4, 5)):
        return None
    # Shoulder, elbow and wrist centre in the plane through the yaw axis across the pitch axis.
    if not all(plane.holds(point) for point in (origins[1], origins[2], centre)):
        return None
    across = np.cross(a6, a5)  # a5 and a6 are not parallel (checked above)
    tool_rotation = zero.rotation[0]
    return SphericalWrist(
        axes=tuple(vector(axis) for axis in axes),
        plane=plane,
        shoulder=plane.coordinate(origins[1] - origins[0]),
        upper_arm=plane.coordinate(origins[2] - origins[1]),
        forearm=plane.coordinate(centre - origins[2]),
        elbow_sign=1.0 if float(a2.dot(a3)) > 0.0 else -1.0,
        wrist_in_tool=vector(tool_rotation.T.dot(centre - zero.position[0])),
        tool_rotation=tool_rotation,
        roll_reference=vector(across / np.linalg.norm(across)),
    )
