"""Closed-form IK for the arms that have one: a yaw, two parallel pitches and a spherical wrist.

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

Every branch is brought into the limits by whole turns (nearest the seed) or dropped; the one
nearest the seed (weighted) that FK confirms and the constraints allow is the answer
(``best_branch``). The per-target arithmetic runs on Python floats (3-vectors as tuples, rotations
as row-major 9-tuples): numpy's per-call overhead would cost ten times the arithmetic here.
``detect`` says from the chain's axes and offsets (at GEOMETRY_TOLERANCE) whether an arm qualifies;
a near miss (an offset of 1e-6 m, an axis tilted by 1e-6 rad) does not, and takes the numerical
solver.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armd.ik.nearest import Inequality, feasible, retract
from armd.ik.objective import Evaluation, Objective
from armd.kinematics.chain import Chain

GEOMETRY_TOLERANCE = 1e-9  # [m] and [rad, as |sin|]: how exactly the chain must have the skeleton
DEGENERATE = 1e-12  # a vector this short has no direction (a wrist or a yaw singularity)
TURN = 2.0 * math.pi

Vector = tuple[float, float, float]
Rotation = tuple[float, float, float, float, float, float, float, float, float]  # row-major


def _dot(a: Vector, b: Vector) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vector, b: Vector) -> Vector:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _apply(m: Rotation, v: Vector) -> Vector:
    """M v."""
    return (
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    )


def _apply_transposed(m: Rotation, v: Vector) -> Vector:
    """Mᵀ v."""
    return (
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    )


def _rotation_about(axis: Vector, angle: float) -> Rotation:
    """The rotation of ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return (
        c + x * x * t, x * y * t - z * s, x * z * t + y * s,
        y * x * t + z * s, c + y * y * t, y * z * t - x * s,
        z * x * t - y * s, z * y * t + x * s, c + z * z * t,
    )  # fmt: skip


def turn_angle(axis: Vector, start: Vector, end: Vector, default: float) -> float:
    """The angle about ``axis`` that turns ``start`` toward ``end`` (Paden–Kahan subproblem 1).

    ``default`` when either vector lies along the axis: then every angle does (a singularity).
    """
    kx, ky, kz = axis
    along_start, along_end = _dot(axis, start), _dot(axis, end)
    sx, sy, sz = start[0] - along_start * kx, start[1] - along_start * ky, start[2] - along_start * kz
    ex, ey, ez = end[0] - along_end * kx, end[1] - along_end * ky, end[2] - along_end * kz
    if sx * sx + sy * sy + sz * sz < DEGENERATE**2 or ex * ex + ey * ey + ez * ez < DEGENERATE**2:
        return default
    sine = kx * (sy * ez - sz * ey) + ky * (sz * ex - sx * ez) + kz * (sx * ey - sy * ex)
    return math.atan2(sine, sx * ex + sy * ey + sz * ez)


def _vector(array: np.ndarray) -> Vector:
    x, y, z = array.tolist()
    return (x, y, z)


