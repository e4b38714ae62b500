"""What the simulated bus leaves until a reply is out never shows: kept replies and deferred goal writes.

The bus answers a repeated read from replies it kept (``ReplyMemo``) and applies a sync write of
goal registers after the next such read's reply (``SimBus.replies_to``). Each test here makes a
change that a kept reply or a deferred write would hide, and checks that the very next status
shows it, as a servo's would. ``run`` consumes a frame as the serving thread does (the bus is
not settled afterwards, as ``handle`` does).
"""

from __future__ import annotations

from collections.abc import Iterable

import pytest
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler

from armd.dynamixel.control_table import DriveMode
from armd.dynamixel.protocol import ALERT_BIT, BROADCAST_ID, Instruction, build_instruction, crc16
from armd.sim.bus import BusOptions, Reply, SimBus
from armd.sim.clock import SimClock
from armd.sim.codec import InstructionPacket, InstructionReader
from armd.sim.injection import ServoFaults, make_fault, parse_fault_option
from armd.sim.process import start_sim_bus
from tests.support.sim_rig import (
    BAUD,
    GOAL,
    PRESENT,
    SIX_IDS,
    TORQUE,
    XM,
    PatientPortHandler,
    six_joint_spec,
    six_servos,
)

MOVING = XM["Moving"].address
DRIVE_MODE = XM["Drive Mode"].address
INDIRECT_ADDRESS_1 = XM["Indirect Address 1"].address
INDIRECT_DATA_1 = XM["Indirect Data 1"].address


def stepped_bus(torque: bool = True, **options: object) -> SimBus:
    """Six XM430 on a stepped clock, physics up to date at t = 0, torque on unless told otherwise."""
    bus = SimBus(six_servos(), clock=SimClock(stepped=True), options=BusOptions(baudrate=BAUD, **options))  # type: ignore[arg-type]
    for servo in bus.servos:
        assert servo.write(TORQUE, bytes([torque])) == 0
    bus.catch_up()
    return bus


def frame(instruction: int, params: bytes, dxl_id: int = BROADCAST_ID) -> InstructionPacket:
    """The frame the reader makes of an instruction packet's wire bytes."""
    (packet,) = InstructionReader().feed(build_instruction(dxl_id, instruction, params), 0.0)
    assert isinstance(packet, InstructionPacket)
    return packet


def sync_write(address: int, values: dict[int, int], size: int = 4) -> InstructionPacket:
    """A Sync Write of ``size``-byte ``values`` by ID at ``address``."""
    body = b"".join(bytes([dxl_id]) + value.to_bytes(size, "little", signed=True) for dxl_id, value in values.items())
    return frame(Instruction.SYNC_WRITE, address.to_bytes(2, "little") + size.to_bytes(2, "little") + body)


def sync_read(address: int, length: int, ids: Iterable[int] = SIX_IDS, fast: bool = False) -> InstructionPacket:
    """A (Fast) Sync Read of ``length`` bytes at ``address`` from ``ids``."""
    instruction = Instruction.FAST_SYNC_READ if fast else Instruction.SYNC_READ
    return frame(instruction, address.to_bytes(2, "little") + length.to_bytes(2, "little") + bytes(ids))


def run(bus: SimBus, packet: InstructionPacket) -> list[Reply]:
    """Execute ``packet`` as the serving thread does: every burst consumed, nothing settled after."""
    return [reply for burst in bus.replies_to(packet) for reply in burst]


def statuses(replies: list[Reply]) -> dict[int, tuple[int, bytes]]:
    """ID -> (ERR byte, params) of plain status packets."""
    return {r.data[4]: (r.data[8], r.data[9:-2]) for r in replies}


def values(replies: list[Reply]) -> dict[int, int]:
    """ID -> the signed 4-byte value each status packet carries."""
    return {dxl_id: int.from_bytes(data, "little", signed=True) for dxl_id, (_, data) in statuses(replies).items()}


