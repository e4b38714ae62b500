"""The simulated bus as a serial device: a pseudo-terminal served by a background thread.

The SDK opens the pty's slave path like any serial port. The thread reads the master side,
frames instruction packets, lets the ``SimBus`` execute them and writes the replies back. With
``wire_timing`` on, each reply is held back until the moment its last byte would arrive on a
real half-duplex bus at the bus's baud rate (10 bits per byte): instruction bytes, Return Delay
Time, then the reply bytes, one packet after another. Without it, each reply goes out as soon as
it is built, so the host parses the first status packet of a sync read while the next is made.
Either way the servos' physics is brought up to date after the replies are out (``SimBus.catch_up``),
once its last tick is ``PHYSICS_TICK_S`` old: a frame is served from the last physics tick
(``armd.sim.bus.FRESH_S``), where the host loses no time to it. A burst of replies (those the bus
kept for a repeated read) goes out in one write. The sync writes the bus deferred take effect with
that physics tick, or before the thread sleeps with nothing owed. The thread never polls: after a
reply it sleeps in ``select``, leaving the CPU to the kernel's hand-over of the reply's bytes
(bench/bus_bench.py's floor: polling at a higher priority than the kernel worker that moves them
held each reply back by about 0.2 ms). Wire timing and the inter-byte timeout use real time,
whatever the simulation clock does.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import select
import termios
import threading
import time
import tty
from types import TracebackType

from armd.dynamixel.control_table import BAUD_RATES
from armd.sim.bus import FRESH_S, Reply, SimBus
from armd.sim.codec import InstructionReader

BITS_PER_BYTE = 10
IDLE_TICK_S = 0.005
"""How often the physics advances when the host is silent (real-time clocks only)."""
SPIN_S = 0.0015
"""Below this much waiting the thread spins instead of sleeping: a sleeping thread wakes late
on a busy machine, and that would show as lost throughput. Only wire timing ever waits."""
PHYSICS_TICK_S = FRESH_S / 2
"""After replies, the physics runs once its last tick is this old [s of simulated time]: a frame
then finds a tick at most ``FRESH_S`` old unless the host paused, and at thousands of cycles per
second the physics runs every few cycles rather than after each."""
READ_CHUNK = 65536
TERMIOS_RATES = {getattr(termios, f"B{rate}"): rate for rate in BAUD_RATES.values() if hasattr(termios, f"B{rate}")}
"""termios speed constant -> bit/s, for the Dynamixel rates a pty can carry."""
OSPEED = 5
"""Index of the output speed in ``termios.tcgetattr``'s list."""
class PtyBus:
    """Serves ``bus`` on a new pty until ``stop``; usable as a context manager.

    ``follow_host_baud`` runs the bus at the baud rate the host sets on the pty, so servos at
    another rate hear noise.
    """

    def __init__(self, bus: SimBus, *, wire_timing: bool = False, follow_host_baud: bool = True) -> None:
        self.bus = bus
        self.wire_timing = wire_timing
        self.follow_host_baud = follow_host_baud
        self.byte_time = BITS_PER_BYTE / bus.options.baudrate
        self._master = -1
        self._slave = -1
        self._wake_r = -1
        self._wake_w = -1
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._device = ""
        self.error: BaseException | None = None

    @property
    def device(self) -> str:
        """The slave path to open with ``PortHandler`` (valid after ``start``)."""
        if not self._device:
            raise RuntimeError("the simulated bus is not started")
        return self._device

    def start(self) -> str:
        """Create the pty, start serving it, and return its device path."""
        if self._thread is not None:
            raise RuntimeError("the simulated bus is already started")
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        self._wake_r, self._wake_w = os.pipe()
        self._device = os.ttyname(self._slave)
        self._stopping.clear()
        self._thread = threading.Thread(target=self._serve, name="armd-sim-bus", daemon=True)
        self._thread.start()
        return self._device

    def stop(self) -> None:
        """Stop serving, join the thread and close the pty."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._stopping.set()
        os.write(self._wake_w, b"x")
        thread.join()
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master = self._slave = self._wake_r = self._wake_w = -1

    def __enter__(self) -> PtyBus:
        """Start serving; ``stop`` runs on leaving the block."""
        self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Stop the bus."""
        self.stop()

    # ----- the serving thread ------------------------------------------------------------------

    def _serve(self) -> None:
        """Thread body: read, execute, schedule and emit until asked to stop."""
        try:
            self._loop()
        except BaseException as exc:  # kept for the owner to inspect; the thread must not die silently
            self.error = exc
            raise

    def _loop(self) -> None:
        """The select loop of the serving thread."""
        reader = InstructionReader()
        outbox: list[tuple[float, int, bytes]] = []
        sequence = 0
        wire_free = 0.0
        realtime = not self.bus.clock.stepped
        next_tick = time.monotonic() + IDLE_TICK_S
        owed = False  # frames were served from the last physics tick's state
        prompt: tuple[list[Reply], int, bytes] = ([], 0, b"")  # the last burst's prompt part: kept replies come again
        while not self._stopping.is_set():
            now = time.monotonic()
            timeout = next_tick - now if realtime else IDLE_TICK_S * 20
            if outbox:
                timeout = min(timeout, outbox[0][0] - now)
            deadline = reader.deadline()
            if deadline is not None:
                timeout = min(timeout, deadline - now)
            if timeout > SPIN_S or not outbox:
                if not (realtime and owed):
                    self.bus.settle()  # idle: the deferred writes need not wait for the physics tick
                ready, _, _ = select.select([self._master, self._wake_r], [], [],
                                            max(0.0, timeout - (SPIN_S if outbox else 0.0)))
            else:
                ready, _, _ = select.select([self._master], [], [], 0.0)
            now = time.monotonic()
            if self._master in ready:
                self._follow_host_baud()
                frames = reader.feed(os.read(self._master, READ_CHUNK), now)
            else:
                frames = reader.expire(now)
            written = False
            for frame in frames:
                start = max(now, wire_free) if self.wire_timing else now
                at = start + frame.wire_size * self.byte_time if self.wire_timing else now
                for burst in self.bus.replies_to(frame):
                    if self.wire_timing:
                        for reply in burst:
                            at += reply.delay + len(reply.data) * self.byte_time
                            heapq.heappush(outbox, (at + reply.late, sequence, reply.data))
                            sequence += 1
                        continue
                    sent = 0
                    if not outbox:  # out at once: the host parses it while the next is built
                        if burst is not prompt[0]:
                            prompt = _prompt_part(burst)
                        sent = prompt[1]
                        if sent:
                            os.write(self._master, prompt[2])
                            written = True
                    for reply in burst[sent:]:
                        heapq.heappush(outbox, (at + reply.late, sequence, reply.data))
                        sequence += 1
                wire_free = at
                owed = True
            if frames:
                next_tick = now + IDLE_TICK_S
            written = self._emit_due(outbox) or written
            if not outbox and ((owed and written) or (realtime and now >= next_tick)):
                wait = (PHYSICS_TICK_S - self.bus.physics_age()) / self.bus.clock.scale if realtime else 0.0
                if wait > 0.0:
                    next_tick = now + wait  # the tick is still owed: then, unless a frame comes first
                else:
                    self.bus.catch_up()  # the physics the frames skipped, now that the host has its replies
                    self.bus.prepare()  # and the replies to the next identical read
                    owed = False
                    next_tick = now + IDLE_TICK_S

    def _follow_host_baud(self) -> None:
        """Run the bus at the baud rate the host set on the pty, so servos at another rate hear noise."""
        if not self.follow_host_baud:
            return
        rate = TERMIOS_RATES.get(termios.tcgetattr(self._slave)[OSPEED])
        if rate is not None and rate != self.bus.options.baudrate:
            self.bus.options.baudrate = rate
            self.byte_time = BITS_PER_BYTE / rate

    def _emit_due(self, outbox: list[tuple[float, int, bytes]]) -> bool:
        """Write every reply whose time has come, spinning briefly for one that is almost due.

        Returns whether anything was written.
        """
        written = False
        while outbox:
            wait = outbox[0][0] - time.monotonic()
            if wait > SPIN_S:
                break
            while wait > 0.0:
                wait = outbox[0][0] - time.monotonic()
            _, _, data = heapq.heappop(outbox)
            os.write(self._master, data)
            written = True
        return written


def _prompt_part(burst: list[Reply]) -> tuple[list[Reply], int, bytes]:
    """``burst``, how many of its first replies have no ``late`` fault, and their bytes joined (sent at once)."""
    sent = 0
    while sent < len(burst) and not burst[sent].late:
        sent += 1
    return burst, sent, b"".join(reply.data for reply in burst[:sent])
