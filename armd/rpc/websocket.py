"""The web face: the page, and ``/rpc``, a WebSocket carrying exactly the socket API's JSON-RPC messages.

One text message is one JSON-RPC message (a request or a batch); replies and ``state``
notifications come back the same way, from the same dispatch and the same state publisher as the
Unix socket. HTTP and the WebSocket protocol are the ``websockets`` library's, on the service's
own event loop. Who may connect: on a loopback address anyone local, as on the socket; on any other
address only a client holding the token (an ``Authorization: Bearer`` header, or an
``authenticate`` request as its first message). Either way an upgrade whose ``Origin`` is not the
page's own is refused, so a page on another site cannot drive the arm through a visitor's browser.
"""

from __future__ import annotations

import asyncio
import contextlib
import email.utils
import hmac
import ipaddress
import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from websockets.asyncio.server import Server as ProtocolServer
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from armd.rpc import jsonrpc
from armd.rpc.jsonrpc import RPCError
from armd.rpc.server import MAX_MESSAGE_BYTES, Connection, Server
from armd.rpc.tokens import read_token, token_path

log = logging.getLogger(__name__)
# The library logs each refused or broken handshake (scanners, bad frames) with a traceback: keep its warnings only.
_protocol_log = logging.getLogger(__name__ + ".protocol")
_protocol_log.setLevel(logging.WARNING)

PAGE_DIR = Path(__file__).with_name("web")
PAGE_FILES: dict[str, tuple[str, str]] = {  # URL path -> (file in PAGE_DIR, content type)
    "/": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/view.js": ("view.js", "text/javascript; charset=utf-8"),
    "/style.css": ("style.css", "text/css; charset=utf-8"),
    "/favicon.svg": ("favicon.svg", "image/svg+xml"),
}
RPC_PATH = "/rpc"
AUTH_METHOD = "authenticate"
AUTH_FAILED = -32007
POLICY_VIOLATION = 1008  # WebSocket close code
DEFAULT_HOST = "127.0.0.1"
MAX_AUTH_FAILURES = 5  # per client address within AUTH_WINDOW_S; then it is refused until the window passes
AUTH_WINDOW_S = 60.0
PAGE_HEADERS = (
    ("Cache-Control", "no-cache"),
    ("X-Content-Type-Options", "nosniff"),
    # Nothing from elsewhere, and no framing by another site (which could trick clicks on STOP's neighbours).
    ("Content-Security-Policy", "default-src 'self'; connect-src 'self'; frame-ancestors 'none'"),
    ("X-Frame-Options", "DENY"),
)
LOOPBACK_NAMES = frozenset({"localhost"})


class WebAddressError(ValueError):
    """The web address is malformed, or is not loopback while no token exists."""


@dataclass(frozen=True)
class WebPlan:
    """Where to serve the page, and the token clients must show (None: loopback, no credentials)."""

    host: str
    port: int
    token: str | None


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (an IPv6 host in brackets) as (host, port); the host defaults to 127.0.0.1."""
    host, colon, port_text = text.strip().rpartition(":")
    if not colon:
        host = DEFAULT_HOST
    elif host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host or not host:
        raise WebAddressError(f"web address {text!r}: write [HOST:]PORT, an IPv6 host in brackets ([::1]:8080)")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise WebAddressError(f"web address {text!r}: the port must be a number in 0..65535, got {port_text!r}")
    return host, int(port_text)


def is_loopback(host: str) -> bool:
    """Whether a host name or address is this machine's loopback (any other name counts as not)."""
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def plan_web(option: str | None, configured: str | None, environ: Mapping[str, str] | None = None) -> WebPlan | None:
    """The web service to run (``--http`` over the config's ``service.http``), or None when neither asks for one.

    A non-loopback address is refused while no token exists: ``serve`` never creates one.
    """
    text = option or configured
    if not text:
        return None
    host, port = parse_address(text)
    if is_loopback(host):
        return WebPlan(host, port, None)
    token = read_token(environ)
    if token is None:
        raise WebAddressError(
            f"refusing to serve the web page on {text} (not a loopback address) without a token: "
            f"run `armd http-token` first (it writes {token_path(environ)})"
        )
    return WebPlan(host, port, token)


