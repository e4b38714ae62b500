"""Unknown socket-method params are refused with a did-you-mean, as unknown config keys are."""

from __future__ import annotations

import pytest

from armd.rpc.jsonrpc import INVALID_PARAMS, RPCError
from armd.rpc.params import home_params, reach_params


def test_a_misspelt_param_gets_a_did_you_mean():
    with pytest.raises(RPCError) as exc:
        reach_params({"position": [0.3, 0.0, 0.2], "spede": 0.5})
    assert exc.value.code == INVALID_PARAMS
    assert exc.value.message == "spede: unknown param (did you mean 'speed'?)"
    assert exc.value.data == {"param": "spede"}


def test_an_unknown_param_far_from_any_lists_what_the_method_takes():
    with pytest.raises(RPCError) as exc:
        home_params({"xyzzy": 1})
    assert exc.value.message == "xyzzy: unknown param (expected one of: pose, speed, wait)"
