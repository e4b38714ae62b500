"""Controller logic on an in-memory bus, stepped by hand: states, start-up, moves, stops, preemption, faults."""

from __future__ import annotations

import dataclasses
import json
import logging

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import Controller
from armd.control.faults import Fault, estop_fault
from armd.control.loop import TRANSITIONS, Command, Mode, park_pose, refusal
from armd.control.requests import REQUESTER, Motion, ReachOptions
from armd.errors import (
    BusCommandError,
    CollisionError,
    FaultLatchedError,
    InvalidParam,
    MotionInterrupted,
    TorqueOffError,
    UnreachableError,
)
from armd.ik.target import make_target
from armd.motion.profile import full_acceleration, scaled_limits
from armd.rpc import to_json
from armd.spec import BoxSpec, ControllerSpec, ObstacleSpec, Origin
from tests.support.fake_bus import FakeBus, FakeClock
from tests.support.motion_checks import assert_acceleration_within, assert_interrupted

ARM = load_arm("wx250s")
PERIOD = 0.01  # the default 100 Hz
GOAL = np.array([0.4, -0.2, 0.3, 0.2, 0.5, -0.3])
SLACK = 1e-9


def make(settings: ControllerSpec | None = None, *, torque: bool = False, positions=None):
    """A started, manually stepped controller on a fake bus, with its clock."""
    clock = FakeClock()
    bus = FakeBus(ARM.spec, positions, torque=torque)
    controller = Controller(ARM, bus, settings or ControllerSpec(), clock=clock)
    controller.start(thread=False)
    return controller, bus, clock


def run(controller: Controller, clock: FakeClock, cycles: int) -> None:
    """Step the loop ``cycles`` times, one period apart."""
    for _ in range(cycles):
        clock.advance(PERIOD)
        controller.step()


def run_until_done(controller: Controller, clock: FakeClock, motion, limit: int = 2000) -> int:
    """Step until ``motion`` is done; returns how many cycles it took."""
    for n in range(limit):
        if motion.done:
            return n
        run(controller, clock, 1)
    raise AssertionError(f"motion not done after {limit} cycles")


def test_start_with_torque_off_stays_disabled_and_writes_nothing() -> None:
    controller, bus, clock = make()
    run(controller, clock, 20)
    assert controller.state().mode == "disabled"
    assert bus.writes == [] and ("torque", True) not in bus.calls


def test_start_with_servos_holding_holds_where_they_are() -> None:
    where = np.array([0.3, 0.1, -0.2, 1.0, -0.5, 2.0])
    controller, bus, clock = make(torque=True, positions=where)
    run(controller, clock, 3)
    assert controller.state().mode == "holding"
    assert np.array_equal(bus.writes[0], where)
    assert all(np.array_equal(w, where) for w in bus.writes)


def test_move_from_disabled_enables_torque_and_starts_from_the_measured_pose() -> None:
    where = np.array([0.3, 0.1, -0.2, 1.0, -0.5, 2.0])
    controller, bus, clock = make(positions=where)
    motion = controller.move_joints(GOAL, speed=1.0)
    run_until_done(controller, clock, motion)
    assert bus.calls.index(("torque", True)) >= 0
    first_step = np.abs(bus.writes[0] - where)
    velocity, _ = scaled_limits(ARM, 1.0)
    assert np.all(first_step <= velocity * PERIOD + SLACK)
    result = motion.wait(0)
    np.testing.assert_allclose(result.measured_q, GOAL, atol=1e-12)
    assert controller.state().mode == "holding"
    json.dumps(to_json.state(controller.state(), gripper=False))  # what the socket sends is JSON


def test_moves_respect_velocity_and_acceleration_limits_per_cycle() -> None:
    controller, bus, clock = make(torque=True)
    speed = 0.7
    motion = controller.move_joints(GOAL, speed=speed)
    run_until_done(controller, clock, motion)
    writes = np.array(bus.writes)
    velocity, acceleration = scaled_limits(ARM, speed)
    steps = np.diff(writes, axis=0) / PERIOD
    assert np.all(np.abs(steps) <= velocity + SLACK)
    assert np.all(np.abs(np.diff(steps, axis=0)) / PERIOD <= acceleration * 1.001 + 1e-6)
    assert np.all(writes >= ARM.lower) and np.all(writes <= ARM.upper)
    assert np.array_equal(writes[-1], GOAL)


