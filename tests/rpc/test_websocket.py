"""The WebSocket transport: the socket API's messages unchanged, and who may connect (token, Origin, Host)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
import stat
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import ClientConnection, connect

from armd.rpc.api import Methods
from armd.rpc.server import Server
from armd.rpc.tokens import ensure_token, read_token, token_path
from armd.rpc.websocket import (
    AUTH_FAILED,
    AUTH_WINDOW_S,
    MAX_AUTH_FAILURES,
    POLICY_VIOLATION,
    WebAddressError,
    WebPlan,
    WebServer,
    is_loopback,
    parse_address,
    plan_web,
)
from tests.support.chains import planar_two_link
from tests.support.fake_controller import FakeController
from tests.support.line_client import MALFORMED, LineClient

TOKEN = "a-test-token"
REPLY_TIMEOUT = 10.0
HANDSHAKE = (
    "GET /rpc HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
)


class FakeClock:
    """A clock the test moves (the rate limit's window without waiting for it)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@dataclass
class Services:
    """The Unix-socket server and the web server of one fake controller, on one event loop in a thread."""

    socket: Path
    web: WebServer
    fake: FakeController
    clock: FakeClock

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.web.port}/rpc"


@contextlib.contextmanager
def running(token: str | None) -> Iterator[Services]:
    """Both servers of a fake controller; the web one needs ``token`` (None: no credentials)."""
    fake = FakeController(planar_two_link())
    methods = Methods(fake)
    clock = FakeClock()
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    with tempfile.TemporaryDirectory(prefix="armd-", dir="/tmp") as directory:
        path = Path(directory) / "armd.sock"
        server = Server(methods, path)
        web = WebServer(server, WebPlan("127.0.0.1", 0, token), clock=clock)

        async def start() -> None:
            await server.start()
            await web.start()

        async def close() -> None:
            await web.close()
            await server.close()

        asyncio.run_coroutine_threadsafe(start(), loop).result(REPLY_TIMEOUT)
        try:
            yield Services(path, web, fake, clock)
        finally:
            asyncio.run_coroutine_threadsafe(close(), loop).result(REPLY_TIMEOUT)
            loop.call_soon_threadsafe(loop.stop)
            thread.join(REPLY_TIMEOUT)
            loop.close()
            methods.close()


@pytest.fixture
def open_services() -> Iterator[Services]:
    with running(None) as services:
        yield services


@pytest.fixture
def guarded() -> Iterator[Services]:
    with running(TOKEN) as services:
        yield services


def call(ws: ClientConnection, method: str, params: Any = None, request_id: int = 1) -> Any:
    """One request; the next reply (notifications skipped)."""
    message: dict[str, Any] = {"jsonrpc": "2.0", "method": method, "id": request_id}
    if params is not None:
        message["params"] = params
    ws.send(json.dumps(message))
    while True:
        reply = json.loads(ws.recv(timeout=REPLY_TIMEOUT))
        if "method" not in reply:
            return reply


def ws_connect(services: Services, **options: Any) -> ClientConnection:
    return connect(services.url, open_timeout=REPLY_TIMEOUT, **options)


# -- addresses and tokens -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [("8080", ("127.0.0.1", 8080)), ("0.0.0.0:80", ("0.0.0.0", 80)), ("[::1]:0", ("::1", 0)),
     ("localhost:9", ("localhost", 9))],
)  # fmt: skip
def test_addresses(text: str, expected: tuple[str, int]) -> None:
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["", "host:", "::1:80", "1.2.3.4:http", "70000", ":80"])
def test_bad_addresses_name_what_is_wrong(text: str) -> None:
    with pytest.raises(WebAddressError, match="web address"):
        parse_address(text)


def test_loopback() -> None:
    assert all(map(is_loopback, ["127.0.0.1", "127.3.0.1", "::1", "localhost", "LOCALHOST"]))
    assert not any(map(is_loopback, ["0.0.0.0", "192.168.1.2", "::", "example.org"]))


def test_a_non_loopback_address_is_refused_without_a_token_and_none_is_made(tmp_path: Path) -> None:
    env = {"STATE_DIRECTORY": str(tmp_path)}
    with pytest.raises(WebAddressError, match="armd http-token"):
        plan_web("0.0.0.0:8080", None, env)
    assert read_token(env) is None and not token_path(env).exists()
    assert plan_web(None, "8080", env) == WebPlan("127.0.0.1", 8080, None)
    assert plan_web(None, None, env) is None


def test_the_token_is_made_once_private_and_then_required(tmp_path: Path) -> None:
    env = {"STATE_DIRECTORY": str(tmp_path / "state")}
    token, created = ensure_token(env)
    assert created and len(token) >= 32
    assert ensure_token(env) == (token, False)
    assert stat.S_IMODE(token_path(env).stat().st_mode) == 0o600
    assert plan_web("0.0.0.0:8080", "9", env) == WebPlan("0.0.0.0", 8080, token)


