"""Rotation pieces of the IK residual: the rotation log, its Jacobian, the axis error.

Each comes for one rotation on plain floats (the single solve's inner loop) and, where the
batch needs it, for N rotations on arrays; the formulas are the same.
"""

from __future__ import annotations

import math

import numpy as np

from armd.kinematics.transforms import rotation_log

_SMALL_ANGLE = 1e-9  # below this the rotation log is its first-order term
_NEAR_PI = math.pi - 1e-4  # above this the rotation log takes the symmetric-part route
SERIES_ANGLE = 1e-4  # below this J_r⁻¹'s β is its limit 1/12
AXIS_SERIES_SIN = 1e-6  # below this sin θ the axis error's Jacobian takes its θ → 0 form
JR_INV_LIMIT = 3.0  # [rad] beyond this the inverse right Jacobian's series is not used (it blows up at π)
_TINY = 1e-12  # guards divisions whose numerator vanishes with the denominator


def rotation_vector(r: tuple[float, ...]) -> tuple[float, float, float, float]:
    """log of a rotation (nine floats, row by row): the rotation vector's x, y, z and its angle [rad]."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    cos_angle = max(-1.0, min(1.0, 0.5 * (r00 + r11 + r22 - 1.0)))
    sx, sy, sz = r21 - r12, r02 - r20, r10 - r01
    sin_angle = 0.5 * math.sqrt(sx * sx + sy * sy + sz * sz)
    angle = math.atan2(sin_angle, cos_angle)
    if angle < _SMALL_ANGLE:
        return 0.5 * sx, 0.5 * sy, 0.5 * sz, angle
    if angle < _NEAR_PI:
        scale = angle / (2.0 * sin_angle)
        return sx * scale, sy * scale, sz * scale, angle
    x, y, z = rotation_log(np.array(r).reshape(3, 3)).tolist()
    return x, y, z, angle


def inverse_right_coefficients(angle: float) -> tuple[float, float]:
    """(a, b) with J_r⁻¹(e) ω = a ω + ½ e × ω + b e (e·ω), the inverse right Jacobian of SO(3).

    log(exp(e) exp(η)) ≈ e + J_r⁻¹(e) η for a small η, and J_r⁻¹ = I + ½[e]× + β[e]×² with
    β = 1/θ² − (1 + cos θ)/(2θ sin θ); [e]×² = e eᵀ − θ² I gives a = 1 − βθ², b = β. Using it
    instead of I keeps the Gauss–Newton step exact to first order for a large orientation error.
    """
    if angle < SERIES_ANGLE:
        beta = 1.0 / 12.0
    else:
        theta = min(angle, JR_INV_LIMIT)
        beta = 1.0 / (theta * theta) - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return 1.0 - beta * angle * angle, beta


def axis_error(current: tuple[float, float, float], wanted: np.ndarray) -> tuple[float, float, float, float]:
    """The rotation vector turning unit vector ``current`` onto unit vector ``wanted``, and its angle."""
    cx, cy, cz = current
    wx, wy, wz = wanted.tolist()
    nx, ny, nz = cy * wz - cz * wy, cz * wx - cx * wz, cx * wy - cy * wx
    sin_angle = math.sqrt(nx * nx + ny * ny + nz * nz)
    angle = math.atan2(sin_angle, cx * wx + cy * wy + cz * wz)
    if sin_angle < _SMALL_ANGLE:
        if angle < 1.0:
            return nx, ny, nz, angle
        # Opposite directions: any axis across ``current`` turns it over.
        helper = (1.0, 0.0, 0.0) if abs(cx) < 0.9 else (0.0, 1.0, 0.0)
        normal = np.cross(current, helper)
        x, y, z = (normal * (angle / np.linalg.norm(normal))).tolist()
        return x, y, z, angle
    scale = angle / sin_angle
    return nx * scale, ny * scale, nz * scale, angle


def times_transposed(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    """A·Bᵀ of two 3×3 matrices given as nine floats each, row by row."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return (
        a00 * b00 + a01 * b01 + a02 * b02,
        a00 * b10 + a01 * b11 + a02 * b12,
        a00 * b20 + a01 * b21 + a02 * b22,
        a10 * b00 + a11 * b01 + a12 * b02,
        a10 * b10 + a11 * b11 + a12 * b12,
        a10 * b20 + a11 * b21 + a12 * b22,
        a20 * b00 + a21 * b01 + a22 * b02,
        a20 * b10 + a21 * b11 + a22 * b12,
        a20 * b20 + a21 * b21 + a22 * b22,
    )


def rotation_vectors(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched log of rotations (n, 3, 3): rotation vectors (n, 3) and angles (n,)."""
    cos_angle = np.clip((np.trace(matrices, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    skew = np.stack(
        [
            matrices[:, 2, 1] - matrices[:, 1, 2],
            matrices[:, 0, 2] - matrices[:, 2, 0],
            matrices[:, 1, 0] - matrices[:, 0, 1],
        ],
        axis=1,
    )
    sin_angle = 0.5 * np.linalg.norm(skew, axis=1)
    angle = np.arctan2(sin_angle, cos_angle)
    scale = np.where(angle < _SMALL_ANGLE, 0.5, angle / (2.0 * np.maximum(sin_angle, _TINY)))
    vectors = skew * scale[:, None]
    near_pi = angle > _NEAR_PI
    if near_pi.any():
        # (R + Rᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ: the axis from the largest diagonal entry.
        m, c = matrices[near_pi], cos_angle[near_pi]
        outer = ((m + m.transpose(0, 2, 1)) / 2.0 - c[:, None, None] * np.eye(3)) / (1.0 - c)[:, None, None]
        column = np.argmax(np.diagonal(outer, axis1=1, axis2=2), axis=1)
        axis = np.take_along_axis(outer, column[:, None, None], axis=2)[:, :, 0]
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        axis *= np.where(np.sum(axis * skew[near_pi], axis=1) < 0.0, -1.0, 1.0)[:, None]
        vectors[near_pi] = axis * angle[near_pi, None]
    return vectors, angle




def inverse_right_coefficients_batch(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``inverse_right_coefficients`` for angles (n,): the arrays a (n,) and b (n,)."""
    theta = np.minimum(angles, JR_INV_LIMIT)
    series = theta < SERIES_ANGLE
    safe = np.where(series, 1.0, theta)
    beta = np.where(series, 1.0 / 12.0, 1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)))
    return 1.0 - beta * angles**2, beta
