"""The simulated bus through the real dynamixel_sdk on a pty: instructions, errors, profiles."""

from __future__ import annotations

import os
import time

import pytest
from dynamixel_sdk import (
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupBulkWrite,
    GroupSyncRead,
    GroupSyncWrite,
)

from armd.dynamixel.protocol import ALERT_BIT, ErrorNumber, build_instruction
from armd.sim.bus import BusOptions
from armd.sim.servo import SimServo
from tests.support.sim_rig import GOAL, PRESENT, SIX_IDS, TORQUE, XM, Rig, rig, six_servos


def le4(value: int) -> list[int]:
    """Four little-endian bytes of ``value`` as the SDK's param list."""
    return list(int(value).to_bytes(4, "little", signed=value < 0))


def torque_all(r: Rig, on: bool = True) -> None:
    """Enable (or disable) torque on every servo with a sync write."""
    group = GroupSyncWrite(r.port, r.ph, TORQUE, 1)
    for dxl_id in SIX_IDS:
        group.addParam(dxl_id, [int(on)])
    assert group.txPacket() == COMM_SUCCESS
    # A sync write has no reply: a ping makes sure the simulator has processed it.
    assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS


def sync_goals(r: Rig, goals: dict[int, int]) -> None:
    """Sync-write Goal Position."""
    group = GroupSyncWrite(r.port, r.ph, GOAL, 4)
    for dxl_id, goal in goals.items():
        group.addParam(dxl_id, le4(goal))
    assert group.txPacket() == COMM_SUCCESS
    assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS


def sync_positions(r: Rig, fast: bool) -> dict[int, int]:
    """Present Position of every servo by (fast) sync read."""
    group = GroupSyncRead(r.port, r.ph, PRESENT, 4)
    for dxl_id in SIX_IDS:
        group.addParam(dxl_id)
    result = group.fastSyncRead() if fast else group.txRxPacket()
    assert result == COMM_SUCCESS, r.ph.getTxRxResult(result)
    return {i: int.from_bytes(group.getData(i, PRESENT, 4).to_bytes(4, "little"), "little",
                              signed=True) for i in SIX_IDS}


def test_ping_reports_model_number_and_firmware() -> None:
    with rig() as r:
        model, result, error = r.ph.ping(r.port, 3)
        assert (model, result, error) == (1020, COMM_SUCCESS, 0)


def test_broadcast_ping_lists_every_servo() -> None:
    servos = six_servos()
    servos[4] = six_servos("XL330-M288")[4]
    with rig(servos) as r:
        found, result = r.ph.broadcastPing(r.port)
        assert result == COMM_SUCCESS
        assert {i: model for i, (model, _fw) in found.items()} == {
            1: 1020, 2: 1020, 3: 1020, 4: 1020, 5: 1200, 6: 1020}


def test_xl330_m077_answers_with_its_model_number_and_its_own_table() -> None:
    """A leader arm's XL330-M077 (e-Manual: model 1190, Velocity Limit 1620, Velocity P Gain 40, Indirect
    Data 1 at 208, PWM Slope at 62) as the SDK sees it; an XM430 has no register at 62."""
    servos = six_servos()
    servos[1] = six_servos("XL330-M077")[1]
    with rig(servos) as r:
        assert r.ph.ping(r.port, 2) == (1190, COMM_SUCCESS, 0)
        assert r.ph.read4ByteTxRx(r.port, 2, 44) == (1620, COMM_SUCCESS, 0)  # Velocity Limit
        assert r.ph.read2ByteTxRx(r.port, 2, 78) == (40, COMM_SUCCESS, 0)  # Velocity P Gain
        assert r.ph.read1ByteTxRx(r.port, 2, 62) == (140, COMM_SUCCESS, 0)  # PWM Slope
        assert r.ph.read2ByteTxRx(r.port, 2, 168) == (208, COMM_SUCCESS, 0)  # Indirect Address 1 -> Data 1
        assert r.ph.read1ByteTxRx(r.port, 1, 62)[2] == ErrorNumber.ACCESS


def test_read_and_write_1_2_4_byte_registers() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 2, XM["LED"].address, 1) == (COMM_SUCCESS, 0)
        assert r.ph.read1ByteTxRx(r.port, 2, XM["LED"].address) == (1, COMM_SUCCESS, 0)
        assert r.ph.write2ByteTxRx(r.port, 2, XM["Position P Gain"].address, 1234) == (
            COMM_SUCCESS, 0)
        assert r.ph.read2ByteTxRx(r.port, 2, XM["Position P Gain"].address) == (
            1234, COMM_SUCCESS, 0)
        assert r.ph.write4ByteTxRx(r.port, 2, XM["Profile Velocity"].address, 77) == (
            COMM_SUCCESS, 0)
        assert r.ph.read4ByteTxRx(r.port, 2, XM["Profile Velocity"].address) == (
            77, COMM_SUCCESS, 0)
        assert r.servo(2).get("Profile Velocity") == 77


