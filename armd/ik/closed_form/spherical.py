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

import cmath
import math
from dataclasses import dataclass

import numpy as np

from armd.ik.closed_form.geometry import (
    DEGENERATE,
    GEOMETRY_TOLERANCE,
    ArmPlane,
    Rotation,
    TwoLink,
    Vector,
    apply,
    line_distance,
    parallel,
    times,
    turned_back,
    turned_in,
    vector,
)
from armd.ik.closed_form.solutions import Solutions
from armd.ik.target import POSE, Target
from armd.kinematics.chain import Chain


@dataclass(frozen=True)
class WristFrame:
    """The spherical wrist's constants in its own frame (rows of ``to_wrist``, the arm plane's coordinates):
    x along a4, z across a4 and a5, so that each subproblem takes a few products of complex numbers."""

    to_wrist: Rotation  # the arm plane's coordinates → the wrist frame
    gram: float  # a4 · a5: the fifth axis is (gram, across, 0) in the wrist frame
    across: float  # |a4 × a5|
    sixth_along_fifth: float  # a5 · a6
    fifth_turn: tuple[complex, complex, complex]  # Z: e^{i q5} is along Z₁ m₁ + Z₂ m₂ + Z₃ m₃ (m: the middle vector)
    sixth_turn: tuple[complex, complex, complex]  # A, B, C: E₅ᵀ a4 across a6 is A + B cos q5 + C sin q5
    fifth: Vector  # a5 in the wrist frame
    reference: Vector  # the roll reference r (across a6) in the wrist frame
    across_reference: Vector  # a6 × r: with r, the plane across a6 in which q6 turns (as r + i a6 × r)

    @classmethod
    def of(cls, a4: np.ndarray, a5: np.ndarray, a6: np.ndarray, reference: np.ndarray) -> WristFrame:
        """The frame of the wrist axes and the roll reference (unit vectors, one frame of any orientation)."""
        normal = np.cross(a4, a5)
        across = float(np.linalg.norm(normal))
        z = normal / across
        to_wrist = np.array([a4, np.cross(z, a4), z])
        fifth, sixth, r = to_wrist @ a5, to_wrist @ a6, to_wrist @ reference
        k = np.cross(sixth, r)
        # q5 turns a6 onto m about a5: cos ∝ (a6 less its part along a5) · m, sin ∝ (a5 × a6) · m.
        cosine, sine = sixth - fifth * fifth.dot(sixth), np.cross(fifth, sixth)
        # E₅ᵀ a4 = a4's part along a5 + cos q5 (the rest of a4) − sin q5 (a5 × a4), read across a6.
        fourth = np.array([1.0, 0.0, 0.0])
        along = fifth * fifth.dot(fourth)
        parts = (along, fourth - along, -np.cross(fifth, fourth))
        return cls(
            to_wrist=tuple(to_wrist.ravel().tolist()),
            gram=float(a4.dot(a5)),
            across=across,
            sixth_along_fifth=float(a5.dot(a6)),
            fifth_turn=tuple(complex(c, s) for c, s in zip(cosine.tolist(), sine.tolist(), strict=True)),  # type: ignore[arg-type]
            sixth_turn=tuple(complex(float(r.dot(part)), float(k.dot(part))) for part in parts),  # type: ignore[arg-type]
            fifth=vector(fifth),
            reference=vector(r),
            across_reference=vector(k),
        )

    def angles(self, pointing: Vector, wanted: Vector, seed: list[float]) -> list[tuple[float, float, float]]:
        """The wrist's branches (q4, q5, q6) with Q a6 = ``pointing`` and Q r = ``wanted`` for Q = E₄E₅E₆
        (both in the arm plane's coordinates; r the roll reference).

        Paden–Kahan subproblem 2 gives the middle vector m = E₅ a6 = E₄ᵀ pointing: its component along
        a4 is the pointing's, along a5 that of a6, and across both ± what is left of the pointing's
        part across a4 (two branches, one where nothing is left). Then subproblem 1 three times: q4
        turns m onto the pointing about a4, q5 a6 onto m about a5, and q6 turns Qᵀ a4 onto E₅ᵀ a4 about
        a6 (as E₆ does), where Qᵀ a4 across a6 is (a4 · Q r, a4 · Q(a6 × r)) = (a4 · wanted, a4 ·
        (pointing × wanted)). Each turn within the plane across its axis is a complex product. On the
        wrist's singularity (a6 turned onto a4: every q4 does) q4 takes the seed's value and q6 makes
        up the rest (``_sixth_after``). The fifth axis is never singular: the detector requires a5 and a6 apart.
        """
        p1, p2, p3 = apply(self.to_wrist, pointing)
        w1, w2, w3 = apply(self.to_wrist, wanted)
        m2 = (self.sixth_along_fifth - self.gram * p1) / self.across
        across_fourth = p2 * p2 + p3 * p3  # the pointing's (and m's) part across a4, squared
        rest = across_fourth - m2 * m2
        if rest < -GEOMETRY_TOLERANCE * self.across * self.across:
            return []
        height = math.sqrt(max(0.0, rest))  # m's component across a4 and a5
        z1, z2, z3 = self.fifth_turn
        fifth_base = z1 * p1 + z2 * m2
        heights = (height, -height) if height > 0.0 else (height,)
        if across_fourth < DEGENERATE * DEGENERATE:  # so is m's part across a4 (m₂² + m₃² is it, or more)
            q4 = seed[3]
            return [(q4, q5, self._sixth_after(q4, q5, (w1, w2, w3), seed[5])) for q5 in
                    (cmath.phase(fifth_base + z3 * m3) for m3 in heights)]  # fmt: skip
        a, b, c = self.sixth_turn
        onto = complex(p2, p3)  # the pointing across a4
        back = complex(w1, p3 * w2 - p2 * w3)  # Qᵀ a4 across a6, conjugated
        found = []
        for m3 in heights:
            turn = fifth_base + z3 * m3
            size = abs(turn)
            found.append((
                cmath.phase(complex(m2, -m3) * onto),
                cmath.phase(turn),
                cmath.phase(back * (a + (b * turn.real + c * turn.imag) / size)),
            ))  # fmt: skip
        return found

    def _sixth_after(self, q4: float, q5: float, wanted: Vector, default: float) -> float:
        """q6 turning r onto ``wanted`` (wrist frame) turned back by q4 about a4 and q5 about a5; ``default``
        where that lies along a6 (every angle does)."""
        w1, w2, w3 = wanted
        c, s = math.cos(q4), math.sin(q4)
        tx, ty, tz = turned_back(self.fifth, q5, (w1, c * w2 + s * w3, c * w3 - s * w2))
        (rx, ry, rz), (kx, ky, kz) = self.reference, self.across_reference
        sine, cosine = kx * tx + ky * ty + kz * tz, rx * tx + ry * ty + rz * tz
        return default if sine * sine + cosine * cosine < DEGENERATE * DEGENERATE else math.atan2(sine, cosine)