# -- the same API ---------------------------------------------------------------------------------


def test_every_message_gets_the_same_reply_as_on_the_socket(open_services: Services) -> None:
    messages = [raw for raw, _code in MALFORMED.values()] + [
        b'{"jsonrpc": "2.0", "method": "state", "id": 7}',
        b'{"jsonrpc": "2.0", "method": "config", "id": "c"}',
        b'{"jsonrpc": "2.0", "method": "nope", "id": 1}',
        b'[{"jsonrpc": "2.0", "method": "state", "id": 1}, {"jsonrpc": "2.0", "method": "x", "id": 2}, 5]',
        b"[]",
    ]
    line_client = LineClient(open_services.socket)
    try:
        with ws_connect(open_services) as ws:
            for message in messages:
                line_client.send_raw(message + b"\n")
                ws.send(message.decode())
                assert json.loads(ws.recv(timeout=REPLY_TIMEOUT)) == line_client.read(), message
    finally:
        line_client.close()


def test_subscribe_pushes_state_notifications(open_services: Services) -> None:
    with ws_connect(open_services) as ws:
        assert call(ws, "subscribe", {"rate_hz": 50})["result"] == {"rate_hz": 50.0}
        notes = [json.loads(ws.recv(timeout=REPLY_TIMEOUT)) for _ in range(3)]
    assert all(note["method"] == "state" and "q" in note["params"] for note in notes)


def test_stop_never_waits_behind_a_pending_reach(open_services: Services) -> None:
    open_services.fake.hold = True
    with ws_connect(open_services) as ws:
        ws.send(json.dumps({"jsonrpc": "2.0", "method": "reach", "params": {"position": [0.3, 0.1, 0]}, "id": 1}))
        ws.send(json.dumps({"jsonrpc": "2.0", "method": "stop", "id": 2}))
        first, second = (json.loads(ws.recv(timeout=REPLY_TIMEOUT)) for _ in range(2))
    assert first == {"jsonrpc": "2.0", "id": 2, "result": {"stopped": True, "estop": False}}
    assert second["id"] == 1 and second["error"]["code"] == -32005


def test_a_client_that_never_reads_does_not_block_others(open_services: Services) -> None:
    with ws_connect(open_services, max_queue=1, close_timeout=0.5) as silent:  # stops reading after one message;
        # its own close then waits for a reply it no longer reads: a short close timeout ends it
        silent.send(json.dumps({"jsonrpc": "2.0", "method": "subscribe", "params": {"rate_hz": 100}, "id": 0}))
        for n in range(200):
            silent.send(json.dumps({"jsonrpc": "2.0", "method": "config", "id": n + 1}))
        with ws_connect(open_services) as busy:
            for n in range(50):
                assert "result" in call(busy, "state", request_id=n)


def test_the_page_and_its_files_are_served_and_nothing_else(open_services: Services) -> None:
    for path, kind in [("/", "text/html"), ("/app.js", "text/javascript"), ("/view.js", "text/javascript")]:
        status, headers, body = http_get(open_services.web.port, path)
        assert status == 200 and kind in headers["content-type"] and body
        assert "frame-ancestors 'none'" in headers["content-security-policy"]
    assert http_get(open_services.web.port, "/../pyproject.toml")[0] == 404
    assert http_get(open_services.web.port, "/rpc")[0] == 426  # not an upgrade


def http_get(port: int, path: str) -> tuple[int, dict[str, str], bytes]:
    """A plain HTTP/1.1 GET: status, lower-cased headers, body."""
    with socket.create_connection(("127.0.0.1", port), timeout=REPLY_TIMEOUT) as sock:
        sock.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
        data = read_all(sock)
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.lower().split(": ", 1) for line in lines[1:])
    return int(lines[0].split()[1]), headers, body


def read_all(sock: socket.socket) -> bytes:
    """Everything until the server closes (bounded by the socket's timeout)."""
    chunks = []
    while chunk := sock.recv(65536):
        chunks.append(chunk)
    return b"".join(chunks)


# -- who may connect ------------------------------------------------------------------------------


def test_a_foreign_origin_is_refused_and_the_own_origin_accepted(open_services: Services) -> None:
    port = open_services.web.port
    for origin in ("http://evil.example", "null", f"http://127.0.0.1:{port + 1}", f"https://127.0.0.1:{port}"):
        with pytest.raises(InvalidStatus) as refused:
            ws_connect(open_services, origin=origin)
        assert refused.value.response.status_code == 403
    with ws_connect(open_services, origin=f"http://127.0.0.1:{port}") as ws:
        assert call(ws, "state")["result"]["state"] == "holding"


