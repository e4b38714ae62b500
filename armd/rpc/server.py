"""The Unix-socket server: newline-framed JSON-RPC 2.0, many clients, concurrent requests, state pushes.

Each request runs in its own task, so replies go out as they are ready and are matched by id. A
``stop`` runs in the socket's data callback, the moment its line arrives, before any queued work
and without waiting for the event loop to come round to it: lines are framed there, a line that
holds a stop is parsed and its stops run at once (``receive``). Every other line waits on its
connection, stamped with the stop count at its arrival (a stop after it cancels its motions,
-32005), and the dispatcher (``armd.rpc.dispatch``) parses the lines and starts their requests a
few per pass of the event loop, connections in turn. Each connection may have
``MAX_PENDING_REQUESTS`` requests queued or running before its next line waits, and a batch has at
most ``MAX_BATCH_ENTRIES`` (a longer one is refused after reading that many). Nothing ever awaits a
client's drain (``armd.rpc.connection``): a slow or dead client never holds up the event loop, the
controller or the other clients.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import fcntl
import logging
import math
import os
import socket
import stat
import threading
from functools import partial
from pathlib import Path
from typing import Any

from armd.rpc import jsonrpc
from armd.rpc.api import Methods
from armd.rpc.connection import MAX_PENDING_REQUESTS, Connection, SocketProtocol
from armd.rpc.dispatch import Dispatcher
from armd.rpc.jsonrpc import INVALID_REQUEST, RPCError
from armd.rpc.params import MAX_SUBSCRIBE_HZ

__all__ = ["MAX_BATCH_ENTRIES", "MAX_MESSAGE_BYTES", "MAX_PENDING_REQUESTS", "Connection", "Server", "ServerThread"]

log = logging.getLogger(__name__)

MAX_MESSAGE_BYTES = 1 << 20
MAX_BATCH_ENTRIES = MAX_PENDING_REQUESTS  # a longer batch is refused whole (-32600)
STOP_MARK = b'"stop"'  # a line without these bytes holds no stop request
STOP_LINE_BYTES = 64 << 10  # a longer line holding a stop has it run when the line's turn comes
PUBLISH_TICK_S = 1.0 / MAX_SUBSCRIBE_HZ
SOCKET_MODE = 0o660
LISTEN_BACKLOG = 64


class SocketInUseError(RuntimeError):
    """Another service already serves this socket path, or the path is not a socket."""


class StatePublisher:
    """Sends ``state`` notifications to subscribers, each at its own rate, reading and encoding state once per tick.

    Ticks fall on a grid of ``PUBLISH_TICK_S``, so the cost is bounded by the fastest rate allowed,
    not by the number of subscribers.
    """

    def __init__(self, read_state: Any) -> None:
        self._read_state = read_state
        self._subscribers: dict[Connection, tuple[float, float]] = {}  # conn -> (period, next due)
        self._changed = asyncio.Event()

    def add(self, connection: Connection, rate_hz: float) -> None:
        """Subscribe a connection (or change its rate); the first notification goes out at once."""
        loop = asyncio.get_running_loop()
        self._subscribers[connection] = (1.0 / rate_hz, loop.time())
        self._changed.set()

    def remove(self, connection: Connection) -> None:
        """Forget a connection's subscription."""
        self._subscribers.pop(connection, None)

    async def run(self) -> None:
        """Forever: sleep until the next subscriber is due, then send one shared encoded state to all due."""
        loop = asyncio.get_running_loop()
        while True:
            if not self._subscribers:
                self._changed.clear()
                await self._changed.wait()
                continue
            now = loop.time()
            # Serve on a fixed grid, so that however many subscribers (in whatever phases), state is read
            # and encoded at most MAX_SUBSCRIBE_HZ times a second; each keeps its own cadence on average.
            due_at = math.ceil(min(due for _, due in self._subscribers.values()) / PUBLISH_TICK_S) * PUBLISH_TICK_S
            if due_at > now:
                self._changed.clear()
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(self._changed.wait(), due_at - now)
                continue
            try:
                line = jsonrpc.encode(jsonrpc.notification("state", self._read_state()))
            except Exception:
                log.exception("reading state for subscribers failed")
                line = None
            for connection, (period, due) in list(self._subscribers.items()):
                if due <= now:
                    if line is not None:
                        try:
                            connection.notify_line(line)
                        except Exception:  # one subscriber's failure is its own: drop it, serve the others
                            log.exception("notifying a subscriber failed; dropping its subscription")
                            self.remove(connection)
                            continue
                    # Keep the cadence; after a stall, restart it rather than bursting to catch up.
                    next_due = due + period if due + period > now else now + period
                    self._subscribers[connection] = (period, next_due)


