"""The controller on the simulated bus through the real SDK and DynamixelBus, with the simulation's stepped clock.

Each cycle is ``controller.step()`` then ``sim.advance(period)``: servo physics only moves when the
test says so, so every run sees the same positions whatever the machine's speed. The clear_faults
test runs in real time (the HAL waits for rebooted servos), with the loop thread.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from armd import load_arm
from armd.arm import Arm
from armd.control.controller import Controller
from armd.control.requests import ReachOptions
from armd.errors import FaultLatchedError, InvalidParam, TorqueOffError
from armd.ik.target import make_target
from armd.motion.profile import full_acceleration
from armd.spec import ControllerSpec
from tests.support.motion_checks import assert_acceleration_within, assert_interrupted
from tests.support.sim_arm import SimArm, sim_arm

PERIOD = 0.01
TICK = 2 * np.pi / 4096  # one Dynamixel X position tick [rad]
REACH_TOLERANCE = 0.002  # measured tool position error allowed after a reach [m]
ARMS = {name: load_arm(name) for name in ("wx250s", "openmanipulator_x")}
# reachable targets: the tool position at these joint angles
TARGET_Q = {
    "wx250s": np.array([0.3, 0.2, 0.1, 0.0, 0.4, 0.0]),
    "openmanipulator_x": np.array([0.4, 0.3, -0.2, 0.5]),
}
REAL_TIME_LIMIT = 20.0  # [s] of wall time for a real-time test to reach a state


class Recorder:
    """Wraps a bus's write_positions to keep every setpoint sent."""

    def __init__(self, bus) -> None:
        self.sent: list[np.ndarray] = []
        self._write = bus.write_positions
        bus.write_positions = self

    def __call__(self, q: np.ndarray) -> np.ndarray:
        sent = self._write(q)
        self.sent.append(np.array(sent))
        return sent


@contextmanager
def controlled(name: str, settings: ControllerSpec | None = None) -> Iterator[tuple[Controller, SimArm, Arm]]:
    """A manually stepped controller on a simulated arm whose clock it shares; closed (holding) afterwards."""
    arm = ARMS[name]
    with sim_arm(arm.spec) as sim:
        controller = Controller(arm, sim.bus, settings, clock=sim.sim.clock.now)
        yield controller, sim, arm


def cycle(controller: Controller, sim: SimArm, cycles: int = 1) -> None:
    """Run ``cycles`` control cycles, one period of simulated time each."""
    for _ in range(cycles):
        controller.step()
        sim.advance(PERIOD)


def until_done(controller: Controller, sim: SimArm, motion, limit: int = 1500) -> None:
    """Cycle until ``motion`` is done."""
    for _ in range(limit):
        if motion.done:
            return
        cycle(controller, sim)
    raise AssertionError(f"motion not done after {limit} cycles")


def ticks_of(sim: SimArm, servo_id: int, register: str) -> int:
    """A simulated servo's register value, signed."""
    value = sim.servo(servo_id).get(register)
    return value - (1 << 32) if value >= 1 << 31 else value


@pytest.mark.parametrize("name", list(ARMS))
def test_reach_lands_within_2_mm_measured(name: str) -> None:
    with controlled(name) as (controller, sim, arm):
        controller.start(thread=False)
        target = arm.fk(TARGET_Q[name])[:3, 3]
        motion = controller.reach(make_target(target), ReachOptions(speed=1.0))
        until_done(controller, sim, motion)
        result = motion.wait(0)
        assert result.reached
        assert result.measured_error <= REACH_TOLERANCE
        measured = arm.fk(controller.state().q)[:3, 3]
        assert np.linalg.norm(measured - target) <= REACH_TOLERANCE


def test_linear_reach_on_the_sim_follows_the_line() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        controller.start(thread=False)
        recorder = Recorder(sim.bus)
        start = arm.fk(arm.rest)[:3, 3]
        target = start + np.array([0.0, 0.06, -0.04])
        motion = controller.reach(make_target(target), ReachOptions(linear=True, speed=1.0))
        until_done(controller, sim, motion)
        assert motion.wait(0).measured_error <= REACH_TOLERANCE
        tool = arm.fk(np.array(recorder.sent))[:, :3, 3]
        direction = (target - start) / np.linalg.norm(target - start)
        offsets = tool - start
        off_line = offsets - np.outer(offsets @ direction, direction)
        assert np.max(np.linalg.norm(off_line, axis=1)) <= 0.001


