"""The Unix-socket server: newline-framed JSON-RPC 2.0, many clients, concurrent requests, state pushes.

Each request runs in its own task, so replies go out as they are ready and are matched by id. A
``stop`` runs as soon as its line is parsed; every other request is queued on its connection and
started by the dispatcher (``armd.rpc.dispatch``), a few per pass of the event loop, connections in
turn; each connection may have ``MAX_PENDING_REQUESTS`` requests (batch entries count one each)
queued or running, and a batch has at most ``MAX_BATCH_ENTRIES``. Nothing ever awaits a client's
drain: a client whose unread output passes ``MAX_PENDING_OUTPUT``
is disconnected, and notifications are skipped for a client that is behind, so a slow or dead
client never holds up the event loop, the controller or the other clients.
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
import struct
import threading
from functools import partial
from pathlib import Path
from typing import Any

from armd.rpc import jsonrpc
from armd.rpc.api import Methods
from armd.rpc.dispatch import Dispatcher, Job, Lane
from armd.rpc.jsonrpc import INVALID_REQUEST, RPCError
from armd.rpc.params import MAX_SUBSCRIBE_HZ

log = logging.getLogger(__name__)

MAX_MESSAGE_BYTES = 1 << 20
MAX_PENDING_OUTPUT = 4 << 20
NOTIFY_BACKLOG_BYTES = 256 << 10
MAX_PENDING_REQUESTS = 64  # per connection, batch entries each; beyond it the server stops reading that client
MAX_BATCH_ENTRIES = MAX_PENDING_REQUESTS  # a longer batch is refused whole (-32600)
PUBLISH_TICK_S = 1.0 / MAX_SUBSCRIBE_HZ
SOCKET_MODE = 0o660
LISTEN_BACKLOG = 64
READERS_EXIT_S = 1.0  # on close, how long the connections' readers get to see their end of stream


class SocketInUseError(RuntimeError):
    """Another service already serves this socket path, or the path is not a socket."""


class Connection:
    """One client: writes without ever waiting on it, its pending requests, its subscription."""

    def __init__(self, server: Server, writer: asyncio.StreamWriter) -> None:
        self._server = server
        self._writer = writer
        self.tasks: set[asyncio.Task[None]] = set()
        self.slots = asyncio.Semaphore(MAX_PENDING_REQUESTS)
        self.lane = Lane(self._start)
        self.reader: asyncio.Task[None] | None = None  # the task reading this connection
        self.outstanding = 0  # requests queued or running
        self.idle = asyncio.Event()
        self.idle.set()
        self.closed = False
        self.dropped_notifications = 0
        self.peer = peer_of(writer.get_extra_info("socket"))

    def send(self, message: Any) -> None:
        """Queue one reply; a client that stopped reading is disconnected rather than waited for."""
        line = jsonrpc.encode(message)
        if self.closed:
            return
        if self._writer.transport.get_write_buffer_size() + len(line) > MAX_PENDING_OUTPUT:
            log.warning("client not reading (%d bytes unread): disconnecting it", MAX_PENDING_OUTPUT)
            self.close()
            return
        self._writer.write(line)

    def notify_line(self, line: bytes) -> None:
        """Queue a state notification, or skip it while the client is behind (the next one supersedes it)."""
        if self.closed:
            return
        if self._writer.transport.get_write_buffer_size() > NOTIFY_BACKLOG_BYTES:
            self.dropped_notifications += 1
            return
        self._writer.write(line)

    def queue(self, job: Job) -> None:
        """Hand a request's job to the dispatcher (its slot is taken)."""
        self.outstanding += 1
        self.idle.clear()
        self._server.dispatcher.submit(self.lane, job)

    def drop_queued(self) -> None:
        """Forget the jobs not yet started (the server is closing), freeing their slots."""
        dropped = self._server.dispatcher.drop(self.lane)
        for _ in range(dropped):
            self.slots.release()
        self.outstanding -= dropped
        if not self.outstanding:
            self.idle.set()

    def _start(self, job: Job) -> None:
        """The dispatcher's turn for one of this connection's jobs: run it as a task."""
        task = asyncio.create_task(job())
        self.tasks.add(task)
        task.add_done_callback(self._finished)

    def _finished(self, task: asyncio.Task[None]) -> None:
        """A request task is done: forget it and free its slot."""
        self.tasks.discard(task)
        self.slots.release()
        self.outstanding -= 1
        if not self.outstanding:
            self.idle.set()

    def subscribe(self, rate_hz: float) -> None:
        """Start or re-rate this connection's state notifications."""
        self._server.publisher.add(self, rate_hz)

    def close(self) -> None:
        """Stop sending, forget the subscription and close the transport (pending motions continue)."""
        if self.closed:
            return
        self.closed = True
        if self.dropped_notifications:
            log.info("a client that read too slowly missed %d state notifications", self.dropped_notifications)
        self._server.publisher.remove(self)
        self._writer.close()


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
        self._server = await asyncio.start_unix_server(self._serve, sock=sock, limit=self.max_message_bytes)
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
        readers = []
        for connection in list(self.connections):
            connection.drop_queued()
            for task in list(connection.tasks):
                task.cancel()  # only the waiting is cancelled; the controller's close() ends motion
            if connection.reader is not None:
                readers.append(connection.reader)
            connection.close()  # its reader meets the end of the stream and returns
        if readers:
            await asyncio.wait(readers, timeout=READERS_EXIT_S)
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

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """One connection: read lines until EOF, each handled in its own task."""
        connection = Connection(self, writer)
        connection.reader = asyncio.current_task()
        self.connections.add(connection)
        try:
            while not connection.closed:
                try:
                    line = await reader.readuntil(b"\n")
                except asyncio.IncompleteReadError as exc:
                    line = exc.partial  # a last line without its newline still counts
                    if line.strip():
                        await self.handle_line(connection, line)
                    break
                except asyncio.LimitOverrunError as exc:
                    message = f"invalid request: message longer than {self.max_message_bytes} bytes"
                    connection.send(jsonrpc.error_response(None, RPCError(INVALID_REQUEST, message)))
                    await _skip_line(reader, exc)
                    continue
                if line.strip():
                    try:
                        await self.handle_line(connection, line)
                    except Exception:  # a bug in the reader's own path: logged; the connection goes on
                        log.exception("handling a request line from %s failed", connection.peer)
                await asyncio.sleep(0)  # one line per pass: a client that pipelines lines cannot hog the loop
        except (ConnectionError, OSError):
            pass
        finally:
            # A client may half-close after its last request: its pending replies still go out.
            # (A client that vanished costs nothing here; its accepted motions carry on either way.)
            try:
                if not connection.idle.is_set():
                    await connection.idle.wait()
            finally:
                self.connections.discard(connection)
                connection.close()

    async def handle_line(self, connection: Connection, line: bytes) -> None:
        """Parse one line (a request or a batch): run its stops now, queue the rest; replies go out when all are in."""
        try:
            value = jsonrpc.parse(line)
        except RPCError as exc:
            connection.send(jsonrpc.error_response(None, exc))
            return
        if isinstance(value, list) and not 0 < len(value) <= MAX_BATCH_ENTRIES:
            why = "empty batch" if not value else f"a batch of {len(value)} entries (at most {MAX_BATCH_ENTRIES})"
            connection.send(jsonrpc.error_response(None, RPCError(INVALID_REQUEST, f"invalid request: {why}")))
            return
        entries = value if isinstance(value, list) else [value]
        replies = Replies(connection, len(entries), batch=isinstance(value, list))
        stops = [index for index, entry in enumerate(entries) if _is_stop(entry)]
        for index in stops:  # never queued: a stop reaches the controller before any other work, its batch's too
            replies.settle(index, await self._respond(connection, entries[index]))
        epoch = self.methods.epoch()  # stamped on arrival: a stop read after it cancels their motions
        for index, entry in enumerate(entries):
            if index in stops:
                continue
            await connection.slots.acquire()  # backpressure on this client alone
            if connection.closed:  # closed while this reader waited for a slot: nobody reads the replies
                connection.slots.release()
                return
            connection.queue(partial(self._run, connection, entry, replies, index, epoch))

    async def _run(self, connection: Connection, entry: Any, replies: Replies, index: int, epoch: int) -> None:
        """One queued request, now started by the dispatcher."""
        replies.settle(index, await self._respond(connection, entry, epoch))

    async def _respond(self, connection: Connection, value: Any, epoch: int | None = None) -> dict[str, Any] | None:
        """The response to one request value, or None for a notification (``epoch``: see ``Methods.call``)."""
        try:
            request = jsonrpc.to_request(value)
        except RPCError as exc:
            return jsonrpc.error_response(jsonrpc.request_id_of(value), exc)
        try:
            result = await self.methods.call(request.method, request.params, connection, epoch=epoch)
        except RPCError as exc:
            response = jsonrpc.error_response(request.id, exc)
        else:
            response = jsonrpc.result_response(request.id, result)
        return None if request.is_notification else response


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


async def _skip_line(reader: asyncio.StreamReader, overrun: asyncio.LimitOverrunError) -> None:
    """Discard the rest of an oversized line, a limit's worth at a time, so the connection can go on."""
    while True:
        await reader.readexactly(overrun.consumed)
        try:
            await reader.readuntil(b"\n")
            return
        except asyncio.LimitOverrunError as again:
            overrun = again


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