def test_torque_explicit_refuses_motion_on_a_disabled_arm_at_once() -> None:
    controller, _bus, clock = make(ControllerSpec(torque_explicit=True))
    with pytest.raises(TorqueOffError):
        controller.move_joints(GOAL)
    controller.torque(True)
    motion = controller.move_joints(GOAL)
    run_until_done(controller, clock, motion)
    assert motion.wait(0).q == pytest.approx(list(GOAL))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda c: c.move_joints(np.array([0, 0, 2.5, 0, 0, 0])), "q: joint elbow 2.5 rad = 143.239deg is outside its"),
        (lambda c: c.move_joints(np.array([0, 0, np.nan, 0, 0, 0])), "q: joint elbow nan rad = nandeg is outside its"),
        (lambda c: c.home("nowhere"), "pose: unknown pose 'nowhere'"),
        (lambda c: c.gripper(width=0.5), "width: must be a number in [0.03, 0.074]"),
    ],
)
def test_bad_parameters_are_refused_naming_the_parameter(call, message: str) -> None:
    """What only the arm can judge; types, lengths, finiteness and ranges are the entries' (tests/rpc)."""
    controller, bus, clock = make(torque=True)
    with pytest.raises(InvalidParam, match=None) as caught:
        call(controller)
    assert message in str(caught.value) and caught.value.param == message.split(":")[0]
    run(controller, clock, 3)
    assert all(np.array_equal(w, ARM.rest) for w in bus.writes)  # nothing moved


def test_stop_decelerates_from_the_next_cycle_within_the_acceleration_limit() -> None:
    controller, bus, clock = make(torque=True)
    motion = controller.move_joints(GOAL, speed=1.0)
    run(controller, clock, 30)
    before = (bus.writes[-1] - bus.writes[-2]) / PERIOD
    controller.stop()
    run(controller, clock, 1)  # obeyed within one period
    after = (bus.writes[-1] - bus.writes[-2]) / PERIOD
    assert np.linalg.norm(after) < np.linalg.norm(before)
    assert_interrupted(motion, "stop")
    run(controller, clock, 200)
    assert controller.state().mode == "holding"
    writes = np.array(bus.writes)
    assert_acceleration_within(writes, PERIOD, full_acceleration(ARM))
    assert np.array_equal(writes[-1], writes[-2])  # holding still
    assert not np.allclose(writes[-1], GOAL)  # stopped short


def test_the_cycle_that_takes_a_stop_writes_the_brake_before_it_reads_the_servos() -> None:
    """The read is a round trip on the bus; the brake, planned from the setpoint, does not wait for it."""
    controller, bus, clock = make(torque=True)
    controller.move_joints(GOAL, speed=1.0)
    run(controller, clock, 30)
    bus.traffic.clear()
    run(controller, clock, 1)
    assert bus.traffic == ["read", "write"]  # an ordinary cycle
    controller.stop()
    bus.traffic.clear()
    run(controller, clock, 2)
    assert bus.traffic == ["write", "read", "read", "write"]  # the stop's cycle, then an ordinary one again
    assert controller.state().mode == "moving"  # braking, still within the acceleration limits (test above)


def estopped(settings: ControllerSpec | None = None):
    """A controller e-stopped 30 cycles into a move to GOAL: (controller, bus, clock, the interrupted motion)."""
    controller, bus, clock = make(settings, torque=True)
    motion = controller.move_joints(GOAL, speed=1.0)
    run(controller, clock, 30)
    controller.stop(estop=True)
    run(controller, clock, 1)
    return controller, bus, clock, motion


def test_estop_holds_at_once_where_the_joints_are_and_latches() -> None:
    controller, bus, clock, motion = estopped()
    held = bus.writes[-1]
    run(controller, clock, 10)
    assert all(np.array_equal(w, held) for w in bus.writes[-10:])
    assert not np.allclose(held, GOAL)
    assert_interrupted(motion, "stop")
    state = controller.state()
    assert state.mode == "fault" and state.torque
    assert [f.reason for f in state.faults] == ["estop"]
    with pytest.raises(FaultLatchedError, match="torque on"):
        controller.move_joints(ARM.rest)  # no motion follows an e-stop by itself