@dataclass(frozen=True)
class SphericalWrist:
    """The skeleton's constants, from the chain at the zero pose (see the module doc)."""

    axes: tuple[Vector, ...]  # the six joint axes at the zero pose, base frame
    base: Vector  # a point on the yaw axis
    forward: Vector  # x of the arm's plane at the zero pose (pitch axis × yaw axis)
    shoulder: complex  # the shoulder point in the plane, x − i z from ``base``
    upper_arm: complex  # shoulder → elbow in the plane
    forearm: complex  # elbow → wrist centre in the plane
    elbow_sign: float  # +1 when joint 3 turns the same way as joint 2 about the pitch axis, else −1
    wrist_in_tool: Vector  # W in the tool frame
    tool_rotation: np.ndarray  # the tool's rotation at the zero pose, R₀
    roll_reference: Vector  # a unit vector across the sixth axis, to read its angle by

    def branches(self, position: np.ndarray, rotation: np.ndarray, seed: np.ndarray) -> list[list[float]]:
        """Every solution (up to 8) of the pose, angles in (−π, π]; singular joints take the seed's value."""
        wanted_total: Rotation = tuple((rotation @ self.tool_rotation.T).ravel().tolist())
        px, py, pz = position.tolist()
        tx, ty, tz = _apply(tuple(rotation.ravel().tolist()), self.wrist_in_tool)
        wrist = (px + tx - self.base[0], py + ty - self.base[1], pz + tz - self.base[2])
        yaw_axis, pitch_axis = self.axes[0], self.axes[1]
        x, y, height = _dot(wrist, self.forward), _dot(wrist, pitch_axis), _dot(wrist, yaw_axis)
        reach = math.hypot(x, y)
        yaw = math.atan2(y, x) if reach > DEGENERATE else float(seed[0])
        seeds = seed.tolist()
        solutions = []
        for q1, radius in ((yaw, reach), (yaw + math.pi, -reach)):
            target = complex(radius, -height) - self.shoulder
            for q2, q3 in self._arm(target):
                solutions.extend(self._wrist(q1, q2, q3, wanted_total, seeds))
        return solutions

    def _arm(self, target: complex) -> list[tuple[float, float]]:
        """(q2, q3) of the planar two-link arm reaching ``target`` (x − i z from the shoulder): 0 to 2 branches."""
        first, second = self.upper_arm, self.forearm
        product = first.conjugate() * second
        rho, beta = abs(product), cmath.phase(product)
        if rho < DEGENERATE:
            return []
        cosine = (abs(target) ** 2 - abs(first) ** 2 - abs(second) ** 2) / (2.0 * rho)
        if abs(cosine) > 1.0 + GEOMETRY_TOLERANCE:
            return []
        bend = math.acos(max(-1.0, min(1.0, cosine)))
        found = []
        for phi in {bend - beta, -bend - beta}:
            reached = first + cmath.exp(1j * phi) * second
            q2 = cmath.phase(target) - cmath.phase(reached)
            found.append((q2, self.elbow_sign * phi))
        return found

    def _wrist(self, q1: float, q2: float, q3: float, total: Rotation, seed: list[float]) -> list[list[float]]:
        """The wrist's branches (q4, q5, q6) completing (q1, q2, q3) to ``total`` = R R₀ᵀ."""
        a1, a2, _, a4, a5, a6 = self.axes
        # E₂E₃ is one rotation about the pitch axis, by q2 + q3 (or q2 − q3 when joint 3's axis is reversed).
        yaw = _rotation_about(a1, q1)
        pitch = _rotation_about(a2, q2 + self.elbow_sign * q3)

        def wrist_of(v: Vector) -> Vector:
            """E₄E₅E₆ v = (E₁E₂E₃)ᵀ R R₀ᵀ v."""
            return _apply_transposed(pitch, _apply_transposed(yaw, _apply(total, v)))

        pointing = wrist_of(a6)  # where E₄E₅ must turn the sixth axis (E₆ leaves it)
        normal = _cross(a4, a5)
        gram, sixth = _dot(a4, a5), _dot(a5, a6)
        along = _dot(a4, pointing)
        determinant = 1.0 - gram * gram
        alpha = (along - gram * sixth) / determinant
        beta = (sixth - gram * along) / determinant
        squared = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * gram) / _dot(normal, normal)
        if squared < -GEOMETRY_TOLERANCE:
            return []
        gamma = math.sqrt(max(0.0, squared))
        reference = self.roll_reference
        reference_wanted = wrist_of(reference)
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
            undone = _apply_transposed(_rotation_about(a4, q4), reference_wanted)
            turned = _apply_transposed(_rotation_about(a5, q5), undone)
            q6 = turn_angle(a6, reference, turned, seed[5])
            found.append([q1, q2, q3, q4, q5, q6])
        return found


def _parallel(a: np.ndarray, b: np.ndarray) -> bool:
    return float(np.linalg.norm(np.cross(a, b))) < GEOMETRY_TOLERANCE


