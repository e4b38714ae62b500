"""The simulated servo's register rules and physical model, driven directly (no bus)."""

from __future__ import annotations

import itertools

import pytest

from armd.dynamixel.blocks import RegisterBlock, block_span
from armd.dynamixel.control_table import TABLES, table_for
from armd.dynamixel.models import MODELS, model_facts
from armd.dynamixel.protocol import ErrorNumber
from armd.sim.servo import TICKS_PER_S_PER_VELOCITY_UNIT, SimServo


def write(servo: SimServo, name: str, value: int) -> int:
    """A host write of register ``name`` with ``value``; returns the error number."""
    reg = servo.table[name]
    return servo.write(reg.address, reg.encode(value))


def write_all(servo: SimServo, *writes: tuple[str, int]) -> None:
    """Host writes of each (register, value) in order: set-up whose error numbers the test does not check."""
    for name, value in writes:
        write(servo, name, value)


def run(servo: SimServo, seconds: float, step: float = 0.05) -> list[int]:
    """Advance ``servo`` in steps; Present Position after each."""
    trace = []
    for _ in range(round(seconds / step)):
        servo.advance(servo.time + step)
        trace.append(servo.get("Present Position"))
    return trace


def test_tables_have_model_numbers_and_model_specific_items() -> None:
    assert {t.model: t.model_number for t in TABLES.values()} == {
        "XM430-W350": 1020, "XL430-W250": 1060, "XL330-M288": 1200, "XL330-M077": 1190}
    assert "Goal Current" not in table_for("XL430-W250")
    assert table_for("XL430-W250")["Present Load"].address == 126
    assert table_for("XL330-M288")["Shutdown"].default == 0x35
    assert table_for("XL330-M288")["Velocity Limit"].maximum == 2047
    with pytest.raises(KeyError, match="known models"):
        table_for("AX-12")


def test_power_up_state() -> None:
    servo = SimServo("XM430-W350", 7)
    assert servo.get("ID") == 7 and not servo.torque_on
    assert servo.get("Goal Position") == servo.get("Present Position") == 2048
    assert servo.get("Present Input Voltage") == 120
    assert servo.get("Return Delay Time") == 250


def test_velocity_based_profile_is_trapezoidal_and_respects_profile_velocity() -> None:
    servo = SimServo("XM430-W350")
    profile = (("Profile Velocity", 50), ("Profile Acceleration", 10))
    write_all(servo, *profile, ("Torque Enable", 1), ("Goal Position", 4000))
    assert servo.get("Moving Status") >> 4 == 3  # trapezoidal
    trace = run(servo, 3.0)
    peak = max(b - a for a, b in itertools.pairwise(trace)) / 0.05
    assert peak == pytest.approx(50 * TICKS_PER_S_PER_VELOCITY_UNIT, rel=0.05)
    assert trace[-1] == 4000
    assert servo.get("Moving") == 0 and servo.get("Moving Status") & 1


def test_time_based_profile_arrives_in_the_profile_time() -> None:
    servo = SimServo("XM430-W350")
    profile_ms = (("Profile Velocity", 1000), ("Profile Acceleration", 300))
    write_all(servo, ("Drive Mode", 4), *profile_ms, ("Torque Enable", 1), ("Goal Position", 2048 + 1000))
    trace = run(servo, 1.5)
    assert 2048 + 900 < trace[round(1.0 / 0.05) - 1] <= 3048  # close after 1 s (tracking lag)
    assert trace[round(0.5 / 0.05) - 1] == pytest.approx(2048 + 500, abs=40)  # symmetric
    assert trace[-1] == 3048


def test_goal_outside_position_limits_rejected_or_clamped() -> None:
    servo = SimServo("XM430-W350")
    write(servo, "Max Position Limit", 3000)
    assert write(servo, "Goal Position", 3500) == ErrorNumber.DATA_LIMIT
    clamping = SimServo("XM430-W350", goal_limit_policy="clamp")
    write(clamping, "Max Position Limit", 3000)
    assert write(clamping, "Goal Position", 3500) == ErrorNumber.NONE
    assert clamping.get("Goal Position") == 3000


def test_extended_position_ignores_limits_and_counts_turns() -> None:
    servo = SimServo("XM430-W350")
    write_all(servo, ("Operating Mode", 4), ("Torque Enable", 1))
    assert write(servo, "Goal Position", 2048 + 2 * 4096) == ErrorNumber.NONE
    assert run(servo, 5.0)[-1] == 2048 + 2 * 4096
    write(servo, "Torque Enable", 0)
    write(servo, "Operating Mode", 3)  # back to Position mode: within one turn
    assert servo.get("Present Position") == 2048


def test_velocity_limit_caps_speed_and_velocity_mode_runs() -> None:
    servo = SimServo("XM430-W350")
    write_all(servo, ("Velocity Limit", 40), ("Operating Mode", 1), ("Torque Enable", 1))
    assert write(servo, "Goal Velocity", 41) == ErrorNumber.DATA_LIMIT
    assert write(servo, "Goal Velocity", -40) == ErrorNumber.NONE
    run(servo, 0.5)
    assert servo.get("Present Velocity") == -40
    assert servo.get("Moving") == 1


