"""Fault handling: each injected fault is classified, a failing servo spoils no one else's reading,
hardware errors are seen despite the SDK's group reads, and the port survives exceptions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import serial

from armd.hal.bus_errors import (
    CorruptReply,
    HardwareAlert,
    PortLostError,
    ServoErrorReply,
    ServoTimeout,
    classify,
    describe_hardware_error,
)
from armd.sim.bus import BusOptions
from tests.support.sim_arm import SimArm, sim_arm
from tests.support.sim_rig import widowx_like_spec

SPEC = widowx_like_spec()
PRESENT_POSITION = 132
ACCESS_ERROR = 7
OVERLOAD = 0x20


def expected_positions(arm: SimArm) -> dict[int, float]:
    """Each servo's joint angle as the HAL reports it when all is well."""
    return {r.id: r.position for r in arm.bus.read_state().servos}


@pytest.mark.parametrize(
    ("fault", "exception", "words"),
    [
        ("4:unplugged", ServoTimeout, "did not answer"),
        ("4:drop=1", ServoTimeout, "did not answer"),
        ("4:late=0.2", ServoTimeout, "did not answer"),
        ("4:corrupt", CorruptReply, "corrupt"),
    ],
)
def test_each_communication_fault_is_classified_and_names_the_servo(
    fault: str, exception: type[Exception], words: str
) -> None:
    with sim_arm(SPEC) as arm:
        arm.inject(fault)
        with pytest.raises(exception, match=words) as caught:
            arm.bus.link.read(4, PRESENT_POSITION, 4, "reading Present Position")
        assert caught.value.servo_id == 4
        assert "servo 4" in str(caught.value)


@pytest.mark.parametrize("fault", ["4:unplugged", "4:corrupt", "4:late=0.2", "2:unplugged"])
@pytest.mark.parametrize("gap", ["truncate", "omit"])
def test_a_failing_servo_does_not_spoil_the_others_readings(fault: str, gap: str) -> None:
    with sim_arm(SPEC, options=BusOptions(baudrate=SPEC.bus.baudrate, fast_read_gap=gap)) as arm:
        good = expected_positions(arm)
        failing = int(fault.split(":")[0])
        arm.inject(fault)
        for cycle in range(2):  # the first cycle finds the culprit, the next reads around it
            state = arm.bus.read_state()
            for reading in state.servos:
                if reading.id != failing:
                    assert reading.ok, reading
                    assert reading.position == good[reading.id]
                elif cycle == 0 or "late" not in fault:  # a late reply may pass for a later request's
                    assert not reading.ok and f"servo {failing}" in reading.error
        arm.clear()
        assert arm.bus.read_state().all_ok


def test_a_missing_primary_leaves_nan_for_its_joint_only() -> None:
    with sim_arm(SPEC) as arm:
        arm.inject("4:unplugged")
        state = arm.bus.read_state()
        assert math.isnan(state.positions[2])
        assert not any(math.isnan(p) for i, p in enumerate(state.positions) if i != 2)


def test_a_hardware_error_is_seen_in_the_cycle_it_appears() -> None:
    with sim_arm(SPEC, stepped=True) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.bus.read_state()
        arm.inject(f"6:hardware_error={OVERLOAD}")
        state = arm.bus.read_state()
        wrist = next(r for r in state.servos if r.id == 6)
        assert wrist.ok and wrist.hardware_error == OVERLOAD
        assert "overload" in wrist.error
        assert wrist.torque is False  # overload is in the Shutdown mask: the servo let go
        assert all(r.hardware_error == 0 for r in state.servos if r.id != 6)


def test_torque_on_with_a_latched_hardware_error_is_a_hardware_alert() -> None:
    with sim_arm(SPEC) as arm:
        arm.inject(f"4:hardware_error={OVERLOAD}")
        with pytest.raises(HardwareAlert, match="servo 4 \\(elbow\\): overload") as caught:
            arm.bus.torque(True)
        assert caught.value.servo_id == 4 and caught.value.bits == OVERLOAD
        assert all(arm.servo(p.id).get("Torque Enable") == 0 for p in arm.bus.plans)


