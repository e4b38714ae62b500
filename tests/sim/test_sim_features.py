"""Bus behaviours through the real SDK: shadows, return levels, staged writes, resets, faults."""

from __future__ import annotations

import time

import pytest
from dynamixel_sdk import (
    BROADCAST_ID,
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
)

from armd.dynamixel.protocol import (
    ErrorNumber,
    FactoryResetOption,
    Instruction,
    build_instruction,
    crc16,
)
from armd.sim.bus import BusOptions, SimBus
from armd.sim.clock import SimClock
from armd.sim.codec import InstructionPacket
from armd.sim.injection import FaultCommand
from armd.sim.servo import SimServo
from tests.support.sim_rig import GOAL, PRESENT, SIX_IDS, TORQUE, XM, rig, six_servos

SRL = XM["Status Return Level"].address


def test_shadow_follows_its_primary_without_replying() -> None:
    servos = six_servos()
    shadow = servos[2]  # ID 3 follows ID 2
    shadow.set("Secondary ID", 2)
    with rig(servos) as r:
        assert r.ph.write1ByteTxRx(r.port, 2, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert shadow.torque_on
        group = GroupSyncWrite(r.port, r.ph, GOAL, 4)
        group.addParam(2, list((2500).to_bytes(4, "little")))
        assert group.txPacket() == COMM_SUCCESS
        assert r.ph.ping(r.port, 2) == (1020, COMM_SUCCESS, 0)  # one reply only: no collision
        r.bus.advance(1.0)
        assert shadow.get("Present Position") == 2500
        assert r.ph.read4ByteTxRx(r.port, 3, PRESENT) == (2500, COMM_SUCCESS, 0)


RDT = XM["Return Delay Time"].address
HOMING = XM["Homing Offset"].address
LED = XM["LED"].address


def shadowed_rig_servos(secondary: int = 2) -> list[SimServo]:
    """Six servos at power-up; ID 3 listens to ``secondary`` as its Secondary ID."""
    servos = six_servos()
    servos[2].set("Secondary ID", secondary)
    return servos


def test_eeprom_write_to_the_primary_id_does_not_change_the_shadow() -> None:
    servos = shadowed_rig_servos()
    primary, shadow = servos[1], servos[2]
    with rig(servos) as r:
        assert r.ph.write1ByteTxRx(r.port, 2, RDT, 0) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 2, LED, 1) == (COMM_SUCCESS, 0)
    assert primary.get("Return Delay Time") == 0
    assert shadow.get("Return Delay Time") == 250, "EEPROM cannot be changed through a Secondary ID"
    assert shadow.get("LED") == 1, "RAM can"


def test_sync_write_of_eeprom_reaches_the_primary_only() -> None:
    servos = shadowed_rig_servos()
    primary, shadow = servos[1], servos[2]
    with rig(servos) as r:
        group = GroupSyncWrite(r.port, r.ph, HOMING, 4)
        group.addParam(2, list((100).to_bytes(4, "little")))
        assert group.txPacket() == COMM_SUCCESS
        assert r.ph.ping(r.port, 2)[1] == COMM_SUCCESS
    assert primary.get("Homing Offset") == 100
    assert shadow.get("Homing Offset") == 0


def test_bare_secondary_id_changes_ram_but_not_eeprom_and_never_replies() -> None:
    servos = shadowed_rig_servos(secondary=100)
    shadow = servos[2]
    with rig(servos) as r:
        assert r.ph.write1ByteTxRx(r.port, 100, RDT, 0)[0] == COMM_RX_TIMEOUT
        assert r.ph.write1ByteTxRx(r.port, 100, LED, 1)[0] == COMM_RX_TIMEOUT
    assert shadow.get("Return Delay Time") == 250
    assert shadow.get("LED") == 1


def test_factory_reset_of_the_primary_leaves_its_shadow_alone() -> None:
    servos = shadowed_rig_servos()
    shadow = servos[2]
    with rig(servos) as r:
        assert r.ph.factoryReset(r.port, 2, FactoryResetOption.ALL) == (COMM_SUCCESS, 0)
    assert shadow.id == 3 and shadow.secondary_id == 2
    assert shadow.get("Baud Rate") == servos[0].get("Baud Rate")


