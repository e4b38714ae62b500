"""Clamping of commanded joint goals: the HAL's last software guard before bytes reach a servo.

Rules (the service's invariants):
- a goal that is NaN or infinite is refused, never clamped (it means a bug upstream);
- a goal is clamped into the joint's range [lower, upper];
- a joint found outside its range (moved by hand while limp) may only be commanded between
  where it is and its range, so it is never jumped to the limit: the allowed interval is
  [min(lower, present), max(upper, present)].
"""

from __future__ import annotations

import math

import numpy as np

from armd.errors import ArmdError


class InvalidCommandError(ArmdError, ValueError):
    """A commanded goal that cannot be sent at all: wrong shape, NaN or infinite."""


def allowed_interval(lower: float, upper: float, present: float) -> tuple[float, float]:
    """The goals a joint at ``present`` may be sent: its range, widened to include where it is."""
    if not math.isfinite(present):
        return lower, upper
    return min(lower, present), max(upper, present)


def clamp_goals(
    q: np.ndarray | list[float], lower: np.ndarray, upper: np.ndarray, present: np.ndarray, names: tuple[str, ...]
) -> np.ndarray:
    """Goals ``q`` [rad] (dof,) clamped per joint; InvalidCommandError on a bad shape or a non-finite goal.

    ``present`` [rad] (dof,) is the last measured position of each joint (NaN if unknown, in
    which case only the range applies).
    """
    goals = np.asarray(q, dtype=float)
    if goals.shape != (len(names),):
        raise InvalidCommandError(f"expected {len(names)} joint goals ({', '.join(names)}), got shape {goals.shape}")
    if not np.isfinite(goals).all():
        bad = [f"{name}={value}" for name, value in zip(names, goals, strict=True) if not math.isfinite(value)]
        raise InvalidCommandError("refusing non-finite joint goal(s): " + ", ".join(bad))
    # fmin/fmax ignore NaN: a joint whose present position is unknown keeps its plain range
    return np.minimum(np.maximum(goals, np.fmin(lower, present)), np.fmax(upper, present))


def clamp_scalar(value: float, lower: float, upper: float, present: float, name: str) -> float:
    """One goal clamped like ``clamp_goals`` (the gripper); InvalidCommandError when not finite."""
    if not math.isfinite(value):
        raise InvalidCommandError(f"refusing non-finite goal for {name}: {value}")
    low, high = allowed_interval(lower, upper, present)
    return min(max(float(value), low), high)
