"""Checks the controller tests make of a motion: how it ended, and that the commands sent stay smooth."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from armd.control.requests import Motion
from armd.errors import MotionInterrupted


def assert_interrupted(motion: Motion, reason: str) -> None:
    """``motion`` has ended, interrupted for ``reason`` (its wait raises at once)."""
    with pytest.raises(MotionInterrupted) as caught:
        motion.wait(0)
    assert caught.value.data["reason"] == reason


def assert_acceleration_within(sent: Sequence[Sequence[float]] | np.ndarray, period: float, limit: float) -> None:
    """No joint of the positions ``sent`` once a ``period`` accelerates past ``limit`` (0.1 % rounding slack)."""
    velocity = np.diff(np.asarray(sent), axis=0) / period
    assert np.all(np.abs(np.diff(velocity, axis=0)) / period <= limit * 1.001 + 1e-6)
