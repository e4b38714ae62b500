"""Device-side Protocol 2.0 framing: turn the host's byte stream into instruction packets.

A servo frames a packet by its LEN field, checks the CRC over the bytes as received, then
removes byte stuffing; an unstuffed ``FF FF FD xx`` (what the Python SDK actually transmits) is
therefore plain data. Garbage, bad headers, impossible LEN values and packets whose CRC fails
are skipped one byte at a time, so the reader resynchronises on the next header even when it
lies inside the rejected bytes. A packet left incomplete for longer than the inter-byte timeout
is abandoned the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

from armd.dynamixel.protocol import (
    CRC_SIZE,
    HEADER,
    ID_INDEX,
    INSTRUCTION_INDEX,
    LENGTH_INDEX,
    MAX_LENGTH,
    MIN_LENGTH,
    PREFIX_SIZE,
    RESERVED,
    STATUS,
    crc16,
    unstuff,
)

BYTE_TIMEOUT_S = 0.0015
"""A gap longer than this inside a packet makes a servo drop it (e-Manual "Byte to Byte Time")."""
KNOWN_PACKETS = 64
"""How many distinct well-formed packets the reader remembers: a host repeats the same few
(a sync read's bytes are the same every cycle), and the same bytes always frame the same way."""


@dataclass(frozen=True)
class InstructionPacket:
    """A well-formed instruction packet: target ID, instruction code, unstuffed params."""

    dxl_id: int
    instruction: int
    params: bytes
    wire_size: int


@dataclass(frozen=True)
class CorruptPacket:
    """A complete frame whose CRC did not match; the ID and instruction bytes as received."""

    dxl_id: int
    instruction: int
    wire_size: int


Frame = InstructionPacket | CorruptPacket


class InstructionReader:
    """Incremental parser of the host-to-servo byte stream; never raises on any input."""

    def __init__(self, byte_timeout: float = BYTE_TIMEOUT_S) -> None:
        self._buffer = bytearray()
        self._byte_timeout = byte_timeout
        self._last_byte_at: float | None = None
        self._known: dict[bytes, InstructionPacket] = {}
        """Packet bytes -> the frame they made, for packets seen before (their CRC is already checked)."""

    def feed(self, data: bytes, now: float) -> list[Frame]:
        """Take bytes received at time ``now`` [s]; return the frames they complete."""
        if not self._buffer and (known := self._known.get(data)) is not None:
            self._last_byte_at = now
            return [known]  # one whole packet seen before, nothing pending: it frames as it did then
        frames = self.expire(now)
        self._buffer += data
        if data:
            self._last_byte_at = now
        return frames + self._parse()

    def expire(self, now: float) -> list[Frame]:
        """Abandon a partial packet older than the inter-byte timeout; return frames found after.

        Resynchronising inside the abandoned bytes may find another partial packet; its bytes are
        just as old, so it is abandoned too, until no stale partial packet is left.
        """
        frames: list[Frame] = []
        while (deadline := self.deadline()) is not None and now > deadline:
            del self._buffer[:1]
            frames += self._parse()
        return frames

    def deadline(self) -> float | None:
        """When the partial packet in the buffer times out, or None if nothing is pending."""
        if not self._buffer.startswith(HEADER) or self._last_byte_at is None:
            return None
        return self._last_byte_at + self._byte_timeout

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a packet."""
        return len(self._buffer)

    def _parse(self) -> list[Frame]:
        """Extract every complete frame at the front of the buffer, dropping garbage."""
        frames: list[Frame] = []
        buf = self._buffer
        while True:
            start = buf.find(HEADER)
            if start < 0:
                self._keep_header_prefix()
                return frames
            del buf[:start]
            if len(buf) < PREFIX_SIZE:
                return frames
            length = buf[LENGTH_INDEX] | (buf[LENGTH_INDEX + 1] << 8)
            if buf[3] != RESERVED or not MIN_LENGTH <= length <= MAX_LENGTH:
                del buf[:1]
                continue
            total = PREFIX_SIZE + length
            if len(buf) < total:
                return frames
            packet = bytes(buf[:total])
            known = self._known.get(packet)
            if known is not None:
                del buf[:total]
                frames.append(known)
                continue
            received_crc = packet[-2] | (packet[-1] << 8)
            if crc16(packet[:-CRC_SIZE]) != received_crc:
                frames.append(CorruptPacket(packet[ID_INDEX], packet[INSTRUCTION_INDEX], total))
                del buf[:1]
                continue
            del buf[:total]
            if packet[INSTRUCTION_INDEX] == STATUS:
                continue
            body = unstuff(packet[INSTRUCTION_INDEX:-CRC_SIZE])
            frame = InstructionPacket(packet[ID_INDEX], body[0], body[1:], total)
            self._remember(packet, frame)
            frames.append(frame)

    def _remember(self, packet: bytes, frame: InstructionPacket) -> None:
        """Keep ``frame`` as what ``packet`` makes (the memory is emptied when full: hosts repeat a few packets)."""
        if len(self._known) >= KNOWN_PACKETS:
            self._known.clear()
        self._known[packet] = frame

    def _keep_header_prefix(self) -> None:
        """With no header in the buffer, keep only a trailing FF or FF FF that may start one."""
        buf = self._buffer
        keep = 0
        if buf.endswith(HEADER[:2]):
            keep = 2
        elif buf.endswith(HEADER[:1]):
            keep = 1
        del buf[: len(buf) - keep]

