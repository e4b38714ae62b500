"""JSON-RPC 2.0 over newline-framed JSON: strict parsing, envelopes and the error codes (knows nothing of arms).

Strict means: the text must be RFC 8259 JSON, so the ``NaN``/``Infinity`` tokens Python's json
accepts are a parse error (-32700). Numbers too large for a float (``1e400``, a 500-digit integer)
parse as infinity, which the params layer then refuses as overflowing (-32602).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

PARSE_ERROR = -32700
INVALID_REQUEST = -32600
METHOD_NOT_FOUND = -32601
INVALID_PARAMS = -32602
INTERNAL_ERROR = -32603

# Longer integer literals than this cannot be a float anyway; they parse as overflow (inf).
MAX_INTEGER_DIGITS = 400
MAX_ID_NUMBER = 2**53  # a larger id would not come back exactly to most clients (a double's exact integers)
MAX_ID_CHARS = 256

_NO_ID = object()


class RPCError(Exception):
    """A JSON-RPC error to send back: ``code``, ``message`` and optional ``data``."""

    def __init__(self, code: int, message: str, data: Any = None) -> None:
        self.code = code
        self.message = message
        self.data = data
        super().__init__(message)

    def to_object(self) -> dict[str, Any]:
        """The error member of a response."""
        error: dict[str, Any] = {"code": self.code, "message": self.message}
        if self.data is not None:
            error["data"] = self.data
        return error


class Request:
    """One request or notification; ``id`` is absent (``is_notification``) for a notification.

    A plain class rather than a dataclass: the CLI imports this module and starts faster without
    ``dataclasses`` (which pulls in ``inspect``).
    """

    __slots__ = ("id", "method", "params")

    def __init__(self, method: str, params: Any, id: Any = _NO_ID) -> None:
        self.method = method
        self.params = params
        self.id = id

    @property
    def is_notification(self) -> bool:
        """Whether the request had no id (then it gets no reply)."""
        return self.id is _NO_ID


def _refuse_constant(token: str) -> Any:
    """parse_constant hook: NaN, Infinity and -Infinity are not JSON."""
    raise ValueError(f"{token} is not valid JSON (numbers must be finite)")


def _parse_int(text: str) -> int | float:
    """parse_int hook: an integer literal too long for any float becomes infinity (overflow)."""
    if len(text.lstrip("-")) > MAX_INTEGER_DIGITS:
        return -math.inf if text.startswith("-") else math.inf
    return int(text)


_DECODER = json.JSONDecoder(parse_constant=_refuse_constant, parse_int=_parse_int)
_SPACE = re.compile(r"[ \t\n\r]*")  # JSON's whitespace


def parse(line: bytes, max_batch: int | None = None) -> Any:
    """One JSON value from one line of bytes, strictly; raises RPCError(-32700) naming the problem.

    With ``max_batch``, a batch (a top-level array) of more entries is refused (-32600) once its
    entry ``max_batch + 1`` is read: the rest of a huge batch is never parsed.
    """
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RPCError(PARSE_ERROR, f"parse error: not UTF-8 at byte {exc.start}") from None
    try:
        start = _SPACE.match(text).end()  # type: ignore[union-attr]  # the pattern matches the empty string
        if max_batch is not None and text.startswith("[", start):
            return _parse_batch(text, start + 1, max_batch)
        return _DECODER.decode(text)
    except ValueError as exc:
        raise RPCError(PARSE_ERROR, f"parse error: {exc}") from None
    except RecursionError:
        raise RPCError(PARSE_ERROR, "parse error: arrays or objects nested too deeply") from None


def _parse_batch(text: str, index: int, limit: int) -> list[Any]:
    """The entries of the array starting at ``index`` (just past its ``[``), at most ``limit`` of them."""
    entries: list[Any] = []
    index = _skip_space(text, index)
    if text.startswith("]", index):
        index += 1
    else:
        while True:
            value, index = _DECODER.raw_decode(text, index)
            entries.append(value)
            if len(entries) > limit:
                why = f"a batch of more than {limit} entries (at most {limit})"
                raise RPCError(INVALID_REQUEST, f"invalid request: {why}")
            index = _skip_space(text, index)
            if text.startswith(",", index):
                index = _skip_space(text, index + 1)
            elif text.startswith("]", index):
                index += 1
                break
            else:
                raise ValueError(f"Expecting ',' or ']': char {index}")
    if _skip_space(text, index) != len(text):
        raise ValueError(f"Extra data: char {index}")
    return entries


def _skip_space(text: str, index: int) -> int:
    """The index of the first character at or after ``index`` that is not JSON whitespace."""
    return _SPACE.match(text, index).end()  # type: ignore[union-attr]  # the pattern matches the empty string


def to_request(value: Any) -> Request:
    """Check one JSON value is a JSON-RPC 2.0 request; raises RPCError(-32600) saying what is wrong."""
    if not isinstance(value, dict):
        raise RPCError(INVALID_REQUEST, f"invalid request: expected an object, got {_json_type(value)}")
    if value.get("jsonrpc") != "2.0":
        raise RPCError(INVALID_REQUEST, 'invalid request: "jsonrpc" must be "2.0"')
    method = value.get("method")
    if not isinstance(method, str):
        raise RPCError(INVALID_REQUEST, 'invalid request: "method" must be a string')
    if "params" in value and not isinstance(value["params"], (dict, list)):
        raise RPCError(INVALID_REQUEST, 'invalid request: "params" must be an object or an array')
    if "id" not in value:
        return Request(method, value.get("params"))
    request_id = value["id"]
    if not _usable_id(request_id):
        raise RPCError(
            INVALID_REQUEST,
            f'invalid request: "id" must be null, a string of at most {MAX_ID_CHARS} characters '
            f"or a number of magnitude at most 2**53",
        )
    return Request(method, value.get("params"), request_id)


def _usable_id(request_id: Any) -> bool:
    """Whether an id can be sent back exactly: null, a short string, or a finite number a double holds exactly."""
    if request_id is None:
        return True
    if isinstance(request_id, str):
        return len(request_id) <= MAX_ID_CHARS
    if isinstance(request_id, bool) or not isinstance(request_id, (int, float)):
        return False
    return math.isfinite(request_id) and abs(request_id) <= MAX_ID_NUMBER


def request_id_of(value: Any) -> Any:
    """The id to answer an invalid request with: its id if it had a usable one, else null."""
    if isinstance(value, dict) and _usable_id(value.get("id")):
        return value.get("id")
    return None


def _json_type(value: Any) -> str:
    """The JSON name of a parsed value's type, for messages."""
    names = {dict: "an object", list: "an array", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(value), "a number")


def result_response(request_id: Any, result: Any) -> dict[str, Any]:
    """A success response."""
    return {"jsonrpc": "2.0", "id": request_id, "result": result}


def error_response(request_id: Any, error: RPCError) -> dict[str, Any]:
    """An error response."""
    return {"jsonrpc": "2.0", "id": request_id, "error": error.to_object()}


def notification(method: str, params: Any = None) -> dict[str, Any]:
    """A notification (no id): what the service pushes to subscribers, and what a client sends for no reply."""
    envelope: dict[str, Any] = {"jsonrpc": "2.0", "method": method}
    if params is not None:
        envelope["params"] = params
    return envelope


def request(method: str, params: Any, request_id: Any) -> dict[str, Any]:
    """A request envelope (the client's side)."""
    return {**notification(method, params), "id": request_id}


def encode(value: Any) -> bytes:
    """One compact JSON line (compact json.dumps never emits a raw newline); non-finite floats become null."""
    return (json.dumps(_finite(value), separators=(",", ":"), allow_nan=False) + "\n").encode()


def _finite(value: Any) -> Any:
    """value with NaN/infinite floats replaced by null, so the output is strict JSON too."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return _finite(tolist())
    return value
