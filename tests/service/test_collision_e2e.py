"""End to end through `armd serve --sim`: a motion through the table is refused with -32004 and nothing moves."""

from __future__ import annotations

import json
from collections.abc import Iterator

import numpy as np
import pytest

from armd.errors import CollisionError
from tests.support.line_client import LineClient
from tests.support.service_process import Service, running_service

SETTLED_RAD = 0.01  # a servo that just arrived may still creep this much while it settles
THROUGH_THE_TABLE = ("0.3", "0", "-0.1")  # below the base plate: reachable by the chain, not by the arm


@pytest.fixture(scope="module")
def wx250s() -> Iterator[Service]:
    with running_service("--sim", "--config", "wx250s") as service:
        yield service


def test_a_reach_through_the_table_is_refused_and_nothing_moves(wx250s: Service) -> None:
    with wx250s.client() as client:
        client.home()
        before = client.state()
        with pytest.raises(CollisionError) as refused:
            client.reach([float(x) for x in THROUGH_THE_TABLE])
        after = client.state()
    assert refused.value.code == -32004
    data = refused.value.data
    assert data["pair"][1] == "floor" and data["time"] > 0.0 and len(data["q"]) == 6 and data["clearance"] < 0.0
    assert after["state"] == "holding" and after["q_goal"] == before["q_goal"]
    assert np.allclose(after["q"], before["q"], atol=SETTLED_RAD)


def test_the_socket_error_carries_code_pair_time_and_pose(wx250s: Service) -> None:
    line = LineClient(wx250s.socket)
    try:
        reply = line.call("move_joints", {"q": [0.0, 1.9, 0.0, 0.0, 0.0, 0.0], "wait": False})
    finally:
        line.close()
    error = reply["error"]
    assert error["code"] == -32004 and "would collide" in error["message"] and "nothing moved" in error["message"]
    assert set(error["data"]) >= {"pair", "time", "q", "clearance"}


def test_the_cli_exits_1_with_the_sentence(wx250s: Service) -> None:
    result = wx250s.cli("reach", *THROUGH_THE_TABLE)
    assert result.returncode == 1
    assert "would collide" in result.stderr and "floor" in result.stderr and "nothing moved" in result.stderr
    as_json = wx250s.cli("reach", *THROUGH_THE_TABLE, "--json")
    assert as_json.returncode == 1 and json.loads(as_json.stdout)["error"]["code"] == -32004


def test_a_free_move_still_runs(wx250s: Service) -> None:
    with wx250s.client() as client:
        rest = client.home()["q"]
        result = client.move_joints([rest[0] + 0.3, *rest[1:]], speed=1.0)
    assert result["q"][0] == pytest.approx(rest[0] + 0.3)
