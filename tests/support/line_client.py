"""A raw newline-JSON socket client, and the malformed request classes with the codes they must get."""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

REPLY_TIMEOUT = 10.0


class LineClient:
    """A raw newline-JSON client, to send exactly the bytes a test wants."""

    def __init__(self, path: Path) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.settimeout(REPLY_TIMEOUT)
        self.sock.connect(str(path))
        self.file = self.sock.makefile("rb")
        self.next_id = 0

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def send(self, method: str, params: Any = None, *, notify: bool = False) -> int | None:
        message: dict[str, Any] = {"jsonrpc": "2.0", "method": method}
        if params is not None:
            message["params"] = params
        if notify:
            self.send_raw(json.dumps(message).encode() + b"\n")
            return None
        self.next_id += 1
        message["id"] = self.next_id
        self.send_raw(json.dumps(message).encode() + b"\n")
        return self.next_id

    def read(self) -> Any:
        line = self.file.readline()
        assert line, "connection closed"
        return json.loads(line)

    def reply(self) -> dict[str, Any]:
        """The next message that is not a notification."""
        while True:
            message = self.read()
            if "id" in message:
                return message

    def call(self, method: str, params: Any = None) -> dict[str, Any]:
        request_id = self.send(method, params)
        reply = self.reply()
        assert reply["id"] == request_id
        return reply

    def close(self) -> None:
        self.file.close()
        self.sock.close()


# Every malformed request class, with the code it must get; shared with the end-to-end tests.
MALFORMED = {
    "not-json": (b"this is not json", -32700),
    "nan": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": [NaN, 0, 0]}, "id": 1}', -32700),
    "infinity": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": [Infinity, 0, 0]}, "id": 1}', -32700),
    "number": (b"5", -32600),
    "string": (b'"state"', -32600),
    "no-method": (b'{"jsonrpc": "2.0", "id": 1}', -32600),
    "no-version": (b'{"method": "state", "id": 1}', -32600),
    "short-vector": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": [0.1, 0]}, "id": 1}', -32602),
    "wrong-type": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": "far"}, "id": 1}', -32602),
    "huge-number": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": [1e400, 0, 0]}, "id": 1}', -32602),
    "outside-limits": (b'{"jsonrpc": "2.0", "method": "move_joints", "params": {"q": [0, 9]}, "id": 1}', -32602),
    "bad-speed": (b'{"jsonrpc": "2.0", "method": "home", "params": {"speed": 2}, "id": 1}', -32602),
    "unknown-method": (b'{"jsonrpc": "2.0", "method": "dance", "id": 1}', -32601),
    "deep-nesting": (b"[" * 5000 + b"]" * 5000, -32700),
    "500-digit-id": (b'{"jsonrpc": "2.0", "method": "state", "id": ' + b"9" * 500 + b"}", -32600),
    "huge-id": (b'{"jsonrpc": "2.0", "method": "state", "id": 1e300}', -32600),
    "tiny-speed": (b'{"jsonrpc": "2.0", "method": "home", "params": {"speed": 5e-324}, "id": 1}', -32602),
    "slow-speed": (b'{"jsonrpc": "2.0", "method": "home", "params": {"speed": 1e-9}, "id": 1}', -32602),
    "tiny-rate": (b'{"jsonrpc": "2.0", "method": "subscribe", "params": {"rate_hz": 1e-310}, "id": 1}', -32602),
    "far-target": (b'{"jsonrpc": "2.0", "method": "reach", "params": {"position": [1e308, 0, 0.2]}, "id": 1}', -32602),
}
