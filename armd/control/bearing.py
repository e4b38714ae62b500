"""A position-only reach points the tool along the target's bearing from the base, when that is no farther.

Interbotix's ``set_ee_pose_components`` gives a target without a yaw the yaw of its bearing,
atan2(y, x): the gripper points away from the base, as people expect. armd does the same for an
absolute position-only reach, without ever making the motion longer for it:

- the free answer is the position-only solve from the measured pose, as before;
- the bearing answer keeps the free answer's approach pitch (the angle of the config's tool
  approach axis above the horizontal) and turns its heading to the bearing: it is the solve with
  that approach ``axis``, seeded from the free answer;
- "nearer" is the time of the synchronised joint move from the start pose, max_i |q_i − q0_i| / v_i
  over the joints' velocity limits v_i (every joint is scaled alike, so this orders the moves as
  their durations do); the bearing answer is taken when it reaches the target and its time is no
  longer than the free answer's (``TIE_S`` allows for rounding).

Left as the free answer: a target on the base's vertical axis (no bearing), and an approach
within ``MIN_HORIZONTAL`` of vertical (no heading to turn).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from armd.arm import Arm
from armd.ik.result import IKResult

TIE_S = 1e-3
"""[s] A bearing answer this much slower than the free one still counts as no farther."""
MIN_HORIZONTAL = 0.1
"""The least horizontal part of the unit approach axis for its heading to mean anything (about 6 deg off vertical)."""
MIN_RADIUS = 1e-6
"""[m] A target closer than this to the base's vertical axis has no bearing."""


def move_time(arm: Arm, q: np.ndarray, start: np.ndarray) -> float:
    """[s] How long the synchronised move from ``start`` to ``q`` takes at the joints' velocity limits."""
    velocity = np.array([joint.limits.velocity for joint in arm.spec.joints])
    return float(np.max(np.abs(np.asarray(q) - start) / velocity))


def bearing_answer(arm: Arm, position: np.ndarray, free: IKResult,
                   constraints: Sequence[Any] | None = None) -> IKResult | None:
    """The solve with the free answer's approach turned to the target's bearing, keeping the clearance the free
    solve kept (``constraints``; None: the arm's default); None where there is no bearing."""
    if math.hypot(position[0], position[1]) < MIN_RADIUS:
        return None
    approach = arm.fk(free.q)[:3, :3] @ np.asarray(arm.spec.tool.approach, dtype=float)
    horizontal = math.hypot(approach[0], approach[1])
    if horizontal < MIN_HORIZONTAL:
        return None
    bearing = math.atan2(position[1], position[0])
    axis = np.array([horizontal * math.cos(bearing), horizontal * math.sin(bearing), approach[2]])
    return arm.ik(position, axis=axis, seed=free.q, constraints=constraints)


def prefer_bearing(arm: Arm, position: np.ndarray, free: IKResult, start: np.ndarray,
                   constraints: Sequence[Any] | None = None) -> IKResult:
    """The bearing answer when it reaches the target and is no farther from ``start`` than ``free``; else ``free``."""
    if not free.success or not np.all(np.isfinite(start)):
        return free
    candidate = bearing_answer(arm, np.asarray(position, dtype=float), free, constraints)
    if candidate is None or not candidate.success:
        return free
    if move_time(arm, candidate.q, start) > move_time(arm, free.q, start) + TIE_S:
        return free
    return replace(candidate, rotation_error=0.0)  # no orientation was asked
