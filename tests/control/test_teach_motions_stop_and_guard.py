"""The teach side's motions (playback, streamed setpoints, relative reach) obey stops and the collision guard."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from armd import load_arm
from armd.control import controller as controller_module
from armd.control.controller import SERVO_STEP_TIME, Controller
from armd.control.requests import MoveRequest, PathRequest, ReachOptions
from armd.errors import CollisionError, MotionInterrupted
from armd.ik.target import POSITION, Target
from armd.motion.profile import scaled_limits
from armd.motion.recording import Recording
from armd.motion.sequence import TrajectorySequence
from tests.support.fake_bus import FakeBus, FakeClock
from tests.support.stepped import stepped_controller

ARM = load_arm("wx250s")
PERIOD = 0.01
START = np.array(ARM.rest)
VELOCITY, _ = scaled_limits(ARM, 1.0)


def started() -> tuple[Controller, FakeBus, FakeClock]:
    """A manually stepped controller on a fake bus standing at the rest pose, torque on."""
    return stepped_controller(ARM, START)


def swing() -> Recording:
    """Two seconds moving the base out and back, at rest at both ends."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.02)
    q = np.tile(START, (len(t), 1))
    q[:, 0] += 0.3 * (1.0 - np.cos(np.pi * t)) / 2
    return Recording(ARM.joint_names, t, q, None)


def nudge() -> np.ndarray:
    """A streamed setpoint one small step from the rest pose."""
    goal = START.copy()
    goal[0] += 0.5 * VELOCITY[0] * SERVO_STEP_TIME
    return goal


MOTIONS: dict[str, Callable[[Controller, int], object]] = {
    "play": lambda c, epoch: c.play(swing(), epoch=epoch),
    "servo": lambda c, epoch: c.servo(nudge(), epoch=epoch),
    "relative_reach": lambda c, epoch: c.reach_relative(
        "base", Target(POSITION, np.array([0.0, 0.0, 0.02])), ReachOptions(speed=1.0), epoch=epoch
    ),
    "relative_linear_reach": lambda c, epoch: c.reach_relative(
        "tool", Target(POSITION, np.array([0.02, 0.0, 0.0])), ReachOptions(speed=1.0, linear=True), epoch=epoch
    ),
}


@pytest.mark.parametrize("kind", list(MOTIONS))
def test_a_stop_after_the_request_arrived_cancels_it_and_nothing_moves(kind: str) -> None:
    controller, bus, clock = started()
    arrived = controller.stop_count
    controller.stop()
    with pytest.raises(MotionInterrupted) as caught:
        MOTIONS[kind](controller, arrived)
    assert caught.value.data["reason"] == "stop"
    for _ in range(50):
        controller.step()
        clock.advance(PERIOD)
    assert all(np.array_equal(w, START) for w in bus.writes)
    assert controller.state().mode.value == "holding"


@pytest.mark.parametrize("kind", list(MOTIONS))
def test_the_collision_guard_sees_it_before_it_is_queued(kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    controller, bus, clock = started()
    seen: list[MoveRequest | PathRequest] = []

    def colliding(arm, request, published, model=None) -> None:
        seen.append(request)
        raise CollisionError("would collide", {})

    monkeypatch.setattr(controller_module, "check_request", colliding)
    with pytest.raises(CollisionError):
        MOTIONS[kind](controller, controller.stop_count)
    for _ in range(50):
        controller.step()
        clock.advance(PERIOD)
    assert len(seen) == 1
    assert all(np.array_equal(w, START) for w in bus.writes)
    if kind == "play":
        request = seen[0]
        assert isinstance(request, PathRequest) and isinstance(request.trajectory, TrajectorySequence)
