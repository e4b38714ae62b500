"""The thin, patched layer over dynamixel-sdk 4.1.0: one owner per port, computed timeouts, no stuck state.

What it fixes in the SDK:
- packet timeouts: the SDK adds a hard-coded 2 × 16 ms latency to every timeout, so a missing
  servo costs ~34 ms; here the timeout is the wire time of the reply plus the adapter's real
  latency (``Timing``) and a small margin;
- busy-polling: with ``timeout=0`` the SDK spins a core while it waits; here a read with
  nothing to read sleeps in ``select`` until data or the packet deadline, polling only
  briefly around the time the reply is due;
- ``is_using``: left True when an exception escapes mid-packet, which makes every later call
  fail with "port is in use"; here it is reset after every call;
- transmit stuffing: ``txPacket`` drops ``addStuffing``'s result; here the stuffed packet is sent;
- reads: the reply's length is checked against the request, and the error byte is checked
  before any data is decoded (the SDK hands back the CRC as "data" for an error reply);
- group reads: the per-servo error byte (alert bit) that GroupSyncRead throws away is kept;
- the port is opened exclusively (flock), so a second armd on the same adapter is refused.

Every call takes the link's lock: all bus access goes through one owner, whichever thread calls.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import select
import termios
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TypeVar

import serial
from dynamixel_sdk import (
    BROADCAST_ID,
    COMM_RX_CORRUPT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
    PortHandler,
    Protocol2PacketHandler,
)
from dynamixel_sdk.protocol2_packet_handler import (
    PKT_ERROR,
    PKT_ID,
    PKT_INSTRUCTION,
    PKT_LENGTH_H,
    PKT_LENGTH_L,
    PKT_PARAMETER0,
    TXPACKET_MAX_LEN,
)

from armd.dynamixel.control_table import RETURN_DELAY_UNIT_S
from armd.dynamixel.protocol import CRC_SIZE, build_instruction, crc16, fast_reply_length
from armd.hal.bus_errors import (
    ERROR_NUMBER_MASK,
    BusFault,
    CorruptReply,
    PortBusyError,
    PortError,
    PortLostError,
    PortMissingError,
    PortPermissionError,
    ServoErrorReply,
    ServoTimeout,
    classify,
)

T = TypeVar("T")

PACKET_PREFIX_SIZE = PKT_LENGTH_H + 1
"""Header, reserved, id and the two LEN bytes: the bytes LEN does not count."""
STATUS_OVERHEAD = 4
"""LEN of a status packet minus its parameters: INST, ERR and the two CRC bytes."""
FAST_SLOT_OVERHEAD = 4
"""Bytes of a fast sync read slot besides its data: ERR, ID and the running CRC."""
BITS_PER_BYTE = 10
"""8 data bits, one start and one stop bit."""
MS_PER_S = 1000.0
SDK_BAUD_MAX = 4_000_000
"""The fastest rate dynamixel-sdk 4.1.0 opens (its getCFlagBaud stops there)."""
USB_LATENCY_SYSFS = "/sys/bus/usb-serial/devices/{name}/latency_timer"
SLOW_LATENCY_MS = 2
"""A latency timer above this many ms is reported as a problem (the FTDI default is 16)."""
DEVICE_GONE = (OSError, serial.SerialException, termios.error)
"""What pyserial raises when the adapter vanishes (termios.error from tcflush is none of the others)."""
FACTORY_RETURN_DELAY_S = 250 * RETURN_DELAY_UNIT_S
"""Return Delay Time of a servo fresh from the factory (500 µs), assumed until the real one is known."""


@dataclass(frozen=True)
class Timing:
    """How long to wait for replies and how often to retry.

    Packet timeout = wire time of the instruction bytes not yet sent + wire time of the expected
    reply + 2 × ``latency_s`` (USB adapter) + the servos' Return Delay Time once per expected
    reply + ``margin_s`` (servo turnaround, host scheduling). ``retries`` bounds the extra attempts
    of a unicast read or write; ``startup_retries`` those of start-up's pings and configuration
    reads, where a transient miss (a USB hiccup, a busy host) must not refuse the whole arm, and
    ``startup_patience_s`` is how long start-up keeps retrying after those are spent (a busy host
    can leave replies late for longer than a few attempts last; see ``retry_for_s``, the time
    every retried exchange is given, 0 outside start-up);
    ``quiet_s`` is the silence that ends the draining of stray bytes
    after a failure. ``poll_s``: from this long before a reply is due until this long after,
    the HAL polls the port instead of sleeping (see ``ArmdPortHandler.readPort``).
    """

    margin_s: float = 0.004
    latency_s: float = 0.0
    retries: int = 2
    startup_retries: int = 5
    startup_patience_s: float = 1.0
    retry_for_s: float = 0.0
    quiet_s: float = 0.002
    drain_max_s: float = 0.05
    poll_s: float = 0.0003


@dataclass(frozen=True)
class Reply:
    """A good status packet: its data and its error byte (only the alert bit may be set)."""

    data: bytes
    error: int


@dataclass(frozen=True)
class SlotResult:
    """One servo's share of a group read: its data and error byte, or the fault that lost it."""

    data: bytes | None
    error: int = 0
    fault: BusFault | None = None

    @property
    def ok(self) -> bool:
        """Whether the slot holds data (its error byte may still carry the alert bit)."""
        return self.fault is None and self.data is not None