def place(sim: SimArm, arm: Arm, q: np.ndarray) -> None:
    """Put every joint's servos (primary and shadows) at joint angles q, by hand, torque off."""
    state = sim.bus.read_state()
    for joint, target, now in zip(arm.spec.joints, q, state.positions, strict=True):
        for servo in joint.servos:
            present = ticks_of(sim, servo.id, "Present Position")
            # a shadow mounted the other way round turns the other way
            sign = servo.direction * joint.servos[0].direction
            sim.servo(servo.id).move_by_hand(present + sign * servo.direction * (target - now) / TICK)


@pytest.mark.parametrize("holding", [True, False], ids=["servos holding", "servos limp"])
def test_start_up_anywhere_never_jumps(holding: bool) -> None:
    with controlled("wx250s") as (controller, sim, arm):
        anywhere = np.array([0.7, -0.4, 0.6, -1.2, 0.9, 2.1])
        place(sim, arm, anywhere)
        if holding:
            sim.bus.torque(True)
        controller.start(thread=False)
        assert controller.state().mode == ("holding" if holding else "disabled")
        motion = None if holding else controller.move_joints(arm.rest, speed=1.0)
        cycle(controller, sim)
        for joint in arm.spec.joints:
            for servo in joint.servos[:1]:
                gap = ticks_of(sim, servo.id, "Goal Position") - ticks_of(sim, servo.id, "Present Position")
                assert abs(gap) <= 1, (joint.name, gap)
        if motion is not None:
            until_done(controller, sim, motion)
            np.testing.assert_allclose(controller.state().q, arm.rest, atol=3 * TICK)


def test_stop_mid_move_decelerates_and_holds_short_of_the_goal() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        controller.start(thread=False)
        recorder = Recorder(sim.bus)
        goal = arm.rest + np.array([1.0, 0.3, -0.3, 1.0, -0.5, 1.0])
        motion = controller.move_joints(goal, speed=1.0)
        cycle(controller, sim, 40)
        controller.stop()
        cycle(controller, sim, 1)
        assert_interrupted(motion, "stop")
        cycle(controller, sim, 150)
        state = controller.state()
        assert state.mode == "holding"
        sent = np.array(recorder.sent)
        assert_acceleration_within(sent, PERIOD, full_acceleration(arm))
        assert np.array_equal(sent[-1], sent[-2])
        assert np.max(np.abs(np.array(state.q) - goal)) > 0.1
        np.testing.assert_allclose(state.q, sent[-1], atol=3 * TICK)


def test_preempt_mid_move_blends_and_arrives_at_the_new_goal() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        controller.start(thread=False)
        recorder = Recorder(sim.bus)
        first = controller.move_joints(arm.rest + np.array([0.8, 0.2, -0.2, 0.6, -0.4, 0.6]), speed=1.0)
        cycle(controller, sim, 30)
        other = arm.rest + np.array([-0.5, -0.1, 0.2, -0.4, 0.3, -0.6])
        second = controller.move_joints(other, speed=1.0)
        until_done(controller, sim, second)
        assert_interrupted(first, "preempted")
        assert_acceleration_within(recorder.sent, PERIOD, full_acceleration(arm))
        np.testing.assert_allclose(second.wait(0).measured_q, other, atol=3 * TICK)


def heat(sim: SimArm, servo_id: int) -> None:
    sim.servo(servo_id).temperature = 80.0


