"""The IK choices in the YAML: comfortable ranges (read like the limits, checked against them, kept by the
writer), ik.plane and ik.prefer."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from armd.description.yaml_reader import bundled_configs, load_spec, resolve_config
from armd.description.yaml_writer import spec_to_yaml
from armd.errors import ConfigError
from armd.spec import PlaneSpec
from tests.support.configs import VALID, write

J2_LIMITS = "    limits: {lower: -1.5, upper: 1.5, velocity: 2.0, acceleration: 5.0}\n"


def with_comfort(comfort: str) -> str:
    """VALID with ``comfort`` (a flow mapping's text) declared on joint j2."""
    assert VALID.count(J2_LIMITS) == 1
    return VALID.replace(J2_LIMITS, f"{J2_LIMITS}    comfort: {comfort}\n")


def problems(tmp_path: Path, text: str) -> list[str]:
    with pytest.raises(ConfigError) as caught:
        load_spec(write(tmp_path, text))
    return caught.value.problems


def test_comfort_is_read_with_the_angle_syntax_of_the_limits(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, with_comfort("{lower: -45deg, upper: 1.2}")))
    comfort = spec.joints[1].comfort
    assert comfort is not None
    assert comfort.lower == pytest.approx(math.radians(-45)) and comfort.upper == 1.2
    assert spec.joints[0].comfort is None


@pytest.mark.parametrize(
    ("comfort", "message"),
    [
        ("{lower: -1.6, upper: 1.0}", "joints[1].comfort.lower: must lie within the joint limits (got -1.6 rad"),
        ("{lower: 0, upper: 100deg}", "joints[1].comfort.upper: must lie within the joint limits (got 1.74533 rad"),
        ("{lower: 1.0, upper: 0.5}", "joints[1].comfort.upper: must be greater than lower"),
        ("{lower: 1.0}", "joints[1].comfort.upper: missing (this key is required)"),
        ("{lower: 0, upper: wide}", "joints[1].comfort.upper: must be an angle"),
        ("{lower: 0, uper: 1}", "joints[1].comfort.uper: unknown key"),
    ],
)
def test_a_bad_comfort_range_is_named_at_its_line(tmp_path: Path, comfort: str, message: str) -> None:
    text = with_comfort(comfort)
    line = text.splitlines().index(f"    comfort: {comfort}") + 1
    found = problems(tmp_path, text)
    assert any(f":{line}:" in problem and message in problem for problem in found), found


@pytest.mark.parametrize("name", bundled_configs())
def test_bundled_arms_declare_comfort_inside_their_limits_with_rest_comfortable(name: str) -> None:
    spec = load_spec(resolve_config(name))
    declared = [joint for joint in spec.joints if joint.comfort is not None]
    assert declared, f"{name}: no comfortable range declared"
    for joint in declared:
        assert joint.comfort is not None
        assert joint.limits.lower <= joint.comfort.lower < joint.comfort.upper <= joint.limits.upper
    for value, joint in zip(spec.rest, spec.joints, strict=True):
        if joint.comfort is not None:
            assert joint.comfort.lower <= value <= joint.comfort.upper, joint.name


def test_the_writer_keeps_comfort(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, with_comfort("{lower: -0.5, upper: 1.25}")))
    again = load_spec(write(tmp_path, spec_to_yaml(spec), "again.yaml"))
    assert again.joints[1].comfort == spec.joints[1].comfort


@pytest.mark.parametrize(
    ("written", "plane"),
    [
        ("arm", PlaneSpec()),
        ("{normal: [0, 2, 0], point: [0, 0, 0.1], links: [j2]}", PlaneSpec((0.0, 1.0, 0.0), (0.0, 0.0, 0.1), ("j2",))),
        ("{normal: [1, 0, 0], point: [0.1, 0, 0]}", PlaneSpec((1.0, 0.0, 0.0), (0.1, 0.0, 0.0), ())),
    ],
)
def test_ik_plane_and_prefer_are_read(tmp_path: Path, written: str, plane: PlaneSpec) -> None:
    text = VALID.replace("rest:", f"ik: {{plane: {written}, prefer: known}}\nrest:")
    spec = load_spec(write(tmp_path, text))
    assert spec.ik.plane == plane and spec.ik.prefer == "known"


@pytest.mark.parametrize(
    ("written", "message"),
    [
        ("{plane: sideways}", "ik.plane: unknown value 'sideways' (expected one of: arm)"),
        ("{plane: {normal: [0, 0, 0], point: [0, 0, 0]}}", "ik.plane.normal: must not be zero"),
        ("{plane: {normal: [0, 1, 0]}}", "ik.plane.point: missing"),
        ("{plane: {normal: [0, 1, 0], point: [0, 0, 0], links: [knee]}}", "ik.plane.links[0]: unknown joint"),
        ("{prefer: nearest}", "ik.prefer: unknown value 'nearest' (expected one of: known, seed)"),
    ],
)
def test_a_bad_ik_choice_is_named_at_its_line(tmp_path: Path, written: str, message: str) -> None:
    text = VALID.replace("rest:", f"ik: {written}\nrest:")
    line = text.splitlines().index(f"ik: {written}") + 1
    found = problems(tmp_path, text)
    assert any(f":{line}:" in problem and message in problem for problem in found), found
