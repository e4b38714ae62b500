"""The `follow` method's params: start needs the leader's port and config text; stop and status take nothing."""

from __future__ import annotations

import pytest

from armd.rpc import params as P


def test_start_is_the_default_action_and_needs_port_and_config() -> None:
    p = P.follow_params({"leader_port": "/dev/ttyACM1", "leader_config": "name: x"})
    assert p == P.FollowParams("start", "/dev/ttyACM1", "name: x", "leader_config")
    with pytest.raises(P.ParamError, match="leader_port: is required") as error:
        P.follow_params({"leader_config": "name: x"})
    assert error.value.param == "leader_port"
    with pytest.raises(P.ParamError, match="leader_config: is required"):
        P.follow_params({"action": "start", "leader_port": "/dev/ttyACM1"})


def test_stop_and_status_take_no_leader_and_unknown_actions_are_named() -> None:
    assert P.follow_params({"action": "stop"}) == P.FollowParams("stop")
    with pytest.raises(P.ParamError, match="follow status takes no leader_port"):
        P.follow_params({"action": "status", "leader_port": "/dev/ttyACM1"})
    with pytest.raises(P.ParamError, match="must be one of start, stop, status"):
        P.follow_params({"action": "pause"})