def test_homing_offset_and_reverse_bit_map_present_position() -> None:
    servo = SimServo("XM430-W350")
    servo.set_shaft_position(2048 + 100)
    assert write(servo, "Homing Offset", 50) == ErrorNumber.NONE
    assert servo.get("Present Position") == 2198
    assert write(servo, "Drive Mode", 1) == ErrorNumber.NONE
    assert servo.get("Present Position") == 50 - 2148  # −shaft + offset, offset not flipped
    write(servo, "Torque Enable", 1)
    assert servo.get("Present Position") == (50 - 2148 - 50) % 4096 + 50  # one turn at torque-on


def test_torque_on_drives_to_a_stale_goal() -> None:
    servo = SimServo("XM430-W350")
    servo.move_by_hand(1000)
    assert servo.get("Goal Position") == 2048
    write(servo, "Torque Enable", 1)
    assert run(servo, 2.0)[-1] == 2048


def test_mode_change_resets_profile_and_goal_limits() -> None:
    servo = SimServo("XM430-W350")
    write_all(servo, ("Profile Velocity", 100), ("Goal Current", 10), ("Operating Mode", 5))
    assert servo.get("Profile Velocity") == 0
    assert servo.get("Goal Current") == servo.get("Current Limit")


def test_stall_heats_the_motor_and_current_saturates() -> None:
    servo = SimServo("XM430-W350")
    write(servo, "Shutdown", 0)  # no shutdown: let it run hot
    write(servo, "Torque Enable", 1)
    servo.faults.stall = True
    write(servo, "Goal Position", 3000)
    run(servo, 5.0, step=0.5)
    assert servo.get("Present Current") == servo.get("Current Limit")
    assert servo.get("Present Temperature") > 30
    assert servo.hardware_error & 0x20 and servo.torque_on  # overload flagged, not latched
    assert servo.get("Present PWM") == 885


def test_xl430_reports_load_in_tenths_of_a_percent() -> None:
    servo = SimServo("XL430-W250")
    write(servo, "Torque Enable", 1)
    servo.faults.stall = True
    write(servo, "Goal Position", 3000)
    run(servo, 0.5)
    assert servo.get("Present Load") == 1000


def test_multi_byte_write_is_all_or_nothing() -> None:
    servo = SimServo("XM430-W350")
    start = servo.table["Profile Acceleration"].address
    data = (10).to_bytes(4, "little") + (40000).to_bytes(4, "little")  # velocity out of range
    assert servo.write(start, data) == ErrorNumber.DATA_RANGE
    assert servo.get("Profile Acceleration") == 0
    assert servo.write(66, b"\x01\x00") == ErrorNumber.ACCESS  # a gap


def test_realtime_tick_counts_milliseconds() -> None:
    servo = SimServo("XM430-W350")
    servo.advance(1.234)
    assert servo.get("Realtime Tick") == 1234


def test_scaled_clock_runs_faster_and_stepped_clock_only_moves_when_told(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from armd.sim import clock as clock_module

    now = [100.0]
    monkeypatch.setattr(clock_module.time, "monotonic", lambda: now[0])
    scaled = clock_module.SimClock(scale=10.0)
    now[0] += 0.5
    assert scaled.now() == pytest.approx(5.0)
    stepped = clock_module.SimClock(stepped=True)
    now[0] += 1.0
    assert stepped.now() == 0.0
    stepped.advance(0.25)
    assert stepped.now() == 0.25
    with pytest.raises(RuntimeError, match="stepped"):
        scaled.advance(1.0)


def test_torque_on_by_goal_update_bit_enables_torque_with_the_goal() -> None:
    servo = SimServo("XM430-W350")
    write(servo, "Drive Mode", 0x08)
    assert write(servo, "Goal Position", 2500) == ErrorNumber.NONE
    assert servo.torque_on
    assert run(servo, 2.0)[-1] == 2500


@pytest.mark.parametrize("model", sorted(TABLES))
def test_present_block_written_by_the_servo_decodes_through_the_hals_block(model: str) -> None:
    servo = SimServo(model)
    servo.temperature = 41.4
    servo.set_shaft_position(3000)  # powers up again: the Present block is written
    table = servo.table
    effort = "Present Current" if model_facts(model).has_current_sensing else "Present Load"
    names = ("Moving", effort, "Present Velocity", "Present Position", "Present Input Voltage", "Present Temperature")
    start, size = block_span(table, "Moving", "Present Temperature")
    _, data = servo.read(start, size)
    values = RegisterBlock(table, start, size, names).decode(data)
    assert values["Present Position"] == 3000
    assert values["Present Temperature"] == 41
    assert values["Present Input Voltage"] == round(model_facts(model).nominal_supply_v * 10)


def test_control_tables_are_built_from_the_model_facts() -> None:
    for name, facts in MODELS.items():
        table = table_for(name)
        assert table.model_number == facts.model_number
        assert table["Firmware Version"].default == facts.firmware
        assert table["Max Voltage Limit"].maximum == facts.voltage_limit_range[1]
        assert ("Present Current" in table) == facts.has_current_sensing
        assert ("PWM Slope" in table) == facts.has_pwm_slope
        first = facts.indirect_banks[0]
        assert table["Indirect Address 1"].address == first.address
        assert table["Indirect Address 1"].default == table["Indirect Data 1"].address == first.data
