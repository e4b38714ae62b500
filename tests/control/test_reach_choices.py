"""Reach with IK choices: a solution outside the comfortable ranges is refused (-32001, the joints named)
unless allowed; a plane is handed to the solver, one the arm cannot take is an invalid param."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.control.requests import ReachOptions
from armd.errors import InvalidParam, UnreachableError
from armd.ik.target import make_target
from armd.rpc import to_json
from armd.spec import PlaneSpec
from tests.support.chains import with_comfort
from tests.support.stepped import stepped_controller

PERIOD = 0.01  # [s] the default 100 Hz loop
CYCLES = 2000  # control periods a short reach takes at most (at full speed it takes a few hundred)
NARROW = (-math.radians(1.0), math.radians(1.0))  # a comfortable range only the home pose's line fits in
ARM = Arm(with_comfort(load_arm("wx250s").spec, shoulder=NARROW, elbow=NARROW, wrist_angle=NARROW))
TARGET = load_arm("wx250s").fk(np.radians([20.0, -10.0, 30.0, 0.0, 40.0, 0.0]))[:3, 3]


def test_an_uncomfortable_solution_is_refused_naming_the_joints_and_nothing_moves() -> None:
    controller, bus, clock = stepped_controller(ARM, ARM.rest)
    with pytest.raises(UnreachableError) as caught:
        controller.reach(make_target(TARGET))
    error = caught.value
    assert error.code == -32001
    named = [entry["joint"] for entry in error.data["uncomfortable"]]
    assert named and set(named) <= {"shoulder", "elbow", "wrist_angle"}
    for name in named:
        assert name in str(error) and "comfortable" in str(error)
    assert "allow_uncomfortable" in str(error)
    for _ in range(5):
        clock.advance(PERIOD)
        controller.step()
    assert all(np.array_equal(written, ARM.rest) for written in bus.writes)


def test_allow_uncomfortable_moves_there() -> None:
    controller, bus, clock = stepped_controller(ARM, ARM.rest)
    motion = controller.reach(make_target(TARGET), ReachOptions(allow_uncomfortable=True, speed=1.0))
    for _ in range(CYCLES):
        if motion.done:
            break
        clock.advance(PERIOD)
        controller.step()
    result = motion.wait(0)
    assert result.reached and not result.comfortable and result.uncomfortable
    assert set(result.uncomfortable) <= {"shoulder", "elbow", "wrist_angle"}
    assert np.linalg.norm(ARM.fk(bus.positions)[:3, 3] - TARGET) < 1e-3
    shaped = to_json.motion_result(result)
    assert shaped["comfortable"] is False and shaped["uncomfortable"] == result.uncomfortable


def test_a_plane_naming_a_link_the_arm_lacks_is_an_invalid_param() -> None:
    controller, bus, _clock = stepped_controller(ARM, ARM.rest)
    plane = PlaneSpec((0.0, 1.0, 0.0), (0.0, 0.0, 0.0), ("knee",))
    with pytest.raises(InvalidParam) as caught:
        controller.reach(make_target(TARGET), ReachOptions(ik_options={"plane": plane}))
    assert caught.value.param == "plane" and "knee" in str(caught.value)
    assert all(np.array_equal(written, ARM.rest) for written in bus.writes)


def test_plane_arm_reaches_with_the_wrist_in_the_arm_s_plane() -> None:
    arm = load_arm("wx250s")
    twisted = np.radians([0.0, 0.0, 30.0, 80.0, 40.0, 0.0])
    controller, bus, clock = stepped_controller(arm, twisted)
    target = np.array([0.0, 0.3, 0.1])
    motion = controller.reach(make_target(target), ReachOptions(ik_options={"plane": PlaneSpec()}, speed=1.0))
    for _ in range(CYCLES):
        if motion.done:
            break
        clock.advance(PERIOD)
        controller.step()
    assert motion.wait(0).reached
    wrist = arm.joint_frames(bus.positions)[5, :3, 3]  # wrist_angle's origin
    assert abs(wrist[0]) < 1e-3  # the plane through the base axis and a target on the y axis: x = 0


def test_a_streamed_setpoint_outside_comfort_is_refused_unless_allowed() -> None:
    controller, _bus, _clock = stepped_controller(ARM, ARM.rest)
    near = ARM.fk(ARM.rest + np.radians([2.0, 0.0, 0.0, 0.0, 0.0, 0.0]))[:3, 3]  # one small step from rest
    with pytest.raises(UnreachableError) as caught:
        controller.servo(target=make_target(near))
    assert str(caught.value).startswith("servo: ") and caught.value.data["uncomfortable"]
    goal = controller.servo(target=make_target(near), allow_uncomfortable=True)
    assert np.linalg.norm(ARM.fk(goal)[:3, 3] - near) <= 1e-4
