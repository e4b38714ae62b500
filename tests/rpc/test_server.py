"""The socket server against a fake controller: framing, codes, concurrency, subscriptions, socket files."""

from __future__ import annotations

import inspect
import json
import logging
import os
import socket
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from armd import load_arm
from armd.control.controller import Controller
from armd.rpc.api import ControllerAPI, Methods
from armd.rpc.server import (
    MAX_BATCH_ENTRIES,
    MAX_MESSAGE_BYTES,
    MAX_PENDING_REQUESTS,
    ServerThread,
    SocketClaim,
    SocketInUseError,
    StatePublisher,
    acquire_lock,
    bind_socket,
)
from tests.support.chains import planar_two_link
from tests.support.fake_bus import FakeBus
from tests.support.fake_controller import FakeController
from tests.support.line_client import MALFORMED, REPLY_TIMEOUT, LineClient
from tests.support.service_process import wait_for


@pytest.fixture
def socket_dir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="armd-", dir="/tmp") as directory:
        yield Path(directory)


@pytest.fixture
def fake() -> FakeController:
    return FakeController(planar_two_link())


@pytest.fixture
def service(socket_dir: Path, fake: FakeController) -> Iterator[Path]:
    path = socket_dir / "armd.sock"
    methods = Methods(fake)
    with ServerThread(methods, path):
        yield path
    methods.close()


@pytest.fixture
def client(service: Path) -> Iterator[LineClient]:
    line_client = LineClient(service)
    yield line_client
    line_client.close()


def error_code(reply: dict[str, Any]) -> int:
    assert "error" in reply, reply
    return reply["error"]["code"]


def test_state_round_trip(client: LineClient) -> None:
    reply = client.call("state")
    assert reply["jsonrpc"] == "2.0"
    assert reply["result"]["state"] == "holding"


FAKE_ONLY = {
    "no-gripper": (b'{"jsonrpc": "2.0", "method": "gripper", "params": {"action": "open"}, "id": 1}', -32601),
    "unreachable": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": [0.9, 0, 0]}, "id": 1}', -32001),
}


@pytest.mark.parametrize(("line", "code"), list({**MALFORMED, **FAKE_ONLY}.values()), ids=[*MALFORMED, *FAKE_ONLY])
def test_malformed_requests_get_their_code_and_the_service_keeps_serving(
    client: LineClient, line: bytes, code: int
) -> None:
    client.send_raw(line + b"\n")
    assert error_code(client.reply()) == code
    assert "result" in client.call("state")


def test_errors_carry_the_param_and_data(client: LineClient) -> None:
    reply = client.call("move_joints", {"q": [0.0, 9.0]})
    assert reply["error"]["data"] == {"param": "q"}
    assert "elbow" in reply["error"]["message"]
    reply = client.call("reach", {"position": [0.9, 0.0, 0.0]})
    assert reply["error"]["data"]["closest_distance"] == pytest.approx(0.1)


def test_fault_latched_is_refused_with_the_faults(client: LineClient, fake: FakeController) -> None:
    fake.fault = [{"joint": "elbow", "servo_id": 2, "reason": "missing", "message": "servo 2 did not answer"}]
    reply = client.call("home")
    assert error_code(reply) == -32002
    assert reply["error"]["data"]["faults"][0]["servo_id"] == 2
    assert "result" in client.call("clear_faults")
    assert "result" in client.call("home")


def test_oversized_line_is_refused_with_id_null_and_skipped(client: LineClient) -> None:
    client.send_raw(b'{"jsonrpc": "2.0", "method": "state", "id": 1, "pad": "' + b"x" * MAX_MESSAGE_BYTES + b'"}\n')
    reply = client.read()
    assert reply["id"] is None and error_code(reply) == -32600
    assert "result" in client.call("state")  # the rest of the long line was skipped, not parsed


def test_an_endless_line_is_refused_at_the_limit(client: LineClient) -> None:
    client.send_raw(b"[" * (3 * MAX_MESSAGE_BYTES))
    assert error_code(client.read()) == -32600
    client.send_raw(b"\n")
    assert "result" in client.call("state")


def test_notifications_get_no_reply_and_run(client: LineClient, fake: FakeController) -> None:
    client.send("torque", {"enable": True}, notify=True)
    client.send("no_such_method", notify=True)
    reply = client.call("state")
    assert "result" in reply
    assert ("torque", {"enable": True}) in fake.calls