def fast_slots(replies: list[Reply], length: int) -> dict[int, tuple[int, bytes]]:
    """ID -> (ERR byte, data) of the one Fast Sync Read reply."""
    (reply,) = replies
    slots, cursor = {}, 8
    while cursor < len(reply.data):
        slots[reply.data[cursor + 1]] = (reply.data[cursor], reply.data[cursor + 2 : cursor + 2 + length])
        cursor += 2 + length + 2
    return slots


def test_a_read_right_after_a_goal_write_sees_the_new_goals() -> None:
    bus = stepped_bus()
    read_goals = sync_read(GOAL, 4)
    assert set(values(run(bus, read_goals)).values()) == {2048}  # kept now
    for goal in (1000, 3000, 2500):
        assert run(bus, sync_write(GOAL, dict.fromkeys(SIX_IDS, goal))) == []
        assert values(run(bus, read_goals)) == dict.fromkeys(SIX_IDS, goal)


def test_moving_shows_at_once_after_a_goal_write() -> None:
    bus = stepped_bus()
    read_moving = sync_read(MOVING, 2, fast=True)
    assert {data for _, data in fast_slots(run(bus, read_moving), 2).values()} == {bytes([0, 0x01])}
    run(bus, sync_write(GOAL, {3: 3000}))
    slots = fast_slots(run(bus, read_moving), 2)
    assert slots[3][1][0] == 1 and slots[3][1][1] & 0x02  # Moving, profile ongoing
    assert all(slots[i][1][0] == 0 for i in SIX_IDS if i != 3)


def test_a_read_answered_before_a_deferred_goal_write_is_the_one_after_it() -> None:
    deferred, direct = stepped_bus(), stepped_bus()
    read_present = sync_read(PRESENT, 4, fast=True)
    run(deferred, read_present)
    write = sync_write(GOAL, {1: 500, 2: 3500, 5: 100_000})  # servo 5's is beyond its limit: refused
    run(deferred, write)
    answered_first = run(deferred, read_present)
    direct.handle(write)
    assert answered_first == direct.handle(read_present)
    assert [deferred.servo(i).get("Goal Position") for i in SIX_IDS] == [500, 3500, 2048, 2048, 2048, 2048]
    for bus in (deferred, direct):
        bus.advance(0.2)
    assert run(deferred, read_present) == direct.handle(read_present)


def test_goal_writes_deferred_together_leave_what_applying_each_in_turn_leaves() -> None:
    """Settled together, newest first, the writes end as applied one by one: refused ones, repeats,
    a shadow reached by two entries, two goal registers, and a servo that boots between them."""
    together, one_by_one = stepped_bus(), stepped_bus()
    velocity = XM["Goal Velocity"].address
    duplicated_id = frame(Instruction.SYNC_WRITE, GOAL.to_bytes(2, "little") + (4).to_bytes(2, "little")
                          + bytes([1]) + (800).to_bytes(4, "little") + bytes([1]) + (100_000).to_bytes(4, "little"))
    writes = [sync_write(GOAL, {1: 500, 2: 3500, 4: 1200, 6: 1000}), sync_write(velocity, {3: 50, 6: 40}),
              sync_write(GOAL, {1: 600, 2: 100_000}), duplicated_id, sync_write(GOAL, {2: 3000, 5: 900})]
    read_present = sync_read(PRESENT, 4, fast=True)
    for bus in (together, one_by_one):
        bus.servos[5].set("Secondary ID", 2)  # servo 6 also hears what is written to ID 2
        bus.servos[3].boot_time = 0.0003
        bus.servos[3].reboot(bus.clock.now())  # servo 4 is still booting when the one write to it comes
        bus.prepare()
        run(bus, read_present)
    for write in writes:
        for bus in (together, one_by_one):
            bus.clock.advance(0.0001)
            run(bus, write)
        one_by_one.settle()
    assert run(together, read_present) == run(one_by_one, read_present)
    together.settle()
    assert [bytes(s.memory) for s in together.servos] == [bytes(s.memory) for s in one_by_one.servos]
    assert [s.last_instruction_at for s in together.servos] == [s.last_instruction_at for s in one_by_one.servos]
    assert together.servo(1).get("Goal Position") == 800 and together.servo(6).get("Goal Position") == 3000
    for bus in (together, one_by_one):
        bus.advance(0.2)
    assert [bytes(s.memory) for s in together.servos] == [bytes(s.memory) for s in one_by_one.servos]