@pytest.mark.parametrize(
    ("inject", "servo_id", "reason"),
    [
        ("4:unplugged", 4, "missing"),
        ("6:corrupt", 6, "comm"),
        ("7:hardware_error=0x20", 7, "hardware_error"),
        ("8:voltage=5.0", 8, "voltage"),
        ("1:stall", 1, "following_error"),
        (heat, 2, "overheating"),
        ("3:stall", 3, "following_error"),  # a shadow left behind by its moving primary
    ],
    ids=["unplugged", "corrupt", "hardware_error", "voltage", "stall", "overheating", "shadow_stall"],
)
def test_each_injected_fault_latches_the_right_fault_and_stops_motion(inject, servo_id: int, reason: str) -> None:
    with controlled("wx250s") as (controller, sim, arm):
        controller.start(thread=False)
        motion = controller.move_joints(arm.rest + np.array([0.8, 0.2, -0.2, 0.6, -0.4, 0.6]), speed=0.5)
        cycle(controller, sim, 20)
        if callable(inject):
            inject(sim, servo_id)
        else:
            sim.inject(inject)
        for _ in range(200):
            cycle(controller, sim)
            if controller.state().faults:
                break
        state = controller.state()
        assert state.mode == "fault"
        assert (servo_id, reason) in [(f.servo_id, f.reason) for f in state.faults], state.faults
        assert_interrupted(motion, "fault")
        cycle(controller, sim, 5)
        before = np.array(controller.state().q, dtype=float)
        cycle(controller, sim, 30)
        after = np.array(controller.state().q, dtype=float)
        healthy = np.isfinite(before) & np.isfinite(after)
        assert np.all(np.abs(after - before)[healthy] <= 2 * TICK)  # no further motion
        with pytest.raises(FaultLatchedError):
            controller.move_joints(arm.rest)


def wait_for(predicate, what: str) -> None:
    """Poll ``predicate`` in real time until true (the loop thread runs meanwhile)."""
    deadline = time.monotonic() + REAL_TIME_LIMIT
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(PERIOD)


def test_after_clear_faults_motion_works_again() -> None:
    arm = ARMS["wx250s"]
    with sim_arm(arm.spec, stepped=False) as sim:
        controller = Controller(arm, sim.bus)
        controller.start()
        try:
            controller.move_joints(arm.rest + 0.05, speed=1.0).wait(REAL_TIME_LIMIT)
            sim.inject("5:hardware_error=0x20")
            wait_for(lambda: controller.state().mode == "fault", "the fault")
            assert controller.state().faults[0].servo_id == 5
            controller.clear_faults()
            state = controller.state()
            assert state.mode == "holding" and state.faults == () and state.torque
            result = controller.move_joints(arm.rest, speed=1.0).wait(REAL_TIME_LIMIT)
            np.testing.assert_allclose(result.measured_q, arm.rest, atol=3 * TICK)
        finally:
            controller.close("hold")


def test_gripper_closes_and_goes_to_a_width() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        controller.start(thread=False)
        closing = controller.gripper(action="close")
        until_done(controller, sim, closing)
        closed = closing.wait(0)
        assert closed.measured_width == pytest.approx(arm.spec.gripper.closed_width, abs=0.001)
        opening = controller.gripper(width=0.05)
        until_done(controller, sim, opening)
        assert opening.wait(0).measured_width == pytest.approx(0.05, abs=0.001)
        assert controller.state().gripper_width == pytest.approx(0.05, abs=0.001)


class TorqueCalls:
    """Wraps a bus's torque() to keep every call (on, ids)."""

    def __init__(self, bus) -> None:
        self.calls: list[tuple[bool, tuple[int, ...] | None]] = []
        self._torque = bus.torque
        bus.torque = self

    def __call__(self, on: bool, ids=None) -> None:
        self.calls.append((on, None if ids is None else tuple(ids)))
        self._torque(on, ids)


WRIST = 4  # wrist_angle: servo 7, mounted reversed (direction -1)
WRIST_SERVO = 7


def turn_by_hand(sim: SimArm, arm: Arm, joint: int, angle: float) -> None:
    """Turn a limp joint's (single) servo by hand to joint ``angle`` [rad]."""
    servo = arm.spec.joints[joint].servos[0]
    now = sim.bus.read_state().positions[joint]
    present = ticks_of(sim, servo.id, "Present Position")
    sim.servo(servo.id).move_by_hand(present + servo.direction * (angle - now) / TICK)


