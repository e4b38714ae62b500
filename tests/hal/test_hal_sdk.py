"""The patched SDK layer byte by byte: stuffing on transmit, computed timeouts, reply checks."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
from dynamixel_sdk import COMM_RX_CORRUPT, COMM_SUCCESS, COMM_TX_ERROR
from hypothesis import given
from hypothesis import strategies as st

from armd.hal import sdk
from armd.hal.sdk import ArmdPacketHandler, ArmdPortHandler, Timing

WRITE = 0x03
GOAL_POSITION = 116


class RecordingPort:
    """Just enough of a PortHandler to capture what txPacket sends."""

    def __init__(self) -> None:
        self.is_using = False
        self.sent: list[int] = []

    def clearPort(self) -> None:
        """Nothing to clear."""

    def writePort(self, packet: list[int]) -> int:
        """Record the packet as sent."""
        self.sent = list(packet)
        return len(packet)


def write_packet(data: list[int]) -> list[int]:
    """An unstuffed Write instruction to servo 1 at Goal Position, as the SDK builds it."""
    params = [GOAL_POSITION, 0, *data]
    length = len(params) + 3
    return [0, 0, 0, 0, 1, length & 0xFF, length >> 8, WRITE, *params, 0, 0]


def test_transmit_stuffs_a_header_pattern_in_the_data() -> None:
    handler, port = ArmdPacketHandler(), RecordingPort()
    assert handler.txPacket(port, write_packet([0xFF, 0xFF, 0xFD, 0x00])) == COMM_SUCCESS
    sent = port.sent
    assert sent[:4] == [0xFF, 0xFF, 0xFD, 0x00]
    assert sent[10:15] == [0xFF, 0xFF, 0xFD, 0xFD, 0x00]  # the stuffed FD the SDK forgets
    assert sent[5] | sent[6] << 8 == len(sent) - 7
    crc = handler.updateCRC(0, sent, len(sent) - 2)
    assert sent[-2:] == [crc & 0xFF, crc >> 8]


def test_transmit_without_a_pattern_is_the_sdks_packet() -> None:
    handler, port = ArmdPacketHandler(), RecordingPort()
    handler.txPacket(port, write_packet([0x00, 0x08, 0x00, 0x00]))
    expected = "FF FF FD 00 01 09 00 03 74 00 00 08 00 00 42 89"  # Write Goal Position (116) = 2048 to id 1
    assert " ".join(f"{b:02X}" for b in port.sent) == expected


@given(st.lists(st.sampled_from([0x00, 0x42, 0xFD, 0xFF]), max_size=12))
def test_transmit_is_the_sdks_stuffing_of_any_data(data: list[int]) -> None:
    """Skipping the stuffing pass when no FF FF FD is present changes no byte."""
    handler, port = ArmdPacketHandler(), RecordingPort()
    handler.txPacket(port, write_packet(data))
    expected = handler.addStuffing(write_packet(data))
    expected[:4] = [0xFF, 0xFF, 0xFD, 0x00]
    crc = handler.updateCRC(0, expected, len(expected) - 2)
    assert port.sent == [*expected[:-2], crc & 0xFF, crc >> 8]


@pytest.mark.parametrize("data", [
    [0] * 1005 + [0xFF, 0xFF, 0xFD] * 2,  # 1023 bytes, 1025 stuffed: over the SDK's 1 KiB
    [0xFF, 0xFF, 0xFD] * 333,  # 1011 bytes, LEN 1337 stuffed: over the protocol's limit
])
def test_a_packet_that_stuffing_makes_too_long_is_refused_not_raised(data: list[int]) -> None:
    handler, port = ArmdPacketHandler(), RecordingPort()
    assert len(write_packet(data)) <= 1024
    assert handler.txPacket(port, write_packet(data)) == COMM_TX_ERROR
    assert port.sent == [] and not port.is_using


def test_packet_timeout_is_wire_time_plus_latency_return_delays_and_margin() -> None:
    port = ArmdPortHandler("/dev/null", Timing(margin_s=0.003, latency_s=0.001))
    port.tx_time_per_byte = 0.01  # ms per byte at 1 Mbps
    port.setPacketTimeout(100)
    assert port.packet_timeout == pytest.approx(1.0 + 2 * 1.0 + 0.5 + 3.0)  # ms; the SDK waits 1 + 32 + 2
    port.replies, port.return_delay_s = 6, 0.0
    port.setPacketTimeout(100)
    assert port.packet_timeout == pytest.approx(1.0 + 2 * 1.0 + 3.0)
    port.return_delay_s = 0.0002
    port.setPacketTimeout(100)
    assert port.packet_timeout == pytest.approx(1.0 + 2 * 1.0 + 6 * 0.2 + 3.0)


@pytest.mark.parametrize("baudrate", [9_600, 57_600, 115_200, 1_000_000])
def test_packet_timeout_counts_the_instruction_bytes_still_on_the_wire(baudrate: int) -> None:
    port = ArmdPortHandler("/dev/null", Timing(margin_s=0.0))
    port.byte_time_s = 10 / baudrate
    port.tx_time_per_byte = port.byte_time_s * 1000.0
    instruction, reply = 14, 82  # a read of the configuration block
    port.wire_free_s = time.monotonic() + instruction * port.byte_time_s  # as writePort leaves it
    port.setPacketTimeout(reply)
    wire_ms = (instruction + reply) * port.tx_time_per_byte + 1000.0 * port.return_delay_s
    assert port.packet_timeout >= wire_ms - 0.5, "the reply cannot be back before its instruction has left"


class SilentSerial:
    """A serial port that takes every write and never has anything to read."""

    def write(self, data: bytes) -> int:
        """Accept all of ``data``."""
        return len(data)

    def read(self, length: int) -> bytes:
        """Nothing is waiting."""
        return b""

    def fileno(self) -> int:
        """Any descriptor: the sdk module's select is replaced in these tests."""
        return 0


