"""JSON-RPC framing, strict parsing and the params layer: each refusal has the contract's code and names the param."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from armd.rpc import jsonrpc
from armd.rpc import params as P
from armd.rpc.jsonrpc import INVALID_PARAMS, INVALID_REQUEST, PARSE_ERROR, RPCError


@pytest.mark.parametrize(
    "text",
    [b"{", b"NaN", b'{"x": NaN}', b'{"x": Infinity}', b'{"x": -Infinity}', b"\xff\xfe", b"{'a': 1}", b"[1,]"],
    ids=["truncated", "nan", "nan-member", "inf", "neg-inf", "not-utf8", "single-quotes", "trailing-comma"],
)
def test_not_strict_json_is_a_parse_error(text: bytes) -> None:
    with pytest.raises(RPCError) as info:
        jsonrpc.parse(text)
    assert info.value.code == PARSE_ERROR


def test_overflowing_numbers_parse_as_infinity() -> None:
    assert jsonrpc.parse(b"[1e400, -1e400]") == [math.inf, -math.inf]
    assert jsonrpc.parse(b"1" + b"0" * 500) == math.inf
    assert jsonrpc.parse(b"-1" + b"0" * 500) == -math.inf
    assert jsonrpc.parse(b"12345") == 12345


@pytest.mark.parametrize(
    "value",
    [
        [1],
        "x",
        {"method": "state"},
        {"jsonrpc": "1.0", "method": "state"},
        {"jsonrpc": "2.0", "method": 5},
        {"jsonrpc": "2.0", "method": "state", "params": 3},
        {"jsonrpc": "2.0", "method": "state", "id": {"a": 1}},
        {"jsonrpc": "2.0", "method": "state", "id": True},
    ],
)
def test_values_that_are_not_requests(value: object) -> None:
    with pytest.raises(RPCError) as info:
        jsonrpc.to_request(value)
    assert info.value.code == INVALID_REQUEST


def test_requests_and_notifications() -> None:
    request = jsonrpc.to_request({"jsonrpc": "2.0", "method": "state", "id": 7})
    assert (request.method, request.id, request.is_notification) == ("state", 7, False)
    assert jsonrpc.to_request({"jsonrpc": "2.0", "method": "stop"}).is_notification
    assert not jsonrpc.to_request({"jsonrpc": "2.0", "method": "stop", "id": None}).is_notification


def test_encoded_lines_are_one_strict_json_line() -> None:
    line = jsonrpc.encode({"a": "x\ny", "b": [math.nan, math.inf, 1.5], "c": (1, 2)})
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert json.loads(line) == {"a": "x\ny", "b": [None, None, 1.5], "c": [1, 2]}


def _param_error(call) -> RPCError:
    with pytest.raises(RPCError) as info:
        call()
    assert info.value.code == INVALID_PARAMS
    return info.value


@pytest.mark.parametrize(
    ("params", "param"),
    [
        ({}, "position"),
        ({"position": [0.1, 0.2]}, "position"),
        ({"position": "here"}, "position"),
        ({"position": [0.1, "a", 0.2]}, "position[1]"),
        ({"position": [0.1, True, 0.2]}, "position[1]"),
        ({"position": [0.1, math.inf, 0.2]}, "position[1]"),
        ({"position": [0.1, 10**400, 0.2]}, "position[1]"),
        ({"position": [0, 0, 0], "speed": 0}, "speed"),
        ({"position": [0, 0, 0], "speed": 1.5}, "speed"),
        ({"position": [0, 0, 0], "speed": "fast"}, "speed"),
        ({"position": [0, 0, 0], "rpy": [0, 0, 0], "axis": [0, 0, -1]}, "axis"),
        ({"position": [0, 0, 0], "rotation": [[1, 0, 0], [0, 1, 0]]}, "rotation"),
        ({"position": [0, 0, 0], "axis": [0, 0, 0]}, "axis"),
        ({"position": [0, 0, 0], "rotation": [[1, 1, 1], [1, 1, 1], [1, 1, 1]]}, "rotation"),
        ({"position": [0, 0, 0], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "rotation"),
        ({"position": [0, 0, 0], "linear": 1}, "linear"),
        ({"position": [0, 0, 0], "wait": "yes"}, "wait"),
        ({"position": [0, 0, 0], "colour": "red"}, "colour"),
    ],
)
def test_reach_params_name_the_bad_param(params: dict, param: str) -> None:
    error = _param_error(lambda: P.reach_params(params))
    assert error.data == {"param": param}
    assert error.message.startswith(f"{param}: ")


def test_reach_params_defaults() -> None:
    p = P.reach_params({"position": [0.1, 0, 0.2], "speed": 1})
    assert p.wait is True and p.options.speed == 1.0 and p.options.linear is False and p.options.allow_closest is False
    assert p.target.kind == "position" and p.target.position.tolist() == [0.1, 0.0, 0.2]
    assert p.target.rotation is None and p.target.axis is None


def test_reach_params_make_the_target_once() -> None:
    """rpy becomes a rotation, an axis a unit vector: the controller takes the Target as it is."""
    posed = P.reach_params({"position": [0.1, 0, 0.2], "rpy": [0, 0, math.pi / 2]}).target
    assert posed.kind == "pose" and np.allclose(posed.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    pointed = P.reach_params({"position": [0.1, 0, 0.2], "axis": [0, 0, -2]}).target
    assert pointed.kind == "axis" and pointed.axis.tolist() == [0.0, 0.0, -1.0]


def test_other_methods_params() -> None:
    joints = P.move_joints_params({"q": [0, 1], "wait": False}, 2)
    assert joints.q.tolist() == [0.0, 1.0] and joints.speed is None and joints.wait is False
    assert _param_error(lambda: P.move_joints_params({"q": [0, 1, 2]}, 2)).data == {"param": "q"}
    assert P.torque_params({"enable": False}) is False
    assert _param_error(lambda: P.torque_params({})).data == {"param": "enable"}
    assert P.stop_params(None) is False and P.stop_params({"estop": True}) is True
    assert P.subscribe_params({"rate_hz": 10}) == 10.0
    assert _param_error(lambda: P.subscribe_params({"rate_hz": 0})).data == {"param": "rate_hz"}
    assert _param_error(lambda: P.subscribe_params({"rate_hz": 1e9})).data == {"param": "rate_hz"}
    assert P.gripper_params({"action": "open"}) == P.GripperParams("open", None, True)
    assert _param_error(lambda: P.gripper_params({"action": "open", "width": 0.01})).data == {"param": "action"}
    assert _param_error(lambda: P.gripper_params({"action": "wave"})).data == {"param": "action"}
    assert _param_error(lambda: P.gripper_params({"width": -0.01})).data == {"param": "width"}
    P.no_params("state", None)
    P.no_params("state", [])
    assert _param_error(lambda: P.no_params("state", {"x": 1})).data == {"param": "x"}
    assert _param_error(lambda: P.no_params("state", [1])).data == {"param": "params"}


def test_a_batch_over_the_limit_is_refused_after_reading_one_entry_more() -> None:
    """Parsing stops at entry limit + 1: the rest of a huge batch (here, garbage) is never read."""
    line = b"[" + b",".join([b'{"jsonrpc": "2.0", "method": "state"}'] * 5) + b", this is never parsed"
    with pytest.raises(jsonrpc.RPCError) as refused:
        jsonrpc.parse(line, max_batch=4)
    assert refused.value.code == jsonrpc.INVALID_REQUEST
    assert "a batch of more than 4 entries (at most 4)" in refused.value.message


@pytest.mark.parametrize(
    ("line", "value"),
    [(b" [ ] ", []), (b'[1, "a" ,{"b": [2]}]', [1, "a", {"b": [2]}]), (b"[[1, 2]]", [[1, 2]])],
)
def test_a_batch_within_the_limit_parses_as_json_does(line: bytes, value: object) -> None:
    assert jsonrpc.parse(line, max_batch=4) == value


@pytest.mark.parametrize("line", [b"[1, 2", b"[1 2]", b"[1,]", b"[1] x", b"[,1]"])
def test_a_malformed_batch_is_a_parse_error(line: bytes) -> None:
    with pytest.raises(jsonrpc.RPCError) as refused:
        jsonrpc.parse(line, max_batch=4)
    assert refused.value.code == jsonrpc.PARSE_ERROR
