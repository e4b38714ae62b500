"""Protocol 2.0 codec: CRC, stuffing, packet bytes, fast replies, and device-side framing."""

from __future__ import annotations

from hypothesis import example, given, settings
from hypothesis import strategies as st

from armd.dynamixel.protocol import (
    FastSlot,
    Instruction,
    build_fast_reply,
    build_instruction,
    build_status,
    crc16,
    stuff,
    unstuff,
)
from armd.sim.bus import SimBus
from armd.sim.clock import SimClock
from armd.sim.codec import BYTE_TIMEOUT_S, CorruptPacket, InstructionPacket, InstructionReader
from armd.sim.servo import SimServo

PING_1 = bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e")


def test_crc16_check_value_and_known_packets() -> None:
    assert crc16(b"123456789") == 0xFEE8
    assert build_instruction(1, Instruction.PING) == PING_1
    assert build_status(1, 0) == bytes.fromhex("ff ff fd 00 01 04 00 55 00 a1 0c")


def bitwise_crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16/UMTS one bit at a time: the definition the table-driven crc16 must agree with."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@given(st.binary(max_size=64), st.integers(0, 0xFFFF))
def test_crc16_two_bytes_at_a_time_is_the_bitwise_crc(data: bytes, start: int) -> None:
    assert crc16(data, start) == bitwise_crc16(data, start)
    assert crc16(list(data), start) == bitwise_crc16(data, start)


def test_sdk_reference_packets() -> None:
    write = build_instruction(1, Instruction.WRITE, bytes([116, 0, 0, 8, 0, 0]))
    assert write == bytes.fromhex("ff ff fd 00 01 09 00 03 74 00 00 08 00 00 42 89")
    sync_read = build_instruction(0xFE, Instruction.SYNC_READ, bytes([132, 0, 4, 0, 1, 2, 3, 4, 5, 6]))
    assert sync_read[-2:] == bytes.fromhex("b2 9b")
    clear = build_instruction(1, Instruction.CLEAR, bytes([1, 0x44, 0x58, 0x4C, 0x22]))
    assert clear[-2:] == bytes.fromhex("b1 dc")


def test_fast_reply_running_crcs_match_the_emanual_example() -> None:
    reply = build_fast_reply([
        FastSlot(0, 3, (166).to_bytes(4, "little")),
        FastSlot(0, 7, (2079).to_bytes(4, "little")),
        FastSlot(0, 4, (1023).to_bytes(4, "little")),
    ])
    assert reply[:9] == bytes.fromhex("ff ff fd 00 fe 19 00 55 00")
    assert reply[14:16] == bytes.fromhex("84 08")
    assert reply[22:24] == bytes.fromhex("16 ca")
    assert reply[-2:] == bytes.fromhex("d1 9e")
    assert crc16(reply[:-2]) == int.from_bytes(reply[-2:], "little")


def test_stuffing_round_trip_and_sdk_unstuffed_data_kept() -> None:
    body = bytes.fromhex("03 74 00 ff ff fd 00")
    assert stuff(body) == bytes.fromhex("03 74 00 ff ff fd fd 00")
    assert unstuff(stuff(body)) == body
    assert unstuff(body) == body
    status = build_status(1, 0, bytes.fromhex("ff ff fd 00"))
    assert status[5] == 9  # LEN counts the stuffing byte


def test_reader_accepts_packets_split_anywhere() -> None:
    stream = PING_1 + build_instruction(2, Instruction.READ, bytes([132, 0, 4, 0]))
    for cut in range(len(stream) + 1):
        reader = InstructionReader()
        frames = reader.feed(stream[:cut], 0.0) + reader.feed(stream[cut:], 0.0)
        assert [f.dxl_id for f in frames] == [1, 2]