def test_reversed_shadow_reports_the_primary_frame() -> None:
    servos = six_servos()
    shadow = servos[2]
    shadow.set("Secondary ID", 2)
    shadow.set("Drive Mode", 1)
    shadow.set_shaft_position(2048 - 100)  # mounted the other way round
    servos[1].set_shaft_position(2048 + 100)
    assert shadow.get("Present Position") == servos[1].get("Present Position") == 2148


def test_status_return_level_gates_replies() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 1, SRL, 1) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, XM["LED"].address, 1)[0] == COMM_RX_TIMEOUT
        assert r.servo(1).get("LED") == 1, "the write takes effect without a reply"
        assert r.ph.read1ByteTxRx(r.port, 1, XM["LED"].address) == (1, COMM_SUCCESS, 0)
        r.servo(1).set("Status Return Level", 0)
        assert r.ph.read1ByteTxRx(r.port, 1, XM["LED"].address)[1] == COMM_RX_TIMEOUT
        assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS


def test_broadcast_write_gets_no_reply_and_reaches_everyone() -> None:
    with rig() as r:
        r.ph.write1ByteTxOnly(r.port, BROADCAST_ID, XM["LED"].address, 1)
        assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS
        assert all(s.get("LED") == 1 for s in r.bus.servos)
        assert r.port.getBytesAvailable() == 0


def test_reg_write_waits_for_action() -> None:
    with rig() as r:
        led = XM["LED"].address
        assert r.ph.regWriteTxRx(r.port, 4, led, 1, [1]) == (COMM_SUCCESS, 0)
        assert r.ph.read1ByteTxRx(r.port, 4, XM["Registered Instruction"].address)[0] == 1
        assert r.servo(4).get("LED") == 0
        r.ph.action(r.port, BROADCAST_ID)
        assert r.ph.read1ByteTxRx(r.port, 4, led) == (1, COMM_SUCCESS, 0)
        assert r.servo(4).get("Registered Instruction") == 0
        # Unicast Action with nothing staged: Instruction Error (the SDK does not wait for it).
        packet = [0] * 10
        packet[4], packet[5], packet[7] = 4, 3, 0x05
        r.ph.txPacket(r.port, packet)
        r.port.setPacketTimeout(11)
        status, result = r.ph.rxPacket(r.port, False)
        assert result == COMM_SUCCESS and status[8] == ErrorNumber.INSTRUCTION


def test_factory_reset_keeps_id_and_baud_with_option_2() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 5, XM["Return Delay Time"].address, 0) == (COMM_SUCCESS, 0)
        assert r.ph.factoryReset(r.port, 5, FactoryResetOption.KEEP_ID_AND_BAUD) == (COMM_SUCCESS, 0)
        assert r.ph.read1ByteTxRx(r.port, 5, XM["Return Delay Time"].address) == (250, COMM_SUCCESS, 0)


def test_factory_reset_all_returns_to_id_1_at_57600() -> None:
    with rig() as r:
        assert r.ph.factoryReset(r.port, 5, FactoryResetOption.ALL) == (COMM_SUCCESS, 0)
        assert r.ph.ping(r.port, 5)[1] == COMM_RX_TIMEOUT
        reset = [s for s in r.bus.servos if s.get("Baud Rate") == 1]
        assert len(reset) == 1 and reset[0].id == 1


def test_broadcast_factory_reset_all_is_refused() -> None:
    with rig() as r:
        r.ph.factoryReset(r.port, BROADCAST_ID, FactoryResetOption.ALL)
        assert [s.id for s in r.bus.servos] == list(SIX_IDS)
        assert r.ph.ping(r.port, 6)[1] == COMM_SUCCESS


def test_reboot_restores_ram_defaults_and_keeps_eeprom() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 1, XM["Return Delay Time"].address, 0) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, XM["LED"].address, 1) == (COMM_SUCCESS, 0)
        assert r.ph.reboot(r.port, 1) == (COMM_SUCCESS, 0)
        assert r.servo(1).get("LED") == 0
        assert r.servo(1).get("Return Delay Time") == 0


