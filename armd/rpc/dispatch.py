"""Fair, bounded work per pass of the event loop, so that a stop is never queued behind other clients' work.

A ``stop`` is run by the socket's data callback the moment its bytes arrive (``armd.rpc.server``).
Everything else is work on its connection's ``Lane``: parsing one received line, or starting one
request it holds. The ``Dispatcher`` does at most ``STEPS_PER_TURN`` such steps per pass of the
event loop, taking the lanes in turn, then yields. However much other clients send (huge batches,
pipelined floods, many connections), each pass of the event loop stays short, so it comes back to
the sockets, and to a stop, within a bounded time.
"""

from __future__ import annotations

import asyncio
import logging
from collections import deque
from typing import Protocol

log = logging.getLogger(__name__)

STEPS_PER_TURN = 8  # lines parsed or requests started per pass of the event loop, over all connections


class Lane(Protocol):
    """One connection's queued work, done one bounded step at a time."""

    def has_work(self) -> bool:
        """Whether a step may be taken now (work is waiting and nothing holds it back)."""

    def step(self) -> None:
        """One bounded unit of work: parse one line, or start one request."""


class Dispatcher:
    """Takes one step per lane in turn, at most ``per_turn`` per pass of the event loop."""

    def __init__(self, per_turn: int = STEPS_PER_TURN) -> None:
        self._per_turn = per_turn
        self._ready: deque[Lane] = deque()  # lanes with work, in turn
        self._queued: set[Lane] = set()  # the lanes in _ready (each once)
        self._wake = asyncio.Event()

    def submit(self, lane: Lane) -> None:
        """A lane may have work now: give it a turn (once, however often it is submitted)."""
        if lane not in self._queued and lane.has_work():
            self._queued.add(lane)
            self._ready.append(lane)
            self._wake.set()

    async def run(self) -> None:
        """Forever: up to ``per_turn`` steps, one lane after the other, then let the event loop run."""
        while True:
            if not self._ready:
                self._wake.clear()
                await self._wake.wait()
                continue
            for _ in range(self._per_turn):
                if not self._ready:
                    break
                lane = self._ready.popleft()
                self._queued.discard(lane)
                if not lane.has_work():
                    continue
                try:
                    lane.step()
                except Exception:  # a bug in one connection's work: logged, the others are served
                    log.exception("a connection's queued work failed")
                self.submit(lane)
            await asyncio.sleep(0)