def test_reader_frames_a_packet_it_has_seen_as_it_did_the_first_time() -> None:
    read = build_instruction(0xFE, Instruction.SYNC_READ, bytes([132, 0, 4, 0, 1, 2, 3]))
    reader = InstructionReader()
    (first,) = reader.feed(read, 0.0)
    assert reader.feed(read, 0.0) == [first]
    assert reader.feed(b"\x00\xff" + read + PING_1, 0.0) == [first, InstructionPacket(1, Instruction.PING, b"", 10)]
    assert reader.feed(read[:9], 0.0) == [] and reader.feed(read[9:], 0.0) == [first]
    assert reader.pending == 0


def test_reader_rejects_a_corrupted_copy_of_a_packet_it_has_seen() -> None:
    read = build_instruction(0xFE, Instruction.SYNC_READ, bytes([132, 0, 4, 0, 1, 2, 3]))
    reader = InstructionReader()
    (first,) = reader.feed(read, 0.0)
    for index in (4, 9, len(read) - 1):  # the ID, a parameter, the CRC
        corrupted = bytearray(read)
        corrupted[index] ^= 0x10
        assert not any(isinstance(f, InstructionPacket) for f in reader.feed(bytes(corrupted), 0.0))
        reader.expire(1.0)
    assert reader.feed(read, 2.0) == [first]


def test_reader_reports_crc_failure_then_resynchronises() -> None:
    bad = bytearray(PING_1)
    bad[-1] ^= 1
    frames = InstructionReader().feed(bytes(bad) + PING_1, 0.0)
    assert isinstance(frames[0], CorruptPacket)
    assert isinstance(frames[-1], InstructionPacket) and frames[-1].dxl_id == 1


def test_reader_finds_a_packet_hidden_inside_a_truncated_one() -> None:
    truncated = bytes.fromhex("ff ff fd 00 05 0c 00 03 74")  # claims 12 bytes, sends 2
    frames = InstructionReader().feed(truncated + PING_1 + b"\0" * 8, 0.0)
    assert any(isinstance(f, InstructionPacket) and f.dxl_id == 1 for f in frames)


def test_reader_drops_a_stale_partial_packet_after_the_byte_timeout() -> None:
    reader = InstructionReader()
    assert reader.feed(bytes.fromhex("ff ff fd 00 05 f0 03 03"), 0.0) == []
    assert reader.feed(PING_1, BYTE_TIMEOUT_S / 2) == []  # still inside the long packet
    reader = InstructionReader()
    reader.feed(bytes.fromhex("ff ff fd 00 05 f0 03 03"), 0.0)
    frames = reader.feed(PING_1, 2 * BYTE_TIMEOUT_S)
    assert [f.dxl_id for f in frames] == [1]


def test_reader_ignores_status_packets() -> None:
    assert InstructionReader().feed(build_status(1, 0) + PING_1, 0.0)[0].dxl_id == 1


@settings(max_examples=60, deadline=None)
@given(noise=st.lists(st.binary(max_size=40) | st.sampled_from([b"\xff\xff\xfd\x00", b"\xff\xff\xfd",
                                                                  PING_1[:7], b"\xfd"]),
                      max_size=12),
       seed=st.integers(0, 2**16))
# A header inside an abandoned partial packet starts another partial packet, just as stale.
@example(noise=[b"\xff\xff\xfd\x00", b"\x00\x08\x00", b"\xff\xff\xfd\x00", b"\x00\x0b\x00"], seed=0)
def test_random_streams_never_raise_and_always_resynchronise(noise: list[bytes], seed: int) -> None:
    """Any bytes, then a gap, then a ping: the simulator survives and answers the ping."""
    servos = [SimServo("XM430-W350", 1), SimServo("XL330-M288", 2)]
    for servo in servos:
        servo.set("Baud Rate", 3)
    bus = SimBus(servos, clock=SimClock(stepped=True))
    reader = InstructionReader()
    now = 0.0
    for chunk in noise:
        for frame in reader.feed(chunk, now):
            bus.handle(frame)
        now += 1e-4
    replies = []
    for frame in reader.feed(PING_1, now + 2 * BYTE_TIMEOUT_S):
        replies += bus.handle(frame)
    assert replies and replies[-1].data[:5] == bytes.fromhex("ff ff fd 00 01")
    assert replies[-1].data[7] == 0x55