def test_batches(client: LineClient) -> None:
    batch = [
        {"jsonrpc": "2.0", "method": "state", "id": "a"},
        {"jsonrpc": "2.0", "method": "stop"},
        {"jsonrpc": "2.0", "method": "nope", "id": "b"},
        5,
    ]
    client.send_raw(json.dumps(batch).encode() + b"\n")
    replies = client.read()
    assert isinstance(replies, list) and len(replies) == 3
    by_id = {reply["id"]: reply for reply in replies}
    assert "result" in by_id["a"] and error_code(by_id["b"]) == -32601 and error_code(by_id[None]) == -32600
    client.send_raw(b"[]\n")
    assert error_code(client.read()) == -32600
    client.send_raw(json.dumps([{"jsonrpc": "2.0", "method": "stop"}]).encode() + b"\n")
    assert "result" in client.call("state")  # the all-notification batch sent nothing back


def test_stop_never_waits_behind_a_pending_reach(client: LineClient, fake: FakeController) -> None:
    fake.hold = True
    reach_id = client.send("reach", {"position": [0.3, 0.1, 0.0]})
    stop_id = client.send("stop")
    stop_reply = client.reply()
    assert stop_reply["id"] == stop_id and "result" in stop_reply
    reach_reply = client.reply()
    assert reach_reply["id"] == reach_id
    assert error_code(reach_reply) == -32005 and reach_reply["error"]["data"] == {"reason": "stop"}


def test_a_stop_cancels_a_reach_still_being_planned(service: Path, client: LineClient, fake: FakeController) -> None:
    """The reach arrived before the stop but reaches the controller after it: cancelled, -32005, nothing pending."""
    fake.hold = True
    fake.plan_gate = threading.Event()
    reach_id = client.send("reach", {"position": [0.3, 0.1, 0.0], "wait": False})
    assert fake.planning.wait(REPLY_TIMEOUT)  # the reach is in a planner thread
    other = LineClient(service)
    assert "result" in other.call("stop")
    other.close()
    fake.plan_gate.set()
    reply = client.reply()
    assert reply["id"] == reach_id and error_code(reply) == -32005 and reply["error"]["data"] == {"reason": "stop"}
    assert fake.pending == []


def test_stop_from_a_second_client(service: Path, client: LineClient, fake: FakeController) -> None:
    fake.hold = True
    reach_id = client.send("reach", {"position": [0.3, 0.1, 0.0], "speed": 0.5})
    other = LineClient(service)
    assert other.call("state")["result"]["state"] == "moving"  # the reach was accepted
    assert "result" in other.call("stop")
    other.close()
    reply = client.reply()
    assert reply["id"] == reach_id and reply["error"]["data"]["reason"] == "stop"


def test_reach_result_and_rpy_becomes_a_rotation(client: LineClient, fake: FakeController) -> None:
    reply = client.call("reach", {"position": [0.3, 0.1, 0.0], "rpy": [0.0, 0.0, 0.0], "linear": True})
    assert reply["result"]["reached"] is True and reply["result"]["measured_position"] == [0.3, 0.1, 0.0]
    name, kwargs = fake.calls[-1]
    assert name == "reach" and kwargs["linear"] is True
    assert [list(row) for row in kwargs["rotation"]] == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]


def test_a_disconnect_during_wait_does_not_stop_the_arm(service: Path, fake: FakeController) -> None:
    fake.hold = True
    leaver = LineClient(service)
    leaver.send("reach", {"position": [0.3, 0.1, 0.0]})
    watcher = LineClient(service)
    assert watcher.call("state")["result"]["moving"] is True
    leaver.close()
    assert watcher.call("state")["result"]["moving"] is True
    assert not any(name == "stop" for name, _ in fake.calls)
    fake.finish_all()
    watcher.close()


def test_two_subscribers_while_a_third_commands(service: Path, fake: FakeController) -> None:
    subscribers = [LineClient(service) for _ in range(2)]
    for subscriber in subscribers:
        assert subscriber.call("subscribe", {"rate_hz": 50})["result"] == {"rate_hz": 50.0}
    commander = LineClient(service)
    for _ in range(3):
        assert commander.call("reach", {"position": [0.3, 0.1, 0.0]})["result"]["reached"] is True
    for subscriber in subscribers:
        for _ in range(5):
            message = subscriber.read()
            assert message["method"] == "state" and "id" not in message
            assert message["params"]["state"] in ("holding", "moving")
        subscriber.close()
    commander.close()


def test_a_client_that_never_reads_does_not_block_others(service: Path) -> None:
    silent = LineClient(service)
    silent.send("subscribe", {"rate_hz": 100})
    for _ in range(200):
        silent.send("config")
    busy = LineClient(service)
    for _ in range(50):
        assert "result" in busy.call("state")
    busy.close()
    silent.close()


