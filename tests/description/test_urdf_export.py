"""URDF export: import of the export gives the same FK (1e-12), ikpy reads it too, the cylinders join the frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armd import Arm
from armd.description.safe_xml import parse_bytes
from armd.description.urdf_reader import load_urdf
from armd.description.urdf_writer import spec_to_urdf
from armd.kinematics.transforms import rpy_to_matrix
from armd.spec import Origin, ServoSpec
from tests.support.chains import skewed_six
from tests.support.urdf_arms import REAL_ARMS, IkpyReference, UrdfChain

ROUND_TRIP_TOLERANCE = 1e-12
CONFIGURATIONS = 30


def exported(spec, tmp_path):
    """Write the spec's URDF and import it again from base to tool."""
    path = tmp_path / f"{spec.name}.urdf"
    path.write_text(spec_to_urdf(spec))
    return path, load_urdf(path, base=spec.base, tip=spec.tool.name)


def assert_same_fk(spec_a, spec_b, seed):
    a, b = Arm(spec_a), Arm(spec_b)
    q = np.random.default_rng(seed).uniform(a.lower, a.upper, size=(CONFIGURATIONS, a.dof))
    assert np.abs(a.fk(q) - b.fk(q)).max() <= ROUND_TRIP_TOLERANCE


def mounted_skewed_six():
    """A six-joint arm with a mounting offset and servos: everything export must carry."""
    spec = skewed_six()
    joints = tuple(
        dataclasses.replace(j, servos=(ServoSpec(10 + i, "XM430-W350", 0.1 * i, -1 if i % 2 else 1),))
        for i, j in enumerate(spec.joints)
    )
    return dataclasses.replace(spec, joints=joints, base_origin=Origin((0.3, -0.1, 0.02), (0.0, 0.0, 0.5)))


@pytest.mark.parametrize("chain", REAL_ARMS, ids=str)
def test_import_of_the_export_has_the_same_fk_and_limits(chain: UrdfChain, tmp_path):
    spec = load_urdf(chain.path, base=chain.base, tip=chain.tip)
    _, again = exported(spec, tmp_path)
    assert again.joint_names == spec.joint_names
    assert [(j.type, j.axis, j.limits) for j in again.joints] == [(j.type, j.axis, j.limits) for j in spec.joints]
    assert again.tool == spec.tool
    assert_same_fk(spec, again, seed=len(chain.file))


def test_mounting_offset_and_servos_survive(tmp_path):
    spec = mounted_skewed_six()
    path, again = exported(spec, tmp_path)
    assert_same_fk(spec, again, seed=6)
    text = path.read_text()
    assert "servo id 11, XM430-W350, offset 0.1 rad, direction -1" in text
    assert "acceleration limit 5.0 rad/s²" in text


def test_ikpy_reads_the_export_with_the_same_fk(tmp_path):
    spec = mounted_skewed_six()
    path, _ = exported(spec, tmp_path)
    reference = IkpyReference(UrdfChain(path.name, spec.base, spec.tool.name, spec.dof, tmp_path))
    arm = Arm(spec)
    for q in np.random.default_rng(7).uniform(arm.lower, arm.upper, size=(10, arm.dof)):
        assert np.allclose(arm.fk(q), reference.fk(q), rtol=0.0, atol=1e-9)


def test_cylinders_run_from_each_frame_to_the_next(tmp_path):
    spec = mounted_skewed_six()
    root = parse_bytes(spec_to_urdf(spec).encode())
    links = {link.attrib["name"]: link for link in root.findall("link")}
    origins = {j.find("child").attrib["link"]: j.find("origin") for j in root.findall("joint")}
    parents = {j.find("parent").attrib["link"]: j.find("child").attrib["link"] for j in root.findall("joint")}
    segments = 0
    for name, link in links.items():
        for visual in link.findall("visual"):
            if visual.find("material").attrib["name"] != "armd_segment":
                continue
            origin = visual.find("origin")
            centre = np.array([float(v) for v in origin.attrib["xyz"].split()])
            rotation = rpy_to_matrix(*[float(v) for v in origin.attrib["rpy"].split()])
            length = float(visual.find("geometry").find("cylinder").attrib["length"])
            target = np.array([float(v) for v in origins[parents[name]].attrib["xyz"].split()])
            assert np.allclose(centre * 2.0, target)
            assert np.allclose(rotation[:, 2] * length, target)
            segments += 1
    assert segments == spec.dof + 2  # base → mount, mount → joint 1, ..., last joint → tool


def test_every_joint_has_an_axis_marker(tmp_path):
    spec = mounted_skewed_six()
    root = parse_bytes(spec_to_urdf(spec).encode())
    markers = [
        v
        for link in root.findall("link")
        for v in link.findall("visual")
        if "joint" in v.find("material").attrib["name"]
    ]
    assert len(markers) == spec.dof