class Server:
    """Serves the method table on a Unix socket; ``start`` binds (refusing a live socket), ``close`` ends it."""

    def __init__(
        self, methods: Methods, path: str | os.PathLike[str], *, max_message_bytes: int = MAX_MESSAGE_BYTES
    ) -> None:
        self.methods = methods
        self.path = Path(path)
        self.max_message_bytes = max_message_bytes
        self.publisher = StatePublisher(methods.state)
        self.connections: set[Connection] = set()
        self.dispatcher = Dispatcher()
        self._server: asyncio.AbstractServer | None = None
        self._claim: SocketClaim | None = None
        self._publisher_task: asyncio.Task[None] | None = None
        self._dispatcher_task: asyncio.Task[None] | None = None

    async def start(self, claim: SocketClaim | None = None) -> None:
        """Listen on ``claim`` (a path claimed earlier), or claim the path now; SocketInUseError if it is live."""
        self._claim = claim if claim is not None else SocketClaim(self.path)
        sock = self._claim.listen()
        loop = asyncio.get_running_loop()
        self._server = await loop.create_unix_server(partial(SocketProtocol, self), sock=sock)
        self._publisher_task = asyncio.create_task(self.publisher.run(), name="armd-state-publisher")
        self._dispatcher_task = asyncio.create_task(self.dispatcher.run(), name="armd-dispatcher")
        log.info("serving on %s", self.path)

    async def finish_pending(self, timeout: float) -> None:
        """Stop accepting clients and give pending requests up to ``timeout`` s to be answered
        (after a ``stop``, waits get their -32005 reply instead of a closed connection)."""
        if self._server is not None:
            self._server.close()
        pending = [asyncio.ensure_future(c.idle.wait()) for c in self.connections if not c.idle.is_set()]
        if pending:
            await asyncio.wait(pending, timeout=timeout)
            for waiter in pending:
                waiter.cancel()

    async def close(self) -> None:
        """Stop accepting, close every connection, remove the socket file and release the lock."""
        if self._server is not None:
            self._server.close()
        for connection in list(self.connections):
            connection.drop_queued()
            for task in list(connection.tasks):
                task.cancel()  # only the waiting is cancelled; the controller's close() ends motion
            connection.close()
        self.connections.clear()
        for background in (self._publisher_task, self._dispatcher_task):
            if background is not None:
                background.cancel()
                try:
                    await background
                except asyncio.CancelledError:
                    pass
                except Exception:  # it died earlier: said here, and the shutdown (the exit policy) goes on
                    log.exception("the server's %s had failed", background.get_name())
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None
        if self._claim is not None:
            self._claim.release()
            self._claim = None

    def receive(self, connection: Connection, text: bytes) -> None:
        """Lines just received (one text, joined by newlines): run the stops among them now, queue the others.

        Called from the socket's data callback, so a stop waits for no other work. The lines before a
        stop are stamped with the stop count before it, so its stop cancels them when they run.
        """
        epoch = self.methods.epoch()
        if STOP_MARK not in text:
            connection.add_lines(text, epoch)
            return
        waiting: list[bytes] = []
        for line in text.split(b"\n"):
            if len(line) <= STOP_LINE_BYTES and STOP_MARK in line and self._stop_line(connection, line, epoch):
                connection.add_lines(b"\n".join(waiting), epoch)
                waiting = []
                epoch = self.methods.epoch()
            else:
                waiting.append(line)
        connection.add_lines(b"\n".join(waiting), epoch)

    def _stop_line(self, connection: Connection, line: bytes, epoch: int) -> bool:
        """If ``line`` holds a stop request (alone or in a batch), admit it now, which runs its stops; else False."""
        try:
            value = jsonrpc.parse(line, MAX_BATCH_ENTRIES)
        except RPCError:
            return False  # its error is answered in its turn
        entries = value if isinstance(value, list) else [value]
        if not any(_is_stop(entry) for entry in entries):
            return False
        self._admit(connection, value, epoch)
        return True

    async def handle_line(self, connection: Connection, line: bytes) -> None:
        """One message from a client that is not on the socket (a WebSocket): received as a socket line is
        (its newlines, JSON whitespace, made spaces); returns once the connection has room for more."""
        self.receive(connection, line.replace(b"\n", b" "))
        await connection.room.wait()

    def admit_line(self, connection: Connection, line: bytes, epoch: int) -> None:
        """Parse one line (a request or a batch) in its turn, and admit it."""
        try:
            value = jsonrpc.parse(line, MAX_BATCH_ENTRIES)
        except RPCError as exc:
            connection.send(jsonrpc.error_response(None, exc))
            return
        self._admit(connection, value, epoch)

    def _admit(self, connection: Connection, value: Any, epoch: int) -> None:
        """Run the stops of a parsed line now, queue its other requests (stamped ``epoch``, or after its own
        stops); the replies go out when all are in (a batch as one array)."""
        if value == []:
            connection.send(jsonrpc.error_response(None, RPCError(INVALID_REQUEST, "invalid request: empty batch")))
            return
        entries = value if isinstance(value, list) else [value]
        replies = Replies(connection, len(entries), batch=isinstance(value, list))
        stops = [index for index, entry in enumerate(entries) if _is_stop(entry)]
        for index in stops:  # never queued: a stop reaches the controller before any other work, its batch's too
            replies.settle(index, self._stop_now(connection, entries[index]))
        if stops:
            epoch = self.methods.epoch()  # the batch's other entries come after its stops
        for index, entry in enumerate(entries):
            if index not in stops:
                connection.queue(partial(self._run, connection, entry, replies, index, epoch))
        self.dispatcher.submit(connection)

    def _stop_now(self, connection: Connection, value: Any) -> dict[str, Any] | None:
        """The response to one ``stop`` request value, run synchronously (None for a notification)."""
        request = _request(value)
        if not isinstance(request, jsonrpc.Request):
            return request
        try:
            result = self.methods.stop_now(request.params, connection)
        except RPCError as exc:
            return _reply(request, error=exc)
        return _reply(request, result)

    async def _run(self, connection: Connection, entry: Any, replies: Replies, index: int, epoch: int) -> None:
        """One queued request, now started by the dispatcher."""
        replies.settle(index, await self._respond(connection, entry, epoch))

    async def _respond(self, connection: Connection, value: Any, epoch: int) -> dict[str, Any] | None:
        """The response to one request value, or None for a notification (``epoch``: see ``Methods.call``)."""
        request = _request(value)
        if not isinstance(request, jsonrpc.Request):
            return request
        try:
            result = await self.methods.call(request.method, request.params, connection, epoch=epoch)
        except RPCError as exc:
            return _reply(request, error=exc)
        return _reply(request, result)


