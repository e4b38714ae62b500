"""The server under floods: a stop runs the moment it arrives, before work received with or before it; a client
that never reads is served no further than its unread output allows; a client that vanishes mid-flood costs
the log nothing (issue 14: items 1, 11, 12)."""

from __future__ import annotations

import json
import logging
import socket
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from armd.rpc.api import Methods
from armd.rpc.connection import (
    MAX_PENDING_OUTPUT,
    WARNING_WINDOW_S,
    WARNINGS_PER_WINDOW,
    Connection,
    WarningLimit,
)
from armd.rpc.server import Server, ServerThread
from tests.support.chains import planar_two_link
from tests.support.fake_controller import FakeController
from tests.support.line_client import REPLY_TIMEOUT, LineClient
from tests.support.service_process import wait_for

FLOOD = 3000  # requests in a flood
LONG_ID = "x" * 200  # ids this long make each reply a few hundred bytes


@pytest.fixture
def fake() -> FakeController:
    return FakeController(planar_two_link())


@pytest.fixture
def served(fake: FakeController) -> Iterator[tuple[Path, Server]]:
    with tempfile.TemporaryDirectory(prefix="armd-", dir="/tmp") as directory:
        path = Path(directory) / "armd.sock"
        methods = Methods(fake)
        with ServerThread(methods, path) as thread:
            assert thread.server is not None
            yield path, thread.server
        methods.close()


def request(method: str, request_id: Any, params: Any = None) -> bytes:
    message: dict[str, Any] = {"jsonrpc": "2.0", "method": method, "id": request_id}
    if params is not None:
        message["params"] = params
    return json.dumps(message).encode() + b"\n"


def the_connection(server: Server) -> Connection:
    """The server's one connection."""
    wait_for(lambda: len(server.connections) == 1, REPLY_TIMEOUT, "the connection")
    return next(iter(set(server.connections)))


def test_a_stop_runs_before_the_requests_received_before_it(served: tuple[Path, Server], fake: FakeController) -> None:
    path, _ = served
    client = LineClient(path)
    client.send_raw(b"".join(request("state", i) for i in range(200)) + request("stop", "stop"))  # one chunk
    replies = [client.reply() for _ in range(201)]
    assert fake.state_reads_at_stop == 0  # the stop ran in the data callback, before any queued line was parsed
    assert sorted(str(reply["id"]) for reply in replies) == sorted([*map(str, range(200)), "stop"])
    client.close()


def test_motions_pipelined_before_a_stop_are_cancelled_and_those_after_it_run(
    served: tuple[Path, Server], fake: FakeController
) -> None:
    path, _ = served
    client = LineClient(path)
    before = b"".join(request("move_joints", i, {"q": [0.1, 0.1]}) for i in range(10))
    after = request("move_joints", "after", {"q": [0.2, 0.2]})
    client.send_raw(before + request("stop", "stop") + after)
    replies = {reply["id"]: reply for reply in (client.reply() for _ in range(12))}
    assert "result" in replies["stop"]
    assert all(replies[i]["error"]["code"] == -32005 for i in range(10))  # requested before the stop
    assert "result" in replies["after"]
    client.close()


def test_a_client_that_never_reads_is_served_no_further_than_its_unread_output_allows(
    served: tuple[Path, Server], fake: FakeController
) -> None:
    path, server = served
    flooder = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    flooder.settimeout(REPLY_TIMEOUT * 10)
    flooder.connect(str(path))
    sender = threading.Thread(
        target=flooder.sendall, args=(b"".join(request("state", f"{LONG_ID}{i}") for i in range(FLOOD)),)
    )
    sender.start()  # blocks while the server does not read: its input waits in the socket
    connection = the_connection(server)
    wait_for(lambda: connection.writing_paused and not connection.jobs and not connection.tasks,
             REPLY_TIMEOUT * 10, "the server to stop serving the client that does not read")  # fmt: skip
    assert fake.state_reads < FLOOD  # served only as far as its unread replies allow ...
    assert connection.get_unread() <= MAX_PENDING_OUTPUT  # ... so what waits for it is bounded
    other = LineClient(path)
    assert "result" in other.call("state")  # the others are served meanwhile
    other.close()
    reader = flooder.makefile("rb")
    replies = [json.loads(reader.readline()) for _ in range(FLOOD)]  # it reads at last: served to the end
    assert all("result" in reply for reply in replies)
    sender.join()
    reader.close()
    flooder.close()


def test_a_client_that_vanishes_while_replies_and_notifications_go_to_it_costs_the_log_nothing(
    served: tuple[Path, Server], fake: FakeController, caplog: pytest.LogCaptureFixture
) -> None:
    path, server = served
    fake.hold = True
    with caplog.at_level(logging.WARNING):
        gone = LineClient(path)
        gone.call("subscribe", {"rate_hz": 100})
        gone.send("move_joints", {"q": [0.1, 0.1], "wait": True})
        wait_for(lambda: fake.pending, REPLY_TIMEOUT, "the move to be pending")
        gone.close()  # gone, subscribed, with a reply still to come
        live = LineClient(path)
        live.call("subscribe", {"rate_hz": 100})
        notifications = 0
        while notifications < 50:  # the publisher's ticks: each one would write to the vanished client too
            notifications += "method" in live.read()
        fake.finish_all()
        live.close()
        wait_for(lambda: not server.connections, REPLY_TIMEOUT, "the clients to be forgotten")
    assert len(caplog.records) <= 2, [record.getMessage() for record in caplog.records]
    assert "socket.send() raised exception." not in caplog.text


def test_client_warnings_are_limited_per_window_and_the_rest_counted(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    limit = WarningLimit(clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="armd.rpc.server"):
        for client in range(100):
            limit.warn("client %d not reading", client)
        now[0] += WARNING_WINDOW_S
        limit.warn("client %d not reading", 100)
    lines = [record.getMessage() for record in caplog.records]
    assert len(lines) == WARNINGS_PER_WINDOW + 2
    summary = f"{100 - WARNINGS_PER_WINDOW} more client warnings like the above in the last 60 s"
    assert lines[WARNINGS_PER_WINDOW] == summary