def test_clear_multi_turn_brings_extended_position_within_one_turn() -> None:
    with rig() as r:
        servo = r.servo(1)
        assert r.ph.write1ByteTxRx(r.port, 1, XM["Operating Mode"].address, 4) == (COMM_SUCCESS, 0)
        servo.move_by_hand(3 * 4096 + 100)
        assert r.ph.read4ByteTxRx(r.port, 1, PRESENT)[0] == 3 * 4096 + 100
        assert r.ph.clearMultiTurn(r.port, 1) == (COMM_SUCCESS, 0)
        assert r.ph.read4ByteTxRx(r.port, 1, PRESENT)[0] == 100
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert r.ph.write4ByteTxRx(r.port, 1, GOAL, 3000) == (COMM_SUCCESS, 0)
        r.bus.advance(0.01)
        assert r.ph.clearMultiTurn(r.port, 1) == (COMM_SUCCESS, ErrorNumber.RESULT_FAIL)


def test_clear_multi_turn_moves_goal_position_by_the_same_turns_so_torque_on_does_not_spin() -> None:
    with rig() as r:
        servo = r.servo(1)
        assert r.ph.write1ByteTxRx(r.port, 1, XM["Operating Mode"].address, 4) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert r.ph.write4ByteTxRx(r.port, 1, GOAL, 3 * 4096 + 100) == (COMM_SUCCESS, 0)
        r.bus.advance(10.0)
        assert r.ph.read4ByteTxRx(r.port, 1, PRESENT)[0] == 3 * 4096 + 100
        assert r.ph.clearMultiTurn(r.port, 1) == (COMM_SUCCESS, 0)
        assert r.ph.read4ByteTxRx(r.port, 1, PRESENT)[0] == 100
        assert r.ph.read4ByteTxRx(r.port, 1, GOAL)[0] == 100
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 0) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        r.bus.advance(2.0)
        assert abs(servo.get("Present Position") - 100) <= 2, "a Clear must not make the servo turn"


def test_fast_sync_read_with_a_missing_servo_fails_while_normal_read_reports_timeout() -> None:
    with rig() as r:
        r.servo(3).faults.unplugged = True
        group = GroupSyncRead(r.port, r.ph, PRESENT, 4)
        for dxl_id in SIX_IDS:
            group.addParam(dxl_id)
        assert group.fastSyncRead() in (COMM_RX_CORRUPT, COMM_RX_TIMEOUT)
        assert group.txRxPacket() == COMM_RX_TIMEOUT
        group.removeParam(3)
        assert group.fastSyncRead() == COMM_SUCCESS
        assert group.getData(6, PRESENT, 4) == 2048


def test_fast_sync_read_omit_policy_leaves_the_gap_out() -> None:
    servos = six_servos()
    servos[5].faults.unplugged = True
    bus = SimBus(servos, clock=SimClock(stepped=True), options=BusOptions(fast_read_gap="omit"))
    params = bytes([132, 0, 4, 0, 1, 6, 2])
    (reply,) = bus.handle(InstructionPacket(BROADCAST_ID, Instruction.FAST_SYNC_READ, params, 17))
    # 8 bytes of prefix, two slots of ERR + ID + 4 data + CRC: the SDK would index past the end
    # of this (it expects three slots), which is why "truncate" is the default.
    assert len(reply.data) == 8 + 2 * 8
    assert [reply.data[9], reply.data[17]] == [1, 2]
    assert crc16(reply.data[:-2]) == int.from_bytes(reply.data[-2:], "little")


def test_corrupt_fault_gives_corrupt_replies() -> None:
    with rig() as r:
        r.bus.inject(FaultCommand(2, "corrupt"))
        assert r.ph.ping(r.port, 2)[1] == COMM_RX_CORRUPT
        r.bus.clear_faults(2)
        assert r.ph.ping(r.port, 2)[1] == COMM_SUCCESS


def test_drop_fault_loses_about_p_of_replies_deterministically() -> None:
    with rig(options=BusOptions(seed=7)) as r:
        r.bus.inject(FaultCommand(2, "drop", 0.5))
        results = [r.ph.read1ByteTxRx(r.port, 2, XM["LED"].address)[1] for _ in range(16)]
        lost = results.count(COMM_RX_TIMEOUT)
        assert 2 <= lost <= 14 and results.count(COMM_SUCCESS) == 16 - lost


def test_late_fault_delays_the_reply_past_the_sdk_timeout() -> None:
    with rig() as r:
        r.bus.inject(FaultCommand(4, "late", 1.0))  # past the SDK timeout and the tests' patience
        assert r.ph.ping(r.port, 4)[1] == COMM_RX_TIMEOUT
        r.bus.clear_faults(4)
        # the next ping is answered at once, whether or not the stale late reply is flushed first
        assert r.ph.ping(r.port, 4) == (1020, COMM_SUCCESS, 0)


