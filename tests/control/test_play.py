"""Playing a recording through the controller: approached by a joint move, followed within the limits, stoppable."""

from __future__ import annotations

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import Controller
from armd.errors import InvalidParam, MotionInterrupted
from armd.motion.profile import scaled_limits
from armd.motion.recording import Recording
from tests.support.fake_bus import FakeBus, FakeClock

ARM = load_arm("openmanipulator_x")
PERIOD = 0.01
VELOCITY, _ = scaled_limits(ARM, 1.0)
LIMIT = 20000  # cycles: far more than any motion here takes


def recording(seconds: float, amplitude: float, rate: float = 50.0) -> Recording:
    """A smooth swing of every joint out and back from a pose inside the limits, at rest at both ends."""
    t = np.arange(0.0, seconds + 1e-9, 1.0 / rate)
    centre = np.array([0.2, -0.3, 0.4, 0.1])
    swing = (1.0 - np.cos(2 * np.pi * t / seconds)) / 2
    q = centre + amplitude * swing[:, None] * np.array([1.0, 0.5, -0.5, 1.0])
    return Recording(ARM.joint_names, t, q, None)


def started() -> tuple[Controller, FakeBus, FakeClock]:
    """A manually stepped controller on a fake bus standing at the rest pose, torque on."""
    clock = FakeClock()
    bus = FakeBus(ARM.spec, np.array(ARM.rest), torque=True)
    controller = Controller(ARM, bus, clock=clock)
    controller.start(thread=False)
    return controller, bus, clock


def run(controller: Controller, clock: FakeClock, motion) -> int:
    """Step until the motion is done; the cycles it took."""
    for count in range(LIMIT):
        if motion.done:
            return count
        controller.step()
        clock.advance(PERIOD)
    raise AssertionError("the motion did not finish")


def steps(bus: FakeBus) -> np.ndarray:
    """The largest setpoint change per joint between two written cycles, as a velocity [rad/s]."""
    return np.max(np.abs(np.diff(np.array(bus.writes), axis=0)), axis=0) / PERIOD


def test_play_approaches_the_first_sample_then_ends_at_the_last() -> None:
    controller, bus, clock = started()
    take = recording(4.0, 0.2)
    motion = controller.play(take)
    run(controller, clock, motion)
    result = motion.wait(0)
    np.testing.assert_allclose(result.measured_q, take.q[-1], atol=1e-6)
    assert result.slowed == pytest.approx(1.0) and result.loops == 1
    assert np.all(steps(bus) <= VELOCITY * 1.001)  # the approach was a move within the limits, not a jump
    assert result.duration > 4.0  # the approach, then the recording as recorded


def test_a_recording_too_fast_for_the_limits_is_slowed_and_says_so() -> None:
    controller, bus, clock = started()
    take = recording(0.5, 0.8)
    motion = controller.play(take, speed=2.0)
    run(controller, clock, motion)
    assert motion.wait(0).slowed > 1.0
    assert np.all(steps(bus) <= VELOCITY * 1.001)


def test_loops_play_it_again_after_a_move_back_to_the_start() -> None:
    controller, _, clock = started()
    take = recording(2.0, 0.3)
    once = controller.play(take)
    run(controller, clock, once)
    twice = controller.play(take, loops=2)
    cycles = run(controller, clock, twice)
    assert twice.wait(0).loops == 2
    assert cycles * PERIOD >= 4.0


def test_stop_interrupts_playback_at_once() -> None:
    controller, _, clock = started()
    motion = controller.play(recording(4.0, 0.3))
    for _ in range(300):
        controller.step()
        clock.advance(PERIOD)
    controller.stop()
    controller.step()
    with pytest.raises(MotionInterrupted, match="stop"):
        motion.wait(0)


def test_a_sample_outside_the_limits_is_refused_before_anything_moves() -> None:
    controller, bus, _ = started()
    take = recording(2.0, 0.2)
    q = take.q.copy()
    q[7, 2] = ARM.upper[2] + 0.05
    with pytest.raises(InvalidParam, match=r"sample 8 .* joint"):
        controller.play(Recording(take.joint_names, take.t, q, None))
    controller.step()
    np.testing.assert_allclose(bus.positions, ARM.rest)
