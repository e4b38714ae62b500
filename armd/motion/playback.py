"""A recording as a trajectory the control loop follows, slowed down where it would break a joint limit.

The samples are joined by a monotone cubic (PCHIP): it passes through every sample, never
overshoots between two of them (so a recording within the joint limits stays within them), and
is continuous in velocity. One sample is repeated before the first and after the last, which
makes the curve start and end at rest: playback joins the move that brought the arm to the first
sample without a velocity step.

Timing: played at ``speed`` (1 = as recorded), the recording's time is stretched by
k = max(1/speed, max|q̇|/v_max, sqrt(max|q̈|/a_max)) over every joint and recorded interval. The
bounds are exact: on an interval the curve is a cubic, so |q̈| (linear) peaks at an end and |q̇|
(quadratic) at an end or its vertex. k above 1/speed means the recording was faster than the
limits allow; ``slowed`` says so, and by how much.

Gripper: a recording's gripper column is joined by the same kind of curve on the same time
scale; ``gripper_goal(t)`` is what the loop sends the gripper servo as the joints follow theirs
(the gripper servo's own profile and limits bound its speed; it is not part of the stretch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from armd.motion.recording import Recording

if TYPE_CHECKING:
    from scipy.interpolate import PchipInterpolator

SPEED_RANGE = (0.01, 10.0)  # playback speeds accepted (a fraction or multiple of the recorded speed)


@dataclass(frozen=True)
class PlaybackTrajectory:
    """A recording's joint curve, sampled at t / ``stretch`` of recorded time; (goal, 0) from ``duration`` on."""

    curve: PchipInterpolator
    start_time: float
    stretch: float
    duration: float
    goal: np.ndarray
    slowed: float  # how much slower than asked the limits made it (1.0: not at all)
    gripper: PchipInterpolator | None = None  # the recorded gripper angle, on the same time scale

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Setpoint and velocity at t [s] after the start of playback."""
        if t >= self.duration:
            return self.goal.copy(), np.zeros_like(self.goal)
        return self.curve(self._recorded(t)), self.curve(self._recorded(t), 1) / self.stretch

    def gripper_goal(self, t: float) -> float | None:
        """The gripper angle [rad] at t [s] after the start of playback (its last one from ``duration`` on);
        None when the recording has no gripper column."""
        if self.gripper is None:
            return None
        return float(self.gripper(self._recorded(min(t, self.duration))))

    def _recorded(self, t: float) -> float:
        """The recording's own time at t [s] of playback."""
        return self.start_time + max(t, 0.0) / self.stretch


def plan_playback(
    recording: Recording, velocity: np.ndarray, acceleration: np.ndarray, speed: float = 1.0
) -> PlaybackTrajectory:
    """The trajectory playing ``recording`` at ``speed`` within per-joint ``velocity``/``acceleration`` limits."""
    from scipy.interpolate import PchipInterpolator  # imported late: scipy costs half a second at start-up

    low, high = SPEED_RANGE
    if not (isinstance(speed, (int, float)) and low <= speed <= high):
        raise ValueError(f"speed: must be within {low:g}..{high:g} (1 = as recorded), got {speed!r}")
    t, q = recording.t, recording.q
    pad = float(t[1] - t[0]) if len(t) > 1 else 1.0
    times = np.concatenate([[t[0] - pad], t, [t[-1] + pad]])
    curve = PchipInterpolator(times, np.vstack([q[:1], q, q[-1:]]), axis=0)
    stretch = 1.0 / speed
    if len(t) > 1:
        peak_velocity, peak_acceleration = _peaks(curve)
        by_velocity = float(np.max(peak_velocity / velocity))
        by_acceleration = math.sqrt(float(np.max(peak_acceleration / acceleration)))
        stretch = max(stretch, by_velocity, by_acceleration)
    duration = float(t[-1] - t[0]) * stretch
    gripper = None
    if recording.gripper is not None:
        g = recording.gripper
        gripper = PchipInterpolator(times, np.concatenate([g[:1], g, g[-1:]]))
    return PlaybackTrajectory(curve, float(t[0]), stretch, duration, q[-1].copy(), stretch * speed, gripper)


def _peaks(curve: PchipInterpolator) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's largest |q̇| and |q̈| over the recorded intervals (the padding intervals at both ends left out).

    On an interval of length h, q = c0·s³ + c1·s² + c2·s + c3 (s from the interval's start), so
    q̈ = 6·c0·s + 2·c1 and q̇ = 3·c0·s² + 2·c1·s + c2, with its vertex at s = -c1 / (3·c0).
    """
    c0, c1, c2 = (curve.c[k, 1:-1] for k in range(3))
    h = np.diff(curve.x)[1:-1, None]
    acceleration = np.maximum(np.abs(2 * c1), np.abs(6 * c0 * h + 2 * c1))
    ends = np.maximum(np.abs(c2), np.abs(3 * c0 * h * h + 2 * c1 * h + c2))
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = -c1 / (3 * c0)
        inside = (c0 != 0) & (vertex > 0) & (vertex < h)
        at_vertex = np.where(inside, np.abs(c2 - c1 * c1 / (3 * c0)), 0.0)
    return np.max(np.maximum(ends, at_vertex), axis=0), np.max(acceleration, axis=0)
