"""Replies kept for a read the host repeats, served again only while everything they were built from is unchanged.

A host polls: the same Sync Read (or Fast Sync Read) of Present Position every cycle. The replies
to a read are a function of the memory bytes it returns, each servo's routing and status
registers (``SimServo.reply_sources``), its injected faults, whether it is booted, and the bus's
options. ``ReplyMemo`` records all of those with the replies; ``valid`` compares them with the
servos as they are now, so a kept reply is byte for byte the one the servos would build. Nothing
is invalidated by hand: a write, the physics, a fault or a test poking a register shows in the
comparison, whichever way it came.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from operator import attrgetter, itemgetter
from typing import TYPE_CHECKING, Any

from armd.sim.injection import ServoFaults

if TYPE_CHECKING:
    from armd.sim.bus import BusOptions, Reply
    from armd.sim.servo import SimServo

_FAULTS = attrgetter("faults")


class ReplyMemo:
    """The replies to one read-only frame, with the state of every servo they were built from.

    Made before the replies are built (the servos' Present registers refreshed, then recorded),
    and given them after: a change that slips in between shows as a difference, never as a
    reply kept for a state it was not built from.
    """

    def __init__(self, addressed: Sequence[SimServo], servos: Sequence[SimServo],
                 options: BusOptions, now: float, ranges: Iterable[tuple[int, int]]) -> None:
        self.replies: list[Reply] = []
        self.addressed = list(addressed)
        """The servos whose Bus Watchdog the frame feeds."""
        self._servos = list(servos)
        self._options = dict(vars(options))
        self.watched: dict[SimServo, frozenset[int]] = {}
        """Per servo, the memory addresses the replies depend on."""
        self.watched_anywhere: frozenset[int] = frozenset()
        """The addresses watched on any servo."""
        self._faults = list(map(_FAULTS, servos))
        self._fault_changes = ServoFaults.changes
        """The faults objects, and the count of fault changes: a fault set in place counts, a new object is compared."""
        self._checks: list[tuple[SimServo, Any, tuple[object, bool]]] = []
        ranges = tuple(ranges) or ((0, 0),)
        for servo in servos:
            sources = [a for address, length in ranges for a in servo.reply_sources(address, length)]
            read = itemgetter(*sources)
            self.watched[servo] = frozenset(sources)
            self.watched_anywhere |= self.watched[servo]
            self._checks.append((servo, read, servo.reply_state(read, now)))

    def valid(self, servos: Sequence[SimServo], options: BusOptions, now: float) -> bool:
        """Whether the servos would build the same replies now (their Present registers refreshed first)."""
        if (servos != self._servos or ServoFaults.changes != self._fault_changes
                or list(map(_FAULTS, servos)) != self._faults or vars(options) != self._options):
            return False
        return all(servo.reply_state(read, now) == state for servo, read, state in self._checks)