def usb_latency_ms(port_name: str) -> int | None:
    """The FTDI latency timer [ms] of a ttyUSB device from sysfs, or None where there is none."""
    name = Path(os.path.realpath(port_name)).name
    try:
        return int(Path(USB_LATENCY_SYSFS.format(name=name)).read_text().strip())
    except (OSError, ValueError):
        return None


def latency_advice(port_name: str, latency_ms: int) -> str:
    """The sentence that explains a slow USB latency timer and the udev fix."""
    name = Path(os.path.realpath(port_name)).name
    return (
        f"{port_name}: the USB latency timer is {latency_ms} ms, so every read waits that long; "
        f"set it to 1 ms: `echo 1 | sudo tee /sys/bus/usb-serial/devices/{name}/latency_timer`, "
        'or permanently with a udev rule: ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", '
        'ATTR{latency_timer}="1"'
    )


class ArmdPortHandler(PortHandler):
    """PortHandler opened exclusively, with computed packet timeouts, a monotonic clock and timed waits.

    It keeps its own estimate of the bus: ``wire_free_s``, when the bytes written so far will
    have left the adapter, and ``reply_due_s``, when the awaited reply's last byte should be
    back (both on the monotonic clock, in seconds).
    """

    is_open: bool
    """Set by the SDK's PortHandler; declared here for the type checker."""

    def __init__(self, port_name: str, timing: Timing) -> None:
        super().__init__(port_name)
        self.timing = timing
        self.replies = 1
        self.return_delay_s = FACTORY_RETURN_DELAY_S
        self.byte_time_s = 0.0
        self.wire_free_s = 0.0
        self.reply_due_s = -math.inf

    def setupPort(self, cflag_baud: int) -> bool:
        """Open the device exclusively; a PortError that says what to do when it cannot be opened."""
        if self.is_open:
            self.closePort()
        try:
            self.ser = serial.Serial(
                port=self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS, timeout=0, exclusive=True
            )
        except serial.SerialException as exc:
            raise port_open_error(self.port_name, exc) from exc
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = MS_PER_S / self.baudrate * BITS_PER_BYTE
        self.byte_time_s = BITS_PER_BYTE / self.baudrate
        return True

    def closePort(self) -> None:
        """Close the device if open (safe to call twice)."""
        if self.ser is not None:
            self.ser.close()
        self.is_open = False

    def setPacketTimeout(self, packet_length: int) -> None:
        """Deadline for ``packet_length`` reply bytes: the instruction bytes still on the wire, the
        reply's wire time, latency, return delays and margin.

        The SDK calls this once the instruction is written, but writing only queues it: at a low
        baud rate its bytes take longer to leave the adapter than the reply takes to come back,
        so the deadline counts from when the wire is free, not from the write.
        """
        self.packet_start_time = self.getCurrentTime()
        sending_ms = max(0.0, self.wire_free_s * MS_PER_S - self.packet_start_time)
        self.packet_timeout = sending_ms + self.tx_time_per_byte * packet_length + self._overhead_ms()
        self.reply_due_s = (max(self.packet_start_time / MS_PER_S, self.wire_free_s) + self.timing.latency_s
                            + self.replies * self.return_delay_s + packet_length * self.byte_time_s)

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """As the SDK: an explicit deadline in ms (broadcast ping uses it); no reply time is estimated."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = msec
        self.reply_due_s = -math.inf

    def writePort(self, packet: bytes | list[int]) -> int:
        """Write ``packet`` and advance ``wire_free_s`` by its time on the wire."""
        written = int(super().writePort(packet))
        self.wire_free_s = max(time.monotonic(), self.wire_free_s) + written * self.byte_time_s
        return written

    def getCurrentTime(self) -> float:
        """Milliseconds on the monotonic clock (the SDK uses wall-clock time, which can jump)."""
        return time.monotonic() * MS_PER_S

    def readPort(self, length: int) -> bytes:
        """Up to ``length`` bytes; when none are waiting, wait until some arrive or the deadline passes.

        The wait sleeps in ``select``, except within ``timing.poll_s`` of the time the reply is
        due, where it polls: a process woken from sleep by the reply starts late and then runs
        slowly for a while. Polling only near the due time keeps part of the gain of polling
        throughout for a fraction of its CPU (README, Benchmarks, has the measured figures).
        """
        data = self.ser.read(length)
        if data:
            return data
        fd = self.ser.fileno()
        deadline = (self.packet_start_time + self.packet_timeout) / MS_PER_S
        poll_from = self.reply_due_s - self.timing.poll_s
        poll_until = self.reply_due_s + self.timing.poll_s
        while (now := time.monotonic()) < deadline:
            if poll_from <= now < poll_until:
                timeout = 0.0
            else:
                timeout = min(poll_from if now < poll_from else deadline, deadline) - now
            if select.select([fd], [], [], timeout)[0]:
                return self.ser.read(length)
        return b""

    def _overhead_ms(self) -> float:
        """Latency, margin, and the servos' Return Delay Time once per expected reply."""
        delay = self.replies * self.return_delay_s
        return (2.0 * self.timing.latency_s + self.timing.margin_s + delay) * MS_PER_S


