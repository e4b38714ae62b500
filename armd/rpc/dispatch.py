"""Fair, bounded starting of socket requests, so that a stop is never queued behind other clients' work.

A ``stop`` is run by the reader that parsed it, at once. Every other request becomes a job queued
on its connection's ``Lane``; the ``Dispatcher`` starts at most ``START_PER_TURN`` jobs per pass of
the event loop, taking the connections in turn, then yields. However much other clients send (huge
batches, pipelined floods), each pass of the event loop stays short, so it comes back to the
sockets, and to a stop, within a bounded time.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable, Coroutine
from typing import Any

START_PER_TURN = 8  # jobs started per pass of the event loop

Job = Callable[[], Coroutine[Any, Any, None]]


class Lane:
    """One connection's jobs waiting to start, and how to start one (as a task of that connection)."""

    def __init__(self, start: Callable[[Job], None]) -> None:
        self.jobs: deque[Job] = deque()
        self.start = start


class Dispatcher:
    """Starts queued jobs a few per pass of the event loop, round robin over the lanes that have some."""

    def __init__(self, per_turn: int = START_PER_TURN) -> None:
        self._per_turn = per_turn
        self._ready: deque[Lane] = deque()  # lanes with jobs, in turn (a dropped lane may linger, empty)
        self._wake = asyncio.Event()

    def submit(self, lane: Lane, job: Job) -> None:
        """Queue a job on its lane."""
        if not lane.jobs:
            self._ready.append(lane)
        lane.jobs.append(job)
        self._wake.set()

    def drop(self, lane: Lane) -> int:
        """Forget a lane's jobs that have not started (its connection is being closed); returns how many."""
        dropped = len(lane.jobs)
        lane.jobs.clear()
        return dropped

    async def run(self) -> None:
        """Forever: start up to ``per_turn`` jobs, one lane after the other, then let the event loop run."""
        while True:
            if not self._ready:
                self._wake.clear()
                await self._wake.wait()
                continue
            for _ in range(self._per_turn):
                if not self._ready:
                    break
                lane = self._ready.popleft()
                if not lane.jobs:
                    continue
                lane.start(lane.jobs.popleft())
                if lane.jobs:
                    self._ready.append(lane)
            await asyncio.sleep(0)