class FakeClock:
    """time.monotonic for the sdk module, advanced by the waits it records instead of by real time."""

    def __init__(self, now: float) -> None:
        self.now = now
        self.waits: list[float] = []

    def monotonic(self) -> float:
        """The fake present."""
        return self.now

    def select(self, rlist: list[int], wlist: list[int], xlist: list[int], timeout: float) -> tuple[list, list, list]:
        """Wait ``timeout`` with nothing arriving; a poll (timeout 0) costs 50 µs of fake time."""
        self.waits.append(timeout)
        self.now += timeout or 50e-6
        return [], [], []


def silent_port(monkeypatch: pytest.MonkeyPatch, clock: FakeClock) -> ArmdPortHandler:
    """An ArmdPortHandler at 1 Mbps on a silent line, on ``clock``'s time."""
    monkeypatch.setattr(sdk, "time", SimpleNamespace(monotonic=clock.monotonic))
    monkeypatch.setattr(sdk, "select", SimpleNamespace(select=clock.select))
    port = ArmdPortHandler("/dev/null", Timing(margin_s=0.003, latency_s=0.001, poll_s=0.0003))
    port.ser = SilentSerial()
    port.byte_time_s, port.tx_time_per_byte = 1e-5, 0.01
    port.replies, port.return_delay_s = 2, 0.0001
    return port


def test_a_reply_is_due_after_queued_instructions_latency_return_delays_and_its_bytes(
        monkeypatch: pytest.MonkeyPatch) -> None:
    port = silent_port(monkeypatch, FakeClock(10.0))
    port.writePort(bytes(44))  # a sync write
    port.writePort(bytes(20))  # the sync read behind it
    port.setPacketTimeout(182)
    assert port.wire_free_s == pytest.approx(10.0 + 64e-5)
    assert port.reply_due_s == pytest.approx(10.0 + 64e-5 + 0.001 + 2 * 0.0001 + 182e-5)