def faulted_wrist(controller: Controller, sim: SimArm, arm: Arm) -> None:
    """Hold a pose, then overload the wrist servo: its firmware drops its torque and the fault latches."""
    controller.start(thread=False)
    until_done(controller, sim, controller.move_joints(TARGET_Q["wx250s"], speed=1.0))
    sim.inject(f"{WRIST_SERVO}:hardware_error=0x20")
    for _ in range(50):
        cycle(controller, sim)
        if controller.state().faults:
            break
    assert [f.servo_id for f in controller.state().faults] == [WRIST_SERVO]
    sim.clear(WRIST_SERVO)  # the overload is over; the servo's shutdown stays latched until it reboots


def test_clear_faults_reboots_only_the_faulted_servo_which_comes_back_holding_where_it_sagged() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        faulted_wrist(controller, sim, arm)
        sagged = TARGET_Q["wx250s"][WRIST] - 0.3
        turn_by_hand(sim, arm, WRIST, sagged)  # limp, it sagged while the fault was latched
        healthy = [s.id for j in arm.spec.joints for s in j.servos if s.id != WRIST_SERVO]
        goals = {i: ticks_of(sim, i, "Goal Position") for i in healthy}
        calls = TorqueCalls(sim.bus)
        controller.clear_faults()
        assert calls.calls == [(True, (WRIST_SERVO,))]  # torque was never turned off, nor on anywhere else
        state = controller.state()
        assert state.mode == "holding" and state.torque and state.faults == () and state.limp == ()
        cycle(controller, sim, 30)
        for servo_id in healthy:  # held throughout, at the same goals
            assert sim.servo(servo_id).get("Torque Enable") == 1
            assert ticks_of(sim, servo_id, "Goal Position") == goals[servo_id]
        assert sim.servo(WRIST_SERVO).get("Torque Enable") == 1
        gap = ticks_of(sim, WRIST_SERVO, "Goal Position") - ticks_of(sim, WRIST_SERVO, "Present Position")
        assert abs(gap) <= 1  # goal = present: no jump back to where it was before it sagged
        assert controller.state().q[WRIST] == pytest.approx(sagged, abs=3 * TICK)
        motion = controller.move_joints(arm.rest, speed=1.0)
        until_done(controller, sim, motion)
        np.testing.assert_allclose(motion.wait(0).measured_q, arm.rest, atol=3 * TICK)


def test_a_servo_that_cannot_hold_after_clear_stays_limp_and_says_why() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        faulted_wrist(controller, sim, arm)
        outside = arm.upper[WRIST] + 0.1
        turn_by_hand(sim, arm, WRIST, outside)
        recovery = controller.clear_faults()
        assert recovery is not None and recovery.rebooted == (WRIST_SERVO,)
        state = controller.state()
        assert state.mode == "holding" and state.torque and state.faults == ()
        assert [(s.joint, s.servo_id) for s in state.limp] == [("wrist_angle", WRIST_SERVO)]
        assert "outside its range" in state.limp[0].reason
        cycle(controller, sim, 30)
        assert sim.servo(WRIST_SERVO).get("Torque Enable") == 0
        assert all(sim.servo(s.id).get("Torque Enable") == 1 for s in arm.spec.joints[0].servos)
        assert controller.state().faults == ()  # a limp joint is no following error
        with pytest.raises(TorqueOffError, match="wrist_angle"):
            controller.move_joints(arm.rest)
        turn_by_hand(sim, arm, WRIST, arm.upper[WRIST] - 0.1)  # back into its range
        controller.torque(True)
        assert controller.state().limp == () and sim.servo(WRIST_SERVO).get("Torque Enable") == 1
        motion = controller.move_joints(arm.rest, speed=1.0)
        until_done(controller, sim, motion)


def test_home_names_rest_among_the_poses_and_takes_it() -> None:
    with controlled("wx250s") as (controller, sim, arm):
        controller.start(thread=False)
        with pytest.raises(InvalidParam, match=r"unknown pose 'nosuch' \(configured: rest, home, sleep\)"):
            controller.home("nosuch")
        until_done(controller, sim, controller.home("home"))
        until_done(controller, sim, controller.home("rest"))
        assert np.allclose(controller.state().q, arm.rest, atol=5 * TICK)