def test_torque_on_releases_an_estop_without_moving_then_motion_works() -> None:
    controller, bus, clock, _ = estopped()
    held = bus.writes[-1]
    controller.torque(True)
    run(controller, clock, 5)
    state = controller.state()
    assert state.mode == "holding" and state.faults == ()
    assert all(np.array_equal(w, held) for w in bus.writes[-5:])  # the release itself moves nothing
    motion = controller.move_joints(GOAL, speed=1.0)
    run_until_done(controller, clock, motion)
    assert np.array_equal(bus.writes[-1], GOAL)


def test_clear_faults_after_an_estop_releases_it_and_keeps_holding() -> None:
    controller, bus, clock, _ = estopped()
    held = bus.writes[-1]
    controller.clear_faults()
    run(controller, clock, 3)
    state = controller.state()
    assert state.mode == "holding" and state.torque and state.faults == ()
    assert ("torque", False) not in bus.calls  # an arm without brakes is not dropped
    assert all(np.array_equal(w, held) for w in bus.writes[-3:])


def test_torque_on_does_not_release_an_estop_latched_with_another_fault() -> None:
    controller, bus, clock, _ = estopped()
    bus.hardware_error[7] = 0x04
    run(controller, clock, 2)
    with pytest.raises(FaultLatchedError, match="clear_faults"):
        controller.torque(True)
    assert {f.reason for f in controller.state().faults} == {"estop", "hardware_error"}


def test_estop_with_the_torque_off_fault_policy_drops_torque_and_torque_on_restores_it() -> None:
    controller, bus, clock, _ = estopped(ControllerSpec(fault_policy="torque_off"))
    assert ("torque", False) in bus.calls and controller.state().mode == "fault"
    controller.torque(True)
    run(controller, clock, 2)
    assert controller.state().mode == "holding" and controller.state().torque


def test_estop_of_an_idle_arm_latches_too() -> None:
    controller, _, clock = make(torque=True)
    run(controller, clock, 2)
    controller.stop(estop=True)
    run(controller, clock, 1)
    assert controller.state().mode == "fault"


def test_preemption_blends_without_a_velocity_jump() -> None:
    controller, bus, clock = make(torque=True)
    first = controller.move_joints(GOAL, speed=1.0)
    run(controller, clock, 40)
    other = np.array([-0.4, 0.2, -0.1, -0.3, 0.0, 0.4])
    second = controller.move_joints(other, speed=1.0)
    run_until_done(controller, clock, second)
    assert_interrupted(first, "preempted")
    assert_acceleration_within(bus.writes, PERIOD, full_acceleration(ARM))
    assert np.array_equal(bus.writes[-1], other)


def inject_missing(bus: FakeBus) -> None:
    bus.silent.add(4)


def inject_hardware(bus: FakeBus) -> None:
    bus.hardware_error[7] = 0x20


def inject_heat(bus: FakeBus) -> None:
    bus.temperature[1] = 85.0


def inject_voltage(bus: FakeBus) -> None:
    bus.voltage[8] = 5.0


def inject_stuck(bus: FakeBus) -> None:
    bus.stuck.add(0)


def inject_bus_failure(bus: FakeBus) -> None:
    bus.read_fails = True


@pytest.mark.parametrize(
    ("inject", "reason", "servo_id"),
    [
        (inject_missing, "missing", 4),
        (inject_hardware, "hardware_error", 7),
        (inject_heat, "overheating", 1),
        (inject_voltage, "voltage", 8),
        (inject_stuck, "following_error", 1),
        (inject_bus_failure, "comm", None),
    ],
    ids=["missing", "hardware_error", "overheating", "voltage", "following_error", "comm"],
)
def test_each_fault_latches_stops_motion_and_refuses_more(inject, reason: str, servo_id: int | None) -> None:
    controller, bus, clock = make(torque=True)
    motion = controller.move_joints(GOAL, speed=0.5)
    run(controller, clock, 20)
    inject(bus)
    run(controller, clock, 120)
    state = controller.state()
    assert state.mode == "fault"
    assert [(f.reason, f.servo_id) for f in state.faults][:1] == [(reason, servo_id)]
    assert state.faults[0].message
    assert_interrupted(motion, "fault")
    held = bus.writes[-1]
    run(controller, clock, 10)
    assert all(np.array_equal(w, held) for w in bus.writes[-10:])  # no further motion
    with pytest.raises(FaultLatchedError) as refused:
        controller.move_joints(ARM.rest)
    assert refused.value.data["faults"][0]["reason"] == reason
    with pytest.raises(FaultLatchedError):
        controller.torque(True)
    json.dumps(to_json.state(state, gripper=False))


