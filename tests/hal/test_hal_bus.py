"""DynamixelBus against the simulated bus: start-up check, exclusive port, shadows, reboot, scan,
read paths (fast and plain sync read), and the round trip of angles for every model and direction."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from armd.description.yaml_reader import load_spec
from armd.dynamixel.control_table import TABLES
from armd.dynamixel.units import joint_to_ticks
from armd.hal.bus_errors import PortBusyError, PortMissingError, StartupCheckError
from armd.hal.dynamixel import DynamixelBus
from armd.hal.scan import scan_port
from armd.hal.sdk import Timing, latency_advice, usb_latency_ms
from armd.spec import ArmSpec, BusSpec, JointSpec, Limits, Origin, ServoSpec
from tests.support.sim_arm import sim_arm
from tests.support.sim_rig import widowx_like_spec

SPEC = widowx_like_spec()
TICK = 2 * math.pi / 4096
OVERLOAD = 0x20
FAST_SYNC_READ, SYNC_READ = True, False


def one_joint_arm(model: str, direction: int, offset: float) -> ArmSpec:
    """A single revolute joint on servo 1 with the given calibration."""
    servo = ServoSpec(id=1, model=model, offset=offset, direction=direction)
    joint = JointSpec("j", "revolute", Origin(), (0.0, 0.0, 1.0), Limits(-1.5, 1.5, 3.0, 6.0), (servo,))
    return ArmSpec(name="one", joints=(joint,), rest=(0.0,), bus=BusSpec(port="/dev/null"))


@pytest.mark.parametrize("model", sorted(TABLES))
@pytest.mark.parametrize("direction", [1, -1])
def test_angles_round_trip_through_calibration_and_ticks(model: str, direction: int) -> None:
    spec = one_joint_arm(model, direction, offset=0.3)
    with sim_arm(spec) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        for goal in (-1.5, -0.123, 0.0, 0.987, 1.5):
            arm.bus.write_positions(np.array([goal]))
            arm.advance(2.0)
            assert arm.bus.read_state().positions[0] == pytest.approx(goal, abs=TICK / 2 + 1e-12)
            assert arm.servo(1).get("Goal Position") == joint_to_ticks(goal, spec.joints[0].servos[0])


def test_open_finds_every_servo_and_uses_fast_sync_read() -> None:
    with sim_arm(SPEC) as arm:
        assert arm.bus.fast_read
        state = arm.bus.read_state()
        assert [r.id for r in state.servos] == [1, 2, 4, 6, 5, 3]
        np.testing.assert_allclose(state.positions, SPEC.rest, atol=TICK)
        assert state.gripper == pytest.approx(0.5, abs=TICK)
        elbow = state.servos[2]
        assert elbow.current is None and elbow.load == 0.0  # XL430: Present Load, no current
        assert state.servos[0].voltage == pytest.approx(12.0)


def test_old_firmware_is_read_with_a_plain_sync_read(monkeypatch: pytest.MonkeyPatch) -> None:
    with sim_arm(SPEC, open_bus=False) as arm:
        arm.servo(6).set("Firmware Version", 44)
        calls: list[bool] = []
        real = arm.bus.link.sync_read

        def sync_read(address: int, size: int, ids: list[int], fast: bool) -> dict:
            calls.append(fast)
            return real(address, size, ids, fast)

        monkeypatch.setattr(arm.bus.link, "sync_read", sync_read)
        arm.bus.open()
        assert not arm.bus.fast_read
        assert arm.bus.read_state().all_ok
        assert FAST_SYNC_READ not in calls and SYNC_READ in calls


def test_start_up_names_missing_and_mismatched_servos_and_suggests_scan() -> None:
    extra = ServoSpec(id=9, model="XM430-W350")
    joints = list(SPEC.joints)
    joints[0] = replace(joints[0], servos=(ServoSpec(id=1, model="XL330-M288"),))
    joints.append(JointSpec("extra", "revolute", Origin(), (0.0, 0.0, 1.0), Limits(-1, 1, 1, 1), (extra,)))
    wrong = replace(SPEC, joints=tuple(joints), rest=(*SPEC.rest, 0.0))
    with sim_arm(SPEC, open_bus=False, hal_spec=wrong) as arm:
        with pytest.raises(StartupCheckError) as caught:
            arm.bus.open()
        assert caught.value.missing == [9]
        assert caught.value.mismatched == {1: ("XL330-M288", "XM430-W350")}
        assert "armd scan" in str(caught.value)
        assert not arm.bus.link.is_open


def test_a_second_open_of_the_same_port_is_refused() -> None:
    with sim_arm(SPEC) as arm:
        second = DynamixelBus(SPEC, arm.device, timing=Timing(margin_s=0.01))
        with pytest.raises(PortBusyError, match="in use by another program"):
            second.open()
        assert arm.bus.read_state().all_ok


def test_a_missing_port_says_so() -> None:
    with pytest.raises(PortMissingError, match="does not exist"):
        DynamixelBus(SPEC, "/dev/ttyUSB-armd-nonexistent").open()


def test_the_latency_timer_advice_names_the_udev_fix(tmp_path: Path) -> None:
    assert usb_latency_ms(str(tmp_path / "ttyS99")) is None
    text = latency_advice("/dev/ttyUSB0", 16)
    assert "16 ms" in text and "latency_timer" in text and "udev" in text


def test_a_slow_usb_latency_timer_is_reported_and_counted_in_timeouts(monkeypatch: pytest.MonkeyPatch) -> None:
    import armd.hal.dynamixel as hal

    monkeypatch.setattr(hal, "usb_latency_ms", lambda port: 16)
    with sim_arm(SPEC, open_bus=False) as arm:
        arm.bus.open()
        assert len(arm.bus.warnings) == 1 and "latency timer is 16 ms" in arm.bus.warnings[0]
        assert arm.bus.link.timing.latency_s == pytest.approx(0.016)
        assert arm.bus.link.port.timing.latency_s == pytest.approx(0.016)


def test_a_shadow_pair_follows_its_primary() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.bus.write_positions(np.array([0.0, 1.2, 1.0, 0.25]))
        arm.advance(2.0)
        state = arm.bus.read_state()
        primary, shadow = state.servos[1], state.servos[5]
        assert primary.position == pytest.approx(1.2, abs=TICK)
        assert shadow.position == pytest.approx(1.2, abs=TICK) and shadow.error is None
        assert arm.servo(3).get("Goal Position") == arm.servo(2).get("Goal Position")  # via Secondary ID


def test_a_shadow_that_slips_away_from_its_primary_is_reported() -> None:
    with sim_arm(SPEC) as arm:
        arm.servo(3).move_by_hand(arm.servo(3).get("Present Position") + 200)
        shadow = arm.bus.read_state().servos[5]
        assert shadow.ok and "disagrees with its primary on shoulder" in shadow.error


def test_a_shadow_failing_is_watched_like_any_servo() -> None:
    with sim_arm(SPEC) as arm:
        arm.inject("3:unplugged")
        state = arm.bus.read_state()
        assert not state.servos[5].ok and state.positions[1] == pytest.approx(SPEC.rest[1], abs=TICK)


def test_reboot_clears_a_latched_error_and_restores_ram_settings() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        arm.inject(f"4:hardware_error={OVERLOAD}")
        assert arm.bus.read_state().servos[2].hardware_error == OVERLOAD
        arm.bus.reboot([4])
        assert arm.bus.read_state().servos[2].hardware_error == 0
        assert arm.servo(4).get("Profile Velocity") == arm.servo(4).get("Velocity Limit") > 0


def test_torque_and_hardware_error_are_checked_every_few_cycles() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.torque(True)
        arm.servo(1).set("Torque Enable", 0)  # let go without an alert (not visible in the Present block)
        for _ in range(arm.bus.status_every):
            state = arm.bus.read_state()
        assert state.servos[0].torque is False


def test_scan_finds_exactly_the_configured_servos() -> None:
    with sim_arm(SPEC, open_bus=False) as arm:
        entries = scan_port(arm.device, [SPEC.bus.baudrate], Timing(margin_s=0.01))
        configured = sorted(p.id for p in arm.bus.plans)
        assert [e.id for e in entries] == configured
        by_id = {e.id: e for e in entries}
        assert by_id[4].model == "XL430-W250" and by_id[5].model == "XL330-M288"
        assert by_id[3].drive_mode & 1 and by_id[3].extra["secondary_id"] == 2
        assert by_id[1].position_ticks == arm.servo(1).get("Present Position")
        assert all(e.baudrate == SPEC.bus.baudrate and not e.torque for e in entries)


@pytest.mark.parametrize("name", ["wx250s", "openmanipulator_x"])
def test_the_bundled_arms_drive_through_the_hal(name: str) -> None:
    from armd.description.yaml_reader import load_spec

    spec = load_spec(Path(__file__).resolve().parents[2] / "config" / f"{name}.yaml")
    target = np.clip(np.array(spec.rest) + 0.2, spec.lower, spec.upper)
    with sim_arm(spec) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.bus.write_positions(target)
        arm.bus.write_gripper(spec.gripper.closed_angle)
        arm.advance(5.0)
        state = arm.bus.read_state()
        assert state.all_ok and all(r.error is None for r in state.servos)
        np.testing.assert_allclose(state.positions, target, atol=TICK)
        assert state.gripper == pytest.approx(spec.gripper.closed_angle, abs=TICK)


def test_a_full_turn_range_is_pulled_in_to_the_last_tick() -> None:
    from armd.hal.servo_setup import build_plans

    spec = one_joint_arm("XM430-W350", 1, 0.0)
    joint = replace(spec.joints[0], limits=replace(spec.joints[0].limits, lower=-math.pi, upper=math.pi))
    plan = build_plans(replace(spec, joints=(joint,)))[0]
    assert (plan.min_tick, plan.max_tick) == (0, 4095)
    with sim_arm(replace(spec, joints=(joint,))) as arm:
        arm.bus.configure()
        arm.bus.write_positions(np.array([math.pi]))
        arm.advance(0.0)
        assert arm.servo(1).get("Goal Position") == 4095


def test_permission_denied_explains_the_dialout_group() -> None:
    import errno

    import serial

    from armd.hal.bus_errors import PortPermissionError
    from armd.hal.sdk import port_open_error

    error = port_open_error("/dev/ttyUSB0", serial.SerialException(errno.EACCES, "Permission denied"))
    assert isinstance(error, PortPermissionError) and "dialout" in str(error)


def test_bus_access_from_several_threads_is_serialised() -> None:
    import threading

    failures: list[BaseException] = []

    def hammer(work: Callable[[], object]) -> None:
        try:
            for _ in range(30):
                work()
        except BaseException as exc:
            failures.append(exc)

    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        jobs = [
            lambda: arm.bus.read_state().all_ok or failures.append(AssertionError("a servo failed")),
            lambda: arm.bus.write_positions(np.array(SPEC.rest)),
            lambda: arm.bus.read_register(4, "Present Temperature"),
        ]
        threads = [threading.Thread(target=hammer, args=(job,)) for job in jobs]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert failures == []


def test_rebooting_a_primary_brings_its_shadow_back_configured() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        arm.bus.reboot([2])
        assert arm.servo(3).get("Profile Velocity") == arm.servo(3).get("Velocity Limit") > 0
        assert arm.bus.read_state().all_ok


def test_timeouts_count_the_servos_return_delay_until_configure_zeroes_it() -> None:
    with sim_arm(SPEC) as arm:
        assert arm.bus.link.port.return_delay_s == pytest.approx(250 * 2e-6)  # factory setting
        arm.bus.configure()
        assert arm.bus.link.port.return_delay_s == 0.0


def test_open_restores_replies_from_a_servo_told_to_answer_pings_only() -> None:
    with sim_arm(SPEC, open_bus=False) as arm:
        arm.servo(4).set("Status Return Level", 0)
        arm.bus.open()
        assert arm.bus.read_state().all_ok
        assert arm.servo(4).get("Status Return Level") == 2


def test_configure_switches_off_a_tripped_bus_watchdog() -> None:
    with sim_arm(SPEC) as arm:
        arm.servo(1).set("Bus Watchdog", -1)
        assert "servo 1 (waist) Bus Watchdog: -1 -> 0" in arm.bus.configure().written
        assert arm.servo(1).get("Bus Watchdog") == 0


def test_a_healthy_cycle_is_one_group_read_and_one_sync_write_to_the_primaries(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    state_block, status_block = 122, 64  # Moving .., Torque Enable .. Hardware Error Status
    with sim_arm(SPEC) as arm:
        link, calls = arm.bus.link, []

        def recorder(name: str, real: Callable[..., object]) -> Callable[..., object]:
            def record(*args: object, **kwargs: object) -> object:
                calls.append((name, args, kwargs))
                return real(*args, **kwargs)

            return record

        for name in ("sync_read", "read", "write", "sync_write"):
            monkeypatch.setattr(link, name, recorder(name, getattr(link, name)))
        cycles = arm.bus.status_every
        for _ in range(cycles):
            arm.bus.write_positions(arm.bus.read_state().positions)
        reads = [(args[0], kwargs["fast"]) for name, args, kwargs in calls if name == "sync_read"]
        assert reads.count((state_block, True)) == cycles and reads.count((status_block, True)) == 1
        writes = [args for name, args, _ in calls if name == "sync_write"]
        assert len(writes) == cycles and all(set(items) == {1, 2, 4, 6} for _, _, items in writes)
        assert len(calls) == len(reads) + len(writes)  # no unicast at all


def test_the_gripper_current_limit_comes_from_the_config() -> None:
    gripper = replace(SPEC.gripper, current_limit=0.5)
    with sim_arm(replace(SPEC, gripper=gripper)) as arm:
        arm.bus.configure()
        assert arm.servo(5).get("Current Limit") == 500  # XL330: 1 mA per unit
        assert arm.servo(5).get("Operating Mode") == 5


def test_a_mirrored_shadow_of_an_offset_primary_agrees_with_it(tmp_path: Path) -> None:
    """The config's default shadow offset (mirrored) matches what the sim and the HAL expect."""
    config = tmp_path / "arm.yaml"
    config.write_text(
        "name: offset_pair\n"
        "joints:\n"
        "  - name: shoulder\n"
        "    type: revolute\n"
        "    origin: {xyz: [0, 0, 0.1]}\n"
        "    axis: [0, 1, 0]\n"
        "    limits: {lower: -1.5, upper: 1.5, velocity: 2.0, acceleration: 5.0}\n"
        "    servo: {id: 2, model: XM430-W350, offset: 0.3}\n"
        "    shadows: [{id: 3, direction: -1}]\n"
        "rest: {shoulder: 0.4}\n"
    )
    spec = replace(load_spec(config), bus=SPEC.bus)
    assert spec.joints[0].servos[1].offset == pytest.approx(-0.3)
    with sim_arm(spec) as arm:
        arm.bus.configure()
        arm.bus.torque(True)  # refused if the pair seemed to disagree
        shadow = arm.bus.read_state().servos[1]
        assert shadow.ok and shadow.error is None and shadow.position == pytest.approx(0.4, abs=TICK)
