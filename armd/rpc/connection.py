"""One client of the service: its received lines and queued requests (a dispatcher ``Lane``), its output, its
flow control; and the asyncio protocol that frames a Unix-socket client's bytes into lines.

Nothing here ever waits on a client. Received lines wait on the connection, stamped with the stop
count at their arrival, until the dispatcher parses them one at a time; while too many wait, the
socket is not read (the client's own bytes wait in the kernel). While the client leaves more than
``OUTPUT_PAUSE_BYTES`` of replies unread, its next lines wait too: a client that never reads costs a
bounded amount of memory, however much it sends. A reply that would still take its unread output
past ``MAX_PENDING_OUTPUT`` disconnects it. Nothing is written to a transport that is closing.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import struct
import time
from collections import deque
from collections.abc import Callable, Coroutine
from typing import TYPE_CHECKING, Any, Protocol

from armd.rpc import jsonrpc
from armd.rpc.framing import LineFramer
from armd.rpc.jsonrpc import INVALID_REQUEST, RPCError

if TYPE_CHECKING:
    from armd.rpc.server import Server

log = logging.getLogger("armd.rpc.server")

MAX_PENDING_OUTPUT = 1 << 20  # a client whose unread replies would pass this is disconnected
OUTPUT_PAUSE_BYTES = 64 << 10  # while more is unread, the client's next requests wait (and notifications are skipped)
MAX_PENDING_REQUESTS = 64  # per connection, batch entries each: requests queued or running before its next line waits
INPUT_BACKLOG_BYTES = 256 << 10  # received bytes waiting to be parsed before the socket is not read
READ_BYTES = 16 << 10  # read from one client at a time: what a stop may wait for of each client sending at once
WARNINGS_PER_WINDOW = 10  # per-client warnings logged per window; the rest are counted, then summed up
WARNING_WINDOW_S = 60.0

Job = Callable[[], Coroutine[Any, Any, None]]  # one parsed request, to run as a task


class Writer(Protocol):
    """What a connection writes to: the socket's protocol, or a WebSocket's outbox (``armd.rpc.websocket``)."""

    def write(self, line: bytes) -> None:
        """Queue bytes for the client, never waiting."""

    def close(self) -> None:
        """Close the client."""

    def get_write_buffer_size(self) -> int:
        """Bytes written and not yet read by the client."""

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        """Transport details (the socket, for the peer's credentials)."""


class WarningLimit:
    """At most ``WARNINGS_PER_WINDOW`` per-client warnings a window, however many clients misbehave; then one
    line says how many more there were. One client (or many) cannot fill the log."""

    def __init__(self, clock: Any = time.monotonic) -> None:
        self._clock = clock
        self._window_start = -WARNING_WINDOW_S
        self._logged = 0
        self._suppressed = 0

    def warn(self, message: str, *args: Any) -> None:
        """Log a warning, unless this window's share is used up (then it is counted)."""
        now = self._clock()
        if now - self._window_start >= WARNING_WINDOW_S:
            if self._suppressed:
                log.warning("%d more client warnings like the above in the last %.0f s", self._suppressed,
                            now - self._window_start)  # fmt: skip
            self._window_start, self._logged, self._suppressed = now, 0, 0
        if self._logged < WARNINGS_PER_WINDOW:
            self._logged += 1
            log.warning(message, *args)
        else:
            self._suppressed += 1


CLIENT_WARNINGS = WarningLimit()


class Connection:
    """One client: its lines and requests waiting (a dispatcher ``Lane``), its output and subscription."""

    def __init__(self, server: Server, writer: Writer, *, reading: asyncio.ReadTransport | None = None) -> None:
        self._server = server
        self._writer = writer
        self._reading = reading  # paused while the input backlog is full (None: the caller waits on ``room``)
        self.inbox: deque[tuple[int, bytes]] = deque()  # (stop count at arrival, lines) not yet parsed
        self._offset = 0  # where the next line starts in the first lines of the inbox
        self.queued_bytes = 0
        self.jobs: deque[Job] = deque()  # parsed requests not yet started
        self.tasks: set[asyncio.Task[None]] = set()
        self.outstanding = 0  # requests queued or running
        self.idle = asyncio.Event()  # nothing received waits or runs
        self.idle.set()
        self.room = asyncio.Event()  # the input backlog has room for more lines
        self.room.set()
        self.writing_paused = False  # the client leaves more than OUTPUT_PAUSE_BYTES unread
        self.input_ended = False  # end of stream, or the client is gone
        self.closed = False  # nothing more is written
        self._writer_closed = False
        self.dropped_notifications = 0
        self.peer = peer_of(writer.get_extra_info("socket"))

    # -- output ----------------------------------------------------------------------------------

    def send(self, message: Any) -> None:
        """Queue one reply; a client that stopped reading is disconnected rather than waited for."""
        if self.closed:
            return
        line = jsonrpc.encode(message)
        unread = self.get_unread()
        if unread + len(line) > MAX_PENDING_OUTPUT:
            CLIENT_WARNINGS.warn("client %s not reading (%d bytes unread): disconnecting it", self.peer, unread)
            self.close()
            return
        self._writer.write(line)

    def get_unread(self) -> int:
        """Bytes written to the client that it has not read yet."""
        return self._writer.get_write_buffer_size()

    def notify_line(self, line: bytes) -> None:
        """Queue a state notification, or skip it while the client is behind (the next one supersedes it)."""
        if self.closed:
            return
        if self.writing_paused or self.get_unread() > OUTPUT_PAUSE_BYTES:
            self.dropped_notifications += 1
            return
        self._writer.write(line)

    def pause_writing(self) -> None:
        """The client leaves too much unread: its next lines wait until it reads."""
        self.writing_paused = True

    def resume_writing(self) -> None:
        """The client has read its replies: its lines may be served again."""
        self.writing_paused = False
        self._server.dispatcher.submit(self)

    # -- input -----------------------------------------------------------------------------------

    def add_lines(self, text: bytes, epoch: int) -> None:
        """Received lines (one text, joined by newlines), stamped with the stop count at their arrival."""
        if not text or self.closed:
            return
        self.inbox.append((epoch, text))
        self.queued_bytes += len(text) + 1
        self.idle.clear()
        if self.queued_bytes > INPUT_BACKLOG_BYTES:
            self.room.clear()
            if self._reading is not None:
                self._reading.pause_reading()
        self._server.dispatcher.submit(self)

    def _next_line(self) -> tuple[int, bytes]:
        """The first line of the inbox, taken out of it, and its stop count."""
        epoch, text = self.inbox[0]
        end = text.find(b"\n", self._offset)
        if end < 0:
            line = text[self._offset :]
            self.inbox.popleft()
            self._offset = 0
        else:
            line = text[self._offset : end]
            self._offset = end + 1
        self.queued_bytes -= len(line) + 1
        if not self.room.is_set() and self.queued_bytes <= INPUT_BACKLOG_BYTES // 2:
            self.room.set()
            if self._reading is not None:
                self._reading.resume_reading()
        return epoch, line

    def queue(self, job: Job) -> None:
        """A parsed request, to be started in its turn."""
        self.jobs.append(job)
        self.outstanding += 1
        self.idle.clear()

    def has_work(self) -> bool:
        """Lane: a request to start, or a line to parse while this client has room for more requests."""
        if self.jobs:
            return True
        return bool(self.inbox) and self.outstanding < MAX_PENDING_REQUESTS and not self.writing_paused

    def step(self) -> None:
        """Lane: start one request, else parse one line (its requests are queued, its stops run)."""
        if self.jobs:
            task = asyncio.create_task(self.jobs.popleft()())
            self.tasks.add(task)
            task.add_done_callback(self._finished)
            return
        epoch, line = self._next_line()
        if line.strip():
            self._server.admit_line(self, line, epoch)
        self._check_idle()

    def _finished(self, task: asyncio.Task[None]) -> None:
        """A request task is done: forget it; this client may have room for its next line."""
        self.tasks.discard(task)
        self.outstanding -= 1
        self._server.dispatcher.submit(self)
        self._check_idle()

    def _check_idle(self) -> None:
        """Set ``idle`` when nothing waits or runs; a client whose input has ended is then closed."""
        if self.outstanding or self.inbox or self.jobs:
            return
        self.idle.set()
        if self.input_ended:
            self._server.connections.discard(self)
            self.close()

    def end_input(self) -> None:
        """End of the client's stream: its pending replies still go out, then it is closed."""
        self.input_ended = True
        self.room.set()
        self._check_idle()

    def lost(self) -> None:
        """The client is gone: nothing more is written; its lines not yet parsed are dropped (nobody would
        read their replies: a client that wants them served half-closes, or waits for its replies), the
        requests already accepted carry on (motions included)."""
        self.closed = True
        self._forget_lines()
        self._server.publisher.remove(self)
        self.end_input()

    def drop_queued(self) -> None:
        """Forget what has not started (the server is closing)."""
        self.outstanding -= len(self.jobs)
        self.jobs.clear()
        self._forget_lines()
        self._check_idle()

    def _forget_lines(self) -> None:
        """Drop the lines not yet parsed."""
        self.inbox.clear()
        self._offset = 0
        self.queued_bytes = 0
        self.room.set()

    def subscribe(self, rate_hz: float) -> None:
        """Start or re-rate this connection's state notifications."""
        self._server.publisher.add(self, rate_hz)

    def close(self) -> None:
        """Stop sending, forget the subscription and close the transport (pending motions continue)."""
        self.closed = True
        self._forget_lines()
        self._server.publisher.remove(self)
        if self._writer_closed:
            return
        self._writer_closed = True
        if self.dropped_notifications:
            log.info("a client that read too slowly missed %d state notifications", self.dropped_notifications)
        self._writer.close()


class SocketProtocol(asyncio.BufferedProtocol):
    """A Unix-socket client: frames its bytes into lines as they are read, where the server runs stops at
    once; as the connection's ``Writer``, writes nothing once the transport is closing.

    Reads are ``READ_BYTES`` at most (asyncio's own are 256 KiB): when many clients send at once, one pass of
    the event loop reads from each of them before it comes back to the socket a stop arrives on.
    """

    def __init__(self, server: Server) -> None:
        self._server = server
        self._buffer = bytearray(READ_BYTES)
        self._framer = LineFramer(server.max_message_bytes)
        self._transport: asyncio.Transport | None = None
        self.connection: Connection | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self._transport = transport
        transport.set_write_buffer_limits(high=OUTPUT_PAUSE_BYTES)
        self.connection = Connection(self._server, self, reading=transport)
        self._server.connections.add(self.connection)

    def get_buffer(self, sizehint: int) -> memoryview:
        return memoryview(self._buffer)

    def buffer_updated(self, nbytes: int) -> None:
        assert self.connection is not None
        chunk = self._framer.feed(bytes(self._buffer[:nbytes]))
        for _ in range(chunk.overlong):
            message = f"invalid request: message longer than {self._server.max_message_bytes} bytes"
            self.connection.send(jsonrpc.error_response(None, RPCError(INVALID_REQUEST, message)))
        if chunk.text:
            self._server.receive(self.connection, chunk.text)

    def eof_received(self) -> bool:
        assert self.connection is not None
        self.connection.end_input()
        return True  # keep the transport open: the replies still pending go out

    def connection_lost(self, exc: Exception | None) -> None:
        if self.connection is not None:
            self.connection.lost()

    def pause_writing(self) -> None:
        if self.connection is not None:
            self.connection.pause_writing()

    def resume_writing(self) -> None:
        if self.connection is not None:
            self.connection.resume_writing()

    # -- Writer ----------------------------------------------------------------------------------

    def write(self, line: bytes) -> None:
        """Queue bytes, unless the transport is closing (asyncio would warn once per write)."""
        if self._transport is not None and not self._transport.is_closing():
            self._transport.write(line)

    def close(self) -> None:
        """Close the transport (what is buffered still goes out)."""
        if self._transport is not None:
            self._transport.close()

    def get_write_buffer_size(self) -> int:
        """Bytes the client has not read yet."""
        return 0 if self._transport is None else self._transport.get_write_buffer_size()

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        """The transport's details."""
        return default if self._transport is None else self._transport.get_extra_info(name, default)


def peer_of(sock: socket.socket | None) -> str:
    """The client's uid and pid from SO_PEERCRED (who moved the arm, for the log)."""
    if sock is None:
        return "unknown peer"
    try:
        credentials = sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    except OSError:
        return "unknown peer"
    pid, uid, _gid = struct.unpack("3i", credentials)
    return f"uid {uid} pid {pid}"