def test_clear_faults_reboots_only_the_faulted_servo_keeps_holding_and_motion_works_again() -> None:
    controller, bus, clock = make(torque=True)
    bus.hardware_error[7] = 0x04
    run(controller, clock, 2)
    assert controller.state().faults[0].reason == "hardware_error"
    bus.calls.clear()
    controller.clear_faults()
    assert bus.calls == [("reboot", (7,)), ("configure", (7,)), ("torque", True, (7,))]  # nothing else touched
    state = controller.state()
    assert state.mode == "holding" and state.torque and state.faults == () and state.limp == ()
    motion = controller.move_joints(GOAL, speed=1.0)
    run_until_done(controller, clock, motion)
    assert np.array_equal(bus.writes[-1], GOAL)


def test_a_fault_that_persists_latches_again_after_clear() -> None:
    controller, bus, clock = make(torque=True)
    bus.silent.add(6)
    cycles_past_missing_time = round(ControllerSpec().missing_time / PERIOD) + 5
    run(controller, clock, cycles_past_missing_time)
    controller.clear_faults()
    run(controller, clock, cycles_past_missing_time)
    assert controller.state().faults[0].reason == "missing"


def test_torque_off_fault_policy_drops_torque() -> None:
    controller, bus, clock = make(ControllerSpec(fault_policy="torque_off"), torque=True)
    bus.temperature[2] = 90.0
    run(controller, clock, 2)
    state = controller.state()
    assert state.mode == "fault" and not state.torque and not bus.torque_on


def test_idle_timeout_parks_in_the_park_pose_then_turns_torque_off() -> None:
    controller, bus, clock = make(ControllerSpec(idle_timeout=1.0), torque=True)
    motion = controller.move_joints(GOAL, speed=1.0)
    run_until_done(controller, clock, motion)
    run(controller, clock, 50)
    assert bus.torque_on  # not idle long enough yet
    run(controller, clock, 600)
    assert not bus.torque_on and controller.state().mode == "disabled"
    np.testing.assert_allclose(bus.writes[-1], park_pose(ARM), atol=1e-12)


def test_park_moves_to_the_sleep_pose_then_turns_torque_off_before_it_answers() -> None:
    controller, bus, clock = make(torque=True)
    motion = controller.park(speed=1.0)
    run_until_done(controller, clock, motion)
    np.testing.assert_allclose(motion.wait(0).q, ARM.spec.poses["sleep"])
    np.testing.assert_allclose(bus.writes[-1], ARM.spec.poses["sleep"])
    assert not bus.torque_on and controller.state().mode == "disabled"  # already limp when the caller hears


def test_a_stop_during_park_keeps_the_arm_holding() -> None:
    controller, bus, clock = make(torque=True)
    motion = controller.park(speed=1.0)
    run(controller, clock, 20)
    controller.stop()
    with pytest.raises(MotionInterrupted):
        run_until_done(controller, clock, motion)
        motion.wait(0)
    run(controller, clock, 300)
    assert bus.torque_on and controller.state().mode == "holding"


def test_no_idle_timeout_by_default() -> None:
    controller, bus, clock = make(torque=True)
    run(controller, clock, 1000)
    assert bus.torque_on and controller.state().mode == "holding"


def test_gripper_closes_on_an_object_and_reports_holding() -> None:
    controller, bus, clock = make(torque=True)
    bus.gripper_block = -0.2  # fingers stop on an object at this angle, short of closed (-0.378)
    motion = controller.gripper(action="close")
    run_until_done(controller, clock, motion)
    result = motion.wait(0)
    assert result.holding and result.measured_angle == pytest.approx(-0.2)
    opened = controller.gripper(width=0.074)
    run_until_done(controller, clock, opened)
    assert not opened.wait(0).holding
    assert opened.wait(0).measured_width == pytest.approx(0.074)


