"""The simulated bus: routes instruction packets to servos and builds their status packets.

This layer has no I/O; ``armd.sim.transport`` feeds it frames and writes out the replies it
yields (``replies_to``), in order, each after its servo's Return Delay Time (and wire time, when
emulated), then calls ``catch_up`` for the physics.

Timing: a frame is executed at the last physics tick when that is at most ``FRESH_S`` (1 ms, one
integration step) old, else the physics is brought up to date first. So Present values may lag
the frame by up to 1 ms, and a goal it writes acts from that tick, as a servo's firmware samples
and applies on its control period; a goal written is visible at once in Goal Position, Moving and
Moving Status. With a stepped clock nothing lags: the clock only moves through ``advance``.

Rules followed:
- Unicast to ID n: the servo whose ID is n executes and replies as its Status Return Level
  allows (0: ping only, 1: ping and reads, 2: everything); servos whose Secondary ID is n
  execute the same instruction silently (shadow servos), in a sync or bulk write too.
- Secondary ID (e-Manual, Secondary ID): the ID outranks it; the EEPROM area cannot be changed
  through it (a write or Reg Write touching EEPROM is refused with Access Error, silently, and
  changes nothing), the RAM area can. Where the e-Manual is silent, what follows from that rule:
  Factory Reset rewrites EEPROM, so a shadow ignores one addressed to its Secondary ID; Reboot and
  Clear change no EEPROM, so a shadow obeys them.
- Broadcast (0xFE): every servo executes; only Ping, Sync/Bulk Read and their fast variants
  produce replies (ping: one per servo, by ascending ID). Broadcast Factory Reset with 0xFF
  is refused.
- Sync/Bulk Read reply per listed ID in the instruction's order; fast variants return one
  combined, unstuffed packet with running CRCs. A missing servo in a fast read cuts the packet
  short there (``fast_read_gap="truncate"``, the default) or is left out of it (``"omit"``).
- A packet with a bad CRC is ignored, or answered with CRC Error by the addressed servo when
  ``reply_to_crc_error`` is set (the e-Manual does not say which real firmware does).
- Servos whose Baud Rate register does not match the bus's baud rate hear only noise.
"""

from __future__ import annotations

import math
import random
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

from armd.dynamixel.protocol import (
    BROADCAST_ID,
    CLEAR_MULTI_TURN,
    CRC_SIZE,
    ErrorNumber,
    FactoryResetOption,
    FastSlot,
    Instruction,
    build_fast_reply,
    build_status,
    fast_reply_length,
)
from armd.sim.clock import SimClock
from armd.sim.codec import CorruptPacket, Frame, InstructionPacket
from armd.sim.injection import ALL, FaultCommand, ServoFaults, apply_fault, hardware_error_bits
from armd.sim.reply_memo import ReplyMemo
from armd.sim.servo import MAX_SUBSTEP_S, SimServo

if TYPE_CHECKING:
    from armd.sim.load import ArmLoad

LEVEL_PING_ONLY, LEVEL_READS, LEVEL_ALL = 0, 1, 2
READ_INSTRUCTIONS = frozenset({
    Instruction.READ, Instruction.SYNC_READ, Instruction.FAST_SYNC_READ,
    Instruction.BULK_READ, Instruction.FAST_BULK_READ,
})
ADDRESS_AND_LENGTH = 4
BULK_ENTRY = 5
FAST_READ_GAPS = ("truncate", "omit")
FRESH_S = MAX_SUBSTEP_S
"""How old the physics may be when a frame is executed [s of simulated time]: one integration step."""
KEPT_READS = 4
"""How many distinct read frames keep their replies (``ReplyMemo``): a host polls with one or two."""


class Reply(NamedTuple):
    """Bytes one servo (or a fast-read chain) puts on the bus, after ``delay`` s of silence (a tuple: one per reply)."""

    data: bytes
    delay: float
    late: float = 0.0


class _Deferred(NamedTuple):
    """A sync write of goal registers received but not yet applied: when it came, its entries, what it can change."""

    at: float
    entries: list[tuple[int, int, bytes]]
    """(id, address, data), as ``_sync_writes`` found them."""
    footprints: list[tuple[SimServo, tuple[int, ...]]]
    """Per servo, the addresses the write can change (``SimServo.goal_write_footprint``)."""


