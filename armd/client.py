"""The Python client of the armd service: one typed method per socket method (standard library only).

    from armd.client import ArmClient
    with ArmClient() as arm:
        result = arm.reach([0.2, 0.0, 0.15], axis=[0, 0, -1])

Application errors raise the armd.errors class that carries their code (UnreachableError -32001,
FaultLatchedError -32002, TorqueOffError -32003, CollisionError -32004, MotionInterrupted -32005,
BusCommandError -32006); protocol errors raise RequestError (InvalidParams, MethodNotFound); no
reachable service raises ServiceUnavailable.
Several threads may share one client: replies are matched by id.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import json
import queue
import socket as socketlib
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from armd.errors import (
    ArmdError,
    BusCommandError,
    CollisionError,
    FaultLatchedError,
    MotionError,
    MotionInterrupted,
    TorqueOffError,
    UnreachableError,
)
from armd.rpc import jsonrpc
from armd.rpc.socket_paths import client_socket

READ_CHUNK = 65536
APPLICATION_ERRORS: dict[int, type[MotionError]] = {
    cls.code: cls
    for cls in (UnreachableError, FaultLatchedError, TorqueOffError, CollisionError, MotionInterrupted, BusCommandError)
}
START_HINT = "start one with `armd serve` (or `sudo systemctl start armd`), or try `armd reach X Y Z --sim`"

StateCallback = Callable[[dict[str, Any]], None]


class ServiceUnavailable(ArmdError):
    """No armd service answers at the socket path(s) tried (``tried``)."""

    def __init__(self, message: str, tried: list[Path]) -> None:
        self.tried = [str(path) for path in tried]
        super().__init__(message)


class RequestError(ArmdError):
    """The service refused the request itself (JSON-RPC protocol codes); ``code``, ``data`` as sent."""

    def __init__(self, code: int, message: str, data: Any = None) -> None:
        self.code = code
        self.data = data
        super().__init__(message)


class InvalidParams(RequestError):
    """-32602: a param was wrong; ``data["param"]`` names it when the service could tell."""


class MethodNotFound(RequestError):
    """-32601: the service has no such method (``gripper`` on an arm without one)."""


PROTOCOL_ERRORS: dict[int, type[RequestError]] = {-32602: InvalidParams, -32601: MethodNotFound}


def error_from(error: dict[str, Any]) -> ArmdError:
    """The exception for a JSON-RPC error object."""
    given, message, data = error.get("code"), str(error.get("message", "")), error.get("data")
    code = given if isinstance(given, int) else 0
    if code in APPLICATION_ERRORS:
        return APPLICATION_ERRORS[code](message, data if isinstance(data, dict) else None)
    return PROTOCOL_ERRORS.get(code, RequestError)(code, message, data)


def connect(option: str | None = None, timeout: float | None = None) -> tuple[socketlib.socket, Path]:
    """A connected socket to the service resolved from option/$ARMD_SOCKET/the default paths."""
    path, tried = client_socket(option)
    if path is None:
        names = " or ".join(str(p) for p in tried)
        raise ServiceUnavailable(f"no armd service is running (no socket at {names}); {START_HINT}.", tried)
    sock = socketlib.socket(socketlib.AF_UNIX, socketlib.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(str(path))
    except OSError as exc:
        sock.close()
        if exc.errno in (errno.EACCES, errno.EPERM):
            raise ServiceUnavailable(
                f"permission denied on {path}; join its group (`sudo usermod -aG armd $USER`, then log in again).",
                [path],
            ) from None
        reason = (exc.strerror or str(exc)).lower()
        raise ServiceUnavailable(f"no armd service is running at {path} ({reason}); {START_HINT}.", [path]) from None
    sock.settimeout(None)
    return sock, path


class ArmClient:
    """A connection to the armd service; safe to share between threads."""

    def __init__(self, socket: str | None = None, *, timeout: float | None = None) -> None:
        self._sock, self.path = connect(socket, timeout)
        self._timeout = timeout
        self._ids = itertools.count(1)
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._reading = False
        self._replies: dict[Any, dict[str, Any]] = {}
        self._buffer = bytearray()
        self._closed = False
        self._on_state: StateCallback | None = None
        self._states: queue.Queue[dict[str, Any]] = queue.Queue()

    # -- the socket methods ------------------------------------------------------------------

    def reach(
        self,
        position: Sequence[float],
        *,
        rpy: Sequence[float] | None = None,
        rotation: Sequence[Sequence[float]] | None = None,
        axis: Sequence[float] | None = None,
        speed: float | None = None,
        linear: bool = False,
        allow_closest: bool = False,
        wait: bool = True,
        relative: str | None = None,
    ) -> dict[str, Any]:
        """Move the tool to ``position`` [m] (optionally an orientation); the result per the contract.

        ``relative`` "base" or "tool": ``position`` is an offset from the tool's measured position, in that frame.
        """
        params: dict[str, Any] = {"position": position, "rpy": rpy, "rotation": rotation, "axis": axis}
        params.update(speed=speed, linear=linear, allow_closest=allow_closest, wait=wait, relative=relative)
        return self.call("reach", _drop_none(params))

    def move_joints(self, q: Sequence[float], *, speed: float | None = None, wait: bool = True) -> dict[str, Any]:
        """Move to joint angles q [rad]."""
        return self.call("move_joints", _drop_none({"q": q, "speed": speed, "wait": wait}))

    def home(self, pose: str | None = None, *, speed: float | None = None, wait: bool = True) -> dict[str, Any]:
        """Move to a named pose (None: the rest pose)."""
        return self.call("home", _drop_none({"pose": pose, "speed": speed, "wait": wait}))

    def gripper(self, action: str | None = None, *, width: float | None = None, wait: bool = True) -> dict[str, Any]:
        """Open or close the gripper (``action``), or set its ``width`` [m]."""
        return self.call("gripper", _drop_none({"action": action, "width": width, "wait": wait}))

    def stop(self, *, estop: bool = False) -> dict[str, Any]:
        """Stop any motion (within one control period); ``estop`` for an emergency stop."""
        return self.call("stop", {"estop": estop})

    def state(self) -> dict[str, Any]:
        """The controller's state: state, q, q_goal, tool_position, torque, faults, servos, loop_hz, ...

        A value the servos did not give is None: an entry of ``q`` (a servo that did not answer), then
        ``tool_position``; a servo's temperature, voltage, current or load; the loop figures at first.
        """
        return self.call("state")

    def torque(self, enable: bool) -> dict[str, Any]:
        """Enable or disable torque (disabling drops an unsupported arm: Dynamixels have no brakes)."""
        return self.call("torque", {"enable": enable})

    def clear_faults(self) -> dict[str, Any]:
        """Clear latched faults: reboot only the servos that need it; the rest of the arm keeps holding."""
        return self.call("clear_faults")

    def play(
        self, recording: str, *, speed: float | None = None, loop: int | None = None, wait: bool = True
    ) -> dict[str, Any]:
        """Play a recording (the text of an ``armd record`` file) ``loop`` times at ``speed`` (1 = as recorded)."""
        return self.call("play", _drop_none({"recording": recording, "speed": speed, "loop": loop, "wait": wait}))

    def servo(
        self, q: Sequence[float] | None = None, *, position: Sequence[float] | None = None,
        rpy: Sequence[float] | None = None,
    ) -> dict[str, Any]:
        """One streamed setpoint: joint angles q [rad], or a tool ``position`` [m] (and ``rpy``); keep them coming
        (no setpoint for 100 ms: the arm brakes and holds). ``{"q": goal}``."""
        return self.call("servo", _drop_none({"q": q, "position": position, "rpy": rpy}))

    def poses(self) -> dict[str, Any]:
        """The named poses the service knows: ``{"poses": {name: q}}``."""
        return self.call("poses")

    def set_pose(self, name: str, q: Sequence[float] | None = None) -> dict[str, Any]:
        """Name joint angles q [rad] (default: the measured pose) for ``home(name)``; not written to any file."""
        return self.call("set_pose", _drop_none({"name": name, "q": None if q is None else list(q)}))

    def delete_pose(self, name: str) -> dict[str, Any]:
        """Forget a named pose."""
        return self.call("delete_pose", {"name": name})

    def teach(self, joints: Sequence[str] | None = None) -> dict[str, Any]:
        """Let ``joints`` go limp to move them by hand (default all but the base): ``{"teaching": [...]}``."""
        return self.call("teach", _drop_none({"joints": None if joints is None else list(joints)}))

    def teach_stop(self) -> dict[str, Any]:
        """Leave teach: torque back on where the hand left each joint: ``{"held": [...]}``."""
        return self.call("teach_stop")

    def obstacles(self) -> dict[str, Any]:
        """The run-time obstacles (``obstacles``: what ``set_obstacles`` replaces), their ``version``, and the
        config's own keep-out shapes (``keep_out``), each as the config writes a shape."""
        return self.call("obstacles")

    def set_obstacles(self, obstacles: Sequence[dict[str, Any]]) -> dict[str, Any]:
        """Replace the run-time obstacles by ``obstacles``, shapes in the base frame as the config's
        ``workspace.keep_out`` writes them (``[]`` clears them); the ``obstacles`` result."""
        return self.call("set_obstacles", {"obstacles": list(obstacles)})

    def follow(self, leader_port: str, leader_config: str, *, leader_name: str | None = None) -> dict[str, Any]:
        """Follow a leader arm: its serial port and the text of its YAML description (``leader_name`` names it in
        errors). Returns the status once the move to the leader's pose has started."""
        params = {"action": "start", "leader_port": leader_port, "leader_config": leader_config}
        return self.call("follow", _drop_none({**params, "leader_name": leader_name}))

    def follow_stop(self) -> dict[str, Any]:
        """End following (the arm brakes and holds): the status, with why it ended."""
        return self.call("follow", {"action": "stop"})

    def follow_status(self) -> dict[str, Any]:
        """Whether the service follows a leader, with counts, and why it ended if it did."""
        return self.call("follow", {"action": "status"})

    def park(self, *, speed: float | None = None, wait: bool = True) -> dict[str, Any]:
        """Move to the park pose (the config's sleep pose, else rest), then turn torque off."""
        return self.call("park", _drop_none({"speed": speed, "wait": wait}))

    def config(self) -> dict[str, Any]:
        """The arm's description (joints, limits, origins, tool, poses)."""
        return self.call("config")

    def subscribe(self, rate_hz: float, callback: StateCallback | None = None) -> dict[str, Any]:
        """Ask for state notifications at ``rate_hz``: to ``callback`` (called by whichever thread is reading)
        or, without one, queued for ``states()``."""
        self._on_state = callback
        return self.call("subscribe", {"rate_hz": rate_hz})

    def states(self, timeout: float | None = None) -> Iterator[dict[str, Any]]:
        """The subscribed state notifications as they arrive; ends after ``timeout`` s without one."""
        while True:
            try:
                yield self._states.get_nowait()
                continue
            except queue.Empty:
                pass
            with self._cond:
                while self._reading:
                    self._cond.wait()
                if not self._states.empty():
                    continue
                self._reading = True
            if not self._read_one(timeout):
                return

    # -- the transport -------------------------------------------------------------------------

    def call(self, method: str, params: dict[str, Any] | None = None) -> Any:
        """Send one request and return its result, raising the error class of its error code."""
        request_id = next(self._ids)
        self._send(jsonrpc.request(method, params, request_id))
        reply = self._reply(request_id)
        if "error" in reply:
            raise error_from(reply["error"])
        return reply.get("result")

    def notify(self, method: str, params: dict[str, Any] | None = None) -> None:
        """Send a notification: the service runs it and sends nothing back."""
        self._send(jsonrpc.notification(method, params))

    def _send(self, message: dict[str, Any]) -> None:
        """Send one message; NaN or infinity in params raise ValueError here rather than go out as non-JSON.

        The values go out as given (NumPy arrays and numbers as plain JSON): the service checks them.
        """
        data = (json.dumps(message, separators=(",", ":"), allow_nan=False, default=_plain) + "\n").encode()
        with self._send_lock:
            try:
                self._sock.sendall(data)
            except OSError as exc:
                raise ServiceUnavailable(
                    f"the armd service at {self.path} went away ({exc.strerror}).", [self.path]
                ) from None

    def _reply(self, request_id: int) -> dict[str, Any]:
        """Wait for the reply with this id; one thread reads at a time and hands others their replies."""
        while True:
            with self._cond:
                while request_id not in self._replies and self._reading:
                    self._cond.wait()
                if request_id in self._replies:
                    return self._replies.pop(request_id)
                self._reading = True
            if not self._read_one(self._timeout):
                raise TimeoutError(f"no reply from the armd service within {self._timeout} s")

    def _read_one(self, timeout: float | None) -> bool:
        """Read one message (as the reader) and file it: a reply by id, or a state notification.

        Returns False when nothing arrived within ``timeout``.
        """
        try:
            message = self._receive(timeout)
        finally:
            with self._cond:
                self._reading = False
                self._cond.notify_all()
        if message is None:
            return False
        if "id" in message and ("result" in message or "error" in message):
            with self._cond:
                self._replies[message["id"]] = message
                self._cond.notify_all()
        elif message.get("method") == "state" and isinstance(message.get("params"), dict):
            if self._on_state is not None:
                self._on_state(message["params"])
            else:
                self._states.put(message["params"])
        return True

    def _receive(self, timeout: float | None) -> dict[str, Any] | None:
        """The next JSON message from the socket (None on timeout), via our own line buffer."""
        self._sock.settimeout(timeout)
        while (end := self._buffer.find(b"\n")) < 0:
            try:
                chunk = self._sock.recv(READ_CHUNK)
            except TimeoutError:
                return None
            except OSError as exc:
                raise ServiceUnavailable(
                    f"the armd service at {self.path} went away ({exc.strerror}).", [self.path]
                ) from None
            if not chunk:
                raise ServiceUnavailable(f"the armd service at {self.path} closed the connection.", [self.path])
            self._buffer += chunk
        line = bytes(self._buffer[:end])
        del self._buffer[: end + 1]
        return json.loads(line)

    def close(self) -> None:
        """Close the connection (pending motions carry on in the service)."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(OSError):
                self._sock.close()

    def __enter__(self) -> ArmClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _plain(value: Any) -> Any:
    """A value ``json`` cannot encode by itself: NumPy arrays and scalars become plain lists and numbers."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot send a {type(value).__name__} to the service: {value!r}")


def _drop_none(params: dict[str, Any]) -> dict[str, Any]:
    """params without the ones left at None (the service's defaults apply)."""
    return {key: value for key, value in params.items() if value is not None}
