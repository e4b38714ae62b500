"""Joint-space motion in time: synchronised trapezoidal moves and stops, sampled by the control loop.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from armd.arm import Arm

TINY = 1e-12  # distances [rad] and times [s] below this are zero


class Trajectory(Protocol):
    """A motion the loop samples: joint setpoints and velocities at t [s] from its start."""

    @property
    def duration(self) -> float:
        """How long the motion takes [s]."""
        ...

    @property
    def goal(self) -> np.ndarray:
        """Where it ends [rad]."""
        ...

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

    def positions(self, times: np.ndarray) -> np.ndarray:
        """Setpoints (M, dof) at many times (M,) [s]: ``sample``'s positions, vectorised (for the collision check)."""
        t = np.maximum(np.asarray(times, dtype=float), 0.0)[:, None]
        tau1 = np.minimum(t, self.t1)
        tau2 = np.clip(t - self.t1, 0.0, self.t2)
        tau3 = np.clip(t - self.t1 - self.t2, 0.0, self.t3)
        position = (
            self.start
            + self.start_velocity * tau1
            + 0.5 * self.acc1 * tau1 * tau1
            + self.cruise * (tau2 + tau3)
            + 0.5 * self.acc3 * tau3 * tau3
        )
        return np.where(t >= self.duration, self.goal, position)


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