def test_home_goes_to_the_rest_pose_and_named_poses() -> None:
    controller, bus, clock = make(torque=True, positions=np.zeros(6))
    motion = controller.home("sleep")
    run_until_done(controller, clock, motion)
    np.testing.assert_allclose(bus.writes[-1], ARM.spec.poses["sleep"])
    motion = controller.home()
    run_until_done(controller, clock, motion)
    np.testing.assert_allclose(bus.writes[-1], ARM.rest)


def test_tick_listeners_run_every_cycle_and_state_reports_loop_timing() -> None:
    controller, _bus, clock = make(torque=True)
    ticks = []
    controller.add_tick_listener(lambda: ticks.append(1))
    run(controller, clock, 25)
    assert len(ticks) == 25
    state = controller.state()
    assert state.loop_hz == pytest.approx(100.0)
    assert state.loop_jitter_ms == pytest.approx(0.0, abs=1e-6)


def test_close_with_hold_leaves_torque_on_and_closes_the_bus() -> None:
    controller, bus, _clock = make(torque=True)
    controller.close("hold")
    assert bus.torque_on and bus.closed


def test_the_loop_thread_runs_a_move_and_closes_parking() -> None:
    spec = dataclasses.replace(ARM.spec)
    bus = FakeBus(spec, torque=True)
    controller = Controller(ARM, bus)
    controller.start()
    try:
        near = ARM.rest + 0.05
        controller.move_joints(near, speed=1.0).wait(timeout=10.0)
        assert np.allclose(bus.positions, near)
    finally:
        controller.close("park", timeout=10.0)
    assert not bus.torque_on and bus.closed
    np.testing.assert_allclose(bus.positions, park_pose(ARM), atol=1e-12)


def test_reach_reports_the_solver_and_the_measured_pose() -> None:
    controller, _bus, clock = make(torque=True)
    target = ARM.fk(GOAL)[:3, 3]
    motion = controller.reach(make_target(target), ReachOptions(speed=1.0))
    run_until_done(controller, clock, motion)
    result = motion.wait(0)
    assert result.reached and result.position_error <= 1e-4 and result.rotation_error == 0.0
    assert result.measured_error <= 1e-4
    np.testing.assert_allclose(result.measured_position, target, atol=1e-4)
    json.dumps(to_json.motion_result(result))


def test_unreachable_reach_refuses_with_the_closest_distance_and_nothing_moves() -> None:
    controller, bus, clock = make(torque=True)
    with pytest.raises(UnreachableError) as caught:
        controller.reach(make_target([1.5, 0.0, 0.3]))
    assert caught.value.data["closest_distance"] > 0.5 and len(caught.value.data["q"]) == ARM.dof
    run(controller, clock, 5)
    assert all(np.array_equal(w, ARM.rest) for w in bus.writes)


def test_a_reach_only_colliding_poses_meet_is_refused_as_a_collision_and_nothing_moves() -> None:
    controller, bus, clock = make(torque=True)
    with pytest.raises(CollisionError) as caught:
        controller.reach(make_target([0.3, 0.0, -0.1]))  # under the table
    assert caught.value.data["pair"] == ["ee_gripper_link", "floor"] and caught.value.data["clearance"] < 0.0
    run(controller, clock, 5)
    assert all(np.array_equal(w, ARM.rest) for w in bus.writes)


def test_a_servo_target_only_colliding_poses_meet_is_ignored_naming_the_pair() -> None:
    controller, _bus, _clock = make(torque=True)
    with pytest.raises(UnreachableError) as caught:
        controller.servo(target=make_target([0.3, 0.0, -0.1]))
    data = caught.value.data
    assert data["reason"] == "collision" and data["pair"] == ["ee_gripper_link", "floor"]
    assert "collides" in str(caught.value) and ARM.clearance.value(np.array(data["q"])) >= 0.0
    json.dumps(data)


