"""Every planned motion is bounded in time and speed, for every caller: refused, typed, before anything moves."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import Controller
from armd.control.requests import ReachOptions
from armd.errors import InvalidParam
from armd.ik.target import make_target
from armd.motion.profile import MAX_MOTION_S, MotionTooLong
from armd.motion.recording import Recording
from tests.support.fake_bus import FakeBus, FakeClock

ARM = load_arm("wx250s")
GOAL = np.array([0.4, -0.2, 0.3, 0.2, 0.5, -0.3])
PERIOD = 0.01


def started(arm=ARM) -> tuple[Controller, FakeBus, FakeClock]:
    """A manually stepped controller on a fake bus at the rest pose, torque on."""
    clock = FakeClock()
    bus = FakeBus(arm.spec, np.array(arm.rest), torque=True)
    controller = Controller(arm, bus, clock=clock)
    controller.start(thread=False)
    return controller, bus, clock


def slow_arm(velocity: float):
    """The wx250s with every joint's velocity limit set to ``velocity`` [rad/s] (a config in the wrong unit)."""
    joints = tuple(
        dataclasses.replace(j, limits=dataclasses.replace(j.limits, velocity=velocity)) for j in ARM.spec.joints
    )
    return type(ARM)(dataclasses.replace(ARM.spec, joints=joints))


@pytest.mark.parametrize("speed", [5e-324, 1e-9, 0.0, -1.0, 1.5, float("nan"), float("inf")])
def test_a_speed_outside_its_range_is_refused_from_python_before_anything_moves(speed: float) -> None:
    controller, bus, clock = started()
    writes = len(bus.writes)
    for command in (
        lambda: controller.move_joints(GOAL, speed=speed),
        lambda: controller.home(speed=speed),
        lambda: controller.park(speed=speed),
        lambda: controller.reach(make_target([0.3, 0.0, 0.2]), ReachOptions(speed=speed)),
    ):
        with pytest.raises(InvalidParam, match=r"speed: must be in \[0.01, 1\]"):
            command()
    for _ in range(5):
        clock.advance(PERIOD)
        controller.step()
    assert controller.state().faults == ()  # nothing reached the loop's arithmetic
    assert all(np.array_equal(w, ARM.rest) for w in bus.writes[writes:])


def test_a_joint_move_longer_than_the_cap_is_refused_naming_its_duration_and_the_cap() -> None:
    arm = slow_arm(1e-4)  # 0.1 rad at 1e-4 rad/s: 1000 s, even at full speed
    controller, _, clock = started(arm)
    goal = np.array(arm.rest) + 0.1
    with pytest.raises(MotionTooLong) as refused:
        controller.move_joints(goal, speed=1.0)
    assert refused.value.duration > MAX_MOTION_S and refused.value.cap == MAX_MOTION_S
    assert f"over the {MAX_MOTION_S:g} s a motion may last" in str(refused.value)
    assert refused.value.param == "speed"
    clock.advance(PERIOD)
    controller.step()
    assert controller.state().mode == "holding"


def test_the_slowest_speed_is_accepted_for_an_ordinary_move() -> None:
    controller, _, _ = started()
    motion = controller.move_joints(np.array(ARM.rest) + 0.2, speed=0.01)  # tens of seconds: within the cap
    assert not motion.done


def test_a_playback_longer_than_the_cap_is_refused_and_the_arm_keeps_holding() -> None:
    controller, _, clock = started()
    t = np.array([0.0, MAX_MOTION_S + 1.0])
    q = np.array([ARM.rest, ARM.rest])
    long = Recording(ARM.joint_names, t, q, None)
    with pytest.raises(MotionTooLong, match="recording: the playback"):
        controller.play(long)
    short = Recording(ARM.joint_names, np.array([0.0, 1.0]), q, None)
    with pytest.raises(MotionTooLong, match=r"\(700 x 1 s\)"):
        controller.play(short, loops=700)
    clock.advance(PERIOD)
    controller.step()
    assert controller.state().mode == "holding"
