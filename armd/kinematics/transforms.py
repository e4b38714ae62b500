"""Rotations and rigid transforms in the URDF convention: R = Rz(yaw) · Ry(pitch) · Rx(roll)."""

from __future__ import annotations

import math

import numpy as np


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The 3×3 rotation of fixed-axis roll, pitch, yaw [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw [rad] of a rotation matrix (the inverse of ``rpy_to_matrix``)."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.cos(pitch) > 1e-9:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: only roll ∓ yaw is defined; put it all in yaw
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


def transform(xyz: tuple[float, float, float], rpy: tuple[float, float, float]) -> np.ndarray:
    """The 4×4 homogeneous transform of a URDF origin (translation [m], rpy [rad])."""
    t = np.eye(4)
    t[:3, :3] = rpy_to_matrix(*rpy)
    t[:3, 3] = xyz
    return t


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector ω (axis × angle [rad]) with exp([ω]×) = R, robust near 0 and π."""
    r = np.asarray(rotation, dtype=float)
    cos_angle = max(-1.0, min(1.0, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0))
    skew = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    sin_angle = 0.5 * float(np.linalg.norm(skew))
    angle = math.atan2(sin_angle, cos_angle)
    if angle < 1e-9:
        return 0.5 * skew
    if angle < math.pi - 1e-4:
        return skew * (angle / (2.0 * sin_angle))
    # Near π the skew part vanishes; (R + Rᵀ)/2 = cosθ·I + (1 − cosθ)·a aᵀ gives the axis a.
    outer = ((r + r.T) / 2.0 - cos_angle * np.eye(3)) / (1.0 - cos_angle)
    i = int(np.argmax(np.diag(outer)))
    axis = outer[:, i] / math.sqrt(outer[i, i])
    if axis @ skew < 0:
        axis = -axis
    return axis * angle


def is_rotation(matrix: np.ndarray, tolerance: float = 1e-6) -> bool:
    """True for a proper 3×3 rotation: orthonormal to ``tolerance`` with determinant +1."""
    m = np.asarray(matrix, dtype=float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        return False
    return bool(np.allclose(m @ m.T, np.eye(3), atol=tolerance) and np.linalg.det(m) > 0)
