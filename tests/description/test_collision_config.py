"""The collision and workspace parts of the YAML description: shapes per body, allowed pairs, errors in place."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from armd.description.yaml_reader import load_spec
from armd.errors import ConfigError
from armd.spec import BoxSpec, CapsuleSpec, SphereSpec
from tests.support.configs import VALID, write

GEOMETRY = VALID.replace(
    "    shadows: [{id: 3, direction: -1}]\n",
    "    shadows: [{id: 3, direction: -1}]\n"
    "    collision:\n"
    "      - {type: capsule, from: [0, 0, 0], to: [0, 0, 0.2], radius: 0.03}\n",
).replace(
    "tool: {origin: {xyz: [0.1, 0, 0]}, approach: [1, 0, 0]}\n",
    "tool:\n"
    "  origin: {xyz: [0.1, 0, 0]}\n"
    "  approach: [1, 0, 0]\n"
    "  collision:\n"
    "    - {type: sphere, center: [0, 0, 0], radius: 0.02}\n"
    "base:\n"
    "  collision:\n"
    "    - {type: box, center: [0, 0, 0.02], size: [0.1, 0.1, 0.04], rpy: [0, 0, 45deg]}\n"
    "collision:\n"
    "  margin: 0.004\n"
    "  allow: [[base_link, j2]]\n"
    "workspace:\n"
    "  z_min: -0.01\n"
    "  bounds: {min: [-0.5, -0.5, -0.1], max: [0.5, 0.5, 0.8]}\n"
    "  keep_out:\n"
    "    - {name: crate, type: box, center: [0.3, 0, 0.05], size: [0.1, 0.1, 0.1]}\n"
    "    - {type: sphere, center: [0, 0.3, 0.1], radius: 0.05}\n",
)


def problems_of(tmp_path: Path, text: str) -> list[str]:
    with pytest.raises(ConfigError) as caught:
        load_spec(write(tmp_path, text))
    return caught.value.problems


def test_shapes_allowed_pairs_margin_and_workspace_are_read(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, GEOMETRY))
    assert spec.collision.shapes["j2"] == (CapsuleSpec(start=(0, 0, 0), end=(0, 0, 0.2), radius=0.03),)
    assert spec.collision.shapes["tool"] == (SphereSpec(center=(0, 0, 0), radius=0.02),)
    (base,) = spec.collision.shapes["base_link"]
    assert isinstance(base, BoxSpec) and base.size == (0.1, 0.1, 0.04)
    assert base.origin.rpy[2] == pytest.approx(0.7853981633974483)
    assert spec.collision.allow == (("base_link", "j2"),) and spec.collision.margin == 0.004
    assert spec.workspace.z_min == -0.01
    assert spec.workspace.bounds == ((-0.5, -0.5, -0.1), (0.5, 0.5, 0.8))
    assert [o.name for o in spec.workspace.keep_out] == ["crate", "keep_out[1]"]


def test_without_geometry_nothing_is_checked_and_the_margin_is_5_mm(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, VALID))
    assert spec.collision.shapes == {} and spec.collision.margin == 0.005 and spec.workspace.z_min is None


# Each bad edit of GEOMETRY (old text, new text) and the problem it must raise, by the section it breaks.
BAD_SHAPES = [
    ("radius: 0.03}", "radius: -0.03}", r"joints\[1\]\.collision\[0\]\.radius: must be positive"),
    ("{type: capsule,", "{type: cylinder,", r"collision\[0\]\.type: unknown value 'cylinder'"),
    ("to: [0, 0, 0.2], ", "", r"collision\[0\]\.to: missing"),
    ("size: [0.1, 0.1, 0.04]", "size: [0.1, 0, 0.04]", r"base\.collision\[0\]\.size: every edge length must be"),
    ("radius: 0.02}", "radius: 0.02, height: 1}", r"tool\.collision\[0\]\.height: unknown key"),
]
BAD_PAIRS_AND_MARGIN = [
    ("[[base_link, j2]]", "[[base_link, j3]]",
     r"collision\.allow\[0\]\[1\]: unknown body 'j3' \(expected one of: base_link"),
    ("[[base_link, j2]]", "[[j2, j2]]", r"collision\.allow\[0\]: a body is never checked against itself"),
    ("[[base_link, j2]]", "[[j2]]", r"collision\.allow\[0\]: must name 2 bodies"),
    ("margin: 0.004", "margin: -1", r"collision\.margin: must not be negative"),
]
BAD_WORKSPACE = [
    ("max: [0.5, 0.5, 0.8]", "max: [0.5, -0.6, 0.8]", r"workspace\.bounds\.max: must exceed min"),
    ("z_min: -0.01", "z_min: low", r"workspace\.z_min: must be a number"),
    ("{type: sphere, center: [0, 0.3", "{name: crate, type: sphere, center: [0, 0.3",
     r"keep_out\[1\]\.name: duplicate obstacle name 'crate'"),
]


@pytest.mark.parametrize(("old", "new", "expected"), BAD_SHAPES + BAD_PAIRS_AND_MARGIN + BAD_WORKSPACE)
def test_bad_geometry_is_reported_with_its_place(tmp_path: Path, old: str, new: str, expected: str) -> None:
    assert GEOMETRY.count(old) == 1, old
    text = GEOMETRY.replace(old, new)
    problems = problems_of(tmp_path, text)
    assert len(problems) == 1, problems
    line = text[: text.index(new) if new else text.index("radius: 0.03}")].count("\n") + 1
    assert f"arm.yaml:{line}:" in problems[0]
    assert re.search(expected, problems[0]), problems[0]