def _request(value: Any) -> jsonrpc.Request | dict[str, Any]:
    """The request a value is, or the error response it gets (-32600)."""
    try:
        return jsonrpc.to_request(value)
    except RPCError as exc:
        return jsonrpc.error_response(jsonrpc.request_id_of(value), exc)


def _reply(request: jsonrpc.Request, result: Any = None, *, error: RPCError | None = None) -> dict[str, Any] | None:
    """The response to a request (its result, or its error); None for a notification."""
    if request.is_notification:
        return None
    if error is not None:
        return jsonrpc.error_response(request.id, error)
    return jsonrpc.result_response(request.id, result)


class Replies:
    """The replies of one line: sent once every entry has one (a batch as one array, in entry order)."""

    def __init__(self, connection: Connection, size: int, *, batch: bool) -> None:
        self._connection = connection
        self._replies: list[dict[str, Any] | None] = [None] * size
        self._left = size
        self._batch = batch

    def settle(self, index: int, reply: dict[str, Any] | None) -> None:
        """Entry ``index`` is answered (None: a notification); the last one sends them all."""
        self._replies[index] = reply
        self._left -= 1
        if self._left:
            return
        answered = [r for r in self._replies if r is not None]
        if answered:
            self._connection.send(answered if self._batch else answered[0])


def _is_stop(entry: Any) -> bool:
    """Whether a request value is a ``stop`` (run the moment it is read)."""
    return isinstance(entry, dict) and entry.get("method") == "stop"


