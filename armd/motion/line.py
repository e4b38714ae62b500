"""Trajectories the control loop samples: joint-space moves, stops and Cartesian straight lines.

Profile: trapezoidal velocity (piecewise-constant acceleration), per joint, three phases —
ramp from the start velocity v0 to a cruise velocity vc at ±a, cruise, ramp from vc to 0 at ∓a.
Why trapezoidal: the config gives velocity and acceleration limits only (no jerk), the trapezoid is
time-optimal under exactly those, it is continuous in velocity, it admits a non-zero start velocity
(so a preempting goal blends from the current motion), and its closed form is cheap enough for the
control loop to plan in a cycle. The acceleration steps it leaves are smoothed by the servos'
position loop at the setpoint rate.

Synchronisation: every joint's time-optimal duration is computed in closed form; the slowest one
sets the duration T, and every other joint gets the cruise velocity that covers its distance in
exactly T (the distance at fixed T is monotonic in vc, piecewise quadratic, so it is solved exactly).
All joints start together and arrive together at rest.

A Cartesian line is IK at waypoints along the segment, each seeded by the previous one, checked
for reachability, joint jumps and joint limits before anything moves; a cubic spline through the
waypoints' joint angles is then time-scaled (a trapezoid in the path parameter) within the joint
limits, so velocity stays continuous and the tool stays on the segment between waypoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from armd.errors import UnreachableError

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
TINY = 1e-12  # distances [rad] and times [s] below this are zero


class Trajectory(Protocol):
    """A motion the loop samples: joint setpoints and velocities at t [s] from its start."""

    duration: float
    goal: np.ndarray

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Setpoint q [rad] and velocity [rad/s] at time t; at and after ``duration``, (goal, 0)."""
        ...