def test_forced_hardware_error_latches_per_shutdown_mask() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 2, TORQUE, 1) == (COMM_SUCCESS, 0)
        r.bus.inject(FaultCommand(1, "hardware_error", 0x08))  # encoder: not in Shutdown
        r.bus.inject(FaultCommand(2, "hardware_error", 0x04))  # overheating: in Shutdown
        assert r.ph.ping(r.port, 1)[2] == 0x80
        assert r.servo(1).torque_on
        assert not r.servo(2).torque_on


def test_voltage_sag_latches_input_voltage_error_on_xl330() -> None:
    servos = six_servos("XL330-M288")
    with rig(servos) as r:
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        r.bus.inject(FaultCommand(1, "voltage", 3.0))
        r.bus.advance(0.01)
        assert r.ph.read2ByteTxRx(r.port, 1, 144)[0] == 30
        assert r.ph.read1ByteTxRx(r.port, 1, 70)[0] == 0x01
        assert not r.servo(1).torque_on


def test_bus_watchdog_stops_a_servo_when_the_host_goes_silent() -> None:
    with rig() as r:
        servo = r.servo(1)
        watchdog = XM["Bus Watchdog"].address
        assert r.ph.write1ByteTxRx(r.port, 1, XM["Operating Mode"].address, 1) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
        assert r.ph.write1ByteTxRx(r.port, 1, watchdog, 5) == (COMM_SUCCESS, 0)  # 100 ms
        assert r.ph.write4ByteTxRx(r.port, 1, XM["Goal Velocity"].address, 50) == (COMM_SUCCESS, 0)
        r.bus.advance(0.09)
        assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS  # keeps the watchdog fed
        r.bus.advance(0.09)
        assert servo.get("Present Velocity") == 50
        r.bus.advance(0.2)
        assert r.ph.read1ByteTxRx(r.port, 1, watchdog)[0] == 0xFF  # reads -1
        r.bus.advance(0.05)
        assert servo.get("Present Velocity") == 0
        velocity = XM["Goal Velocity"].address
        assert r.ph.write4ByteTxRx(r.port, 1, velocity, 10)[1] == ErrorNumber.DATA_RANGE
        assert r.ph.write1ByteTxRx(r.port, 1, watchdog, 0) == (COMM_SUCCESS, 0)
        assert r.ph.write4ByteTxRx(r.port, 1, velocity, 10) == (COMM_SUCCESS, 0)


def test_id_change_moves_the_servo_to_its_new_id() -> None:
    with rig() as r:
        assert r.ph.write1ByteTxRx(r.port, 6, XM["ID"].address, 20) == (COMM_SUCCESS, 0)
        assert r.ph.ping(r.port, 20)[1] == COMM_SUCCESS
        assert r.ph.ping(r.port, 6)[1] == COMM_RX_TIMEOUT


@pytest.mark.parametrize("return_delay", [0, 250])
def test_wire_timing_holds_replies_for_bytes_and_return_delay(return_delay: int) -> None:
    servos = six_servos()
    for servo in servos:
        servo.set("Return Delay Time", return_delay)
    with rig(servos, wire_timing=True) as r:
        group = GroupSyncRead(r.port, r.ph, PRESENT, 4)
        for dxl_id in SIX_IDS:
            group.addParam(dxl_id)
        expected = (20 + 6 * 15) * 10e-6 + 6 * return_delay * 2e-6
        start = time.perf_counter()
        assert group.txRxPacket() == COMM_SUCCESS
        elapsed = time.perf_counter() - start
        assert elapsed >= expected * 0.95, f"{elapsed * 1e3:.2f} ms < {expected * 1e3:.2f} ms"


def test_crc_error_reply_when_configured() -> None:
    with rig(options=BusOptions(reply_to_crc_error=True)) as r:
        bad = bytearray(build_instruction(2, Instruction.PING))
        bad[-2] ^= 0x01
        r.port.writePort(bytes(bad))
        r.port.setPacketTimeout(11)
        status, result = r.ph.rxPacket(r.port, False)
        assert result == COMM_SUCCESS and status[4] == 2 and status[8] == ErrorNumber.CRC
