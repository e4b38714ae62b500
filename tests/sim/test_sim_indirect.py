"""Indirect Address / Indirect Data through the real SDK: the client flow of ROBOTIS's indirect example
(map Goal Position and LED for writing, Present Position and Moving for reading, then sync
write and sync read through Indirect Data), fast reads through it, and the e-Manual's rules."""

from __future__ import annotations

import random

import pytest
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite

from armd.dynamixel.control_table import indirect_address_name, indirect_data_name, table_for
from armd.dynamixel.models import model_facts
from armd.dynamixel.protocol import ErrorNumber
from armd.sim.servo import SimServo
from tests.support.sim_rig import SIX_IDS, Rig, rig

XM = table_for("XM430-W350")
WRITE_ITEMS = ("Goal Position", "LED")
READ_ITEMS = ("Present Position", "Moving")
IDS = SIX_IDS[:2]


def address_of(n: int) -> int:
    """The address of Indirect Address ``n``."""
    return XM[indirect_address_name(n)].address


def data_of(n: int) -> int:
    """The address of Indirect Data ``n``."""
    return XM[indirect_data_name(n)].address


def map_items(r: Rig, dxl_id: int, first: int, items: tuple[str, ...]) -> int:
    """Point Indirect Address ``first``.. at every byte of ``items``, one 2-byte write each; the next free entry."""
    n = first
    for name in items:
        reg = XM[name]
        for byte in range(reg.address, reg.end):
            assert r.ph.write2ByteTxRx(r.port, dxl_id, address_of(n), byte) == (COMM_SUCCESS, 0)
            n += 1
    return n


def test_the_indirect_example_flow_writes_and_reads_through_indirect_data() -> None:
    with rig() as r:
        for dxl_id in IDS:
            read_first = map_items(r, dxl_id, 1, WRITE_ITEMS)
            map_items(r, dxl_id, read_first, READ_ITEMS)
            assert r.ph.write1ByteTxRx(r.port, dxl_id, XM["Torque Enable"].address, 1) == (COMM_SUCCESS, 0)
        write = GroupSyncWrite(r.port, r.ph, data_of(1), 5)
        for dxl_id in IDS:
            assert write.addParam(dxl_id, [*(3000).to_bytes(4, "little"), 1])
        assert write.txPacket() == COMM_SUCCESS
        assert r.ph.ping(r.port, 1)[1] == COMM_SUCCESS  # the sync write has been handled
        r.bus.advance(3.0)
        read = GroupSyncRead(r.port, r.ph, data_of(6), 5)
        for dxl_id in IDS:
            assert read.addParam(dxl_id)
        assert read.txRxPacket() == COMM_SUCCESS
        for dxl_id in IDS:
            assert read.getData(dxl_id, data_of(6), 4) == 3000
            assert read.getData(dxl_id, data_of(10), 1) == 0
            assert r.servo(dxl_id).get("LED") == 1


def test_fast_sync_read_through_indirect_data() -> None:
    with rig() as r:
        for dxl_id in IDS:
            r.servo(dxl_id).move_by_hand(1000 + dxl_id)
            map_items(r, dxl_id, 1, ("Present Position",))
        read = GroupSyncRead(r.port, r.ph, data_of(1), 4)
        for dxl_id in IDS:
            assert read.addParam(dxl_id)
        assert read.fastSyncRead() == COMM_SUCCESS
        assert [read.getData(i, data_of(1), 4) for i in IDS] == [1001, 1002]


@pytest.mark.parametrize("target", [XM["Return Delay Time"].address, XM.size])
def test_an_indirect_address_outside_the_ram_area_is_a_data_range_error(target: int) -> None:
    with rig() as r:
        assert r.ph.write2ByteTxRx(r.port, 1, address_of(1), target) == (COMM_SUCCESS, ErrorNumber.DATA_RANGE)
        assert r.servo(1).get(indirect_address_name(1)) == data_of(1)


def test_indirect_data_carries_its_targets_properties() -> None:
    with rig() as r:
        goal = XM["Goal Position"].address
        map_items(r, 1, 1, ("Present Position",))
        assert r.ph.write2ByteTxRx(r.port, 1, address_of(5), goal) == (COMM_SUCCESS, 0)
        assert r.ph.write2ByteTxRx(r.port, 1, address_of(6), goal + 1) == (COMM_SUCCESS, 0)
        assert r.ph.write4ByteTxRx(r.port, 1, data_of(1), 5) == (COMM_SUCCESS, ErrorNumber.ACCESS)
        assert r.ph.write2ByteTxRx(r.port, 1, data_of(5), 7) == (COMM_SUCCESS, ErrorNumber.DATA_LENGTH)
        assert r.servo(1).get("Goal Position") == 2048, "a refused write changes nothing"


def test_reboot_resets_the_indirect_addresses() -> None:
    with rig() as r:
        map_items(r, 1, 1, ("Present Position",))
        assert r.ph.reboot(r.port, 1) == (COMM_SUCCESS, 0)
        assert r.ph.read2ByteTxRx(r.port, 1, address_of(1)) == (data_of(1), COMM_SUCCESS, 0)


def test_a_read_over_both_banks_returns_each_indirect_data_byte_s_target() -> None:
    servo = SimServo("XM430-W350", 1)
    rng = random.Random(11)
    facts = model_facts("XM430-W350")
    count = sum(bank.count for bank in facts.indirect_banks)
    targets = {n: rng.randrange(64, facts.indirect_target_max + 1) for n in range(1, count + 1)}
    for n, target in targets.items():
        assert servo.write(address_of(n), target.to_bytes(2, "little")) == ErrorNumber.NONE
    data_number = {data_of(n): n for n in targets}

    def expected(address: int, length: int) -> bytes:
        return bytes(servo.memory[targets[data_number[a]]] if a in data_number else servo.memory[a]
                     for a in range(address, address + length))

    for bank in facts.indirect_banks:
        for address, length in ((bank.data - 5, 9), (bank.data, bank.count), (bank.data + bank.count - 3, 7),
                                (bank.data + 7, 17)):
            length = min(length, servo.table.size - address)
            assert servo.read(address, length) == (ErrorNumber.NONE, expected(address, length))