def test_a_reach_solves_clear_of_the_run_time_obstacles_too() -> None:
    controller, _bus, _clock = make(torque=True)
    assert controller._ik_constraints() is None  # the arm's own clearance (config shapes and obstacles)
    crate = ObstacleSpec("crate", BoxSpec(size=(0.1, 0.1, 0.1), origin=Origin(xyz=(0.3, 0.0, 0.05))))
    controller.set_obstacles((crate,))
    (constraint,) = controller._ik_constraints()
    assert ("ee_gripper_link", "crate") in constraint.model.pairs
    inside = ARM.ik([0.3, 0.0, 0.05], constraints=())
    assert constraint.value(inside.q) < 0.0 <= ARM.clearance.value(inside.q)


def test_allow_closest_moves_to_the_closest_pose_and_says_not_reached() -> None:
    controller, _bus, clock = make(torque=True)
    motion = controller.reach(make_target([1.5, 0.0, 0.3]), ReachOptions(allow_closest=True, speed=1.0))
    run_until_done(controller, clock, motion)
    result = motion.wait(0)
    assert not result.reached
    assert result.measured_error == pytest.approx(result.position_error, abs=1e-6)


def test_point_down_reach_points_the_tool_down() -> None:
    controller, _bus, clock = make(torque=True)
    motion = controller.reach(make_target([0.3, 0.0, 0.1], axis=[0, 0, -1]), ReachOptions(speed=1.0))
    run_until_done(controller, clock, motion)
    q = np.array(motion.wait(0).q)
    approach = ARM.fk(q)[:3, :3] @ ARM.chain.approach
    np.testing.assert_allclose(approach, [0, 0, -1], atol=1e-3)


def test_linear_reach_from_holding_follows_the_segment() -> None:
    controller, bus, clock = make(torque=True)
    start = ARM.fk(ARM.rest)[:3, 3]
    target = start + np.array([0.05, -0.04, 0.03])
    motion = controller.reach(make_target(target), ReachOptions(linear=True, speed=1.0))
    run_until_done(controller, clock, motion)
    assert motion.wait(0).measured_error <= 1e-4
    tool = ARM.fk(np.array(bus.writes))[:, :3, 3]
    direction = (target - start) / np.linalg.norm(target - start)
    off_line = (tool - start) - np.outer((tool - start) @ direction, direction)
    assert np.max(np.linalg.norm(off_line, axis=1)) <= 0.001


def test_torque_on_is_refused_naming_a_joint_left_outside_its_range() -> None:
    outside = np.array(ARM.rest)
    outside[2] = ARM.upper[2] + 0.2  # the elbow, pushed past its limit by hand while limp
    controller, bus, _clock = make(positions=outside)
    with pytest.raises(TorqueOffError, match=r"joint elbow is at [0-9.]+ rad = [0-9.]+deg, outside its range"):
        controller.move_joints(ARM.rest)
    with pytest.raises(TorqueOffError, match="joint elbow"):
        controller.torque(True)
    assert not bus.torque_on


def test_close_ends_motions_still_queued_so_no_caller_waits_forever() -> None:
    controller, _bus, _clock = make(torque=True)
    queued = controller.move_joints(GOAL)
    controller.close("hold")
    assert_interrupted(queued, "stop")


def test_a_motion_finishes_once() -> None:
    motion = Motion("move_joints", lambda measured: {"measured_q": list(measured)})
    seen = []
    motion.add_done_callback(seen.append)
    motion.complete(np.array([1.0]))
    motion.interrupt("stop")  # too late: ignored
    assert motion.wait(0) == {"measured_q": [1.0]} and seen == [motion]
    motion.add_done_callback(seen.append)  # already done: called at once
    assert seen == [motion, motion]


@pytest.mark.parametrize("linear", [False, True], ids=["joint", "linear"])
def test_a_stop_while_a_reach_is_still_planning_cancels_it(monkeypatch: pytest.MonkeyPatch, linear: bool) -> None:
    """A stop cancels every motion requested before it, planned or still planning: nothing moves afterwards."""
    controller, bus, clock = make(torque=True)
    solve = ARM.ik

    def stopped_while_solving(*args, **kwargs):
        controller.stop()  # the stop arrives from another client while this reach is in its IK
        return solve(*args, **kwargs)

    monkeypatch.setattr(ARM, "ik", stopped_while_solving)
    with pytest.raises(MotionInterrupted) as caught:
        controller.reach(make_target(ARM.fk(GOAL)[:3, 3]), ReachOptions(speed=1.0, linear=linear))
    assert caught.value.data["reason"] == "stop"
    run(controller, clock, 20)
    assert all(np.array_equal(w, ARM.rest) for w in bus.writes)  # it never started
    assert controller.state().mode == "holding"


