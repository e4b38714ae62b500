"""Validation of what a caller asks for: the target, the seed, the method and the settings.

Every problem raises ``IKInputError`` (a ``ValueError``) naming the argument, before any solving starts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armd.errors import ArmdError
from armd.kinematics.transforms import rpy_to_matrix
from armd.spec import PREFER_CHOICES, IKSettings, PlaneSpec

POSITION, POSE, AXIS = "position", "pose", "axis"
ROTATION_TOLERANCE = 1e-6  # how far from orthonormal a given 3×3 may be and still count as a rotation
FLOAT64 = np.dtype(np.float64)  # what the arrays of a target are (and a caller's usually are already)
_POSITIVE_SETTINGS = ("position_tolerance", "rotation_tolerance", "position_weight", "rotation_weight", "time_limit")
_NON_NEGATIVE_SETTINGS = ("regularization", "limit_margin")
_COUNT_SETTINGS = {"max_iterations": 1, "restarts": 0}


class IKInputError(ArmdError, ValueError):
    """A malformed IK argument, refused before any solving: ``argument`` names it, ``reason`` says why.

    Its message is ``"argument: reason"``; callers that map it to their own errors (a socket
    param, a CLI option) read ``argument`` rather than parse the message.
    """

    def __init__(self, argument: str, reason: str) -> None:
        self.argument = argument
        self.reason = reason
        super().__init__(f"{argument}: {reason}")


@dataclass(frozen=True)
class Target:
    """A validated IK target in the base frame.

    ``kind`` is POSITION (only ``position`` matters), POSE (``rotation`` too) or AXIS (the tool's
    approach axis must point along the unit vector ``axis``).
    """

    kind: str
    position: np.ndarray
    rotation: np.ndarray | None = None
    axis: np.ndarray | None = None


def finite_vector(value: Any, length: int, name: str) -> np.ndarray:
    """``value`` as a finite float vector of ``length``, or IKInputError naming ``name``.

    A float64 array of that shape with a finite sum is accepted at once (a finite sum has finite
    terms); anything else takes the full conversion and checks, which name what is wrong."""
    fast = type(value) is np.ndarray and value.dtype is FLOAT64 and value.shape == (length,)
    if fast and math.isfinite(sum(value.tolist())):
        return value.copy()
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise IKInputError(name, f"expected {length} numbers, got {value!r}") from error
    if array.shape != (length,):
        raise IKInputError(name, f"expected shape ({length},), got {array.shape}")
    if not np.isfinite(array).all():
        raise IKInputError(name, f"contains NaN or infinity ({array.tolist()})")
    return array


def rotation_matrix(value: Any, name: str = "rotation") -> np.ndarray:
    """A 3×3 rotation matrix, or roll/pitch/yaw [rad] (URDF convention) made into one.

    A float64 3×3 array that is a rotation is accepted at once (orthonormal rows are finite); anything
    else takes the full conversion and checks, which name what is wrong."""
    if type(value) is np.ndarray and value.dtype is FLOAT64 and value.shape == (3, 3) and _is_rotation(value.tolist()):
        return value.copy()
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise IKInputError(name, f"expected a 3×3 rotation matrix or roll, pitch, yaw, got {value!r}") from error
    if array.shape == (3,):
        return rpy_to_matrix(*finite_vector(array, 3, name))
    if array.shape != (3, 3):
        raise IKInputError(name, f"expected a 3×3 rotation matrix or roll, pitch, yaw, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise IKInputError(name, "contains NaN or infinity")
    if not _is_rotation(array.tolist()):
        raise IKInputError(
            name, f"not a rotation matrix (needs RᵀR = I and det R = +1, got det {np.linalg.det(array):.6g})"
        )
    return array


def _is_rotation(rows: list[list[float]]) -> bool:
    """Rows (3 × 3 floats) orthonormal to ROTATION_TOLERANCE, determinant +1 (``transforms.is_rotation`` on
    floats); False for any NaN or infinity (its row's norm is not 1)."""
    (a, b, c), (d, e, f), (g, h, i) = rows
    off_identity = (
        a * a + b * b + c * c - 1.0, d * d + e * e + f * f - 1.0, g * g + h * h + i * i - 1.0,
        a * d + b * e + c * f, a * g + b * h + c * i, d * g + e * h + f * i,
    )  # fmt: skip
    if not all(abs(x) <= ROTATION_TOLERANCE for x in off_identity):
        return False
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0.0


def make_target(position: Any, rotation: Any = None, axis: Any = None) -> Target:
    """Validate a position with at most one of a rotation and an approach axis."""
    point = finite_vector(position, 3, "position")
    if rotation is not None and axis is not None:
        raise IKInputError("rotation, axis", "give one of them, not both")
    if rotation is not None:
        return Target(POSE, point, rotation=rotation_matrix(rotation))
    if axis is not None:
        direction = finite_vector(axis, 3, "axis")
        norm = float(np.linalg.norm(direction))
        if norm < 1e-9:
            raise IKInputError("axis", f"must be a non-zero direction, got {direction.tolist()}")
        return Target(AXIS, point, axis=direction / norm)
    return Target(POSITION, point)


def make_seed(seed: Any, lower: np.ndarray, upper: np.ndarray, default: np.ndarray) -> np.ndarray:
    """The start configuration: ``seed`` clipped into the limits, or ``default`` (already within them).
    (``np.clip``'s own checks cost more than the two comparisons at this size.)"""
    if seed is None:
        return default
    return np.minimum(np.maximum(finite_vector(seed, lower.size, "seed"), lower), upper)


def make_settings(base: IKSettings, options: dict[str, Any]) -> IKSettings:
    """``base`` with per-call ``options`` applied; unknown names and bad values are refused."""
    known = {f.name for f in dataclasses.fields(IKSettings)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise IKInputError("options", f"unknown {', '.join(unknown)}; expected some of {', '.join(sorted(known))}")
    settings = dataclasses.replace(base, **options)
    for name in _POSITIVE_SETTINGS:
        value = getattr(settings, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise IKInputError(name, f"must be a positive number, got {value!r}")
    for name in _NON_NEGATIVE_SETTINGS:
        value = getattr(settings, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise IKInputError(name, f"must be a number ≥ 0, got {value!r}")
    for name, least in _COUNT_SETTINGS.items():
        value = getattr(settings, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise IKInputError(name, f"must be an integer ≥ {least}, got {value!r}")
    if settings.prefer not in PREFER_CHOICES:
        raise IKInputError("prefer", f"must be one of {', '.join(PREFER_CHOICES)}, got {settings.prefer!r}")
    if "plane" in options:
        settings = dataclasses.replace(settings, plane=make_plane(settings.plane))
    return settings


PLANE_ARM, PLANE_NONE = "arm", "none"
MIN_NORMAL = 1e-9  # a plane normal shorter than this has no direction


def make_plane(value: Any) -> PlaneSpec | None:
    """A validated plane: ``"arm"``, ``"none"`` or None (no plane), a PlaneSpec, a mapping
    ``{normal, point[, links]}``, or six numbers NX NY NZ PX PY PZ (the normal, then a point) [m]."""
    if value is None or value == PLANE_NONE:
        return None
    if value == PLANE_ARM:
        return PlaneSpec()
    if isinstance(value, PlaneSpec):
        if value.normal is None:
            return value
        value = {"normal": value.normal, "point": value.point, "links": value.links}
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"normal", "point", "links"})
        if unknown or "normal" not in value or "point" not in value:
            raise IKInputError("plane", f"expected {{normal, point[, links]}}, got keys {sorted(value)}")
        normal, point, links = value["normal"], value["point"], value.get("links", ())
    elif isinstance(value, str):
        raise IKInputError("plane", f"expected {PLANE_ARM}, {PLANE_NONE} or {{normal, point}}, got {value!r}")
    else:
        numbers = finite_vector(value, 6, "plane")
        normal, point, links = numbers[:3], numbers[3:], ()
    direction = finite_vector(normal, 3, "plane.normal")
    length = float(np.linalg.norm(direction))
    if length < MIN_NORMAL:
        raise IKInputError("plane.normal", "must not be the zero vector")
    origin = finite_vector(point, 3, "plane.point")
    if isinstance(links, str) or not all(isinstance(name, str) for name in links):
        raise IKInputError("plane.links", f"expected a list of joint names, got {links!r}")
    unit = direction / length
    return PlaneSpec(
        (float(unit[0]), float(unit[1]), float(unit[2])),
        (float(origin[0]), float(origin[1]), float(origin[2])),
        tuple(links),
    )