def test_waiting_sleeps_until_near_the_due_time_polls_around_it_then_sleeps_to_the_deadline(
        monkeypatch: pytest.MonkeyPatch) -> None:
    clock = FakeClock(10.0)
    port = silent_port(monkeypatch, clock)
    port.setPacketTimeout(100)
    due, deadline = port.reply_due_s, (port.packet_start_time + port.packet_timeout) / 1000.0
    assert port.readPort(11) == b""
    polls = clock.waits[1:-1]
    assert clock.waits[0] == pytest.approx(due - 0.0003 - 10.0)  # asleep until just before the reply is due
    assert polls and set(polls) == {0.0} and len(polls) == pytest.approx(0.0006 / 50e-6, abs=1)
    assert clock.now == pytest.approx(deadline)  # then asleep again until the deadline


def test_a_reply_that_arrives_early_ends_the_sleep_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = FakeClock(10.0)
    port = silent_port(monkeypatch, clock)
    port.setPacketTimeout(100)
    arrived: list[bytes] = []

    def select_with_data(rlist: list[int], wlist: list[int], xlist: list[int], timeout: float):
        clock.waits.append(timeout)
        clock.now += 1e-4  # the reply comes 0.1 ms into a sleep meant to last longer
        arrived.append(b"\xff\xff\xfd")
        return rlist, [], []

    monkeypatch.setattr(sdk, "select", SimpleNamespace(select=select_with_data))
    port.ser.read = lambda length: arrived.pop() if arrived else b""
    assert port.readPort(11) == b"\xff\xff\xfd"
    assert len(clock.waits) == 1 and clock.waits[0] > 1e-4  # one sleep, cut short by the data


class ReplyPort(RecordingPort):
    """A port whose next reads return one canned status packet."""

    def __init__(self, reply: list[int]) -> None:
        super().__init__()
        self.reply = bytes(reply)

    def readPort(self, length: int) -> bytes:
        """The next ``length`` bytes of the canned reply."""
        chunk, self.reply = self.reply[:length], self.reply[length:]
        return chunk

    def isPacketTimeout(self) -> bool:
        """Whatever is not there yet never comes."""
        return True


def status(handler: ArmdPacketHandler, dxl_id: int, error: int, params: list[int]) -> list[int]:
    """A status packet with a valid CRC."""
    length = len(params) + 4
    packet = [0xFF, 0xFF, 0xFD, 0x00, dxl_id, length & 0xFF, length >> 8, 0x55, error, *params]
    crc = handler.updateCRC(0, packet, len(packet))
    return [*packet, crc & 0xFF, crc >> 8]


def test_a_reply_of_the_wrong_length_is_corrupt_not_data() -> None:
    handler = ArmdPacketHandler()
    data, result, _ = handler.readRx(ReplyPort(status(handler, 1, 0, [1, 2])), 1, 4)
    assert (data, result) == ([], COMM_RX_CORRUPT)


def test_an_error_reply_carries_no_data() -> None:
    handler = ArmdPacketHandler()
    data, result, error = handler.readRx(ReplyPort(status(handler, 1, 0x07, [])), 1, 4)
    assert (data, result, error) == ([], COMM_SUCCESS, 0x07)


def test_an_alert_reply_keeps_its_data() -> None:
    handler = ArmdPacketHandler()
    data, result, error = handler.readRx(ReplyPort(status(handler, 1, 0x80, [1, 2, 3, 4])), 1, 4)
    assert (data, result, error) == ([1, 2, 3, 4], COMM_SUCCESS, 0x80)


def test_the_crc_is_the_sdks() -> None:
    import random

    from dynamixel_sdk import Protocol2PacketHandler

    rng = random.Random(3)
    ours, sdks = ArmdPacketHandler(), Protocol2PacketHandler()
    for size in (0, 1, 9, 64, 300):
        data = [rng.randrange(256) for _ in range(size + 5)]
        assert ours.updateCRC(0, data, size) == sdks.updateCRC(0, data, size)
    assert ours.updateCRC(0, list(b"123456789"), 9) == 0xFEE8  # the CRC-16/UMTS check value