def test_config_describes_the_arm(client: LineClient) -> None:
    config = client.call("config")["result"]
    assert config["dof"] == 2 and config["joint_names"] == ["shoulder", "elbow"]
    assert config["joints"][1]["origin"]["xyz"] == [0.3, 0.0, 0.0]


def test_socket_mode_is_0660(service: Path) -> None:
    assert stat.S_IMODE(service.stat().st_mode) == 0o660


def test_a_second_service_on_the_same_socket_is_refused(service: Path, fake: FakeController) -> None:
    methods = Methods(fake)
    with pytest.raises(SocketInUseError, match="already serving"):
        ServerThread(methods, service).start()
    methods.close()
    assert "result" in LineClient(service).call("state")


def test_a_claim_holds_the_path_but_no_socket_until_it_listens(socket_dir: Path, fake: FakeController) -> None:
    path = socket_dir / "armd.sock"
    claim = SocketClaim(path)
    assert not path.exists()  # a client gets "no service" at once, not a connection nobody answers
    with pytest.raises(SocketInUseError, match="already serving"):
        SocketClaim(path)  # the lock already refuses a second service
    claim.listen()
    assert stat.S_ISSOCK(path.lstat().st_mode)
    claim.release()
    assert list(socket_dir.iterdir()) == []


def test_a_released_claim_that_never_listened_leaves_nothing(socket_dir: Path) -> None:
    SocketClaim(socket_dir / "armd.sock").release()
    assert list(socket_dir.iterdir()) == []


def test_a_live_socket_without_the_lock_is_not_replaced(socket_dir: Path) -> None:
    path = socket_dir / "other.sock"
    listener = bind_socket(path)
    try:
        with pytest.raises(SocketInUseError, match="already serving"):
            bind_socket(path)
    finally:
        listener.close()


def test_a_stale_socket_is_replaced(socket_dir: Path, fake: FakeController) -> None:
    path = socket_dir / "armd.sock"
    crashed = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    crashed.bind(str(path))
    crashed.close()  # the file stays, nobody listens: what a killed service leaves
    methods = Methods(fake)
    with ServerThread(methods, path):
        assert "result" in LineClient(path).call("state")
    methods.close()
    assert not path.exists()


def test_a_file_that_is_not_a_socket_is_never_replaced(socket_dir: Path) -> None:
    path = socket_dir / "armd.sock"
    path.write_text("precious")
    with pytest.raises(SocketInUseError, match="not a socket"):
        bind_socket(path)
    assert path.read_text() == "precious"
    os.unlink(path)


def test_a_lock_file_that_is_a_symlink_is_not_followed(socket_dir: Path) -> None:
    target = socket_dir / "elsewhere"
    (socket_dir / "armd.sock.lock").symlink_to(target)
    with pytest.raises(SocketInUseError, match="symbolic link; refusing to follow it"):
        acquire_lock(socket_dir / "armd.sock")
    assert not target.exists()


def test_a_socket_directory_writable_by_everyone_is_refused(socket_dir: Path) -> None:
    shared = socket_dir / "shared"
    shared.mkdir()
    shared.chmod(0o1777)
    with pytest.raises(SocketInUseError, match="writable by every user"):
        acquire_lock(shared / "armd.sock")
    assert list(shared.iterdir()) == []


def test_a_flood_of_requests_is_throttled_per_connection(service: Path, fake: FakeController) -> None:
    fake.hold = True
    flooder = LineClient(service)
    extra = 6
    for _ in range(MAX_PENDING_REQUESTS + extra):
        flooder.send("reach", {"position": [0.3, 0.1, 0.0]})
    wait_for(lambda: len(fake.pending) == MAX_PENDING_REQUESTS, what="the first requests to be accepted")
    other = LineClient(service)
    assert "result" in other.call("state")  # others are served meanwhile
    assert len(fake.pending) == MAX_PENDING_REQUESTS  # the rest wait unread, unaccepted
    fake.hold = False
    fake.finish_all()
    replies = [flooder.reply() for _ in range(MAX_PENDING_REQUESTS + extra)]
    assert all("result" in reply for reply in replies)
    assert sorted(reply["id"] for reply in replies) == list(range(1, MAX_PENDING_REQUESTS + extra + 1))
    other.close()
    flooder.close()


def test_motion_commands_are_logged_with_the_callers_uid(client: LineClient, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="armd.rpc.api"):
        client.call("torque", {"enable": True})
        client.call("state")
    lines = [record.getMessage() for record in caplog.records]
    assert lines == [f'torque from uid {os.getuid()} pid {os.getpid()}: {{"enable":true}}']


