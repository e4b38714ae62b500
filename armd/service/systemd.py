"""systemd's sd_notify protocol with the standard library: READY, STATUS, STOPPING, and loop-driven WATCHDOG pings.

A datagram of newline-separated ``KEY=VALUE`` lines goes to the AF_UNIX address in $NOTIFY_SOCKET
(a leading ``@`` is the abstract namespace). Without $NOTIFY_SOCKET every call does nothing, so the
service runs the same in a terminal. Watchdog pings come from the control loop's own tick (a stuck
loop stops them) and only when $WATCHDOG_USEC is set (and $WATCHDOG_PID, if set, is this process).
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Mapping

log = logging.getLogger(__name__)

# Ping at a third of the watchdog period: comfortably "under half", with one tick of slack.
WATCHDOG_FRACTION = 1.0 / 3.0
USEC_PER_S = 1_000_000


class Notifier:
    """Sends sd_notify messages to $NOTIFY_SOCKET, or nothing when it is unset."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        address = env.get("NOTIFY_SOCKET", "")
        self._address = "\0" + address[1:] if address.startswith("@") else address
        self._sock: socket.socket | None = None
        if self._address:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.setblocking(False)

    @property
    def enabled(self) -> bool:
        """Whether $NOTIFY_SOCKET was set."""
        return self._sock is not None

    def send(self, *lines: str) -> None:
        """One datagram of KEY=VALUE lines; a failure is logged, never raised (systemd may be gone)."""
        if self._sock is None:
            return
        try:
            self._sock.sendto("\n".join(lines).encode(), self._address)
        except OSError as exc:
            log.warning("sd_notify to %s failed: %s", self._address.replace("\0", "@"), exc)

    def ready(self, status: str) -> None:
        """READY=1 with a status line: the socket is bound and the bus answers."""
        self.send("READY=1", f"STATUS={status}")

    def stopping(self, status: str) -> None:
        """STOPPING=1 with a status line: shutting down."""
        self.send("STOPPING=1", f"STATUS={status}")

    def close(self) -> None:
        """Close the datagram socket."""
        if self._sock is not None:
            self._sock.close()
            self._sock = None


def watchdog_interval(environ: Mapping[str, str] | None = None) -> float | None:
    """Seconds between WATCHDOG=1 pings, or None when systemd asked for no watchdog (for this process)."""
    env = os.environ if environ is None else environ
    usec = env.get("WATCHDOG_USEC")
    pid = env.get("WATCHDOG_PID")
    if not usec or (pid and pid != str(os.getpid())):
        return None
    try:
        period = int(usec) / USEC_PER_S
    except ValueError:
        log.warning("ignoring WATCHDOG_USEC=%r: not an integer", usec)
        return None
    return period * WATCHDOG_FRACTION if period > 0 else None


class WatchdogPinger:
    """A controller tick listener that sends WATCHDOG=1 once per interval: quick, never blocks the loop."""

    def __init__(self, notifier: Notifier, interval: float) -> None:
        self._notifier = notifier
        self._interval = interval
        self._next = 0.0

    def __call__(self) -> None:
        now = time.monotonic()
        if now >= self._next:
            self._next = now + self._interval
            self._notifier.send("WATCHDOG=1")
