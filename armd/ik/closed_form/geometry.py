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


def times(a: Rotation, b: Rotation) -> Rotation:
    """A B of two row-major rotations."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return (
        a00 * b00 + a01 * b10 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21, a00 * b02 + a01 * b12 + a02 * b22,
        a10 * b00 + a11 * b10 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21, a10 * b02 + a11 * b12 + a12 * b22,
        a20 * b00 + a21 * b10 + a22 * b20, a20 * b01 + a21 * b11 + a22 * b21, a20 * b02 + a21 * b12 + a22 * b22,
    )  # fmt: skip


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


@dataclass(frozen=True)
class TwoLink:
    """The planar two-link arm e^{i q2}(first + e^{i s q3} second), its constants computed once (``of``)."""

    first: complex  # the first link (shoulder → elbow) at q2 = q3 = 0, x − i z
    second: complex  # the second link (elbow → its end)
    rho: float  # |first̄ second|: the law of cosines' cross term, halved
    beta: float  # the phase of first̄ second
    lengths: float  # |first|² + |second|²

    @classmethod
    def of(cls, first: complex, second: complex) -> TwoLink:
        """The arm of two links."""
        product = first.conjugate() * second
        return cls(first, second, abs(product), cmath.phase(product), abs(first) ** 2 + abs(second) ** 2)

    def solve(self, target: complex, elbow_sign: float) -> list[tuple[float, float]]:
        """(q2, q3) in (−π, π] with e^{i q2}(first + e^{i s q3} second) = target: 0 to 2 branches.

        ``elbow_sign`` s is +1 when the elbow turns the same way as the shoulder, −1 when its axis is reversed.
        """
        if self.rho < DEGENERATE:
            return []
        cosine = (target.real * target.real + target.imag * target.imag - self.lengths) / (2.0 * self.rho)
        if abs(cosine) > 1.0 + GEOMETRY_TOLERANCE:
            return []
        bend = math.acos(max(-1.0, min(1.0, cosine)))
        heading, first, second = cmath.phase(target), self.first, self.second
        found = []
        for phi in (bend - self.beta, -bend - self.beta) if bend > 0.0 else (-self.beta,):
            reached = first + complex(math.cos(phi), math.sin(phi)) * second
            found.append((turned_in(heading - cmath.phase(reached)), elbow_sign * turned_in(phi)))
        return found


def turned_in(angle: float) -> float:
    """The angle by a whole turn into (−π, π] if it lies within a turn of it."""
    if angle > math.pi:
        return angle - TURN
    return angle + TURN if angle <= -math.pi else angle


@dataclass(frozen=True)
class Box:
    """Joint limits as floats, with the range where an angle is the only turn of itself within them (``of``)."""

    lower: list[float]
    upper: list[float]
    first: list[float]  # an angle from ``first`` to ``last`` (both included) is within the limits, and a
    last: list[float]  # turn more or less lies beyond them by over GEOMETRY_TOLERANCE: it is the answer

    @classmethod
    def of(cls, lower: list[float], upper: list[float]) -> Box:
        """The box of the limits [lower, upper]."""
        above = [high + GEOMETRY_TOLERANCE - TURN for high in upper]  # a turn less is beyond the upper limit
        below = [low - GEOMETRY_TOLERANCE + TURN for low in lower]  # and a turn more beyond the lower one
        first = [max(low, math.nextafter(edge, math.inf)) for low, edge in zip(lower, above, strict=True)]
        last = [min(high, math.nextafter(edge, -math.inf)) for high, edge in zip(upper, below, strict=True)]
        return cls(lower, upper, first, last)


def placed_in(q: list[float], box: Box, seed: list[float], weights: list[float]) -> tuple[float, list[float]] | None:
    """q with each angle moved by whole turns into the box's limits, nearest the seed, and its squared
    weighted distance Σ wᵢ (qᵢ − seedᵢ)² to the seed; None if an angle cannot be.

    One pass over the joints: an angle that is the only turn of itself within the limits (the usual
    case) stays as it is, and q is copied only when one moves.
    """
    distance, moved = 0.0, q
    for index, (angle, first, last, near, weight) in enumerate(zip(q, box.first, box.last, seed, weights, strict=True)):
        if not first <= angle <= last:
            turned = _nearest_turn(angle, box.lower[index], box.upper[index], near)
            if turned is None:
                return None
            if moved is q:
                moved = list(q)
            moved[index] = angle = turned
        distance += weight * (angle - near) ** 2
    return distance, moved


def _nearest_turn(angle: float, low: float, high: float, near: float) -> float | None:
    """The turn of ``angle`` within [low, high] (within GEOMETRY_TOLERANCE, clipped) nearest ``near``, or None."""
    candidate = angle + TURN * math.ceil((low - angle) / TURN - GEOMETRY_TOLERANCE)
    best = None
    while candidate <= high + GEOMETRY_TOLERANCE:
        value = min(max(candidate, low), high)
        if best is None or abs(value - near) < abs(best - near):
            best = value
        candidate += TURN
    return best
