"""Straight Cartesian lines of the tool, as joint trajectories the control loop samples.

A line is IK at waypoints along the segment, each seeded by the previous one, checked
for reachability, joint jumps and joint limits before anything moves; a cubic spline through the
waypoints' joint angles is then time-scaled (a trapezoid in the path parameter, ``profile``) within
the joint limits, so velocity stays continuous and the tool stays on the segment between waypoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from armd.errors import UnreachableError
from armd.motion.profile import TINY, ThreePhaseProfile, plan_joint_move

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

    from armd.arm import Arm

LINE_STEP = 0.005  # waypoint spacing along a Cartesian line [m]
LINE_ROTATION_STEP = 0.05  # waypoint spacing of the tool's rotation along a line [rad]
MAX_JOINT_STEP = 0.25  # a joint moving more than this between adjacent waypoints is a jump [rad]
LIMIT_MARGIN = 1e-3  # an intermediate waypoint this close to a joint limit cannot be followed [rad]
CURVATURE_SHARE = 0.5  # fraction of each joint's acceleration a line may spend on path curvature
SAMPLED_BOUND_SHARE = 0.98  # a line's limits are bounded at samples: keep this share of them
SPLINE_SAMPLES = 8  # samples per waypoint interval when bounding a line's joint derivatives


@dataclass(frozen=True)
class LineTrajectory:
    """A tool straight line: a joint spline over path parameter s ∈ [0, 1], time-scaled by a trapezoid in s."""

    spline: CubicSpline
    timing: ThreePhaseProfile
    waypoints: np.ndarray
    duration: float
    goal: np.ndarray

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Setpoint and velocity at t [s]; exactly (goal, 0) from ``duration`` on."""
        if t >= self.duration:
            return self.goal.copy(), np.zeros_like(self.goal)
        s, s_dot = self.timing.sample(t)
        return self.spline(s[0]), self.spline(s[0], 1) * s_dot[0]