def test_signed_register_reads_back_two_complement() -> None:
    with rig() as r:
        offset = XM["Homing Offset"].address
        assert r.ph.write4ByteTxRx(r.port, 1, offset, 2**32 - 100) == (COMM_SUCCESS, 0)
        assert r.servo(1).get("Homing Offset") == -100
        assert r.servo(1).get("Present Position") == 2048 - 100


@pytest.mark.parametrize("fast", [False, True], ids=["sync-read", "fast-sync-read"])
def test_sync_write_goals_then_position_converges_along_profile(fast: bool) -> None:
    with rig() as r:
        for servo in r.bus.servos:
            servo.set("Profile Velocity", 100)
            servo.set("Profile Acceleration", 20)
        torque_all(r)
        goals = {i: 2048 + 200 * i for i in SIX_IDS}
        sync_goals(r, goals)
        trace = []
        for _ in range(12):
            r.bus.advance(0.1)
            trace.append(sync_positions(r, fast))
        for dxl_id, goal in goals.items():
            seen = [t[dxl_id] for t in trace]
            assert seen == sorted(seen), f"servo {dxl_id} did not move monotonically: {seen}"
            assert seen[0] > 2048, "the profile did not start"
            assert abs(seen[-1] - goal) <= 2, f"servo {dxl_id} ended at {seen[-1]}, goal {goal}"
        # A longer move takes longer: at 0.3 s the farther servos are still farther from goal.
        errors = [goals[i] - trace[2][i] for i in SIX_IDS]
        assert errors == sorted(errors)


def test_bulk_write_and_bulk_read_of_different_registers() -> None:
    with rig() as r:
        write = GroupBulkWrite(r.port, r.ph)
        assert write.addParam(1, XM["LED"].address, 1, [1])
        assert write.addParam(2, XM["Profile Velocity"].address, 4, le4(321))
        assert write.txPacket() == COMM_SUCCESS
        for fast in (False, True):
            read = GroupBulkRead(r.port, r.ph)
            assert read.addParam(1, XM["LED"].address, 1)
            assert read.addParam(2, XM["Profile Velocity"].address, 4)
            assert read.addParam(3, PRESENT, 4)
            result = read.fastBulkRead() if fast else read.txRxPacket()
            assert result == COMM_SUCCESS, r.ph.getTxRxResult(result)
            assert read.getData(1, XM["LED"].address, 1) == 1
            assert read.getData(2, XM["Profile Velocity"].address, 4) == 321
            assert read.getData(3, PRESENT, 4) == 2048


def test_eeprom_write_with_torque_on_is_refused_with_access_error() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        result, error = r.ph.write1ByteTxRx(r.port, 1, XM["Operating Mode"].address, 4)
        assert (result, error) == (COMM_SUCCESS, ErrorNumber.ACCESS)
        assert r.servo(1).get("Operating Mode") == 3
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 0) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, XM["Operating Mode"].address, 4) == (
            COMM_SUCCESS, 0)


def test_write_errors_read_only_range_length_limit() -> None:
    with rig() as r:
        ph, port = r.ph, r.port
        assert ph.write4ByteTxRx(port, 1, PRESENT, 5)[1] == ErrorNumber.ACCESS
        assert ph.write1ByteTxRx(port, 1, XM["Status Return Level"].address, 3)[1] == (
            ErrorNumber.DATA_RANGE)
        assert ph.write2ByteTxRx(port, 1, GOAL, 100)[1] == ErrorNumber.DATA_LENGTH
        assert ph.write4ByteTxRx(port, 1, XM["Max Position Limit"].address, 3000)[1] == 0
        assert ph.write4ByteTxRx(port, 1, GOAL, 3500)[1] == ErrorNumber.DATA_LIMIT
        assert r.servo(1).get("Goal Position") == 2048
        assert ph.write4ByteTxRx(port, 1, GOAL, 2900)[1] == 0


def test_read_of_undefined_address_is_access_error_without_data() -> None:
    with rig() as r:
        _data, result, error = r.ph.readTxRx(r.port, 1, 300, 2)
        assert (result, error) == (COMM_SUCCESS, ErrorNumber.ACCESS)


def test_unknown_instruction_gets_instruction_error_and_bus_keeps_working() -> None:
    with rig() as r:
        packet = [0] * 10
        packet[4], packet[5], packet[7] = 1, 3, 0x77
        _, result, error = r.ph.txRxPacket(r.port, packet)
        assert (result, error) == (COMM_SUCCESS, ErrorNumber.INSTRUCTION)
        assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS


def test_bad_crc_is_ignored_and_next_packet_answered() -> None:
    with rig() as r:
        bad = bytearray(build_instruction(1, 0x01))
        bad[-1] ^= 0xFF
        r.port.writePort(bytes(bad))
        assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS


def test_wrong_length_read_gets_data_length_error() -> None:
    with rig() as r:
        packet = [0] * 13
        packet[4], packet[5], packet[7] = 1, 6, 0x02  # READ with 3 parameter bytes
        packet[8:11] = [132, 0, 4]
        _, result, error = r.ph.txRxPacket(r.port, packet)
        assert (result, error) == (COMM_SUCCESS, ErrorNumber.DATA_LENGTH)