def test_a_stalled_joint_ends_in_an_overload_the_hal_reports() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.inject("1:stall")
        arm.bus.write_positions([1.5, -0.5, 1.0, 0.25])
        arm.advance(3.0)
        waist = arm.bus.read_state().servos[0]
        assert waist.hardware_error & OVERLOAD


def test_a_servo_error_number_is_classified_with_its_meaning() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.torque(True)
        with pytest.raises(ServoErrorReply, match="Access Error") as caught:
            arm.bus.link.write(1, 9, b"\x00", "writing Return Delay Time")  # EEPROM, torque on
        assert caught.value.number == ACCESS_ERROR and caught.value.servo_id == 1


def test_classify_maps_every_sdk_result() -> None:
    from dynamixel_sdk import COMM_PORT_BUSY, COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS

    assert isinstance(classify(COMM_RX_TIMEOUT, 0, 3, "x"), ServoTimeout)
    assert isinstance(classify(COMM_RX_CORRUPT, 0, 3, "x"), CorruptReply)
    assert "in use" in str(classify(COMM_PORT_BUSY, 0, 3, "x"))
    assert classify(COMM_SUCCESS, 0x80, 3, "x") is None  # alert only: the data is good
    assert classify(COMM_SUCCESS, 0x86, 3, "x").number == 6
    assert describe_hardware_error(0x24) == "overheating, overload"


def test_the_port_recovers_after_an_exception_inside_the_sdk(monkeypatch: pytest.MonkeyPatch) -> None:
    with sim_arm(SPEC) as arm:
        handler = arm.bus.link.packet
        real = handler.rxPacket

        def explode(*args: object, **kwargs: object) -> object:
            monkeypatch.setattr(handler, "rxPacket", real)
            raise IndexError("bug inside the SDK")

        monkeypatch.setattr(handler, "rxPacket", explode)
        with pytest.raises(IndexError):
            arm.bus.read_state()
        assert arm.bus.link.port.is_using is False
        assert arm.bus.read_state().all_ok


def test_a_lost_adapter_is_reported_and_reopened_when_back(monkeypatch: pytest.MonkeyPatch) -> None:
    with sim_arm(SPEC) as arm:
        ser = arm.bus.link.port.ser

        def unplugged(*args: object) -> bytes:
            raise serial.SerialException("device reports readiness to read but returned no data")

        monkeypatch.setattr(ser, "read", unplugged)
        with pytest.raises(PortLostError, match="reopened when the adapter is back"):
            arm.bus.read_state()
        assert arm.bus.link.lost
        assert arm.bus.read_state().all_ok  # a new serial object: the adapter is back
        assert arm.bus.link.reconnects == 1


def test_an_adapter_that_disappears_and_comes_back_is_reopened(tmp_path: Path) -> None:
    from armd.hal.dynamixel import DynamixelBus
    from armd.sim.bus import SimBus
    from armd.sim.clock import SimClock
    from armd.sim.power_up import build_servos
    from armd.sim.transport import PtyBus
    from tests.support.sim_arm import TEST_TIMING

    sim = SimBus(build_servos(SPEC), clock=SimClock(stepped=True), options=BusOptions(baudrate=SPEC.bus.baudrate))
    stable_name = tmp_path / "ttyDXL"  # what a udev symlink gives: one name, whichever pty is behind it
    first = PtyBus(sim)
    stable_name.symlink_to(first.start())
    bus = DynamixelBus(SPEC, str(stable_name), timing=TEST_TIMING)
    bus.open()
    try:
        first.stop()  # unplugged
        with pytest.raises(PortLostError):
            bus.read_state()
        with pytest.raises(PortLostError, match="still unavailable"):
            bus.read_state()
        with PtyBus(sim) as second:  # plugged back in
            stable_name.unlink()
            stable_name.symlink_to(second.device)
            assert bus.read_state().all_ok
            assert bus.link.reconnects == 1
    finally:
        bus.close()


def test_the_fixture_steps_time_even_with_the_first_servo_unplugged() -> None:
    with sim_arm(SPEC) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.inject("1:unplugged")
        arm.bus.write_positions(np.array([0.0, 0.5, 1.0, 0.25]))
        arm.advance(2.0)
        assert arm.bus.read_state().positions[1] == pytest.approx(0.5, abs=2 * math.pi / 4096)
