"""yaml2urdf writes the collision shapes back as URDF <collision> elements of their links."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from armd.description.urdf_reader import load_urdf
from armd.description.urdf_writer import spec_to_urdf
from armd.description.yaml_reader import load_spec, resolve_config
from armd.kinematics.chain import Chain
from armd.kinematics.transforms import rpy_to_matrix


def _numbers(element: ET.Element, attribute: str) -> list[float]:
    return [float(v) for v in element.get(attribute).split()]


def _collisions(urdf: str) -> dict[str, list[ET.Element]]:
    root = ET.fromstring(urdf)
    return {link.get("name"): link.findall("collision") for link in root.findall("link")}


def test_every_shape_of_the_bundled_arm_becomes_collision_elements() -> None:
    spec = load_spec(resolve_config("wx250s"))
    collisions = _collisions(spec_to_urdf(spec))
    (base,) = collisions["base_link"]
    assert _numbers(base.find("geometry/box"), "size") == [0.1, 0.1, 0.066]
    assert _numbers(base.find("origin"), "xyz") == [0.0, 0.0, 0.033]
    shoulder = collisions["shoulder_link"]  # a capsule: its cylinder, then the two end spheres
    assert [c.find("geometry")[0].tag for c in shoulder] == ["cylinder", "sphere", "sphere"]
    cylinder = shoulder[0].find("geometry/cylinder")
    assert float(cylinder.get("radius")) == 0.03
    assert float(cylinder.get("length")) == pytest.approx(np.hypot(0.04975, 0.22))
    assert [_numbers(c.find("origin"), "xyz") for c in shoulder[1:]] == [[0, 0, 0.03], [0.04975, 0, 0.25]]
    assert [c.find("geometry")[0].tag for c in collisions["ee_gripper_link"]] == ["cylinder", "sphere", "sphere"]


def test_the_cylinder_of_a_capsule_lies_along_its_segment() -> None:
    spec = load_spec(resolve_config("wx250s"))
    cylinder = _collisions(spec_to_urdf(spec))["shoulder_link"][0].find("origin")
    axis = rpy_to_matrix(*_numbers(cylinder, "rpy")) @ [0.0, 0.0, 1.0]
    direction = np.array([0.04975, 0.0, 0.22]) / np.hypot(0.04975, 0.22)
    np.testing.assert_allclose(axis, direction, atol=1e-12)
    np.testing.assert_allclose(_numbers(cylinder, "xyz"), [0.024875, 0.0, 0.14], atol=1e-12)


def test_the_written_urdf_still_imports_with_the_same_kinematics(tmp_path) -> None:
    spec = load_spec(resolve_config("wx250s"))
    path = tmp_path / "wx250s.urdf"
    path.write_text(spec_to_urdf(spec))
    imported = load_urdf(path, base=spec.base, tip=spec.tool.name)
    q = np.random.default_rng(1).uniform(spec.lower, spec.upper, (20, spec.dof))
    np.testing.assert_allclose(Chain(imported).fk(q), Chain(spec).fk(q), atol=1e-12)