def _axis_path(start: np.ndarray, end: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Unit directions turning from ``start`` to ``end`` at constant angular rate (spherical interpolation)."""
    start = start / np.linalg.norm(start)
    end = end / np.linalg.norm(end)
    angle = math.acos(float(np.clip(start @ end, -1.0, 1.0)))
    if angle <= TINY:
        return np.repeat(end[None, :], len(fractions), axis=0)
    weights_start = np.sin((1.0 - fractions) * angle) / math.sin(angle)
    weights_end = np.sin(fractions * angle) / math.sin(angle)
    return weights_start[:, None] * start + weights_end[:, None] * end


def line_waypoints(
    arm: Arm, start_q: Any, position: Any, rotation: Any = None, axis: Any = None
) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """Fractions along the line and the IK targets (position, rotation, axis keyword arguments) there."""
    from scipy.spatial.transform import Rotation, Slerp  # imported late: only lines need it

    start_pose = arm.fk(np.asarray(start_q, dtype=float))
    p0 = start_pose[:3, 3]
    p1 = np.asarray(position, dtype=float)
    length = float(np.linalg.norm(p1 - p0))
    steps = max(1, math.ceil(length / LINE_STEP))
    rotations = axes = None
    if rotation is not None:
        ends = Rotation.from_matrix(np.stack([start_pose[:3, :3], np.asarray(rotation, dtype=float)]))
        angle = float(np.linalg.norm((ends[0].inv() * ends[1]).as_rotvec()))
        steps = max(steps, math.ceil(angle / LINE_ROTATION_STEP))
    elif axis is not None:
        approach_now = start_pose[:3, :3] @ arm.chain.approach
        target_axis = np.asarray(axis, dtype=float)
        cosine = approach_now @ target_axis / np.linalg.norm(target_axis)
        angle = math.acos(float(np.clip(cosine, -1.0, 1.0)))
        steps = max(steps, math.ceil(angle / LINE_ROTATION_STEP))
    fractions = np.linspace(0.0, 1.0, steps + 1)
    if rotation is not None:
        rotations = Slerp([0.0, 1.0], ends)(fractions).as_matrix()
        rotations[-1] = np.asarray(rotation, dtype=float)
    elif axis is not None:
        axes = _axis_path(approach_now, np.asarray(axis, dtype=float), fractions)
    points = p0 + fractions[:, None] * (p1 - p0)
    points[-1] = p1
    targets = [
        {
            "position": points[k],
            "rotation": None if rotations is None else rotations[k],
            "axis": None if axes is None else axes[k],
        }
        for k in range(len(fractions))
    ]
    return fractions, points, targets


def _line_failure(
    what: str, k: int, fractions: np.ndarray, length: float, result: Any, q: np.ndarray
) -> UnreachableError:
    """The error for waypoint k of a line: where along it, and what went wrong."""
    along = float(fractions[k] * length)
    return UnreachableError(
        f"linear: the line cannot be followed {along:.3f} m ({100 * fractions[k]:.0f}%) along "
        f"(waypoint {k} of {len(fractions) - 1}): {what}; nothing moved",
        {
            "closest_distance": float(result.position_error),
            "q": [float(x) for x in q],
            "along": along,
            "fraction": float(fractions[k]),
        },
    )


def plan_line_waypoints(
    arm: Arm, start_q: Any, position: Any, rotation: Any = None, axis: Any = None
) -> tuple[np.ndarray, np.ndarray, Any]:
    """IK at every waypoint along the line, each seeded by the previous one; raises at the first that fails.

    Returns (fractions, joint waypoints (N+1, dof), the last waypoint's IKResult).
    """
    start_q = np.asarray(start_q, dtype=float)
    fractions, points, targets = line_waypoints(arm, start_q, position, rotation, axis)
    length = float(np.linalg.norm(points[-1] - points[0]))
    lower, upper = arm.lower, arm.upper
    waypoints = [start_q]
    result = None
    for k in range(1, len(targets)):
        result = arm.ik(**targets[k], seed=waypoints[-1])
        q = np.asarray(result.q, dtype=float)
        if not result.success:
            what = f"the target there is out of reach (closest {result.position_error * 1000:.1f} mm)"
            raise _line_failure(what, k, fractions, length, result, q)
        step = np.abs(q - waypoints[-1])
        worst = int(np.argmax(step))
        if step[worst] > MAX_JOINT_STEP:
            what = f"joint {arm.joint_names[worst]} would jump {step[worst]:.2f} rad between waypoints"
            raise _line_failure(what, k, fractions, length, result, q)
        if k < len(targets) - 1:
            _check_limit_proximity(arm, q, start_q, k, fractions, length, result, lower, upper)
        waypoints.append(q)
    return fractions, np.array(waypoints), result


def _check_limit_proximity(
    arm: Arm,
    q: np.ndarray,
    start_q: np.ndarray,
    k: int,
    fractions: np.ndarray,
    length: float,
    result: Any,
    lower: np.ndarray,
    upper: np.ndarray,
) -> None:
    """Raise if an intermediate waypoint presses a joint against a limit the start was not already at."""
    at_lower = (q - lower < LIMIT_MARGIN) & (start_q - lower >= LIMIT_MARGIN)
    at_upper = (upper - q < LIMIT_MARGIN) & (upper - start_q >= LIMIT_MARGIN)
    pressed = np.flatnonzero(at_lower | at_upper)
    if pressed.size:
        i = int(pressed[0])
        bound = lower[i] if at_lower[i] else upper[i]
        what = f"joint {arm.joint_names[i]} reaches its limit {bound:.3f} rad"
        raise _line_failure(what, k, fractions, length, result, q)


def time_scale_path(
    waypoints: np.ndarray, fractions: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray
) -> tuple[CubicSpline, ThreePhaseProfile]:
    """Time-scale a joint spline through ``waypoints`` at ``fractions`` within per-joint limits.

    Bounds: |q'(s)|·ṡ ≤ v and |q''(s)|·ṡ² + |q'(s)|·|s̈| ≤ a at dense samples, with curvature
    allowed at most CURVATURE_SHARE of a, so velocity and acceleration stay within the limits.
    """
    from scipy.interpolate import CubicSpline  # imported late: scipy costs half a second at start-up

    velocity = velocity * SAMPLED_BOUND_SHARE
    acceleration = acceleration * SAMPLED_BOUND_SHARE
    spline = CubicSpline(fractions, waypoints, axis=0)
    dense = np.linspace(0.0, 1.0, SPLINE_SAMPLES * (len(fractions) - 1) + 1)
    first = np.abs(spline(dense, 1))
    second = np.abs(spline(dense, 2))
    with np.errstate(divide="ignore"):
        s_dot = min(
            float(np.min(velocity / first)),
            float(np.min(np.sqrt(CURVATURE_SHARE * acceleration / second))),
        )
        s_ddot = float(np.min((acceleration - second * s_dot * s_dot) / first))
    if not math.isfinite(s_dot):  # nothing moves
        s_dot = s_ddot = 1.0
    timing = plan_joint_move([0.0], [1.0], np.array([s_dot]), np.array([s_ddot]))
    return spline, timing


def plan_line(
    arm: Arm,
    start_q: Any,
    position: Any,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    *,
    rotation: Any = None,
    axis: Any = None,
) -> tuple[LineTrajectory, Any]:
    """A straight tool line from FK(start_q) to ``position`` (and rotation/axis), starting and ending at rest.

    Raises UnreachableError naming the first waypoint that fails; returns the trajectory and the
    final waypoint's IKResult.
    """
    fractions, waypoints, result = plan_line_waypoints(arm, start_q, position, rotation, axis)
    spline, timing = time_scale_path(waypoints, fractions, velocity, acceleration)
    trajectory = LineTrajectory(spline, timing, waypoints, timing.duration, waypoints[-1].copy())
    return trajectory, result