@dataclass
class BusOptions:
    """Behaviour the e-Manual leaves open, and the bus's baud rate."""

    baudrate: int = 1_000_000
    reply_to_crc_error: bool = False
    fast_read_gap: str = "truncate"
    fast_read_slot_delay: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        if self.fast_read_gap not in FAST_READ_GAPS:
            raise ValueError(f"fast_read_gap must be one of {FAST_READ_GAPS}, "
                             f"not {self.fast_read_gap!r}")


class SimBus:
    """A set of simulated servos sharing one half-duplex bus and one clock."""

    def __init__(self, servos: Iterable[SimServo], *, clock: SimClock | None = None,
                 options: BusOptions | None = None) -> None:
        self.servos = list(servos)
        self.clock = clock or SimClock()
        self.options = options or BusOptions()
        self.lock = threading.RLock()
        self._random = random.Random(self.options.seed)
        self.load: ArmLoad | None = None
        """The arm's load model, when the bus was built from an arm description."""
        self._listening_now: list[SimServo] = []
        self._by_id: dict[int, SimServo] = {}
        self._reached: dict[int, list[SimServo]] = {}
        self._kept: dict[InstructionPacket, ReplyMemo] = {}
        self._deferred: list[_Deferred] = []
        """Sync writes received but not yet applied (see ``replies_to``)."""
        self._deferred_anywhere: set[int] = set()
        """The addresses the deferred writes can change on any servo."""
        self._now = 0.0
        self._updated_at = -math.inf
        self._handlers: dict[int, Callable[[InstructionPacket], Iterable[Reply]]] = {
            Instruction.PING: self._ping,
            Instruction.READ: self._read,
            Instruction.WRITE: self._write,
            Instruction.REG_WRITE: self._reg_write,
            Instruction.ACTION: self._action,
            Instruction.FACTORY_RESET: self._factory_reset,
            Instruction.REBOOT: self._reboot,
            Instruction.CLEAR: self._clear,
            Instruction.SYNC_READ: self._sync_read,
            Instruction.FAST_SYNC_READ: self._sync_read,
            Instruction.SYNC_WRITE: self._sync_write,
            Instruction.BULK_READ: self._bulk_read,
            Instruction.FAST_BULK_READ: self._bulk_read,
            Instruction.BULK_WRITE: self._bulk_write,
        }

    # ----- public API ------------------------------------------------------------------------

    def servo(self, dxl_id: int) -> SimServo:
        """The servo whose ID register is ``dxl_id``, with every write received applied."""
        with self.lock:
            self.settle()
            for servo in self.servos:
                if servo.id == dxl_id:
                    return servo
        raise KeyError(f"no simulated servo with ID {dxl_id}")

    def settle(self) -> None:
        """Apply the sync writes ``replies_to`` deferred, with the effect of applying them in the order they arrived.

        Each is routed as it was when it arrived. Nothing else happened to the servos in between
        (anything else settles first), so a goal register's newest write that its servo accepts
        leaves the state the earlier ones would have been overwritten by: they are skipped, newest first.
        """
        with self.lock:
            if not self._deferred:
                return
            deferred, self._deferred = self._deferred, []
            self._deferred_anywhere.clear()
            self._route(deferred[-1].at)
            # who can hear only grows with time (a servo comes up): same at both ends, same for every frame
            reroute = len(deferred) > 1 and self._find_listening(deferred[0].at) != self._listening_now
            applied: set[tuple[SimServo, int]] = set()
            for write in reversed(deferred):
                if reroute:
                    self._route(write.at)
                for servo in self._listening():
                    servo.note_instruction(write.at)
                for dxl_id, address, data in reversed(write.entries):
                    for servo in self._addressed(dxl_id):
                        if (servo, address) not in applied and servo.write(
                                address, data, through_secondary=servo.id != dxl_id) == ErrorNumber.NONE:
                            applied.add((servo, address))

    def update(self) -> None:
        """Bring every servo's physics up to the clock's present time (deferred writes applied first)."""
        with self.lock:
            self.settle()
            now = self.clock.now()
            if self.load is not None:
                self.load.apply(now)
            for servo in self.servos:
                servo.advance(now)
            self._updated_at = now

    def physics_age(self) -> float:
        """How long ago the physics last ran [s of simulated time]."""
        return self.clock.now() - self._updated_at

    def catch_up(self) -> None:
        """``update``, then the Present registers of every servo: the work a frame may skip, done after its replies."""
        with self.lock:
            self.update()
            for servo in self.servos:
                servo.refresh()

    def advance(self, seconds: float) -> None:
        """Step a stepped clock by ``seconds`` and integrate the servos to the new time."""
        with self.lock:
            self.clock.advance(seconds)
            self.update()

    def prepare(self) -> None:
        """Rebuild the kept replies that no longer hold (the physics ran): the next identical read is answered at once.

        Reads change nothing but the Bus Watchdog's clock, which is fed only when a read arrives.
        """
        with self.lock:
            self.settle()
            if self._dropping():
                return
            now = self.clock.now()
            for frame, memo in list(self._kept.items()):
                if not memo.valid(self.servos, self.options, now):
                    self._route(now)
                    for _ in self._keep(frame, self._addressed(frame.dxl_id), now):
                        pass

    def inject(self, command: FaultCommand) -> None:
        """Switch on a fault for one servo (by ID) or for ``all``."""
        with self.lock:
            self.settle()
            for servo in self._targets(command.target):
                if command.kind == "hardware_error":
                    servo.raise_hardware_error(hardware_error_bits(command))
                else:
                    apply_fault(servo.faults, command)

    def clear_faults(self, target: int | str = ALL) -> None:
        """Remove injected faults (latched hardware errors stay until the servo reboots)."""
        with self.lock:
            self.settle()
            for servo in self._targets(target):
                servo.faults = ServoFaults()

    def handle(self, frame: Frame) -> list[Reply]:
        """Execute one frame from the host, every write applied; return the replies in bus order."""
        with self.lock:
            replies = [reply for burst in self.replies_to(frame) for reply in burst]
            self.settle()
        return replies

    def replies_to(self, frame: Frame) -> Iterator[list[Reply]]:
        """Execute one frame from the host, yielding its replies in bus order, in bursts: lists ready at once.

        The servos answer from their physics as of the last ``update`` when that is at most
        ``FRESH_S`` old, else the physics is brought up to date first: a frame is executed at the
        time of the last physics tick, as a servo's firmware samples and applies on its control
        period. The serving thread calls ``update`` once the replies are out, where it costs the
        host nothing. The frame must be consumed whole (the bus stays locked until then).

        What is not needed for a reply waits until the reply is out, invisibly to the host:
        - A read the host repeats is answered from the replies kept for it (``ReplyMemo``) when
          everything they were built from still holds: one burst, built before the frame came.
        - A sync write whose every entry is a goal register (``SimServo.goal_write_footprint``) is
          deferred: applied before any other frame, physics or call into the bus, except a read
          answered from kept replies that none of the deferred writes can change, which is answered
          first. A servo would answer that read the same either way.
        """
        with self.lock:
            now = self.clock.now()
            if now - self._updated_at > FRESH_S:
                self.update()
            if isinstance(frame, InstructionPacket):
                kept = self._kept.get(frame)
                if (kept is not None and self._unchanged_by_deferred(kept)
                        and kept.valid(self.servos, self.options, now)):
                    yield kept.replies
                    for servo in kept.addressed:
                        servo.note_instruction(now)
                    return
                if self._defer(frame, now):
                    return
            self.settle()
            self._route(now)
            if isinstance(frame, CorruptPacket):
                yield from ([reply] for reply in self._corrupt(frame))
                return
            addressed = self._addressed(frame.dxl_id)
            for servo in addressed:
                servo.note_instruction(now)
            if frame.instruction in READ_INSTRUCTIONS and not self._dropping():
                yield from self._keep(frame, addressed, now)
                return
            handler = self._handlers.get(frame.instruction)
            yield from ([reply] for reply in (self._unknown(frame) if handler is None else handler(frame)))

    # ----- replies kept and writes deferred --------------------------------------------------

    def _keep(self, frame: InstructionPacket, addressed: list[SimServo], now: float) -> Iterator[list[Reply]]:
        """Build the replies to read ``frame`` (routed at ``now``), yielding each as it is made, and keep them."""
        memo = ReplyMemo(addressed, self.servos, self.options, now, _read_ranges(frame))
        for reply in self._handlers[frame.instruction](frame):
            memo.replies.append(reply)
            yield [reply]
        self._kept.pop(frame, None)
        if len(self._kept) >= KEPT_READS:
            del self._kept[next(iter(self._kept))]
        self._kept[frame] = memo

    def _dropping(self) -> bool:
        """Whether a ``drop`` fault is on: its replies are random, so none are kept."""
        if any(servo.faults.drop > 0.0 for servo in self.servos):
            self._kept.clear()
            return True
        return False

    def _defer(self, frame: InstructionPacket, now: float) -> bool:
        """Defer ``frame``, arriving at ``now``, if it is a sync write of one goal register; whether it was.

        Who hears it is settled when it is applied (nothing that decides it can change before), so
        here every servo's footprint counts, addressed or not.
        """
        if frame.instruction != Instruction.SYNC_WRITE or len(frame.params) <= ADDRESS_AND_LENGTH:
            return False
        address, length = _address_length(frame.params)
        footprints = [(servo, servo.goal_write_footprint(address, length)) for servo in self.servos]
        changes = [(servo, addresses) for servo, addresses in footprints if addresses is not None]
        entries = _sync_writes(frame)
        if not entries or len(changes) < len(footprints):
            return False
        self._deferred.append(_Deferred(now, entries, changes))
        self._deferred_anywhere.update(*{addresses for _, addresses in changes})
        return True

    def _unchanged_by_deferred(self, memo: ReplyMemo) -> bool:
        """Whether no deferred write can change what ``memo``'s replies were built from."""
        if memo.watched_anywhere.isdisjoint(self._deferred_anywhere):
            return True
        return all(memo.watched.get(servo, frozenset()).isdisjoint(addresses)
                   for write in self._deferred for servo, addresses in write.footprints)

    # ----- routing ---------------------------------------------------------------------------

    def _targets(self, target: int | str) -> list[SimServo]:
        """The servos a fault command names."""
        if target == ALL:
            return list(self.servos)
        return [self.servo(int(target))]

    def _listening(self) -> list[SimServo]:
        """Servos that heard the frame being handled (found once per frame)."""
        return self._listening_now

    def _route(self, now: float) -> None:
        """Settle who hears a frame arriving at ``now``: the listening servos, by ID and Secondary ID."""
        self._now = now
        self._listening_now = self._find_listening(now)
        self._index_listening()

    def _find_listening(self, now: float) -> list[SimServo]:
        """Servos that can hear the bus now: connected, booted, at the bus's baud rate."""
        return [
            s for s in self.servos
            if s.available(now) and s.baud_rate == self.options.baudrate
        ]

    def _index_listening(self) -> None:
        """Index the listening servos by ID and Secondary ID: who an ID reaches is settled when the frame arrives."""
        self._by_id = {}
        self._reached = {}
        for servo in self._listening_now:
            dxl_id, secondary = servo.id, servo.secondary_id
            self._by_id.setdefault(dxl_id, servo)
            self._reached.setdefault(dxl_id, []).append(servo)
            if secondary != dxl_id:
                self._reached.setdefault(secondary, []).append(servo)

    def _addressed(self, dxl_id: int) -> list[SimServo]:
        """Servos an instruction to ``dxl_id`` reaches: all on broadcast, else primary and shadows."""
        if dxl_id == BROADCAST_ID:
            return self._listening()
        return self._reached.get(dxl_id, [])

    def _primary(self, dxl_id: int) -> SimServo | None:
        """The listening servo whose ID is ``dxl_id`` (the one that replies), if any."""
        return self._by_id.get(dxl_id)

    def _shadows(self, dxl_id: int) -> list[SimServo]:
        """Listening servos that follow ``dxl_id`` through their Secondary ID."""
        return [s for s in self._addressed(dxl_id) if s.id != dxl_id]

    def _status(self, servo: SimServo, instruction: int, error: int,
                params: bytes = b"") -> list[Reply]:
        """A status packet from ``servo`` if its Status Return Level and faults let it out."""
        if not self._may_reply(servo, instruction):
            return []
        return [self._reply(servo, servo.id, error, params)]

    def _reply(self, servo: SimServo, dxl_id: int, error: int, params: bytes) -> Reply:
        """``servo``'s status packet under ID ``dxl_id``, with its faults applied."""
        data = build_status(dxl_id, servo.status_error(error), params)
        if servo.faults.corrupt:
            data = _corrupt_crc(data)
        return Reply(data, servo.return_delay, servo.faults.late)

    def _may_reply(self, servo: SimServo, instruction: int) -> bool:
        """Whether ``servo`` answers ``instruction``: its Status Return Level, then a ``drop`` fault."""
        level = servo.status_return_level
        if instruction != Instruction.PING and (
            level == LEVEL_PING_ONLY
            or (level == LEVEL_READS and instruction not in READ_INSTRUCTIONS)
        ):
            return False
        return not (servo.faults.drop > 0.0 and self._random.random() < servo.faults.drop)

    def _unicast(self, packet: InstructionPacket, run: Callable[[SimServo], tuple[int, bytes]],
                 shadow_run: Callable[[SimServo], object] | None = None) -> list[Reply]:
        """Run ``run`` on every addressed servo; the primary replies with its result.

        Shadows (servos reached by their Secondary ID) run ``shadow_run`` instead when given.
        The reply goes out under the ID the instruction addressed, if the Status Return Level in
        force when the instruction arrived allows it (so writing a new ID or level is still
        acknowledged).
        """
        if packet.dxl_id == BROADCAST_ID:
            for servo in self._listening():
                run(servo)
            return []
        for shadow in self._shadows(packet.dxl_id):
            (shadow_run or run)(shadow)
        primary = self._primary(packet.dxl_id)
        if primary is None:
            return []
        replies = self._may_reply(primary, packet.instruction)
        error, params = run(primary)
        return [self._reply(primary, packet.dxl_id, error, params)] if replies else []

    # ----- instructions ----------------------------------------------------------------------

    def _unknown(self, packet: InstructionPacket) -> list[Reply]:
        """An instruction the servos do not implement: Instruction Error."""
        return self._unicast(packet, lambda s: (ErrorNumber.INSTRUCTION, b""))

    def _corrupt(self, frame: CorruptPacket) -> list[Reply]:
        """A frame with a bad CRC: ignored, or CRC Error from its addressee if so configured."""
        if not self.options.reply_to_crc_error or frame.dxl_id == BROADCAST_ID:
            return []
        primary = self._primary(frame.dxl_id)
        if primary is None:
            return []
        return self._status(primary, frame.instruction, ErrorNumber.CRC)

    def _ping(self, packet: InstructionPacket) -> list[Reply]:
        """Ping: model number and firmware version; broadcast gets every servo by ascending ID."""
        def info(servo: SimServo) -> bytes:
            return servo.get("Model Number").to_bytes(2, "little") + bytes(
                [servo.get("Firmware Version")])

        if packet.dxl_id != BROADCAST_ID:
            primary = self._primary(packet.dxl_id)
            if primary is None:
                return []
            return self._status(primary, Instruction.PING, ErrorNumber.NONE, info(primary))
        replies: list[Reply] = []
        for servo in sorted(self._listening(), key=lambda s: s.id):
            replies += self._status(servo, Instruction.PING, ErrorNumber.NONE, info(servo))
        return replies

    def _read(self, packet: InstructionPacket) -> list[Reply]:
        """Read: the data, or an error with no data."""
        if len(packet.params) != ADDRESS_AND_LENGTH:
            return self._unicast(packet, lambda s: (ErrorNumber.DATA_LENGTH, b""))
        address, length = _address_length(packet.params)
        if packet.dxl_id == BROADCAST_ID:
            return []
        primary = self._primary(packet.dxl_id)
        if primary is None:
            return []
        error, data = primary.read(address, length)
        return self._status(primary, Instruction.READ, error, data)

    def _write(self, packet: InstructionPacket) -> list[Reply]:
        """Write: checked and applied on every addressed servo; the primary acknowledges."""
        return self._addressed_write(packet, SimServo.write)

    def _reg_write(self, packet: InstructionPacket) -> list[Reply]:
        """Reg Write: stage the write until Action."""
        return self._addressed_write(packet, SimServo.reg_write)

    def _addressed_write(self, packet: InstructionPacket, store: Callable[..., int]) -> list[Reply]:
        """Write or Reg Write (``store``) of the packet's address and data on every addressed servo."""
        if len(packet.params) < 3:
            return self._unicast(packet, lambda s: (ErrorNumber.DATA_LENGTH, b""))
        address = int.from_bytes(packet.params[:2], "little")
        data = packet.params[2:]
        return self._unicast(packet, lambda s: (store(s, address, data), b""),
                             lambda s: store(s, address, data, through_secondary=True))

    def _action(self, packet: InstructionPacket) -> list[Reply]:
        """Action: run staged writes (broadcast: every servo that has one)."""
        if packet.dxl_id == BROADCAST_ID:
            for servo in self._listening():
                if servo.staged is not None:
                    servo.action()
            return []
        return self._unicast(packet, lambda s: (s.action(), b""))

    def _reboot(self, packet: InstructionPacket) -> list[Reply]:
        """Reboot: the status goes out first, then the servo restarts."""
        rebooting: list[SimServo] = []

        def run(servo: SimServo) -> tuple[int, bytes]:
            rebooting.append(servo)
            return ErrorNumber.NONE, b""

        replies = self._unicast(packet, run)
        for servo in rebooting:
            servo.reboot(self._now)
        return replies

    def _factory_reset(self, packet: InstructionPacket) -> list[Reply]:
        """Factory Reset: status first, then defaults per the option and a reboot."""
        option = packet.params[0] if len(packet.params) == 1 else None
        if option not in tuple(FactoryResetOption):
            return self._unicast(packet, lambda s: (ErrorNumber.DATA_RANGE, b""))
        if packet.dxl_id == BROADCAST_ID and option == FactoryResetOption.ALL:
            return []
        resetting: list[SimServo] = []

        def run(servo: SimServo) -> tuple[int, bytes]:
            resetting.append(servo)
            return ErrorNumber.NONE, b""

        replies = self._unicast(packet, run, shadow_run=lambda s: None)
        for servo in resetting:
            servo.factory_reset(option, self._now)
        return replies

    def _clear(self, packet: InstructionPacket) -> list[Reply]:
        """Clear: reset the multi-turn count; Result Fail while moving."""
        if packet.params != CLEAR_MULTI_TURN:
            return self._unicast(packet, lambda s: (ErrorNumber.DATA_RANGE, b""))
        return self._unicast(packet, lambda s: (s.clear_multi_turn(), b""))

    def _sync_read(self, packet: InstructionPacket) -> Iterable[Reply]:
        """Sync Read / Fast Sync Read: the same address range from each listed ID, in order."""
        if packet.dxl_id != BROADCAST_ID or len(packet.params) <= ADDRESS_AND_LENGTH:
            return []
        address, length = _address_length(packet.params)
        requests = [(dxl_id, address, length) for dxl_id in packet.params[ADDRESS_AND_LENGTH:]]
        return self._group_read(packet.instruction, requests)

    def _bulk_read(self, packet: InstructionPacket) -> Iterable[Reply]:
        """Bulk Read / Fast Bulk Read: each listed ID its own address range, in order."""
        params = packet.params
        if packet.dxl_id != BROADCAST_ID or not params or len(params) % BULK_ENTRY:
            return []
        requests = [
            (params[i], *_address_length(params[i + 1 : i + BULK_ENTRY]))
            for i in range(0, len(params), BULK_ENTRY)
        ]
        return self._group_read(packet.instruction, requests)

    def _sync_write(self, packet: InstructionPacket) -> list[Reply]:
        """Sync Write: one address range, per-ID data, applied to each ID and its shadows."""
        self._group_write(_sync_writes(packet))
        return []

    def _bulk_write(self, packet: InstructionPacket) -> list[Reply]:
        """Bulk Write: per-ID address ranges and data."""
        params = packet.params
        if packet.dxl_id != BROADCAST_ID:
            return []
        writes: list[tuple[int, int, bytes]] = []
        cursor = 0
        while cursor + BULK_ENTRY <= len(params):
            dxl_id = params[cursor]
            address, length = _address_length(params[cursor + 1 : cursor + BULK_ENTRY])
            data = params[cursor + BULK_ENTRY : cursor + BULK_ENTRY + length]
            if len(data) != length:
                return []
            writes.append((dxl_id, address, data))
            cursor += BULK_ENTRY + length
        if cursor != len(params):
            return []
        self._group_write(writes)
        return []

    def _group_write(self, writes: Sequence[tuple[int, int, bytes]]) -> None:
        """Apply (id, address, data) writes to each ID's servo and its shadows; no replies."""
        for dxl_id, address, data in writes:
            for servo in self._addressed(dxl_id):
                servo.write(address, data, through_secondary=servo.id != dxl_id)

    def _group_read(self, instruction: int, requests: Sequence[tuple[int, int, int]]) -> Iterator[Reply]:
        """Replies to a sync or bulk read, each as soon as built; fast variants are chained into one packet."""
        fast = instruction in (Instruction.FAST_SYNC_READ, Instruction.FAST_BULK_READ)
        if fast:
            yield from self._fast_read(instruction, requests)
            return
        for dxl_id, address, length in requests:
            servo = self._primary(dxl_id)
            if servo is not None:
                error, data = servo.read(address, length)
                yield from self._status(servo, instruction, error, data)

    def _fast_read(self, instruction: int, requests: Sequence[tuple[int, int, int]]) -> list[Reply]:
        """One combined fast-read packet; slots of absent or silent servos per ``fast_read_gap``."""
        slots: list[FastSlot] = []
        delays: list[float] = []
        corrupt = False
        late = 0.0
        truncated = False
        for dxl_id, address, length in requests:
            servo = self._primary(dxl_id)
            if servo is None or not self._may_reply(servo, instruction):
                if self.options.fast_read_gap == "truncate":
                    truncated = True
                    break
                continue
            error, data = servo.read(address, length)
            slots.append(FastSlot(servo.status_error(error), servo.id, data.ljust(length, b"\0")))
            delays.append(servo.return_delay)
            corrupt = corrupt or servo.faults.corrupt
            late = max(late, servo.faults.late)
        if not slots:
            return []
        full_length = fast_reply_length(length for _, _, length in requests)
        data = build_fast_reply(slots, full_length if truncated else None)
        if corrupt:
            data = _corrupt_crc(data)
        delay = sum(delays) if self.options.fast_read_slot_delay else delays[0]
        return [Reply(data, delay, late)]


