"""``set_obstacles`` params: the config's keep-out schema, read by the config's own reader, bounded, errors placed."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from armd.description.yaml_reader import load_spec
from armd.errors import ConfigError
from armd.rpc.params import MAX_OBSTACLES, ParamError, set_obstacles_params
from armd.spec import BoxSpec, CapsuleSpec, SphereSpec
from tests.support.configs import VALID, write

TAKEN = frozenset({"waist", "floor", "crate_from_config"})
BOX = {"type": "box", "center": [0.3, 0.0, 0.05], "size": [0.1, 0.1, 0.1]}


def refused(obstacles: Any) -> ParamError:
    with pytest.raises(ParamError) as error:
        set_obstacles_params({"obstacles": obstacles}, TAKEN)
    assert error.value.code == -32602
    return error.value


def test_boxes_spheres_and_capsules_in_the_configs_schema() -> None:
    read = set_obstacles_params({"obstacles": [
        {**BOX, "name": "crate", "rpy": [0, 0, "45deg"]},
        {"type": "sphere", "center": [0.2, 0.1, 0.1], "radius": 0.04},
        {"type": "capsule", "from": [0, 0.3, 0], "to": [0, 0.3, 0.2], "radius": 0.02},
    ]}, TAKEN)  # fmt: skip
    assert [o.name for o in read] == ["crate", "obstacle[1]", "obstacle[2]"]
    box, sphere, capsule = (o.shape for o in read)
    assert isinstance(box, BoxSpec) and box.origin.rpy[2] == pytest.approx(math.pi / 4)
    assert isinstance(sphere, SphereSpec) and sphere.radius == 0.04
    assert isinstance(capsule, CapsuleSpec) and capsule.end == (0.0, 0.3, 0.2)
    assert set_obstacles_params({"obstacles": []}, TAKEN) == ()


@pytest.mark.parametrize(
    ("obstacles", "param", "words"),
    [
        ([BOX, {**BOX, "center": [math.nan, 0, 0]}], "obstacles[1].center[0]", "must be finite"),
        ([{**BOX, "size": [0.1, math.inf, 0.1]}], "obstacles[0].size[1]", "must be finite"),
        ([BOX, BOX, {"type": "cone", "radius": 0.1}], "obstacles[2].type", "unknown value 'cone'"),
        ([{"type": "sphere", "center": [0, 0, 0], "radius": -0.1}], "obstacles[0].radius", "must be positive"),
        ([{"type": "sphere", "center": [0, 0, 0]}], "obstacles[0].radius", "missing"),
        ([{**BOX, "radius": 0.1}], "obstacles[0].radius", "unknown key"),
        ([{**BOX, "center": [0, 0, 1000]}], "obstacles[0].center[2]", "within ±100 m"),
        ([{"type": "sphere", "center": [0, 0, 0], "radius": 500}], "obstacles[0].radius", "within ±100 m"),
        ([{**BOX, "name": "waist"}], "obstacles[0].name", "already names a body"),
        ([{**BOX, "name": "a"}, {**BOX, "name": "a"}], "obstacles[1].name", "duplicate obstacle name"),
        ([{**BOX, "name": "n" * 65}], "obstacles[0].name", "at most 64 characters"),
        ([BOX, 5], "obstacles[1]", "must be a mapping"),
        ([{**BOX, "size": [0.1, 0.1]}], "obstacles[0].size", "must have 3 elements"),
    ],
)
def test_a_bad_entry_is_refused_naming_where(obstacles: list[Any], param: str, words: str) -> None:
    error = refused(obstacles)
    assert error.param == param and error.data["param"] == param
    assert error.message.startswith(f"{param}: ") and words in error.message
    assert error.data["index"] == int(param.split("[")[1].split("]")[0])


def test_the_count_is_bounded_before_any_entry_is_read() -> None:
    error = refused([BOX] * 10_000)
    assert error.param == "obstacles" and f"at most {MAX_OBSTACLES}" in error.message and "10000" in error.message
    assert len(set_obstacles_params({"obstacles": [BOX] * MAX_OBSTACLES}, TAKEN)) == MAX_OBSTACLES


@pytest.mark.parametrize(
    ("params", "param"),
    [({}, "obstacles"), ({"obstacles": {"type": "box"}}, "obstacles"), ({"obstacles": [], "more": 1}, "more")],
)
def test_the_list_itself_is_required_and_alone(params: dict[str, Any], param: str) -> None:
    with pytest.raises(ParamError) as error:
        set_obstacles_params(params, TAKEN)
    assert error.value.param == param


def test_the_words_are_the_configs_own(tmp_path: Path) -> None:
    path = write(tmp_path, VALID + "workspace: {keep_out: [{type: sphere, center: [0, 0, 0], radius: -0.1}]}\n")
    with pytest.raises(ConfigError) as config_error:
        load_spec(path)
    wire = refused([{"type": "sphere", "center": [0, 0, 0], "radius": -0.1}])
    assert wire.message.removeprefix("obstacles[0].radius: ") in str(config_error.value)
