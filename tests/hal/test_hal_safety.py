"""The HAL's safety guarantees, each against the simulated bus through the real SDK.

Clamping and NaN refusal, a joint outside its range, configure() writing only differences and
never toggling torque, torque-on without a jump, the servo-side guards it sets.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from armd.dynamixel.control_table import DriveMode
from armd.dynamixel.units import joint_to_ticks, ticks_to_joint
from armd.hal.dynamixel import TorqueRefusedError
from armd.hal.limits import InvalidCommandError, clamp_goals
from armd.spec import ServoSpec
from tests.support.sim_arm import SimArm, sim_arm
from tests.support.sim_rig import widowx_like_spec

SPEC = widowx_like_spec()
TORQUE_ENABLE = 64
HOMING_OFFSET = 20
LIMIT = 2.0
"""Every joint of the test arm has range ±2 rad."""


@contextmanager
def configured_arm() -> Iterator[SimArm]:
    """The test arm, opened and configured (servo-side guards in place), torque off."""
    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        yield arm


def record_writes(arm: SimArm, monkeypatch: pytest.MonkeyPatch) -> list[tuple[int, int, bytes]]:
    """Every (id, address, data) the HAL writes from now on, unicast or sync."""
    writes: list[tuple[int, int, bytes]] = []
    link = arm.bus.link
    unicast, group = link.write, link.sync_write

    def write(dxl_id: int, address: int, data: bytes, *args: object, **kwargs: object) -> int:
        writes.append((dxl_id, address, bytes(data)))
        return unicast(dxl_id, address, data, *args, **kwargs)

    def sync_write(address: int, size: int, items: dict[int, bytes]) -> None:
        writes.extend((dxl_id, address, bytes(data)) for dxl_id, data in items.items())
        group(address, size, items)

    monkeypatch.setattr(link, "write", write)
    monkeypatch.setattr(link, "sync_write", sync_write)
    return writes


def goal_ticks(arm: SimArm, dxl_id: int) -> int:
    """The Goal Position register of simulated servo ``dxl_id``."""
    return arm.servo(dxl_id).get("Goal Position")


def spec_servo(dxl_id: int) -> ServoSpec:
    """The config entry of servo ``dxl_id``."""
    return next(s for j in SPEC.joints for s in j.servos if s.id == dxl_id)


# ----- clamping ---------------------------------------------------------------------------------


def test_goals_beyond_the_limits_are_clamped_to_them() -> None:
    with configured_arm() as arm:
        sent = arm.bus.write_positions(np.array([5.0, -5.0, 0.3, 1e9]))
        arm.advance(0.0)
        np.testing.assert_allclose(sent, [LIMIT, -LIMIT, 0.3, LIMIT])
        assert goal_ticks(arm, 1) == joint_to_ticks(LIMIT, spec_servo(1))
        assert goal_ticks(arm, 2) == joint_to_ticks(-LIMIT, spec_servo(2))
        assert goal_ticks(arm, 6) == joint_to_ticks(LIMIT, spec_servo(6))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_goals_are_refused_and_nothing_is_sent(bad: float, monkeypatch: pytest.MonkeyPatch) -> None:
    with configured_arm() as arm:
        writes = record_writes(arm, monkeypatch)
        with pytest.raises(InvalidCommandError, match="non-finite"):
            arm.bus.write_positions(np.array([0.1, bad, 0.0, 0.0]))
        with pytest.raises(InvalidCommandError):
            arm.bus.write_gripper(bad)
        assert writes == []


def test_a_goal_vector_of_the_wrong_length_is_refused() -> None:
    with configured_arm() as arm, pytest.raises(InvalidCommandError, match="expected 4 joint goals"):
        arm.bus.write_positions(np.zeros(3))


def test_gripper_goal_is_clamped_to_its_open_closed_span() -> None:
    with configured_arm() as arm:
        tick = 2 * math.pi / 4096  # it starts at 0.5 rad, which reads back up to a tick beyond
        assert arm.bus.write_gripper(3.0) == pytest.approx(0.5, abs=tick)
        assert arm.bus.write_gripper(-3.0) == pytest.approx(-0.5)


def test_a_joint_outside_its_range_is_only_commanded_between_where_it_is_and_its_range() -> None:
    with configured_arm() as arm:
        outside = 2.5
        arm.servo(1).move_by_hand(joint_to_ticks(outside, spec_servo(1)))
        present = arm.bus.read_state().positions[0]
        assert present == pytest.approx(outside, abs=1e-3)
        assert arm.bus.write_positions(np.array([3.0, 0, 0, 0]))[0] == pytest.approx(present)
        assert arm.bus.write_positions(np.array([2.2, 0, 0, 0]))[0] == pytest.approx(2.2)
        assert arm.bus.write_positions(np.array([-5.0, 0, 0, 0]))[0] == pytest.approx(-LIMIT)


def test_clamp_goals_widens_the_range_only_towards_the_present_position() -> None:
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    present = np.array([1.5, -1.5])
    np.testing.assert_allclose(clamp_goals([2.0, 2.0], lower, upper, present, ("a", "b")), [1.5, 1.0])
    np.testing.assert_allclose(clamp_goals([-2.0, -2.0], lower, upper, present, ("a", "b")), [-1.0, -1.5])
    np.testing.assert_allclose(clamp_goals([0.5, -1.2], lower, upper, present, ("a", "b")), [0.5, -1.2])
    unknown = np.array([np.nan, np.nan])
    np.testing.assert_allclose(clamp_goals([2.0, -2.0], lower, upper, unknown, ("a", "b")), [1.0, -1.0])


# ----- torque on without a jump -----------------------------------------------------------------


def test_torque_on_sets_goal_to_present_first_so_nothing_moves() -> None:
    rng = np.random.default_rng(7)
    with configured_arm() as arm:
        for plan in arm.bus.plans:
            if plan.role == "shadow":
                continue
            servo = arm.servo(plan.id)
            servo.move_by_hand(int(rng.integers(plan.min_tick + 1, plan.max_tick)))
            servo.set("Goal Position", plan.min_tick)  # a stale goal far from where it stands
        arm.servo(3).move_by_hand(arm.servo(2).get("Present Position"))  # the pair is one joint
        arm.servo(1).move_by_hand(arm.servo(1).get("Present Position") + 4096)  # limp multi-turn count
        before = {p.id: arm.servo(p.id).get("Present Position") % 4096 for p in arm.bus.plans}
        arm.bus.torque(True)
        arm.advance(1.0)
        for plan in arm.bus.plans:
            servo = arm.servo(plan.id)
            assert servo.get("Torque Enable") == 1
            assert abs(servo.get("Present Position") - before[plan.id]) <= 1, plan


def test_torque_on_leaves_servos_that_already_hold_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    with configured_arm() as arm:
        arm.bus.torque(True)
        writes = record_writes(arm, monkeypatch)
        arm.bus.torque(True)
        assert writes == []


def test_torque_on_in_extended_mode_keeps_the_turn_count_it_stands_at() -> None:
    with sim_arm(SPEC, open_bus=False) as arm:
        arm.servo(1).set("Operating Mode", 4)  # left in Extended Position mode by another tool
        arm.servo(1).move_by_hand(5000)  # more than a turn: wrapping it would be a full-turn jump
        arm.bus.open()
        arm.bus.torque(True)
        arm.advance(1.0)
        assert arm.servo(1).get("Goal Position") == 5000
        assert abs(arm.servo(1).get("Present Position") - 5000) <= 1


def test_torque_on_is_refused_when_a_joint_stands_outside_its_range() -> None:
    with configured_arm() as arm:
        arm.servo(4).move_by_hand(joint_to_ticks(-2.4, spec_servo(4)))
        with pytest.raises(TorqueRefusedError, match=r"elbow \(servo 4\) is at -137.5 deg"):
            arm.bus.torque(True)
        assert all(arm.servo(p.id).get("Torque Enable") == 0 for p in arm.bus.plans)


def test_torque_on_is_refused_while_a_shadow_disagrees_with_its_primary() -> None:
    with configured_arm() as arm:
        arm.servo(3).move_by_hand(arm.servo(3).get("Present Position") + 300)
        with pytest.raises(TorqueRefusedError, match="shadow servo 3 disagrees"):
            arm.bus.torque(True)
        assert all(arm.servo(p.id).get("Torque Enable") == 0 for p in arm.bus.plans)


def test_torque_on_is_refused_while_a_servo_is_missing() -> None:
    with configured_arm() as arm:
        arm.inject("6:unplugged")
        with pytest.raises(TorqueRefusedError, match="servo 6"):
            arm.bus.torque(True)
        assert all(arm.servo(p.id).get("Torque Enable") == 0 for p in arm.bus.plans)


# ----- configure ----------------------------------------------------------------------------------


def test_configure_sets_the_servo_side_guards() -> None:
    with configured_arm() as arm:
        for plan in arm.bus.plans:
            servo = arm.servo(plan.id)
            assert servo.get("Operating Mode") == plan.mode
            assert servo.get("Min Position Limit") == plan.min_tick
            assert servo.get("Max Position Limit") == plan.max_tick
            assert servo.get("Return Delay Time") == 0
            assert servo.get("Profile Velocity") > 0
            assert servo.get("Velocity Limit") == servo.get("Profile Velocity")
        assert arm.servo(5).get("Operating Mode") == 5  # the XL330 gripper: current-based position
        assert arm.servo(3).get("Secondary ID") == 2
        assert arm.servo(3).get("Drive Mode") & DriveMode.REVERSE


def test_configure_writes_eeprom_only_where_it_differs(monkeypatch: pytest.MonkeyPatch) -> None:
    with configured_arm() as arm:
        writes = record_writes(arm, monkeypatch)
        assert arm.bus.configure().written == ()
        assert writes == []
        arm.servo(4).set("Return Delay Time", 250)
        report = arm.bus.configure()
        assert report.written == ("servo 4 (elbow) Return Delay Time: 250 -> 0",)
        assert writes == [(4, 9, b"\x00")]


def test_configure_never_writes_homing_offset_or_a_primarys_reverse_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    with sim_arm(SPEC) as arm:
        arm.servo(1).set("Drive Mode", DriveMode.REVERSE | DriveMode.TORQUE_ON_BY_GOAL_UPDATE)
        arm.servo(1).set("Homing Offset", 100)
        writes = record_writes(arm, monkeypatch)
        arm.bus.configure()
        assert arm.servo(1).get("Drive Mode") == DriveMode.REVERSE  # goal-update torque-on bit cleared
        assert arm.servo(1).get("Homing Offset") == 100
        assert all(address != HOMING_OFFSET for _, address, _ in writes)


def test_configure_on_a_holding_arm_defers_and_never_turns_torque_off(monkeypatch: pytest.MonkeyPatch) -> None:
    with configured_arm() as arm:
        arm.bus.torque(True)
        arm.servo(4).set("Velocity Limit", 200)  # changed behind armd's back
        writes = record_writes(arm, monkeypatch)
        report = arm.bus.configure()
        assert report.written == ()
        assert report.deferred == ("servo 4 (elbow) Velocity Limit: 200 -> 83",)
        assert all(address != TORQUE_ENABLE for _, address, _ in writes)
        assert all(arm.servo(p.id).get("Torque Enable") == 1 for p in arm.bus.plans)
        arm.bus.torque(False)
        assert arm.servo(4).get("Velocity Limit") == 83


def test_a_joint_range_that_does_not_fit_in_the_servo_ticks_is_refused() -> None:
    from dataclasses import replace

    from armd.errors import ConfigError
    from armd.hal.servo_setup import build_plans

    joint = replace(SPEC.joints[0], limits=replace(SPEC.joints[0].limits, lower=-3.5))
    with pytest.raises(ConfigError, match=r"outside the servo's 0\.\.4095"):
        build_plans(replace(SPEC, joints=(joint, *SPEC.joints[1:])))


def test_readings_round_trip_the_commanded_goal_within_one_tick() -> None:
    with configured_arm() as arm:
        arm.bus.torque(True)
        goal = np.array([1.234, -0.777, 0.5, -1.9])
        arm.bus.write_positions(goal)
        arm.advance(3.0)
        state = arm.bus.read_state()
        tick = 2 * math.pi / 4096
        np.testing.assert_allclose(state.positions, goal, atol=tick)
        shadow = next(r for r in state.servos if r.id == 3)
        assert shadow.position == pytest.approx(goal[1], abs=tick) and shadow.error is None
        assert ticks_to_joint(arm.servo(2).get("Present Position"), spec_servo(2)) == pytest.approx(goal[1], abs=tick)