def test_a_motion_requested_before_a_stop_is_cancelled_even_when_it_reaches_the_controller_after() -> None:
    """The socket layer takes the stop count when a request arrives; a stop since then cancels the motion."""
    controller, bus, clock = make(torque=True)
    arrived = controller.stop_count
    controller.stop()
    with pytest.raises(MotionInterrupted):
        controller.move_joints(GOAL, speed=1.0, epoch=arrived)
    run(controller, clock, 20)
    assert all(np.array_equal(w, ARM.rest) for w in bus.writes)
    after = controller.move_joints(GOAL, speed=1.0, epoch=controller.stop_count)  # a request after the stop runs
    run_until_done(controller, clock, after)
    assert after.wait(0).q == pytest.approx(GOAL)


@pytest.mark.parametrize("estop", [False, True], ids=["stop", "estop"])
def test_after_a_stop_the_goal_is_where_the_arm_stops_not_the_cancelled_target(estop: bool) -> None:
    controller, bus, clock = make(torque=True)
    motion = controller.move_joints(GOAL, speed=1.0)
    run(controller, clock, 10)  # early in the move: far from its target
    controller.stop(estop=estop)
    run(controller, clock, 300)
    assert motion.done
    state = controller.state()
    assert np.max(np.abs(state.q_goal - GOAL)) > 0.1  # the cancelled target is no goal any more
    np.testing.assert_allclose(state.q_goal, bus.writes[-1], atol=1e-9)  # the goal is where it holds


def test_the_state_machine_allows_no_motion_out_of_a_fault_and_names_each_refusal() -> None:
    """One table of mode changes, one function of preconditions: what the loop and the controller both ask."""
    assert Mode.MOVING not in TRANSITIONS[Mode.FAULT] and Mode.MOVING not in TRANSITIONS[Mode.DISABLED]
    assert set(TRANSITIONS) == set(Mode)
    controller, _bus, _clock = make(ControllerSpec(torque_explicit=True))
    disabled = controller._current()
    assert isinstance(refusal(Command.MOVE, disabled, ARM, ControllerSpec(torque_explicit=True)), TorqueOffError)
    assert refusal(Command.TORQUE_ON, disabled, ARM, ControllerSpec(torque_explicit=True)) is None
    estopped = dataclasses.replace(disabled, faults=(estop_fault(),))
    assert isinstance(refusal(Command.MOVE, estopped, ARM, ControllerSpec()), FaultLatchedError)
    assert refusal(Command.TORQUE_ON, estopped, ARM, ControllerSpec()) is None  # torque on releases an e-stop
    broken = dataclasses.replace(disabled, faults=(Fault("missing", "servo 2 did not answer", "shoulder", 2),))
    assert isinstance(refusal(Command.TORQUE_ON, broken, ARM, ControllerSpec()), FaultLatchedError)


def test_the_loop_refuses_a_mode_change_outside_the_table() -> None:
    """A change the table does not list is a bug: the cycle raises, and the loop latches it as a fault."""
    controller, _bus, clock = make(torque=True)
    controller.stop(estop=True)
    run(controller, clock, 1)
    assert controller.state().mode is Mode.FAULT
    with pytest.raises(RuntimeError, match="from fault to moving"):
        controller._loop._enter(Mode.MOVING)


def loop_log(caplog: pytest.LogCaptureFixture) -> list[str]:
    """What the control loop logged."""
    return [record.getMessage() for record in caplog.records if record.name == "armd.control.loop"]


