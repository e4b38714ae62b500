"""What the closed forms share: 3-vector arithmetic on floats, the arm's plane, the two-link arm, limits.

The per-target arithmetic runs on Python floats (3-vectors as tuples, rotations as row-major
9-tuples): numpy's per-call overhead would cost ten times the arithmetic at this size. In the
arm's plane a point is one complex number x − i z (x forward, z up the yaw axis), so that a
pitch rotation by θ is a multiplication by e^{iθ}.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

GEOMETRY_TOLERANCE = 1e-9  # [m] and [rad, as |sin|]: how exactly the chain must have the skeleton
DEGENERATE = 1e-12  # a vector this short has no direction (a wrist or a yaw singularity)
TURN = 2.0 * math.pi

Vector = tuple[float, float, float]
Rotation = tuple[float, float, float, float, float, float, float, float, float]  # row-major


def dot(a: Vector, b: Vector) -> float:
    """a · b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vector, b: Vector) -> Vector:
    """a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def apply(m: Rotation, v: Vector) -> Vector:
    """M v."""
    return (
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    )


def apply_transposed(m: Rotation, v: Vector) -> Vector:
    """Mᵀ v."""
    return (
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    )


def rotation_about(axis: Vector, angle: float) -> Rotation:
    """The rotation of ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return (
        c + x * x * t, x * y * t - z * s, x * z * t + y * s,
        y * x * t + z * s, c + y * y * t, y * z * t - x * s,
        z * x * t - y * s, z * y * t + x * s, c + z * z * t,
    )  # fmt: skip


def turned_back(axis: Vector, angle: float, v: Vector) -> Vector:
    """Rot(axis, angle)ᵀ v: v turned by −angle about the unit ``axis`` (Rodrigues)."""
    c, s = math.cos(angle), math.sin(angle)
    kx, ky, kz = axis
    x, y, z = v
    along = (kx * x + ky * y + kz * z) * (1.0 - c)
    return (
        x * c - (ky * z - kz * y) * s + kx * along,
        y * c - (kz * x - kx * z) * s + ky * along,
        z * c - (kx * y - ky * x) * s + kz * along,
    )


def turn_angle(axis: Vector, start: Vector, end: Vector, default: float) -> float:
    """The angle about ``axis`` that turns ``start`` toward ``end`` (Paden–Kahan subproblem 1).

    ``default`` when either vector lies along the axis: then every angle does (a singularity).
    """
    kx, ky, kz = axis
    along_start, along_end = dot(axis, start), dot(axis, end)
    sx, sy, sz = start[0] - along_start * kx, start[1] - along_start * ky, start[2] - along_start * kz
    ex, ey, ez = end[0] - along_end * kx, end[1] - along_end * ky, end[2] - along_end * kz
    if sx * sx + sy * sy + sz * sz < DEGENERATE**2 or ex * ex + ey * ey + ez * ez < DEGENERATE**2:
        return default
    sine = kx * (sy * ez - sz * ey) + ky * (sz * ex - sx * ez) + kz * (sx * ey - sy * ex)
    return math.atan2(sine, sx * ex + sy * ey + sz * ez)


def vector(array: np.ndarray) -> Vector:
    """A numpy 3-vector as a tuple of floats."""
    x, y, z = array.tolist()
    return (x, y, z)


def parallel(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two unit axes are parallel (or opposite) to GEOMETRY_TOLERANCE."""
    return float(np.linalg.norm(np.cross(a, b))) < GEOMETRY_TOLERANCE


def line_distance(point: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    """Distance of ``point`` from the line through ``origin`` along the unit ``axis``."""
    offset = point - origin
    return float(np.linalg.norm(offset - axis * axis.dot(offset)))


@dataclass(frozen=True)
class ArmPlane:
    """The vertical plane of a yaw-then-pitches arm at the zero pose: through the yaw axis, across the pitch axis."""

    base: Vector  # a point on the yaw axis (the first joint's origin)
    yaw_axis: Vector
    pitch_axis: Vector
    forward: Vector  # x of the plane: pitch axis × yaw axis

    @classmethod
    def of(cls, base: np.ndarray, yaw_axis: np.ndarray, pitch_axis: np.ndarray) -> ArmPlane | None:
        """The plane, or None when the pitch axis is not square to the yaw axis (to GEOMETRY_TOLERANCE)."""
        if abs(float(yaw_axis.dot(pitch_axis))) > GEOMETRY_TOLERANCE:
            return None
        return cls(vector(base), vector(yaw_axis), vector(pitch_axis), vector(np.cross(pitch_axis, yaw_axis)))

    def holds(self, point: np.ndarray) -> bool:
        """Whether a point (base frame, zero pose) lies in the plane to GEOMETRY_TOLERANCE."""
        return abs(float((point - np.array(self.base)).dot(np.array(self.pitch_axis)))) <= GEOMETRY_TOLERANCE

    def coordinate(self, offset: np.ndarray) -> complex:
        """A vector of the plane as x − i z."""
        return complex(float(offset.dot(np.array(self.forward))), -float(offset.dot(np.array(self.yaw_axis))))

    def yaws(self, point: Vector, default: float) -> tuple[tuple[float, complex], ...]:
        """The two yaws that turn the plane onto ``point`` (base frame), facing it and facing away,
        each with the point's coordinate in the turned plane; ``default`` on the yaw axis itself."""
        offset = (point[0] - self.base[0], point[1] - self.base[1], point[2] - self.base[2])
        x, y, height = dot(offset, self.forward), dot(offset, self.pitch_axis), dot(offset, self.yaw_axis)
        reach = math.hypot(x, y)
        yaw = math.atan2(y, x) if reach > DEGENERATE else default
        return (yaw, complex(reach, -height)), (yaw + math.pi, complex(-reach, -height))


def two_link(first: complex, second: complex, target: complex, elbow_sign: float) -> list[tuple[float, float]]:
    """(q2, q3) of the planar two-link arm e^{i q2}(first + e^{i s q3} second) = target: 0 to 2 branches.

    ``elbow_sign`` s is +1 when the elbow turns the same way as the shoulder, −1 when its axis is reversed.
    """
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
        found.append((q2, elbow_sign * phi))
    return found


def into_limits(q: list[float], lower: list[float], upper: list[float], seed: list[float]) -> list[float] | None:
    """q with each angle moved by whole turns into [lower, upper], nearest the seed; None if one cannot be."""
    placed = []
    for angle, low, high, near in zip(q, lower, upper, seed, strict=True):
        alone = angle - TURN < low - GEOMETRY_TOLERANCE and angle + TURN > high + GEOMETRY_TOLERANCE
        if alone and low <= angle <= high:
            placed.append(angle)  # within the limits, and no other turn is: the usual case, at once
            continue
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
