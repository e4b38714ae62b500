"""Dynamixel Protocol 2.0 codec pieces shared by host and device: CRC, stuffing, packet bytes.

Packet layout (both directions)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | [ERR] | params... | CRC_L CRC_H

LEN counts every byte after itself (INST, ERR for status packets, params, CRC). Inside the
INST..params region every ``FF FF FD`` is followed by a stuffed ``FD``; the CRC (CRC-16/UMTS:
polynomial 0x8005, init 0, unreflected) covers the stuffed bytes from the first FF onward.
Fast Sync/Bulk Read replies are one combined packet, never stuffed, in which each slot ends
with the running CRC of everything before it.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Sequence
from enum import IntEnum
from typing import NamedTuple

HEADER = b"\xff\xff\xfd"
RESERVED = 0x00
PREFIX = HEADER + bytes([RESERVED])
STUFFING_BYTE = 0xFD
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
STATUS = 0x55
ALERT_BIT = 0x80
ERROR_NUMBER_MASK = 0x7F

ID_INDEX = 4
LENGTH_INDEX = 5
INSTRUCTION_INDEX = 7
ERROR_INDEX = 8
PREFIX_SIZE = 7
"""Bytes before INST: header, reserved, ID and the two LEN bytes."""
CRC_SIZE = 2
MIN_LENGTH = 3
"""The smallest LEN: INST plus the CRC."""
MAX_LENGTH = 1024
"""The largest LEN armd sends or accepts (the SDK's own packet limit)."""


class Instruction(IntEnum):
    """Protocol 2.0 instruction codes."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    CONTROL_TABLE_BACKUP = 0x20
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class ErrorNumber(IntEnum):
    """The error number in bits 0-6 of a status packet's ERR byte (bit 7 is the alert)."""

    NONE = 0x00
    RESULT_FAIL = 0x01
    INSTRUCTION = 0x02
    CRC = 0x03
    DATA_RANGE = 0x04
    DATA_LENGTH = 0x05
    DATA_LIMIT = 0x06
    ACCESS = 0x07


class FactoryResetOption(IntEnum):
    """The parameter of Factory Reset: what survives the reset."""

    ALL = 0xFF
    KEEP_ID = 0x01
    KEEP_ID_AND_BAUD = 0x02


CLEAR_MULTI_TURN = bytes([0x01, 0x44, 0x58, 0x4C, 0x22])
"""The parameters of Clear that reset the multi-turn position count."""


CRC_POLYNOMIAL = 0x8005
CRC_TOP_BIT = 0x8000
CRC_MASK = 0xFFFF


def _crc_byte_table() -> tuple[int, ...]:
    """The 256-entry lookup table of CRC-16/UMTS (polynomial 0x8005, MSB first)."""
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLYNOMIAL) if crc & CRC_TOP_BIT else (crc << 1)
        table.append(crc & CRC_MASK)
    return tuple(table)


def _crc_word_table(byte_table: tuple[int, ...]) -> array:
    """The 65536-entry table that advances the CRC by two bytes at a time.

    Shifting a 16-bit word w into a 16-bit register r leaves a value that depends on r ^ w
    alone, so crc' = table[crc ^ w]: the byte step applied to w's high byte, then its low byte.
    """
    table = array("H")
    for high in range(256):
        after_high = byte_table[high]
        shifted, index = (after_high << 8) & CRC_MASK, after_high >> 8
        table.extend([shifted ^ byte_table[index ^ low] for low in range(256)])
    return table


_CRC_BYTE_TABLE = _crc_byte_table()
_CRC_WORD_TABLE = _crc_word_table(_CRC_BYTE_TABLE)


def crc16(data: Sequence[int], crc: int = 0) -> int:
    """CRC-16/UMTS of ``data`` (bytes or a list of byte values), continuing from ``crc`` (0 starts a packet).

    Two bytes per table lookup, which halves the Python work on the bus's hot path.
    """
    pairs = iter(data)
    for high, low in zip(pairs, pairs, strict=False):  # an odd last byte is left in ``pairs``
        crc = _CRC_WORD_TABLE[crc ^ (high << 8 | low)]
    if len(data) % 2:
        crc = ((crc << 8) & CRC_MASK) ^ _CRC_BYTE_TABLE[(crc >> 8) ^ data[-1]]
    return crc


def stuff(body: bytes | bytearray) -> bytes:
    """``body`` (INST..params) with an ``FD`` inserted after every ``FF FF FD``."""
    if HEADER not in body:
        return bytes(body)
    out = bytearray()
    for i, byte in enumerate(body):
        out.append(byte)
        if byte == STUFFING_BYTE and i >= 2 and body[i - 1] == 0xFF and body[i - 2] == 0xFF:
            out.append(STUFFING_BYTE)
    return bytes(out)


def unstuff(body: bytes | bytearray) -> bytes:
    """``body`` with every ``FF FF FD FD`` turned back into ``FF FF FD``.

    An unstuffed ``FF FF FD xx`` (xx ≠ FD), as the Python SDK transmits, is kept as data.
    """
    stuffed = HEADER + bytes([STUFFING_BYTE])
    if stuffed not in body:
        return bytes(body)
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        # After FF FF FD, a following FD is the stuffing and is dropped.
        if i >= 2 and body[i - 2 : i + 2] == stuffed:
            i += 1
        i += 1
    return bytes(out)


def _frame(dxl_id: int, body: bytes) -> bytes:
    """A whole packet: prefix, ID, LEN, ``body`` (already stuffed if needed) and CRC."""
    length = len(body) + CRC_SIZE
    if length > MAX_LENGTH:
        raise ValueError(f"packet LEN {length} exceeds the limit {MAX_LENGTH}")
    packet = PREFIX + bytes([dxl_id]) + length.to_bytes(2, "little") + body
    return packet + crc16(packet).to_bytes(2, "little")


def build_instruction(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """The wire bytes of an instruction packet, stuffed as the protocol says."""
    return _frame(dxl_id, stuff(bytes([instruction]) + bytes(params)))


def build_status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """The wire bytes of a normal (stuffed) status packet."""
    return _frame(dxl_id, stuff(bytes([STATUS, error]) + bytes(params)))


class FastSlot(NamedTuple):
    """One servo's part of a Fast Sync/Bulk Read reply (a tuple: made for every servo of every fast read)."""

    error: int
    dxl_id: int
    data: bytes


def fast_reply_length(data_sizes: Iterable[int]) -> int:
    """LEN of a fast reply whose slots carry ``data_sizes`` bytes: INST + Σ(ERR, ID, data, CRC)."""
    return 1 + sum(size + 4 for size in data_sizes)


def build_fast_reply(slots: Sequence[FastSlot], length: int | None = None) -> bytes:
    """The wire bytes of a Fast Sync/Bulk Read reply (ID 0xFE, never stuffed).

    Each slot ends with the running CRC of all bytes before it, so the last slot's CRC is also
    the whole packet's. ``length`` overrides LEN, for a reply whose later slots never arrive.
    """
    if length is None:
        length = fast_reply_length(len(s.data) for s in slots)
    packet = bytearray(PREFIX + bytes([BROADCAST_ID]) + length.to_bytes(2, "little") + bytes([STATUS]))
    crc = 0
    covered = 0  # bytes of ``packet`` already in ``crc``
    for slot in slots:
        packet += bytes([slot.error, slot.dxl_id]) + slot.data
        crc = crc16(packet[covered:], crc)
        covered = len(packet)
        packet += crc.to_bytes(2, "little")
    return bytes(packet)