def _line_distance(point: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    """Distance of ``point`` from the line through ``origin`` along the unit ``axis``."""
    offset = point - origin
    return float(np.linalg.norm(offset - axis * axis.dot(offset)))


def detect(chain: Chain) -> SphericalWrist | None:
    """The chain's closed-form skeleton, or None when it is not exactly a yaw-pitch-pitch arm with a
    spherical wrist (all revolute, axes and offsets to GEOMETRY_TOLERANCE)."""
    if chain.dof != 6 or not chain.revolute.all():
        return None
    zero = chain.pose(np.zeros((1, 6)))
    axes, origins = zero.joint_axes[0], zero.joint_origins[0]
    a1, a2, a3, a4, a5, a6 = axes
    if abs(float(a1.dot(a2))) > GEOMETRY_TOLERANCE or not _parallel(a2, a3):
        return None
    if _parallel(a4, a5) or _parallel(a5, a6):
        return None
    # The wrist centre: the point of axis 4 nearest axis 5; every wrist axis must pass through it.
    normal = np.cross(a4, a5)
    offset = origins[4] - origins[3]
    along = float(np.cross(offset, a5).dot(normal)) / float(normal.dot(normal))
    centre = origins[3] + along * a4
    if any(_line_distance(centre, origins[i], axes[i]) > GEOMETRY_TOLERANCE for i in (3, 4, 5)):
        return None
    base = origins[0]
    # Shoulder, elbow and wrist centre in the plane through the yaw axis across the pitch axis.
    if any(abs(float((point - base).dot(a2))) > GEOMETRY_TOLERANCE for point in (origins[1], origins[2], centre)):
        return None
    forward = np.cross(a2, a1)

    def plane(vector: np.ndarray) -> complex:
        """A vector of the arm's zero-pose plane as x − i z (x forward, z up the yaw axis)."""
        return complex(float(vector.dot(forward)), -float(vector.dot(a1)))

    across = np.cross(a6, a5)  # a5 and a6 are not parallel (checked above)
    tool_rotation = zero.rotation[0]
    return SphericalWrist(
        axes=tuple(_vector(axis) for axis in axes),
        base=_vector(base),
        forward=_vector(forward),
        shoulder=plane(origins[1] - base),
        upper_arm=plane(origins[2] - origins[1]),
        forearm=plane(centre - origins[2]),
        elbow_sign=1.0 if float(a2.dot(a3)) > 0.0 else -1.0,
        wrist_in_tool=_vector(tool_rotation.T.dot(centre - zero.position[0])),
        tool_rotation=tool_rotation,
        roll_reference=_vector(across / np.linalg.norm(across)),
    )


def into_limits(q: list[float], lower: list[float], upper: list[float], seed: list[float]) -> list[float] | None:
    """q with each angle moved by whole turns into [lower, upper], nearest the seed; None if one cannot be."""
    placed = []
    for angle, low, high, near in zip(q, lower, upper, seed, strict=True):
        candidate = angle + TURN * math.ceil((low - angle) / TURN - GEOMETRY_TOLERANCE)
        best = None
        while candidate <= high + GEOMETRY_TOLERANCE:
            value = min(max(candidate, low), high)
            if best is None or abs(value - near) < abs(best - near):
                best = value
            candidate += TURN
        if best is None:
            return None
        placed.append(best)
    return placed


def best_branch(
    objective: Objective, skeleton: SphericalWrist, weights: np.ndarray, constraints: Sequence[Inequality] = ()
) -> Evaluation | None:
    """The branch to answer with: within the limits (by whole turns), meeting the pose (polished
    by Gauss–Newton steps if round-off needs them), every constraint held, nearest q_ref (weighted).
    None when no branch qualifies (out of reach, or outside the limits).
    """
    target = objective.target
    assert target.rotation is not None  # a POSE target: the caller checks the kind
    q_ref = objective.q_ref
    branches = skeleton.branches(target.position, target.rotation, q_ref)
    lower, upper, seed = objective.limits.lower.tolist(), objective.limits.upper.tolist(), q_ref.tolist()
    placed = [q for q in (into_limits(branch, lower, upper, seed) for branch in branches) if q is not None]
    w = weights.tolist()
    placed.sort(key=lambda q: sum(wi * (x - x_ref) ** 2 for wi, x, x_ref in zip(w, q, seed, strict=True)))
    scale = np.sqrt(weights)
    for q in placed:
        evaluation = retract(objective, np.array(q), scale)
        if evaluation.converged and feasible(evaluation.q, constraints):
            return evaluation
    return None
