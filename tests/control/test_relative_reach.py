"""Relative reaches: an offset from the measured tool position, in the base frame or the tool's own axes."""

from __future__ import annotations

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import Controller
from armd.control.requests import ReachOptions
from armd.errors import InvalidParam
from armd.ik.target import POSITION, Target
from tests.support.fake_bus import FakeBus, FakeClock

ARM = load_arm("wx250s")
PERIOD = 0.01
TOLERANCE = 0.002  # [m]
START = np.array([0.2, 0.1, 0.2, 0.3, 0.5, 0.2])


def reach_by(frame: str, offset: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """(the tool pose before, the tool position after) a relative reach from START."""
    clock = FakeClock()
    controller = Controller(ARM, FakeBus(ARM.spec, START, torque=True), clock=clock)
    controller.start(thread=False)
    before = ARM.fk(START)
    motion = controller.reach_relative(frame, Target(POSITION, np.array(offset)), ReachOptions(speed=1.0))
    for _ in range(3000):
        if motion.done:
            break
        controller.step()
        clock.advance(PERIOD)
    return before, motion.wait(0).measured_position


def test_a_base_frame_offset_moves_the_tool_by_it() -> None:
    before, after = reach_by("base", [0.0, 0.03, -0.02])
    np.testing.assert_allclose(after, before[:3, 3] + [0.0, 0.03, -0.02], atol=TOLERANCE)


def test_a_tool_frame_offset_moves_along_the_tools_axes() -> None:
    before, after = reach_by("tool", [0.03, 0.0, 0.0])
    np.testing.assert_allclose(after, before[:3, 3] + 0.03 * before[:3, 0], atol=TOLERANCE)


def test_an_unknown_frame_is_refused() -> None:
    controller = Controller(ARM, FakeBus(ARM.spec, START, torque=True), clock=FakeClock())
    controller.start(thread=False)
    with pytest.raises(InvalidParam, match="base or tool"):
        controller.reach_relative("world", Target(POSITION, np.zeros(3)))