def port_open_error(port_name: str, exc: serial.SerialException) -> Exception:
    """The PortError for a failed open: missing device, permission (dialout) or held by another process."""
    code = getattr(exc, "errno", None)
    if code == errno.ENOENT:
        return PortMissingError(f"{port_name} does not exist: is the USB adapter plugged in? (`ls /dev/ttyUSB*`)")
    if code == errno.EACCES:
        return PortPermissionError(
            f"permission denied on {port_name}: add yourself to its group (usually dialout): "
            "`sudo usermod -aG dialout $USER`, then log out and back in"
        )
    if code in (errno.EWOULDBLOCK, errno.EAGAIN) or "exclusively lock" in str(exc):
        return PortBusyError(
            f"{port_name} is in use by another program (another armd, Dynamixel Wizard?); only one may own the bus"
        )
    return PortLostError(f"cannot open {port_name}: {exc}")


class ArmdPacketHandler(Protocol2PacketHandler):
    """Protocol2PacketHandler whose transmit really stuffs, and whose reads check length and error first."""

    def updateCRC(self, crc_accum: int, data_blk_ptr: list[int], data_blk_size: int) -> int:
        """The SDK's CRC-16, by the codec armd shares with its simulator (the SDK rebuilds its table per call)."""
        return crc16(data_blk_ptr[:data_blk_size], crc_accum)

    def txPacket(self, port: PortHandler, txpacket: list[int]) -> int:
        """Send ``txpacket`` stuffed (the SDK computes the stuffing, then drops it), encoded by armd's codec."""
        if port.is_using:
            return super().txPacket(port, txpacket)  # reports COMM_PORT_BUSY as the SDK does
        total = (txpacket[PKT_LENGTH_L] | txpacket[PKT_LENGTH_H] << 8) + PACKET_PREFIX_SIZE
        if total > TXPACKET_MAX_LEN:
            return COMM_TX_ERROR
        port.is_using = True
        try:
            packet = build_instruction(txpacket[PKT_ID], txpacket[PKT_INSTRUCTION],
                                       bytes(txpacket[PKT_PARAMETER0 : total - CRC_SIZE]))
        except ValueError:  # stuffing took LEN over the protocol's limit
            packet = b""
        if not packet or len(packet) > TXPACKET_MAX_LEN:  # stuffing made it too long
            port.is_using = False
            return COMM_TX_ERROR
        port.clearPort()
        if port.writePort(packet) != len(packet):
            port.is_using = False
            return COMM_TX_FAIL
        return COMM_SUCCESS

    def readRx(self, port: PortHandler, dxl_id: int, length: int) -> tuple[list[int], int, int]:
        """The reply of ``dxl_id``: (data, result, error); a reply of the wrong length is corrupt."""
        while True:
            rxpacket, result = self.rxPacket(port, False)
            if result != COMM_SUCCESS or rxpacket[PKT_ID] == dxl_id:
                break
        if result != COMM_SUCCESS:
            return [], result, 0
        error = rxpacket[PKT_ERROR]
        params = (rxpacket[PKT_LENGTH_L] | rxpacket[PKT_LENGTH_H] << 8) - STATUS_OVERHEAD
        if error & ERROR_NUMBER_MASK:
            return [], COMM_SUCCESS, error
        if params != length:
            return [], COMM_RX_CORRUPT, error
        return rxpacket[PKT_PARAMETER0 + 1 : PKT_PARAMETER0 + 1 + length], COMM_SUCCESS, error

    def readTxRx(self, port: PortHandler, dxl_id: int, address: int, length: int) -> tuple[list[int], int, int]:
        """Read ``length`` bytes at ``address`` of ``dxl_id`` with the checks of ``readRx``."""
        result = self.readTx(port, dxl_id, address, length)
        if result != COMM_SUCCESS:
            return [], result, 0
        return self.readRx(port, dxl_id, length)


