"""Rotation helpers: URDF rpy convention, the rotation log near 0 and π, rotation checks."""

import math

import numpy as np
import pytest

from armd.kinematics.transforms import is_rotation, matrix_to_rpy, rotation_log, rpy_to_matrix


def test_rpy_is_z_then_y_then_x_fixed_axes():
    # yaw 90° alone turns x into y.
    assert np.allclose(rpy_to_matrix(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0])
    # pitch 90° alone turns x into -z.
    assert np.allclose(rpy_to_matrix(0, math.pi / 2, 0) @ [1, 0, 0], [0, 0, -1])
    # roll 90° alone turns y into z.
    assert np.allclose(rpy_to_matrix(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1])


@pytest.mark.parametrize("seed", range(20))
def test_rpy_round_trip(seed):
    rng = np.random.default_rng(seed)
    rpy = rng.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi])
    assert np.allclose(matrix_to_rpy(rpy_to_matrix(*rpy)), rpy)


def _exp(omega):
    angle = np.linalg.norm(omega)
    if angle == 0:
        return np.eye(3)
    k = omega / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


@pytest.mark.parametrize("angle", [0.0, 1e-10, 0.3, 2.0, math.pi - 1e-3, math.pi - 1e-6, math.pi])
def test_rotation_log_inverts_exp(angle):
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    log = rotation_log(_exp(axis * angle))
    assert np.allclose(_exp(log), _exp(axis * angle), atol=1e-9)
    assert abs(np.linalg.norm(log) - angle) < 1e-6


def test_is_rotation_refuses_reflections_and_nan():
    assert is_rotation(rpy_to_matrix(0.1, 0.2, 0.3))
    assert not is_rotation(np.diag([1.0, 1.0, -1.0]))
    assert not is_rotation(np.full((3, 3), np.nan))
    assert not is_rotation(np.eye(3) * 2)