def test_a_foreign_host_name_on_a_loopback_bind_is_refused(open_services: Services) -> None:
    """DNS rebinding: evil.example resolving to 127.0.0.1 would send Host and Origin both evil.example."""
    port = open_services.web.port
    host = f"evil.example:{port}"
    request = HANDSHAKE.format(port=port).replace(f"Host: 127.0.0.1:{port}", f"Host: {host}\r\nOrigin: http://{host}")
    with socket.create_connection(("127.0.0.1", port), timeout=REPLY_TIMEOUT) as sock:
        sock.sendall(request.encode())
        assert read_all(sock).startswith(b"HTTP/1.1 403")


def test_a_token_in_the_header_or_the_first_message(guarded: Services) -> None:
    with ws_connect(guarded, additional_headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
        assert call(ws, "state")["result"]["state"] == "holding"
    with ws_connect(guarded) as ws:
        assert call(ws, "authenticate", {"token": TOKEN})["result"] == {"authenticated": True, "required": True}
        assert call(ws, "state", request_id=2)["result"]["state"] == "holding"
        assert call(ws, "authenticate", {"token": TOKEN}, 3)["error"]["code"] == -32601  # only as the first message


def test_authenticate_first_on_an_open_service_says_none_is_required(open_services: Services) -> None:
    with ws_connect(open_services) as ws:
        assert call(ws, "authenticate", {"token": "any"})["result"] == {"authenticated": True, "required": False}
        assert call(ws, "state", request_id=2)["result"]["state"] == "holding"


def test_a_wrong_or_missing_token_is_refused_and_the_client_closed(guarded: Services) -> None:
    with pytest.raises(InvalidStatus) as refused:
        ws_connect(guarded, additional_headers={"Authorization": "Bearer wrong"})
    assert refused.value.response.status_code == 401
    for first in (("authenticate", {"token": "wrong"}), ("authenticate", None), ("state", None)):
        with ws_connect(guarded) as ws:
            reply = call(ws, *first)
            assert reply["error"]["code"] == AUTH_FAILED
            with pytest.raises(ConnectionClosed) as closed:
                ws.recv(timeout=REPLY_TIMEOUT)
            assert closed.value.rcvd is not None and closed.value.rcvd.code == POLICY_VIOLATION
    assert guarded.fake.calls == []  # nothing reached the controller


def test_failed_authentication_is_rate_limited_logged_and_the_service_keeps_serving(
    guarded: Services, caplog: pytest.LogCaptureFixture
) -> None:
    for _ in range(MAX_AUTH_FAILURES):
        with pytest.raises(InvalidStatus):
            ws_connect(guarded, additional_headers={"Authorization": "Bearer wrong"})
    with pytest.raises(InvalidStatus) as refused:  # even the right token, for now
        ws_connect(guarded, additional_headers={"Authorization": f"Bearer {TOKEN}"})
    assert refused.value.response.status_code == 429
    failures = [r for r in caplog.records if "authentication failed from 127.0.0.1" in r.getMessage()]
    assert len(failures) == MAX_AUTH_FAILURES and "refused for" in failures[-1].getMessage()
    line_client = LineClient(guarded.socket)  # the socket was never affected
    try:
        line_client.send("state")
        assert line_client.read()["result"]["state"] == "holding"
    finally:
        line_client.close()
    guarded.clock.now += AUTH_WINDOW_S + 1
    with ws_connect(guarded, additional_headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
        assert call(ws, "state")["result"]["state"] == "holding"


@pytest.mark.parametrize(
    "frame",
    [b"\x81\x05hello", b"\x89\xfe\x00\x80abcd" + b"x" * 128, b"\xf1\x80abcd", b"\x88\x81abcd\x00"],
    ids=["unmasked", "oversized-control", "reserved-bits", "short-close"],
)
def test_malformed_frames_close_that_client_and_the_service_keeps_serving(
    open_services: Services, frame: bytes
) -> None:
    port = open_services.web.port
    with socket.create_connection(("127.0.0.1", port), timeout=REPLY_TIMEOUT) as sock:
        sock.sendall(HANDSHAKE.format(port=port).encode())
        response = sock.recv(4096)
        assert response.startswith(b"HTTP/1.1 101")
        sock.sendall(frame)
        closing = read_all(sock)
    assert closing[:1] == b"\x88"  # the server's close frame, then it hung up
    with ws_connect(open_services) as ws:
        assert call(ws, "state")["result"]["state"] == "holding"


def test_garbage_instead_of_http_is_refused_and_the_service_keeps_serving(open_services: Services) -> None:
    with socket.create_connection(("127.0.0.1", open_services.web.port), timeout=REPLY_TIMEOUT) as sock:
        sock.sendall(b"\x16\x03\x01 this is not http\r\n\r\n")
        read_all(sock)
    with ws_connect(open_services) as ws:
        assert call(ws, "state")["result"]["state"] == "holding"
