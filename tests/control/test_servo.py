"""Streamed setpoints (``servo``): checked against the limits and a maximum step; the arm holds when they stop."""

from __future__ import annotations

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import SERVO_HOLD_AFTER, SERVO_STEP_TIME, Controller
from armd.errors import InvalidParam, TorqueOffError
from armd.ik.target import POSITION, Target
from armd.motion.profile import scaled_limits
from tests.support.fake_bus import FakeBus, FakeClock
from tests.support.stepped import stepped_controller

ARM = load_arm("wx250s")
PERIOD = 0.01
VELOCITY, _ = scaled_limits(ARM, 1.0)
START = np.array(ARM.rest)


def started() -> tuple[Controller, FakeBus, FakeClock]:
    """A manually stepped controller on a fake bus standing at the rest pose, torque on."""
    return stepped_controller(ARM, START)


def cycle(controller: Controller, clock: FakeClock, cycles: int = 1) -> None:
    """Run ``cycles`` control cycles."""
    for _ in range(cycles):
        controller.step()
        clock.advance(PERIOD)


def test_a_stream_of_setpoints_is_followed_within_the_limits() -> None:
    controller, bus, clock = started()
    step = np.zeros(ARM.dof)
    step[0] = 0.5 * VELOCITY[0] * 2 * PERIOD  # half speed, one setpoint every other cycle
    for k in range(1, 51):
        controller.servo(START + k * step)
        cycle(controller, clock, 2)
    cycle(controller, clock, 100)
    np.testing.assert_allclose(bus.positions, START + 50 * step, atol=1e-6)
    moves = np.abs(np.diff(np.array(bus.writes), axis=0)) / PERIOD
    assert np.all(moves <= VELOCITY * 1.001)


def test_without_a_new_setpoint_the_arm_brakes_and_holds_short_of_it() -> None:
    controller, bus, clock = started()
    goal = START.copy()
    goal[0] += 0.9 * VELOCITY[0] * SERVO_STEP_TIME
    controller.servo(goal)
    cycle(controller, clock, int(SERVO_HOLD_AFTER / PERIOD) + 200)
    assert controller.state().mode.value == "holding"
    assert START[0] < bus.positions[0] < goal[0]  # it braked on its way: the stream stopped


def test_setpoints_outside_the_limits_or_too_far_are_refused() -> None:
    controller, bus, clock = started()
    far = START.copy()
    far[1] += 2 * VELOCITY[1] * SERVO_STEP_TIME
    with pytest.raises(InvalidParam, match="would step"):
        controller.servo(far)
    outside = START.copy()
    outside[2] = ARM.upper[2] + 0.01
    with pytest.raises(InvalidParam, match="outside"):
        controller.servo(outside)
    cycle(controller, clock, 10)
    np.testing.assert_allclose(bus.positions, START)


def test_a_cartesian_setpoint_is_solved_from_the_current_goal() -> None:
    controller, bus, clock = started()
    tool = ARM.fk(START)[:3, 3]
    up = tool + np.array([0.0, 0.0, 0.01])
    goal = controller.servo(target=Target(POSITION, up))
    cycle(controller, clock, 5)
    controller.servo(goal)  # keep it alive until it arrives
    cycle(controller, clock, 100)
    np.testing.assert_allclose(ARM.fk(bus.positions)[:3, 3], up, atol=1e-3)


def test_servo_is_refused_while_teaching() -> None:
    controller, _, _ = started()
    controller.teach()
    with pytest.raises(TorqueOffError, match="teaching"):
        controller.servo(START)
