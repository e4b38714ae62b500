"""Trajectories played one after another as one: an approach, a recording, the moves between its loops.

Each part must start where the one before it ends, at rest (joint moves and playbacks do), so the
whole is continuous in position and velocity; the loop samples it like any other trajectory.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from itertools import accumulate

import numpy as np

from armd.motion.profile import Trajectory


class TrajectorySequence:
    """``parts`` back to back: sampled at t, the part running at t, from its own start."""

    def __init__(self, parts: Sequence[Trajectory]) -> None:
        if not parts:
            raise ValueError("a trajectory sequence needs at least one part")
        self.parts = tuple(parts)
        self._starts = [0.0, *accumulate(part.duration for part in self.parts)][:-1]
        self._duration = self._starts[-1] + self.parts[-1].duration

    @property
    def duration(self) -> float:
        """The sum of the parts' durations [s]."""
        return self._duration

    @property
    def goal(self) -> np.ndarray:
        """Where the last part ends."""
        return self.parts[-1].goal

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Setpoint and velocity at t [s] from the start of the first part; (goal, 0) from ``duration`` on."""
        if t >= self._duration:
            return self.goal.copy(), np.zeros_like(self.goal)
        index = max(bisect.bisect_right(self._starts, t) - 1, 0)
        return self.parts[index].sample(t - self._starts[index])

    def gripper_goal(self, t: float) -> float | None:
        """The gripper angle at t: the running part's, or for a part that asks none (a joint move) the angle
        the next part that asks one starts with; None if no part asks for the gripper."""
        index = max(bisect.bisect_right(self._starts, t) - 1, 0)
        for number, part in enumerate(self.parts[index:], start=index):
            goal = getattr(part, "gripper_goal", None)
            angle = None if goal is None else goal(t - self._starts[number] if number == index else 0.0)
            if angle is not None:
                return float(angle)
        return None