@pytest.mark.parametrize(
    ("inject", "expected"),
    [
        (lambda bus: bus.temperature.__setitem__(2, 90.0), ["overheating", "shoulder, servo 2", "90 °C", "65 °C"]),
        (lambda bus: bus.hardware_error.__setitem__(7, 0x20), ["hardware_error", "servo 7", "overload"]),
        (lambda bus: bus.silent.add(6), ["missing", "servo 6", "cycles", "5 silent cycles in a row over 0.5 s"]),
        (lambda bus: bus.stuck.add(0), ["following_error", "waist", "rad from its setpoint", "0.3 rad for 0.5 s"]),
    ],
    ids=["overheating", "hardware_error", "missing", "following_error"],
)
def test_every_latch_is_logged_with_reason_joint_servo_measured_value_and_threshold(
    caplog: pytest.LogCaptureFixture, inject, expected: list[str]
) -> None:
    controller, bus, clock = make(torque=True)
    motion = controller.move_joints(GOAL, speed=1.0)
    with caplog.at_level(logging.INFO, logger="armd.control.loop"):
        inject(bus)
        run_until_done(controller, clock, motion)
    latched = [line for line in loop_log(caplog) if line.startswith("fault latched")]
    assert len(latched) == 1 and all(part in latched[0] for part in expected), latched
    assert any(line.endswith("-> fault (" + expected[0] + " fault)") for line in loop_log(caplog)), loop_log(caplog)


def test_clears_estops_and_mode_changes_are_logged_with_who_asked(caplog: pytest.LogCaptureFixture) -> None:
    controller, bus, clock = make(torque=True)
    with caplog.at_level(logging.INFO, logger="armd.control.loop"):
        token = REQUESTER.set("uid 1000 pid 42")
        try:
            controller.stop(estop=True)
            run(controller, clock, 1)
            controller.clear_faults()
            bus.hardware_error[7] = 0x04
            run(controller, clock, 2)
            controller.clear_faults()
        finally:
            REQUESTER.reset(token)
    lines = loop_log(caplog)
    assert "mode holding -> fault (estop asked by uid 1000 pid 42)" in lines
    assert "emergency stop released (clear_faults asked by uid 1000 pid 42)" in lines
    assert "clearing 1 fault(s) (clear_faults asked by uid 1000 pid 42)" in lines
    assert any(line.startswith("faults cleared: rebooted [7]") for line in lines), lines
    assert "mode fault -> holding (clear_faults asked by uid 1000 pid 42)" in lines


def test_clearing_an_estop_with_another_fault_touches_only_the_faulted_servo() -> None:
    controller, bus, clock = make(torque=True)
    controller.stop(estop=True)
    bus.hardware_error[7] = 0x04
    run(controller, clock, 2)
    bus.calls.clear()
    controller.clear_faults()
    assert bus.calls == [("reboot", (7,)), ("configure", (7,)), ("torque", True, (7,))]
    assert controller.state().mode == "holding"


def test_clear_faults_while_the_port_is_gone_says_so_changes_nothing_and_works_once_it_is_back() -> None:
    controller, bus, clock = make(torque=True)
    bus.read_fails = True
    run(controller, clock, 10)
    latched = controller.state().faults
    assert [f.reason for f in latched] == ["comm"]
    with pytest.raises(BusCommandError, match="read timed out"):
        controller.clear_faults()
    state = controller.state()
    assert state.faults == latched and state.torque and state.mode == "fault"
    bus.read_fails = False
    bus.calls.clear()
    controller.clear_faults()
    assert controller.state().mode == "holding" and controller.state().faults == ()
    assert ("torque", False) not in bus.calls


def test_a_linear_reach_preempts_a_running_move_brakes_then_follows_its_line() -> None:
    """The linear reach is a loop request: the loop brakes the running move, then hands over the hold point."""
    bus = FakeBus(ARM.spec, torque=True)
    controller = Controller(ARM, bus)
    controller.start()
    try:
        first = controller.move_joints(GOAL, speed=0.3)
        target = ARM.fk(ARM.rest + 0.1)[:3, 3]
        line = controller.reach(make_target(target), ReachOptions(linear=True, speed=1.0))
        with pytest.raises(MotionInterrupted) as caught:
            first.wait(timeout=10.0)
        assert caught.value.data["reason"] == "preempted"
        result = line.wait(timeout=30.0)
        assert result.measured_error is not None and result.measured_error <= 1e-4
    finally:
        controller.close("hold", timeout=10.0)