def test_a_goal_write_that_switches_torque_on_shows_in_the_next_read() -> None:
    bus = stepped_bus(torque=False)
    for servo in bus.servos:
        servo.set("Drive Mode", DriveMode.TORQUE_ON_BY_GOAL_UPDATE)
    read_torque = sync_read(TORQUE, 1)
    assert {data for _, data in statuses(run(bus, read_torque)).values()} == {b"\x00"}
    run(bus, sync_write(GOAL, {4: 2100}))
    assert statuses(run(bus, read_torque))[4][1] == b"\x01"


@pytest.mark.parametrize("through_bus", [True, False], ids=["injected", "raised-by-the-servo"])
def test_a_hardware_error_shows_in_the_very_next_status(through_bus: bool) -> None:
    bus = stepped_bus()
    read_present = sync_read(PRESENT, 4, fast=True)
    run(bus, read_present)
    run(bus, sync_write(GOAL, dict.fromkeys(SIX_IDS, 2000)))
    if through_bus:
        bus.inject(make_fault(3, "hardware_error", "0x20"))
    else:
        bus.servos[2].raise_hardware_error(0x04)
    slots = fast_slots(run(bus, read_present), 4)
    assert slots[3][0] & ALERT_BIT
    assert not any(slots[i][0] & ALERT_BIT for i in SIX_IDS if i != 3)


def test_faults_set_on_a_servo_directly_show_in_the_very_next_reply() -> None:
    bus = stepped_bus()
    read_present = sync_read(PRESENT, 4)
    assert len(run(bus, read_present)) == 6
    bus.servos[1].faults.corrupt = True
    corrupt = statuses(run(bus, read_present))
    assert set(corrupt) == set(SIX_IDS)
    packet = next(r.data for r in run(bus, read_present) if r.data[4] == 2)
    assert crc16(packet[:-2]) != int.from_bytes(packet[-2:], "little")
    bus.servos[1].faults.corrupt = False
    bus.servos[3].faults.late = 0.05
    late = {r.data[4]: r.late for r in run(bus, read_present)}
    assert late[4] == 0.05 and late[1] == 0.0
    bus.servos[3].faults.late = 0.0
    bus.servos[4].faults.unplugged = True
    assert sorted(statuses(run(bus, read_present))) == [1, 2, 3, 4, 6]
    bus.servos[4].faults = ServoFaults()  # a new faults object, then another servo's
    assert sorted(statuses(run(bus, read_present))) == list(SIX_IDS)
    bus.servos[0].faults = bus.servos[3].faults = ServoFaults(unplugged=True)
    assert sorted(statuses(run(bus, read_present))) == [2, 3, 5, 6]


def test_a_drop_fault_is_drawn_for_every_read() -> None:
    bus = stepped_bus(seed=7)
    read_present = sync_read(PRESENT, 4)
    run(bus, read_present)
    bus.inject(parse_fault_option("1:drop=0.5"))
    answered = sum(1 in statuses(run(bus, read_present)) for _ in range(200))
    assert 50 < answered < 150