class SdkLink:
    """The one owner of one serial port: locked, retried, classified access to the servos on it."""

    def __init__(self, port_name: str, baudrate: int, timing: Timing | None = None) -> None:
        self.port_name = port_name
        self.baudrate = baudrate
        self.timing = timing or Timing()
        self.port = ArmdPortHandler(port_name, self.timing)
        self.packet = ArmdPacketHandler()
        self.lock = threading.RLock()
        self.lost = False
        self.reconnects = 0

    # --- port ---

    def open(self) -> None:
        """Open the port at the link's baud rate (exclusive); a PortError says why it cannot."""
        with self.lock:
            self.port.baudrate = self.baudrate
            if not self.port.setBaudRate(self.baudrate):
                raise PortError(
                    f"{self.port_name}: baud rate {self.baudrate} is not supported by dynamixel-sdk "
                    f"(it opens 9600 .. {SDK_BAUD_MAX} only); choose another"
                )
            self.lost = False

    @contextlib.contextmanager
    def patient(self) -> Iterator[None]:
        """Inside the block, unicast exchanges are retried ``timing.startup_retries`` times and for at
        least ``timing.startup_patience_s`` (start-up)."""
        with self.lock:
            everyday = self.timing
            self.timing = replace(everyday, retries=everyday.startup_retries, retry_for_s=everyday.startup_patience_s)
            try:
                yield
            finally:
                self.timing = everyday

    def use_latency(self, latency_s: float) -> None:
        """Count the adapter's measured latency timer in every packet timeout (unless the caller set one)."""
        if self.timing.latency_s == 0.0:
            self.timing = replace(self.timing, latency_s=latency_s)
            self.port.timing = self.timing

    def use_return_delay(self, seconds: float) -> None:
        """The longest Return Delay Time among the servos, counted once per reply in packet timeouts."""
        self.port.return_delay_s = seconds

    def close(self) -> None:
        """Close the port (idempotent)."""
        with self.lock:
            self.port.closePort()
            self.port.is_using = False

    @property
    def is_open(self) -> bool:
        """Whether the port is open."""
        return bool(self.port.is_open)

    def set_baudrate(self, baudrate: int) -> None:
        """Switch the host side to ``baudrate`` (scan at several rates)."""
        with self.lock:
            self.baudrate = baudrate
            self.open()

    # --- unicast ---

    def ping(self, dxl_id: int, retries: int | None = None) -> int:
        """The Model Number of ``dxl_id``; ServoTimeout etc. when it does not answer."""

        def attempt() -> int:
            model, result, error = self.packet.ping(self.port, dxl_id)
            self._raise_for(result, error, dxl_id, "answering a ping")
            return int(model)

        return self._retry(attempt, retries)

    def read(self, dxl_id: int, address: int, size: int, doing: str, retries: int | None = None) -> Reply:
        """``size`` bytes at ``address`` of ``dxl_id`` (retried on timeout or corruption)."""

        def attempt() -> Reply:
            data, result, error = self.packet.readTxRx(self.port, dxl_id, address, size)
            self._raise_for(result, error, dxl_id, doing)
            return Reply(bytes(data), error)

        return self._retry(attempt, retries)

    def write(self, dxl_id: int, address: int, data: bytes, doing: str, retries: int | None = None) -> int:
        """Write ``data`` at ``address`` of ``dxl_id`` and wait for its status; returns the error byte."""

        def attempt() -> int:
            result, error = self.packet.writeTxRx(self.port, dxl_id, address, len(data), list(data))
            self._raise_for(result, error, dxl_id, doing)
            return int(error)

        return self._retry(attempt, retries)

    def write_no_reply(self, dxl_id: int, address: int, data: bytes) -> None:
        """Write ``data`` at ``address`` of ``dxl_id`` without waiting for a status (call ``drain`` after)."""

        def attempt() -> None:
            result = self.packet.writeTxOnly(self.port, dxl_id, address, len(data), list(data))
            self._raise_for(result, 0, dxl_id, "sending a write")

        self._call(attempt)

    def drain(self) -> None:
        """Discard replies nobody waits for (after ``write_no_reply``)."""
        with self.lock:
            self._drain()

    def reboot(self, dxl_id: int) -> None:
        """Send Reboot to ``dxl_id`` and wait for its acknowledgement."""

        def attempt() -> None:
            result, error = self.packet.reboot(self.port, dxl_id)
            self._raise_for(result, error, dxl_id, "rebooting")

        self._retry(attempt, None)

    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """Every servo that answers a broadcast ping: id → (model number, firmware version)."""

        def attempt() -> dict[int, tuple[int, int]]:
            found, _result = self.packet.broadcastPing(self.port)
            return {int(i): (int(m), int(fw)) for i, (m, fw) in found.items()}

        return self._call(attempt)

    # --- group ---

    def sync_write(self, address: int, size: int, items: dict[int, bytes]) -> None:
        """One Sync Write of ``size`` bytes at ``address`` to each id of ``items`` (no replies)."""
        param: list[int] = []
        for dxl_id, data in items.items():
            if len(data) != size:
                raise ValueError(f"sync write to servo {dxl_id}: {len(data)} bytes, expected {size}")
            param.append(dxl_id)
            param.extend(data)

        def attempt() -> None:
            result = self.packet.syncWriteTxOnly(self.port, address, size, param, len(param))
            self._raise_for(result, 0, None, "sending a sync write")

        self._call(attempt)

    def sync_read(self, address: int, size: int, ids: Iterable[int], fast: bool) -> dict[int, SlotResult]:
        """One (fast) Sync Read; every id gets a SlotResult, failed ones carry their fault.

        A fast read is one combined reply, so any failure fails every slot. A plain read is a
        chain of replies: the ones before the failing servo are kept, the failing one gets its
        fault, the later ones are lost (their replies were consumed looking for it) and come
        back with ``data=None`` and no fault, for the caller to re-read one by one.
        """
        id_list = list(ids)

        def attempt() -> dict[int, SlotResult]:
            self.port.replies = len(id_list)
            try:
                if fast:
                    return self._fast_sync_read(address, size, id_list)
                return self._plain_sync_read(address, size, id_list)
            finally:
                self.port.replies = 1

        return self._call(attempt)

    def _fast_sync_read(self, address: int, size: int, ids: list[int]) -> dict[int, SlotResult]:
        """One Fast Sync Read: every slot, or the same fault for all of them."""
        doing = f"a fast sync read of {size} bytes at {address}"
        result = self.packet.syncReadTx(self.port, address, size, ids, len(ids), True)
        if result == COMM_SUCCESS:
            length = (size + FAST_SLOT_OVERHEAD) * len(ids)
            # syncReadTx timed a plain sync read's replies; the combined reply is shorter, and its
            # exact length is what tells readPort when to start polling
            self.port.setPacketTimeout(PACKET_PREFIX_SIZE + fast_reply_length([size] * len(ids)))
            raw, result, _error = self.packet.fastSyncReadRx(self.port, BROADCAST_ID, length)
        fault = classify(result, 0, None, doing)
        if fault is None:
            slots = self._parse_fast_slots(bytes(raw), size, ids, doing)
            if slots is not None:
                return slots
            fault = CorruptReply(None, f"the combined reply to {doing} did not hold the servos asked for")
        self._drain()
        return {dxl_id: SlotResult(None, 0, fault) for dxl_id in ids}

    @staticmethod
    def _parse_fast_slots(raw: bytes, size: int, ids: list[int], doing: str) -> dict[int, SlotResult] | None:
        """The slots of a fast sync read reply (ERR, ID, data, CRC each), or None if malformed."""
        stride = size + FAST_SLOT_OVERHEAD
        if len(raw) != stride * len(ids):
            return None
        slots: dict[int, SlotResult] = {}
        for index, expected in enumerate(ids):
            start = index * stride
            error, dxl_id = raw[start], raw[start + 1]
            if dxl_id != expected:
                return None
            fault = classify(COMM_SUCCESS, error, dxl_id, doing)
            data = None if fault else raw[start + 2 : start + 2 + size]
            slots[dxl_id] = SlotResult(data, error, fault)
        return slots

    def _plain_sync_read(self, address: int, size: int, ids: list[int]) -> dict[int, SlotResult]:
        """One Sync Read: replies up to the first servo that fails (see ``sync_read``)."""
        doing = f"a sync read of {size} bytes at {address}"
        slots: dict[int, SlotResult] = {}
        result = self.packet.syncReadTx(self.port, address, size, ids, len(ids), False)
        failed = classify(result, 0, None, doing)
        if failed is not None:
            self._drain()
            return {dxl_id: SlotResult(None, 0, failed) for dxl_id in ids}
        for dxl_id in ids:
            if failed is not None:
                slots[dxl_id] = SlotResult(None)
                continue
            data, result, error = self.packet.readRx(self.port, dxl_id, size)
            fault = classify(result, error, dxl_id, doing)
            slots[dxl_id] = SlotResult(None if fault else bytes(data), error, fault)
            if fault is not None and result != COMM_SUCCESS:
                failed = fault
        if failed is not None:
            self._drain()
        return slots

    # --- plumbing ---

    def _raise_for(self, result: int, error: int, dxl_id: int | None, doing: str) -> None:
        """Raise the classified fault of (result, error), draining stray bytes unless the servo answered."""
        fault = classify(result, error, dxl_id, doing)
        if fault is not None:
            if not isinstance(fault, ServoErrorReply):
                self._drain()
            raise fault

    def _retry(self, attempt: Callable[[], T], retries: int | None) -> T:
        """Run ``attempt`` under the lock, again on timeout or corruption: 1 + retries times, and then
        on until ``timing.retry_for_s`` has passed since the first attempt. An explicit ``retries``
        (a scan, a reboot's wait) is a count alone."""
        spare = self.timing.retries if retries is None else retries
        give_up_at = time.monotonic() + (self.timing.retry_for_s if retries is None else 0.0)
        while True:
            try:
                return self._call(attempt)
            except (ServoTimeout, CorruptReply):
                if spare <= 0 and time.monotonic() >= give_up_at:
                    raise
                spare -= 1

    def _call(self, attempt: Callable[[], T]) -> T:
        """Run one SDK exchange under the lock; never leave the port "in use"; detect a lost adapter."""
        with self.lock:
            if self.lost:
                self._reopen()
            try:
                return attempt()
            except DEVICE_GONE as exc:
                self.lost = True
                self.port.closePort()
                raise PortLostError(
                    f"lost {self.port_name} ({exc}); it is reopened when the adapter is back"
                ) from exc
            finally:
                self.port.is_using = False

    def _reopen(self) -> None:
        """Reopen a port lost earlier (the adapter came back); PortLostError while it is still gone."""
        try:
            self.open()
        except (PortLostError, PortMissingError, PortBusyError, PortPermissionError) as exc:
            raise PortLostError(f"{self.port_name} is still unavailable: {exc}") from exc
        self.reconnects += 1

    def _drain(self) -> None:
        """After a failed exchange, discard stray bytes until the line has been quiet for ``quiet_s``."""
        ser = self.port.ser
        deadline = time.monotonic() + self.timing.drain_max_s
        try:
            while time.monotonic() < deadline:
                ready, _, _ = select.select([ser.fileno()], [], [], self.timing.quiet_s)
                if not ready:
                    return
                ser.read(ser.in_waiting or 1)
        except (*DEVICE_GONE, ValueError):
            return