def scaled_limits(arm: Arm, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint velocity and acceleration limits at a speed scale (v·s, a·s²: the same motion, slower)."""
    velocity = np.array([j.limits.velocity for j in arm.spec.joints]) * speed
    acceleration = np.array([j.limits.acceleration for j in arm.spec.joints]) * speed * speed
    return velocity, acceleration


def full_acceleration(arm: Arm) -> np.ndarray:
    """Per-joint acceleration limits at full scale (what a stop may use)."""
    return np.array([j.limits.acceleration for j in arm.spec.joints])


@dataclass(frozen=True)
class ThreePhaseProfile:
    """Per-joint piecewise-constant acceleration: acc1 for t1, cruise at vc for t2, acc3 for t3.

    Arrays are (dof,); t1 + t2 + t3 equals ``duration`` for every joint.
    """

    start: np.ndarray
    start_velocity: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    t3: np.ndarray
    acc1: np.ndarray
    acc3: np.ndarray
    cruise: np.ndarray
    duration: float
    goal: np.ndarray

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Setpoint and velocity at t [s]; exactly (goal, 0) from ``duration`` on."""
        if t >= self.duration:
            return self.goal.copy(), np.zeros_like(self.goal)
        t = max(t, 0.0)
        tau1 = np.minimum(t, self.t1)
        tau2 = np.clip(t - self.t1, 0.0, self.t2)
        tau3 = np.clip(t - self.t1 - self.t2, 0.0, self.t3)
        v0 = self.start_velocity
        position = (
            self.start
            + v0 * tau1
            + 0.5 * self.acc1 * tau1 * tau1
            + self.cruise * (tau2 + tau3)
            + 0.5 * self.acc3 * tau3 * tau3
        )
        velocity = v0 + self.acc1 * tau1 + self.acc3 * tau3
        return position, velocity


def _min_time(distance: float, v0: float, vmax: float, acc: float) -> float:
    """Shortest time [s] to travel ``distance`` and stop, from velocity v0, within vmax and acc."""
    stop_distance = v0 * abs(v0) / (2.0 * acc)
    remaining = distance - stop_distance
    if abs(remaining) <= TINY:
        return abs(v0) / acc
    sign = math.copysign(1.0, remaining)
    peak = math.sqrt(acc * sign * distance + 0.5 * v0 * v0)
    if peak <= vmax:
        return (peak - sign * v0) / acc + peak / acc
    t1 = abs(vmax - sign * v0) / acc
    t3 = vmax / acc
    displacement = 0.5 * (v0 + sign * vmax) * t1 + 0.5 * sign * vmax * t3
    return t1 + (distance - displacement) / (sign * vmax) + t3


def _distance(vc: float, v0: float, acc: float, duration: float) -> float:
    """Distance covered in ``duration`` by the three-phase profile with cruise velocity vc."""
    t1 = abs(vc - v0) / acc
    t3 = abs(vc) / acc
    t2 = duration - t1 - t3
    return 0.5 * (v0 + vc) * t1 + vc * t2 + 0.5 * vc * t3


def _cruise_for(distance: float, v0: float, vmax: float, acc: float, duration: float) -> float:
    """The cruise velocity that covers ``distance`` in exactly ``duration`` (duration ≥ the minimum)."""
    low = max(-vmax, 0.5 * (v0 - acc * duration))
    high = min(vmax, 0.5 * (v0 + acc * duration))
    breaks = sorted({low, high, min(max(0.0, low), high), min(max(v0, low), high)})
    values = [_distance(b, v0, acc, duration) for b in breaks]
    if distance <= values[0]:
        return breaks[0]
    if distance >= values[-1]:
        return breaks[-1]
    for (left, right), (d_left, d_right) in zip(pairwise(breaks), pairwise(values), strict=True):
        if d_left <= distance <= d_right:
            return _solve_piece(distance, v0, acc, duration, left, right)
    raise AssertionError("distance is bracketed by the breakpoints")  # pragma: no cover


def _solve_piece(distance: float, v0: float, acc: float, duration: float, left: float, right: float) -> float:
    """Solve distance(vc) = distance on [left, right], where it is one quadratic in vc."""
    if right - left <= TINY:
        return left
    middle = 0.5 * (left + right)
    s1 = math.copysign(1.0, middle - v0)
    s3 = math.copysign(1.0, middle)
    a = -(s1 + s3) / (2.0 * acc)
    b = duration + s1 * v0 / acc
    c = -s1 * v0 * v0 / (2.0 * acc) - distance
    if abs(a) <= TINY:
        root = -c / b if abs(b) > TINY else middle
    else:
        disc = max(b * b - 4.0 * a * c, 0.0)
        q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
        candidates = [r for r in (q / a, c / q if q != 0.0 else middle) if left - 1e-9 <= r <= right + 1e-9]
        root = candidates[0] if candidates else middle
    return min(max(root, left), right)


def _braking_acceleration(
    start: np.ndarray, v0: np.ndarray, acceleration: np.ndarray, lower: np.ndarray | None, upper: np.ndarray | None
) -> np.ndarray:
    """Accelerations at least high enough for each moving joint to stop before the limit it moves toward."""
    if lower is None or upper is None:
        return acceleration
    room = np.where(v0 > 0, upper - start, start - lower)
    needed = np.where(room > TINY, v0 * v0 / (2.0 * np.maximum(room, TINY)), np.inf)
    return np.where(v0 != 0, np.maximum(acceleration, needed), acceleration)


def plan_joint_move(
    start: Any,
    goal: Any,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    start_velocity: Any = None,
    *,
    brake_limit: np.ndarray | None = None,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
) -> ThreePhaseProfile:
    """A synchronised trapezoidal move from (start, start_velocity) to rest at goal.

    ``velocity``/``acceleration`` are per-joint limits [rad/s], [rad/s²] (already speed-scaled).
    With a non-zero start velocity and ``lower``/``upper`` given, a joint brakes harder than its
    scaled acceleration (up to ``brake_limit``, its full-scale limit) when that is what keeps it
    inside its range.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    v0 = np.zeros_like(start) if start_velocity is None else np.asarray(start_velocity, dtype=float)
    acc = _braking_acceleration(start, v0, acceleration, lower, upper)
    if brake_limit is not None:
        acc = np.minimum(acc, np.maximum(brake_limit, acceleration))
    distance = goal - start
    joints = list(zip(distance, v0, velocity, acc, strict=True))
    duration = max((_min_time(d, v, vm, a) for d, v, vm, a in joints), default=0.0)
    cruise = np.array([_cruise_for(d, v, vm, a, duration) for d, v, vm, a in joints])
    t1 = np.abs(cruise - v0) / acc
    t3 = np.abs(cruise) / acc
    t2 = np.maximum(duration - t1 - t3, 0.0)
    return ThreePhaseProfile(
        start=start,
        start_velocity=v0,
        t1=t1,
        t2=t2,
        t3=t3,
        acc1=np.sign(cruise - v0) * acc,
        acc3=-np.sign(cruise) * acc,
        cruise=cruise,
        duration=float(duration),
        goal=goal.copy(),
    )


def plan_stop(position: Any, velocity: Any, acceleration: np.ndarray) -> ThreePhaseProfile:
    """Decelerate every joint to rest at once, all stopping together, within ``acceleration``.

    Each joint brakes at |v|/T, T the longest braking time, so the joints keep their velocity
    ratio: the arm stops along the direction it was moving in.
    """
    position = np.asarray(position, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    duration = float(np.max(np.abs(velocity) / acceleration, initial=0.0))
    zeros = np.zeros_like(position)
    if duration <= TINY:
        return ThreePhaseProfile(position, zeros, zeros, zeros, zeros, zeros, zeros, zeros, 0.0, position.copy())
    braking = -velocity / duration
    goal = position + 0.5 * velocity * duration
    full = np.full_like(position, duration)
    return ThreePhaseProfile(position, velocity, full, zeros, zeros, braking, zeros, zeros, duration, goal)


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