def test_a_new_indirect_mapping_shows_in_the_next_read() -> None:
    bus = stepped_bus()
    for k in range(4):
        bus.handle(sync_write(INDIRECT_ADDRESS_1 + 2 * k, dict.fromkeys(SIX_IDS, PRESENT + k), size=2))
    read_indirect = sync_read(INDIRECT_DATA_1, 4, fast=True)
    assert {data for _, data in fast_slots(run(bus, read_indirect), 4).values()} == {(2048).to_bytes(4, "little")}
    run(bus, sync_write(GOAL, {6: 1234}))
    for k in range(4):
        run(bus, sync_write(INDIRECT_ADDRESS_1 + 2 * k, {6: GOAL + k}, size=2))
    slots = fast_slots(run(bus, read_indirect), 4)
    assert slots[6][1] == (1234).to_bytes(4, "little") and slots[5][1] == (2048).to_bytes(4, "little")


def test_the_physics_between_two_identical_reads_shows_in_the_second() -> None:
    bus = stepped_bus()
    read_present = sync_read(PRESENT, 4)
    run(bus, sync_write(GOAL, {2: 3000}))
    before = values(run(bus, read_present))
    bus.advance(0.05)
    bus.prepare()
    after = values(run(bus, read_present))
    assert after[2] > before[2] and after[1] == before[1]


def test_an_id_written_directly_reroutes_the_next_read() -> None:
    bus = stepped_bus()
    read_present = sync_read(PRESENT, 4, fast=True)
    assert sorted(fast_slots(run(bus, read_present), 4)) == list(SIX_IDS)
    bus.servos[5].set("ID", 9)
    assert sorted(fast_slots(run(bus, read_present), 4)) == [1, 2, 3, 4, 5]


def test_a_goal_written_through_the_sdk_is_read_back_in_the_next_cycle() -> None:
    """The whole path as a host drives it: the sim in its own process, replies kept, goal writes deferred."""
    with start_sim_bus(six_joint_spec(), return_delay=0) as sim:
        port = PatientPortHandler(sim.device)
        assert port.openPort() and port.setBaudRate(BAUD)
        ph = PacketHandler(2.0)
        for dxl_id in SIX_IDS:
            assert ph.write1ByteTxRx(port, dxl_id, TORQUE, 1)[0] == COMM_SUCCESS
        write = GroupSyncWrite(port, ph, GOAL, 4)
        read_goals = GroupSyncRead(port, ph, GOAL, 4)
        read_present = GroupSyncRead(port, ph, PRESENT, 4)
        for dxl_id in SIX_IDS:
            write.addParam(dxl_id, list((2048).to_bytes(4, "little")))
            read_goals.addParam(dxl_id)
            read_present.addParam(dxl_id)
        try:
            for cycle in range(150):
                goal = 1500 + 7 * cycle
                for dxl_id in SIX_IDS:
                    write.changeParam(dxl_id, list((goal + dxl_id).to_bytes(4, "little")))
                assert write.txPacket() == COMM_SUCCESS
                assert read_present.fastSyncRead() == COMM_SUCCESS
                assert read_goals.txRxPacket() == COMM_SUCCESS
                assert [read_goals.getData(i, GOAL, 4) for i in SIX_IDS] == [goal + i for i in SIX_IDS]
            sim.inject(make_fault(2, "hardware_error", None))
            _, result, error = ph.read4ByteTxRx(port, 2, PRESENT)
            assert result == COMM_SUCCESS and error & ALERT_BIT
        finally:
            port.closePort()


def test_a_rebooting_servo_is_silent_in_the_next_read_and_back_once_booted() -> None:
    bus = stepped_bus()
    bus.servos[2].boot_time = 0.05
    read_present = sync_read(PRESENT, 4)
    assert sorted(statuses(run(bus, read_present))) == list(SIX_IDS)
    bus.servos[2].reboot(bus.clock.now())
    assert sorted(statuses(run(bus, read_present))) == [1, 2, 4, 5, 6]
    bus.advance(0.1)
    assert sorted(statuses(run(bus, read_present))) == list(SIX_IDS)