class FailureLimiter:
    """Counts failed authentications per client address; past ``MAX_AUTH_FAILURES`` in a window, refuses it."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._failures: dict[str, list[float]] = {}

    def _recent(self, address: str) -> list[float]:
        """The failure times of an address within the window (older ones forgotten)."""
        horizon = self._clock() - AUTH_WINDOW_S
        recent = [t for t in self._failures.get(address, ()) if t > horizon]
        if recent:
            self._failures[address] = recent
        else:
            self._failures.pop(address, None)
        return recent

    def blocked(self, address: str) -> bool:
        """Whether this address has used up its failures for now."""
        return len(self._recent(address)) >= MAX_AUTH_FAILURES

    def failed(self, address: str, why: str) -> None:
        """Record (and log, up to the limit) one failed authentication."""
        count = len(self._recent(address)) + 1
        self._failures.setdefault(address, []).append(self._clock())
        if count < MAX_AUTH_FAILURES:
            log.warning("web: authentication failed from %s (%s)", address, why)
        elif count == MAX_AUTH_FAILURES:
            log.warning(
                "web: authentication failed from %s (%s); %d failures: it is refused for %g s",
                address, why, count, AUTH_WINDOW_S,
            )  # fmt: skip


class WebSocketWriter:
    """What a socket ``Connection`` writes to, over a WebSocket: each line it writes becomes one text message.

    The socket server's own ``Connection`` (its output limits, skipped notifications, subscription,
    pending requests) then serves a web client unchanged. Messages go out in order from one task;
    nothing here ever waits on the client.
    """

    def __init__(self, websocket: ServerConnection) -> None:
        self._websocket = websocket
        self._outbox: asyncio.Queue[str | None] = asyncio.Queue()  # None: the end, close after what is queued
        self._queued_bytes = 0
        self._close = (1000, "")
        self._closing: asyncio.Task[None] | None = None
        self.transport = self  # Connection asks its writer's transport how much is unread
        self.task = asyncio.create_task(self._write_out())

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        """No Unix peer credentials on a WebSocket (the session names its address instead)."""
        return default

    def get_write_buffer_size(self) -> int:
        """Bytes queued here or in the TCP transport that the client has not read yet."""
        transport = self._websocket.transport
        return self._queued_bytes + (transport.get_write_buffer_size() if transport is not None else 0)

    def write(self, line: bytes) -> None:
        """Queue one encoded message (a reply or a notification, newline-terminated as on the socket)."""
        text = line.decode().rstrip("\n")
        self._queued_bytes += len(text)
        self._outbox.put_nowait(text)

    def finish(self, code: int = 1000, reason: str = "") -> None:
        """No more messages: what is queued goes out, then the WebSocket closes with ``code``."""
        self._close = (code, reason)
        self._outbox.put_nowait(None)

    def close(self) -> None:
        """Close now (the Connection gave up on a client that does not read, or is done with it)."""
        if self._closing is None:
            self._closing = asyncio.create_task(self._websocket.close(*self._close))

    async def _write_out(self) -> None:
        """Send the queued messages in order until ``finish``, then close."""
        with contextlib.suppress(ConnectionClosed):
            while (text := await self._outbox.get()) is not None:
                self._queued_bytes -= len(text)
                await self._websocket.send(text)
            await self._websocket.close(*self._close)


class WebServer:
    """Serves the page and ``/rpc`` on a TCP address for a socket ``Server`` (its method table, its request
    handling and its state publisher); ``start`` binds, ``close`` ends every web client."""

    def __init__(self, server: Server, plan: WebPlan, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.server = server
        self.plan = plan
        self.limiter = FailureLimiter(clock)
        self.connections: set[Connection] = set()
        self._loopback = is_loopback(plan.host)
        self._files = {path: (kind, (PAGE_DIR / name).read_bytes()) for path, (name, kind) in PAGE_FILES.items()}
        self._protocol: ProtocolServer | None = None

    @property
    def port(self) -> int:
        """The bound port (the one chosen when the plan said 0)."""
        assert self._protocol is not None, "not started"
        return int(self._protocol.sockets[0].getsockname()[1])

    @property
    def url(self) -> str:
        """The page's address."""
        host = f"[{self.plan.host}]" if ":" in self.plan.host else self.plan.host
        return f"http://{host}:{self.port}/"

    async def start(self) -> None:
        """Bind and serve (OSError if the address is taken)."""
        self._protocol = await serve(
            self._serve, self.plan.host, self.plan.port, process_request=self._process_request,
            max_size=MAX_MESSAGE_BYTES, compression=None, server_header=None, logger=_protocol_log,
        )  # fmt: skip
        credentials = "a token" if self.plan.token else "no credentials (loopback)"
        log.info("serving the web page on %s (needs %s)", self.url, credentials)

    async def close(self) -> None:
        """Stop accepting, cancel pending waits, close every web client."""
        if self._protocol is None:
            return
        for connection in list(self.connections):
            for task in list(connection.tasks):
                task.cancel()  # only the waiting is cancelled; the controller's close() ends motion
        self._protocol.close()
        await self._protocol.wait_closed()
        self._protocol = None

    # -- HTTP: the page's files, and the checks before an upgrade -------------------------------

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        """A file of the page, a refusal, or None to let the WebSocket upgrade of ``/rpc`` proceed."""
        path = urlsplit(request.path).path
        if path != RPC_PATH:
            return self._page_file(connection, path)
        host = request.headers.get("Host", "")
        address = remote_address(connection)
        if self._loopback and not is_loopback(urlsplit(f"//{host}").hostname or ""):
            # A foreign name resolving to 127.0.0.1 (DNS rebinding) would otherwise make its Origin "its own".
            log.warning("web: refused an upgrade from %s for Host %r (not a loopback name)", address, host)
            return connection.respond(403, "Host must name this machine's loopback\n")
        origin = request.headers.get("Origin")
        if origin is not None and origin != f"http://{host}":
            log.warning("web: refused an upgrade from %s with Origin %r (not http://%s)", address, origin, host)
            return connection.respond(403, "a page from another origin may not use this service\n")
        if self.plan.token is None:
            return None
        if self.limiter.blocked(address):
            return connection.respond(429, "too many failed authentications; try again later\n")
        authorization = request.headers.get("Authorization")
        if authorization is not None and not self._token_matches(authorization.removeprefix("Bearer ").strip()):
            self.limiter.failed(address, "wrong token in the Authorization header")
            return connection.respond(401, "wrong token\n")
        return None

    def _page_file(self, connection: ServerConnection, path: str) -> Response:
        """One of the page's files (or 404)."""
        found = self._files.get(path)
        if found is None:
            return connection.respond(404, f"no such page: {path}\n")
        content_type, body = found
        headers = Headers(
            [
                ("Date", email.utils.formatdate(usegmt=True)),
                ("Connection", "close"),
                ("Content-Length", str(len(body))),
                ("Content-Type", content_type),
                *PAGE_HEADERS,
            ]
        )
        return Response(200, "OK", headers, body)

    def _token_matches(self, token: Any) -> bool:
        """Whether a presented token is the service's (in constant time)."""
        expected = self.plan.token
        if not isinstance(token, str) or expected is None:
            return False
        return hmac.compare_digest(token.encode(), expected.encode())

    # -- WebSocket: messages in, replies and notifications out ----------------------------------

    async def _serve(self, websocket: ServerConnection) -> None:
        """One client, served as the socket serves a connection: each message through ``Server.handle_line``."""
        assert websocket.request is not None
        writer = WebSocketWriter(websocket)
        connection = Connection(self.server, writer)
        address = remote_address(websocket)
        connection.peer = f"web {address}"
        # A wrong Authorization header was refused before the upgrade; one that is there is right.
        authenticated = self.plan.token is None or websocket.request.headers.get("Authorization") is not None
        self.connections.add(connection)
        try:
            first = True
            async for message in websocket:
                if first:
                    first = False
                    authenticated, consumed = self._first_message(connection, writer, address, message, authenticated)
                    if not authenticated:
                        break
                    if consumed:
                        continue
                line = message.encode() if isinstance(message, str) else message
                await self.server.handle_line(connection, line)  # the socket's own path: stops first, then queued
        except ConnectionClosed:
            pass
        finally:
            if not connection.idle.is_set():
                await connection.idle.wait()
            self.connections.discard(connection)
            writer.finish(*((1000, "") if authenticated else (POLICY_VIOLATION, "authentication failed")))
            await writer.task
            connection.close()

    def _first_message(
        self, connection: Connection, writer: WebSocketWriter, address: str, message: str | bytes, authenticated: bool
    ) -> tuple[bool, bool]:
        """(authenticated, consumed) after a client's first message: an ``authenticate`` request is answered
        here; any other is refused from a client that needed a token and sent none, else dispatched."""
        request = _as_request(message)
        if request is None or request.method != AUTH_METHOD:
            if not authenticated:
                self.limiter.failed(address, "no token sent")
                self._refuse(connection, request.id if request else None, "authentication required: send "
                             f"{AUTH_METHOD} {{token}} first, or an Authorization: Bearer header")
            return authenticated, False
        if self.plan.token is None:
            connection.send(jsonrpc.result_response(request.id, {"authenticated": True, "required": False}))
            return True, True
        token = request.params.get("token") if isinstance(request.params, dict) else None
        if self.limiter.blocked(address) or not self._token_matches(token):
            self.limiter.failed(address, "wrong token")
            self._refuse(connection, request.id, "authentication failed: wrong token")
            return False, True
        connection.send(jsonrpc.result_response(request.id, {"authenticated": True, "required": True}))
        return True, True

    @staticmethod
    def _refuse(connection: Connection, request_id: Any, message: str) -> None:
        """Answer with the authentication error (the client is then closed: policy violation)."""
        connection.send(jsonrpc.error_response(request_id, RPCError(AUTH_FAILED, message)))


def _as_request(message: str | bytes) -> jsonrpc.Request | None:
    """The message as a single request, or None (malformed, a batch, not a request)."""
    try:
        return jsonrpc.to_request(jsonrpc.parse(message.encode() if isinstance(message, str) else message))
    except RPCError:
        return None


def remote_address(connection: ServerConnection) -> str:
    """The client's IP address (the rate limit's key, and what the log names)."""
    address = connection.remote_address
    return str(address[0]) if address else "unknown"