def test_garbage_and_truncated_packet_then_valid_packet_answered() -> None:
    with rig() as r:
        r.port.writePort(bytes(range(256)) + b"\xff\xff\xfd\x00\x01\x07\x00\x02\x84")
        assert r.ph.read4ByteTxRx(r.port, 1, PRESENT) == (2048, COMM_SUCCESS, 0)
        # A header claiming a long packet, cut short: abandoned after the inter-byte timeout.
        r.port.writePort(b"\xff\xff\xfd\x00\x02\xf0\x03\x03")
        assert r.ph.ping(r.port, 2)[1] == COMM_SUCCESS


def test_unstuffed_packet_as_the_sdk_sends_is_accepted() -> None:
    with rig() as r:
        value = -131073  # bytes FF FF FD FF: the SDK sends them without the stuffing FD
        offset = XM["Homing Offset"].address
        assert r.ph.write4ByteTxRx(r.port, 1, offset, value & 0xFFFFFFFF) == (COMM_SUCCESS, 0)
        assert r.servo(1).get("Homing Offset") == value
        # the reply carries FF FF FD FF stuffed; the SDK removes the stuffing
        assert r.ph.read4ByteTxRx(r.port, 1, offset) == (value & 0xFFFFFFFF, COMM_SUCCESS, 0)


def test_stuffed_status_reply_is_destuffed_by_the_sdk() -> None:
    with rig() as r:
        r.servo(1).set("Goal Velocity", 0x00FDFFFF)
        assert r.ph.read4ByteTxRx(r.port, 1, XM["Goal Velocity"].address) == (
            0x00FDFFFF, COMM_SUCCESS, 0)


def test_latched_overload_sets_alert_and_torque_off_until_reboot() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        r.servo(1).faults.stall = True
        assert r.ph.write4ByteTxRx(r.port, 1, GOAL, 3000) == (COMM_SUCCESS, 0)
        r.bus.advance(2.0)
        value, result, error = r.ph.read1ByteTxRx(r.port, 1, XM["Hardware Error Status"].address)
        assert result == COMM_SUCCESS and error & ALERT_BIT
        assert value == 0x20
        assert r.ph.read1ByteTxRx(r.port, 1, TORQUE)[0] == 0
        r.servo(1).faults.stall = False
        result, error = r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1)
        assert result == COMM_SUCCESS and error & ALERT_BIT
        assert r.ph.read1ByteTxRx(r.port, 1, TORQUE)[0] == 0, "torque must stay off until reboot"
        assert r.ph.reboot(r.port, 1) == (COMM_SUCCESS, ALERT_BIT)
        assert r.ph.read1ByteTxRx(r.port, 1, XM["Hardware Error Status"].address) == (
            0, COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert r.ph.read1ByteTxRx(r.port, 1, TORQUE)[0] == 1


def test_unplugged_servo_times_out_while_others_answer() -> None:
    with rig() as r:
        r.servo(3).faults.unplugged = True
        assert r.ph.ping(r.port, 3)[1] == COMM_RX_TIMEOUT
        for dxl_id in (1, 2, 4, 5, 6):
            assert r.ph.ping(r.port, dxl_id)[1] == COMM_SUCCESS
        r.servo(3).faults.unplugged = False
        assert r.ph.ping(r.port, 3)[1] == COMM_SUCCESS


def test_pty_device_is_a_tty() -> None:
    with rig() as r:
        assert os.path.exists(r.pty.device)
        assert r.pty.device.startswith("/dev/pts/")


def test_one_block_read_across_gaps_returns_every_state_field() -> None:
    with rig() as r:
        r.servo(2).raise_hardware_error(0x08)
        assert r.ph.write1ByteTxRx(r.port, 3, TORQUE, 1) == (COMM_SUCCESS, 0)
        start, end = TORQUE, XM["Backup Ready"].end
        group = GroupSyncRead(r.port, r.ph, start, end - start)
        for dxl_id in SIX_IDS:
            group.addParam(dxl_id)
        assert group.fastSyncRead() == COMM_SUCCESS
        assert group.getData(2, XM["Hardware Error Status"].address, 1) == 0x08
        assert group.getData(3, TORQUE, 1) == 1
        assert group.getData(4, PRESENT, 4) == 2048
        assert group.getData(5, XM["Present Input Voltage"].address, 2) == 120
        assert group.getData(6, XM["Present Temperature"].address, 1) == 25


PINGS = 20


def test_with_wire_timing_no_reply_beats_the_wire_at_57600() -> None:
    servo = SimServo("XM430-W350", 1)  # factory settings: 57600 baud, Return Delay Time 500 us
    with rig([servo], options=BusOptions(baudrate=57_600), wire_timing=True) as r:
        ping, reply = 10, 14
        wire_s = (ping + reply) * 10 / 57_600 + servo.return_delay
        for _ in range(PINGS):
            start = time.monotonic()
            assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS
            assert time.monotonic() - start >= wire_s
