"""A position-only reach on the wx250s points the tool along the target's bearing when that is no farther."""

from __future__ import annotations

import math

import numpy as np

from armd import load_arm
from armd.control.bearing import TIE_S, move_time, prefer_bearing
from armd.control.controller import Controller
from armd.ik.target import make_target
from armd.spec import ControllerSpec
from tests.support.fake_bus import FakeBus, FakeClock

ARM = load_arm("wx250s")
APPROACH = np.asarray(ARM.spec.tool.approach)
TWISTED_NEARER = (np.radians([-5.4, 11.3, 5.8, 34.7, 49.4, -46.5]), np.array([0.2469, -0.3063, 0.4301]))
"""A start pose with the forearm rolled, and a target for which turning the heading to the bearing is nearer."""
TWISTED_FARTHER = (np.radians([-59.0, -33.9, 3.4, -69.7, -47.8, 59.9]), np.array([0.1394, -0.4101, 0.4395]))
"""One for which it is farther: the free answer stands."""


def heading_error(q: np.ndarray, target: np.ndarray) -> float:
    """[rad] How far the tool's approach heading is from the target's bearing."""
    approach = ARM.fk(q)[:3, :3] @ APPROACH
    error = math.atan2(approach[1], approach[0]) - math.atan2(target[1], target[0])
    return abs((error + math.pi) % (2 * math.pi) - math.pi)


def test_a_twisted_start_gets_the_bearing_answer_when_its_move_is_no_longer() -> None:
    start, target = TWISTED_NEARER
    free = ARM.ik(target, seed=start)
    assert free.success and heading_error(free.q, target) > math.radians(5)
    chosen = prefer_bearing(ARM, target, free, start)
    assert chosen.success and chosen.rotation_error == 0.0
    assert np.linalg.norm(ARM.fk(chosen.q)[:3, 3] - target) < 1e-3
    assert heading_error(chosen.q, target) < 1e-3
    assert move_time(ARM, chosen.q, start) <= move_time(ARM, free.q, start) + TIE_S


def test_the_free_answer_stands_when_the_bearing_one_is_farther() -> None:
    start, target = TWISTED_FARTHER
    free = ARM.ik(target, seed=start)
    chosen = prefer_bearing(ARM, target, free, start)
    assert chosen is free and heading_error(free.q, target) > math.radians(5)


def test_a_target_on_the_base_axis_has_no_bearing_and_keeps_the_free_answer() -> None:
    start = np.asarray(ARM.spec.rest)
    target = np.array([0.0, 0.0, 0.55])
    free = ARM.ik(target, seed=start)
    assert prefer_bearing(ARM, target, free, start) is free


def reached_q(relative: bool) -> np.ndarray:
    """Where a controller's reach to the TWISTED_NEARER target ends: absolute, or as a relative move."""
    start, target = TWISTED_NEARER
    clock = FakeClock()
    controller = Controller(ARM, FakeBus(ARM.spec, start), ControllerSpec(), clock=clock)
    controller.start(thread=False)
    if relative:
        motion = controller.reach_relative("base", make_target(target - ARM.fk(start)[:3, 3]))
    else:
        motion = controller.reach(make_target(target))
    for _ in range(3000):
        if motion.done:
            break
        clock.advance(0.01)
        controller.step()
    return np.asarray(motion.wait(0).q)


def test_the_controller_reach_points_the_tool_along_the_bearing_and_a_relative_reach_does_not() -> None:
    target = TWISTED_NEARER[1]
    assert heading_error(reached_q(relative=False), target) < 1e-3
    assert heading_error(reached_q(relative=True), target) > math.radians(5)
