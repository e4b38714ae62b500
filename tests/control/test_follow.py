"""Following a leader, cycle by cycle: `servo` clamped to the limits and the step; a stop or a lost leader ends it."""

from __future__ import annotations

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import SERVO_STEP_TIME, Controller
from armd.control.follow import LEADER_MISSING_CYCLES, Follower, gripper_width, pair_joints
from armd.errors import InvalidParam
from armd.hal.interface import BusState, ServoReading
from armd.motion.profile import scaled_limits
from tests.support.fake_bus import FakeBus, FakeClock
from tests.support.stepped import stepped_controller

ARM = load_arm("wx250s")
LEADER = load_arm("koch_leader").spec
PERIOD = 0.01
VELOCITY, _ = scaled_limits(ARM, 1.0)
START = np.array(ARM.rest)


class Leader:
    """A leader arm's bus whose servos are wherever the test puts them (``pose``), or silent."""

    def __init__(self, pose: np.ndarray, gripper: float | None = None) -> None:
        self.pose = pose.copy()
        self.gripper = gripper
        self.silent = False
        self.torque_asked: list[bool] = []
        self.closed = False

    def read_state(self) -> BusState:
        """Every joint's primary at ``pose`` (all silent when ``silent``)."""
        servos = tuple(ServoReading(i + 1, name, ok=not self.silent) for i, name in enumerate(ARM.joint_names))
        positions = np.full(ARM.dof, np.nan) if self.silent else self.pose.copy()
        return BusState(positions, np.zeros(ARM.dof), servos, None if self.silent else self.gripper)

    def torque(self, on: bool, ids: list[int] | None = None) -> None:
        self.torque_asked.append(on)

    def close(self) -> None:
        self.closed = True


def cycle(controller: Controller, clock: FakeClock, cycles: int = 1) -> None:
    """Run ``cycles`` control cycles."""
    for _ in range(cycles):
        controller.step()
        clock.advance(PERIOD)


def following(leader: Leader) -> tuple[Follower, Controller, FakeBus, FakeClock]:
    """A follower of ``leader`` (the same arm) on a stepped controller, not yet stepped."""
    controller, bus, clock = stepped_controller(ARM, START)
    follower = Follower(controller, leader, ARM.spec, "/dev/leader")  # type: ignore[arg-type]
    return follower, controller, bus, clock


def test_servo_clamp_brings_a_setpoint_inside_the_limits_and_the_maximum_step() -> None:
    controller, _bus, _clock = stepped_controller(ARM, START)
    far = START.copy()
    far[0] += 3 * VELOCITY[0] * SERVO_STEP_TIME
    far[1] = ARM.upper[1] + 1.0
    goal = controller.servo(far, clamp=True)
    assert goal[0] == pytest.approx(START[0] + VELOCITY[0] * SERVO_STEP_TIME)
    assert goal[1] == pytest.approx(min(ARM.upper[1], START[1] + VELOCITY[1] * SERVO_STEP_TIME))
    np.testing.assert_array_equal(goal[2:], START[2:])
    with pytest.raises(InvalidParam):
        controller.servo(far)


def test_a_leader_beyond_the_limits_drives_the_arm_to_its_limit_and_no_further() -> None:
    beyond = START.copy()
    beyond[0] = ARM.upper[0] + 0.5  # the waist: turning it all the way collides with nothing
    leader = Leader(beyond)
    follower, controller, bus, clock = following(leader)
    for _ in range(400):
        follower.step()
        cycle(controller, clock)
        assert np.all(bus.positions <= ARM.upper + 1e-9) and np.all(bus.positions >= ARM.lower - 1e-9)
    assert bus.positions[0] == pytest.approx(ARM.upper[0], abs=1e-6)
    status = follower.status()
    assert status.following and status.setpoints == 400 and status.clamped > 0


def test_a_stop_ends_following_and_no_setpoint_after_it_moves_the_arm() -> None:
    leader = Leader(START)
    follower, controller, bus, clock = following(leader)
    follower.step()
    cycle(controller, clock, 5)
    controller.stop()
    cycle(controller, clock, 50)
    held = bus.positions.copy()
    leader.pose = START + 0.05
    follower.step()
    cycle(controller, clock, 50)
    np.testing.assert_allclose(bus.positions, held)
    status = follower.status()
    assert not status.following and status.stopped and "stopped" in (status.ended or "")


def test_a_leader_silent_for_some_readings_in_a_row_ends_following_and_the_arm_holds() -> None:
    leader = Leader(START)
    follower, controller, _bus, clock = following(leader)
    follower.step()
    leader.silent = True
    stops = controller.stop_count
    for _ in range(LEADER_MISSING_CYCLES - 1):
        follower.step()
        cycle(controller, clock)
    assert follower.status().following  # a few dropped readings are only skipped
    follower.step()
    cycle(controller, clock, 50)
    status = follower.status()
    assert not status.following and not status.stopped
    assert status.ended is not None and status.ended.startswith("leader lost on /dev/leader: leader servo 1 (waist)")
    assert controller.stop_count == stops + 1 and controller.state().mode.value == "holding"


def test_joints_pair_by_name_and_the_gripper_by_its_fraction_of_travel() -> None:
    follower = load_arm("koch_follower").spec
    np.testing.assert_array_equal(pair_joints(LEADER, follower), np.arange(5))
    with pytest.raises(InvalidParam, match="no joint waist"):
        pair_joints(LEADER, ARM.spec)
    assert LEADER.gripper is not None and follower.gripper is not None
    halfway = (LEADER.gripper.open_angle + LEADER.gripper.closed_angle) / 2
    assert gripper_width(LEADER.gripper, follower.gripper, halfway) == pytest.approx(0.035)
    assert gripper_width(LEADER.gripper, follower.gripper, 10.0) == follower.gripper.closed_width