class SocketClaim:
    """The service's hold on a socket path: an exclusive lock file beside it, then (``listen``) the socket.

    Claim it before opening the bus, so a second service is refused before it touches the servos;
    listen only once the service is ready, so no client ever connects to a service still starting
    (it would wait unanswered, or be reset when start-up fails).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._released = False
        self.sock: socket.socket | None = None
        self._lock_fd = acquire_lock(self.path)
        try:
            check_replaceable(self.path)
        except BaseException:
            os.close(self._lock_fd)
            raise

    def listen(self) -> socket.socket:
        """Bind and listen on the claimed path (once); the socket to serve."""
        if self.sock is None:
            self.sock = bind_socket(self.path)
        return self.sock

    def release(self) -> None:
        """Close the socket, remove the socket and lock files, release the lock (once)."""
        if self._released:
            return
        self._released = True
        if self.sock is not None:
            self.sock.close()
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
        with contextlib.suppress(FileNotFoundError):
            _lock_path(self.path).unlink()
        os.close(self._lock_fd)


def _lock_path(path: Path) -> Path:
    """The lock file beside a socket path."""
    return path.with_name(path.name + ".lock")


def acquire_lock(path: Path) -> int:
    """An exclusive lock beside the socket, held for the service's lifetime; a second service is refused.

    The directory must not be writable by other users and the lock file is never a symlink: in a
    directory anyone can write, another user could point it at a file the service would create.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    if os.stat(path.parent).st_mode & stat.S_IWOTH:
        raise SocketInUseError(
            f"the socket directory {path.parent} is writable by every user; "
            "give the service a directory only it (and its group) can write, such as $RUNTIME_DIRECTORY"
        )
    lock = _lock_path(path)
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o600)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise SocketInUseError(f"{lock} is a symbolic link; refusing to follow it") from None
        raise
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            raise SocketInUseError(f"another armd service is already serving {path}; stop it first") from None
        raise
    return fd


def check_replaceable(path: Path) -> None:
    """SocketInUseError unless path is free or a stale socket (nobody listening), which may be replaced."""
    if path.exists() or path.is_symlink():
        if not stat.S_ISSOCK(path.lstat().st_mode):
            raise SocketInUseError(f"{path} exists and is not a socket; refusing to replace it")
        if socket_is_live(path):
            raise SocketInUseError(f"another armd service is already serving {path}; stop it first")


def bind_socket(path: Path) -> socket.socket:
    """A listening Unix socket at path, mode 0660; a stale socket file (nobody listening) is replaced."""
    check_replaceable(path)
    if path.is_symlink() or path.exists():
        log.warning("replacing stale socket %s (left by a service that did not shut down)", path)
        path.unlink()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(str(path))
        os.chmod(path, SOCKET_MODE)
        sock.listen(LISTEN_BACKLOG)
        sock.setblocking(False)
    except BaseException:
        sock.close()
        raise
    return sock


def socket_is_live(path: Path) -> bool:
    """Whether something accepts connections on the Unix socket at path."""
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.connect(str(path))
    except (ConnectionRefusedError, FileNotFoundError):
        return False
    except OSError as exc:
        if exc.errno == errno.ECONNREFUSED:
            return False
        raise
    finally:
        probe.close()
    return True


class ServerThread:
    """A Server on its own event loop in a background thread: for an in-process service (``reach --sim``, tests)."""

    def __init__(self, methods: Methods, path: str | os.PathLike[str], **options: Any) -> None:
        self._methods = methods
        self._path = path
        self._options = options
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="armd-server", daemon=True)
        self.server: Server | None = None

    def start(self) -> None:
        """Claim the socket (errors are raised here), then serve it from the loop thread."""
        try:
            claim = SocketClaim(self._path)
        except BaseException:
            self._loop.close()
            raise
        self._thread.start()
        self.server = Server(self._methods, self._path, **self._options)
        asyncio.run_coroutine_threadsafe(self.server.start(claim), self._loop).result()

    def close(self) -> None:
        """Close the server and end the loop thread."""
        if self.server is not None:
            asyncio.run_coroutine_threadsafe(self.server.close(), self._loop).result()
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join()
        self._loop.close()

    def __enter__(self) -> ServerThread:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