def _sync_writes(packet: InstructionPacket) -> list[tuple[int, int, bytes]]:
    """A Sync Write's (id, address, data) entries; none if it is not broadcast or is malformed."""
    params = packet.params
    if packet.dxl_id != BROADCAST_ID or len(params) <= ADDRESS_AND_LENGTH:
        return []
    address, length = _address_length(params)
    entry = 1 + length
    body = params[ADDRESS_AND_LENGTH:]
    if length == 0 or len(body) % entry:
        return []
    return [(body[i], address, body[i + 1 : i + entry]) for i in range(0, len(body), entry)]


def _read_ranges(packet: InstructionPacket) -> list[tuple[int, int]]:
    """The (address, length) ranges a read instruction asks for (any servo's; empty if it is malformed)."""
    params = packet.params
    if packet.instruction in (Instruction.BULK_READ, Instruction.FAST_BULK_READ):
        entries = range(0, len(params) - BULK_ENTRY + 1, BULK_ENTRY)
        return [_address_length(params[i + 1 : i + BULK_ENTRY]) for i in entries]
    return [_address_length(params)] if len(params) >= ADDRESS_AND_LENGTH else []


def _address_length(params: bytes) -> tuple[int, int]:
    """The (address, length) pair at the start of ``params``."""
    return int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")


def _corrupt_crc(packet: bytes) -> bytes:
    """``packet`` with its final CRC inverted."""
    return packet[:-CRC_SIZE] + bytes(b ^ 0xFF for b in packet[-CRC_SIZE:])