@dataclass(frozen=True)
class SphericalWrist:
    """The skeleton's constants, from the chain at the zero pose (see the module doc)."""

    axes: tuple[Vector, ...]  # the six joint axes at the zero pose, base frame
    plane: ArmPlane  # the arm's plane at the zero pose
    shoulder: complex  # the shoulder point in the plane, x − i z from the plane's base
    links: TwoLink  # shoulder → elbow → wrist centre in the plane
    elbow_sign: float  # +1 when joint 3 turns the same way as joint 2 about the pitch axis, else −1
    wrist_in_tool: Vector  # W in the tool frame
    tool_rotation: np.ndarray  # the tool's rotation at the zero pose, R₀
    roll_reference: Vector  # a unit vector across the sixth axis, to read its angle by
    to_plane: Rotation  # base frame → the arm plane's coordinates (forward, pitch axis, yaw axis)
    base_in_plane: Vector  # the plane's base point in those coordinates
    sixth_in_tool: Vector  # R₀ᵀ a6: the sixth axis in the tool frame
    reference_in_tool: Vector  # R₀ᵀ r: the roll reference in the tool frame
    wrist: WristFrame  # the wrist's constants

    def solutions(self, target: Target, seed: list[float]) -> Solutions | None:
        """Every branch of a full pose; None for the other target kinds (the numerical path)."""
        if target.kind != POSE:
            return None
        assert target.rotation is not None  # a POSE target has one
        return Solutions(self.branches(target.position, target.rotation, seed))

    def branches(self, position: np.ndarray, rotation: np.ndarray, seed: list[float]) -> list[list[float]]:
        """Every solution (up to 8) of the pose, angles in (−π, π] (a singular joint: the seed's value).

        In the arm plane's coordinates (x forward, y the pitch axis, z the yaw axis) a yaw is a turn
        about z and a pitch one about y, each a few products: R R₀ᵀ applied to a6 and to the roll
        reference is turned back by the yaw, then by the pitch q2 ± q3 of each elbow branch, and
        what is left is the wrist's (``WristFrame.angles``).
        """
        in_plane = times(self.to_plane, tuple(rotation.ravel().tolist()))
        sx, sy, sz = apply(in_plane, self.sixth_in_tool)
        rx, ry, rz = apply(in_plane, self.reference_in_tool)
        wx, wy, wz = apply(in_plane, self.wrist_in_tool)
        px, py, pz = apply(self.to_plane, vector(position))
        bx, by, bz = self.base_in_plane
        x, y, height = px + wx - bx, py + wy - by, pz + wz - bz  # the wrist centre from the plane's base
        reach = math.hypot(x, y)
        if reach > DEGENERATE:
            yaw, c, s = math.atan2(y, x), x / reach, y / reach
        else:  # on the yaw axis: every yaw reaches it
            yaw = seed[0]
            c, s = math.cos(yaw), math.sin(yaw)
        undo_yaw = complex(c, -s)  # Rz(yaw)ᵀ on (x + i y)
        sixth, roll = complex(sx, sy) * undo_yaw, complex(rx, ry) * undo_yaw
        wrist, sign = self.wrist, self.elbow_sign
        solutions: list[list[float]] = []
        # Facing the wrist centre, then reaching over backwards: turned by π more, x and y change sign.
        for q1, side in ((yaw, 1.0), (turned_in(yaw + math.pi), -1.0)):
            u, v = side * sixth, side * roll
            point = complex(side * reach, -height) - self.shoulder
            for q2, q3 in self.links.solve(point, sign):
                # E₂E₃ is one rotation about the pitch axis (y), by q2 + q3 (q2 − q3 when joint 3's axis is
                # reversed): Ry(pitch)ᵀ on (x + i z) is a product by e^{i pitch}.
                pitch = q2 + sign * q3
                undo_pitch = complex(math.cos(pitch), math.sin(pitch))
                pointing, wanted = complex(u.real, sz) * undo_pitch, complex(v.real, rz) * undo_pitch
                turned = wrist.angles((pointing.real, u.imag, pointing.imag), (wanted.real, v.imag, wanted.imag), seed)
                solutions.extend([q1, q2, q3, *angles] for angles in turned)
        return solutions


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
    reference = across / np.linalg.norm(across)
    tool_rotation = zero.rotation[0]
    to_plane = np.array([plane.forward, plane.pitch_axis, plane.yaw_axis])
    return SphericalWrist(
        axes=tuple(vector(axis) for axis in axes),
        plane=plane,
        shoulder=plane.coordinate(origins[1] - origins[0]),
        links=TwoLink.of(plane.coordinate(origins[2] - origins[1]), plane.coordinate(centre - origins[2])),
        elbow_sign=1.0 if float(a2.dot(a3)) > 0.0 else -1.0,
        wrist_in_tool=vector(tool_rotation.T.dot(centre - zero.position[0])),
        tool_rotation=tool_rotation,
        roll_reference=vector(reference),
        to_plane=tuple(to_plane.ravel().tolist()),
        base_in_plane=vector(to_plane @ origins[0]),
        sixth_in_tool=vector(tool_rotation.T @ a6),
        reference_in_tool=vector(tool_rotation.T @ reference),
        wrist=WristFrame.of(to_plane @ a4, to_plane @ a5, to_plane @ a6, to_plane @ reference),
    )