@pytest.mark.parametrize("implementation", [FakeController, Controller], ids=["fake", "controller"])
def test_controllers_take_the_calls_the_socket_layer_makes(implementation: type) -> None:
    """The real controller and the tests' fake have ControllerAPI's methods, with its parameters."""
    for name, member in vars(ControllerAPI).items():
        if name.startswith("_") or not callable(member):
            continue
        expected = inspect.signature(member).parameters
        actual = inspect.signature(getattr(implementation, name)).parameters
        assert [(p.name, p.kind) for p in actual.values()] == [(p.name, p.kind) for p in expected.values()], name
    assert isinstance(inspect.getattr_static(implementation, "arm"), property)


def test_the_loop_logs_who_asked_for_each_change_of_mode(socket_dir: Path, caplog: pytest.LogCaptureFixture) -> None:
    arm = load_arm("wx250s")
    controller = Controller(arm, FakeBus(arm.spec))
    controller.start()
    methods = Methods(controller)
    path = socket_dir / "armd.sock"
    try:
        with caplog.at_level(logging.INFO, logger="armd.control.loop"), ServerThread(methods, path):
            client = LineClient(path)
            assert "result" in client.call("torque", {"enable": True})
            assert "result" in client.call("stop", {"estop": True})
            wait_for(lambda: controller.state().mode == "fault", what="the loop to take the e-stop")  # it is queued
            client.close()
    finally:
        controller.close("hold")
        methods.close()
    lines = [record.getMessage() for record in caplog.records if record.name == "armd.control.loop"]
    peer = f"uid {os.getuid()} pid {os.getpid()}"
    assert f"mode disabled -> holding (torque_on asked by {peer})" in lines
    assert f"mode holding -> fault (estop asked by {peer})" in lines


def test_a_stop_in_a_batch_runs_before_the_batch_s_other_entries(client: LineClient, fake: FakeController) -> None:
    batch = [{"jsonrpc": "2.0", "method": "state", "id": i} for i in range(MAX_BATCH_ENTRIES - 1)]
    batch.append({"jsonrpc": "2.0", "method": "stop", "id": "stop"})
    client.send_raw(json.dumps(batch).encode() + b"\n")
    replies = client.read()
    assert [reply["id"] for reply in replies] == [*range(MAX_BATCH_ENTRIES - 1), "stop"]  # in entry order
    assert fake.state_reads_at_stop == 0  # the stop was not queued behind the states


def test_a_batch_over_the_limit_is_refused_whole_and_the_connection_goes_on(
    client: LineClient, fake: FakeController
) -> None:
    batch = [{"jsonrpc": "2.0", "method": "state"} for _ in range(MAX_BATCH_ENTRIES + 1)]
    client.send_raw(json.dumps(batch).encode() + b"\n")
    reply = client.read()
    assert reply["id"] is None and error_code(reply) == -32600
    assert f"at most {MAX_BATCH_ENTRIES}" in reply["error"]["message"]
    assert fake.state_reads == 0
    assert "result" in client.call("state")


def test_a_failed_state_publisher_does_not_stop_the_shutdown(
    socket_dir: Path, fake: FakeController, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """Whatever killed the publisher, close() still ends the server (the daemon then applies its exit policy)."""

    async def broken(self: StatePublisher) -> None:
        raise RuntimeError("publisher broke")

    monkeypatch.setattr(StatePublisher, "run", broken)
    methods = Methods(fake)
    server = ServerThread(methods, socket_dir / "armd.sock")
    server.start()
    client = LineClient(socket_dir / "armd.sock")
    assert "result" in client.call("state")
    client.close()
    with caplog.at_level(logging.ERROR, logger="armd.rpc.server"):
        server.close()
    methods.close()
    assert "publisher broke" in caplog.text
    assert not (socket_dir / "armd.sock").exists()


def test_a_huge_refused_value_gives_a_short_message_and_log_line(
    client: LineClient, fake: FakeController, caplog: pytest.LogCaptureFixture
) -> None:
    huge = "x" * 500_000
    with caplog.at_level(logging.INFO, logger="armd.rpc.api"):
        for method, params, param in [("move_joints", {"q": huge}, "q"), ("home", {"pose": huge}, "pose")]:
            reply = client.call(method, params)
            assert reply["error"]["data"] == {"param": param}
            assert len(reply["error"]["message"]) < 1000
        assert len(client.call(huge)["error"]["message"]) < 1000  # an unknown method's name, quoted
    assert caplog.records and all(len(record.getMessage()) < 1000 for record in caplog.records)
    assert not any(name in ("move_joints", "home") for name, _ in fake.calls)
