"""urdf2yaml turns URDF <collision> cylinders, spheres and boxes into shapes; a mesh into a capsule to review."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armd.description.urdf_reader import read_urdf
from armd.description.urdf_to_yaml import urdf_to_yaml
from armd.description.yaml_reader import load_spec
from armd.spec import BoxSpec, CapsuleSpec, SphereSpec
from tests.support.urdf_arms import URDF_TEXTS

URDF = (URDF_TEXTS / "collision_shapes.urdf").read_text()


@pytest.fixture
def urdf(tmp_path: Path) -> Path:
    path = tmp_path / "two.urdf"
    path.write_text(URDF)
    return path


def test_shapes_land_in_their_bodies_frames(urdf: Path) -> None:
    imported = read_urdf(urdf, base="base", tip="tip")
    shapes = imported.spec.collision.shapes
    (base,) = shapes["base"]
    assert isinstance(base, BoxSpec) and base.size == (0.1, 0.1, 0.04) and base.origin.xyz == (0, 0, 0.02)
    cylinder, sphere = shapes["j1"]
    assert isinstance(cylinder, CapsuleSpec) and cylinder.radius == 0.02
    np.testing.assert_allclose(sorted([cylinder.start, cylinder.end]), [[-0.1, 0, 0.1], [0.1, 0, 0.1]], atol=1e-12)
    assert isinstance(sphere, SphereSpec) and sphere.radius == 0.03
    np.testing.assert_allclose(sphere.center, [0.01, 0.0, 0.2], atol=1e-12)  # through the fixed bracket
    (mesh,) = shapes["j2"]
    assert isinstance(mesh, CapsuleSpec) and mesh.start == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(mesh.end, [0.1, 0.0, 0.0], atol=1e-12)  # the link's extent, to the tool
    assert any("link 'l2' collides with a mesh" in note and "review" in note for note in imported.notes)


def test_urdf2yaml_writes_the_shapes_and_the_config_reads_them_back(urdf: Path, tmp_path: Path) -> None:
    text = urdf_to_yaml(urdf, base="base", tip="tip")
    assert "collides with a mesh" in text  # the note, as a comment for the user
    path = tmp_path / "two.yaml"
    path.write_text(text)
    spec = load_spec(path)
    imported = read_urdf(urdf, base="base", tip="tip").spec
    assert set(spec.collision.shapes) == {"base", "j1", "j2"}
    for body, shapes in imported.collision.shapes.items():
        for ours, theirs in zip(spec.collision.shapes[body], shapes, strict=True):
            assert type(ours) is type(theirs)
            for name in ("start", "end", "center", "size", "radius"):
                if hasattr(theirs, name):
                    np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), atol=1e-12)
