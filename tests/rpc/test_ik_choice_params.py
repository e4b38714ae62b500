"""The IK choices on the socket: allow_uncomfortable and prefer, validated, handed to the controller."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from armd.rpc.jsonrpc import INVALID_PARAMS, RPCError
from armd.rpc.params import reach_params, servo_params
from armd.spec import PlaneSpec
from tests.support.chains import planar_two_link
from tests.support.fake_controller import FakeController, serving
from tests.support.line_client import LineClient

POSITION = [0.3, 0.1, 0.0]


def test_the_choices_default_to_refusing_discomfort_and_the_configs_preference() -> None:
    p = reach_params({"position": POSITION})
    assert p.options.allow_uncomfortable is False and p.options.ik_options == {}


def test_the_choices_are_read() -> None:
    p = reach_params({"position": POSITION, "allow_uncomfortable": True, "prefer": "known"})
    assert p.options.allow_uncomfortable is True and p.options.ik_options == {"prefer": "known"}


@pytest.mark.parametrize(
    ("params", "param", "message"),
    [
        ({"allow_uncomfortable": "yes"}, "allow_uncomfortable", "must be true or false"),
        ({"prefer": "nearest"}, "prefer", "must be one of seed, known"),
        ({"prefer": 1}, "prefer", "must be a string"),
    ],
)
def test_a_bad_choice_names_the_param(params: dict, param: str, message: str) -> None:
    with pytest.raises(RPCError) as caught:
        reach_params({"position": POSITION, **params})
    assert caught.value.code == INVALID_PARAMS and caught.value.data == {"param": param}
    assert message in caught.value.message


@pytest.fixture
def fake() -> FakeController:
    return FakeController(planar_two_link())


@pytest.fixture
def client(fake: FakeController) -> Iterator[LineClient]:
    with serving(fake) as path:
        line_client = LineClient(path)
        yield line_client
        line_client.close()


def test_reach_hands_the_choices_to_the_controller(client: LineClient, fake: FakeController) -> None:
    reply = client.call("reach", {"position": POSITION, "allow_uncomfortable": True, "prefer": "known"})
    assert "result" in reply
    name, kwargs = fake.calls[-1]
    assert name == "reach"
    assert kwargs["allow_uncomfortable"] is True and kwargs["ik_options"] == {"prefer": "known"}


def test_a_plane_is_read_into_the_ik_options() -> None:
    assert reach_params({"position": POSITION, "plane": "arm"}).options.ik_options == {"plane": PlaneSpec()}
    given = {"normal": [0, 2, 0], "point": [0, 0, 0.1], "links": ["elbow"]}
    expected = PlaneSpec((0.0, 1.0, 0.0), (0.0, 0.0, 0.1), ("elbow",))
    assert reach_params({"position": POSITION, "plane": given}).options.ik_options == {"plane": expected}


@pytest.mark.parametrize(
    "plane",
    ["sideways", [0, 0, 1, 0, 0, 0], {"normal": [0, 0, 0], "point": [0, 0, 0]}, {"normal": [0, 0, 1]}, 3],
)
def test_a_bad_plane_names_the_param(plane) -> None:
    with pytest.raises(RPCError) as caught:
        reach_params({"position": POSITION, "plane": plane})
    assert caught.value.code == INVALID_PARAMS and caught.value.data == {"param": "plane"}


def test_servo_reads_allow_uncomfortable() -> None:
    assert servo_params({"position": POSITION, "allow_uncomfortable": True}, 2).allow_uncomfortable is True
    assert servo_params({"position": POSITION}, 2).allow_uncomfortable is False
    with pytest.raises(RPCError) as caught:
        servo_params({"position": POSITION, "allow_uncomfortable": 1}, 2)
    assert caught.value.data == {"param": "allow_uncomfortable"}


def test_servo_hands_allow_uncomfortable_to_the_controller(client: LineClient, fake: FakeController) -> None:
    assert "result" in client.call("servo", {"position": POSITION, "allow_uncomfortable": True})
    name, kwargs = fake.calls[-1]
    assert name == "servo" and kwargs["allow_uncomfortable"] is True
