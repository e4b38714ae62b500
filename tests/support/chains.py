"""Small hand-made chains for tests: specs built in code, so the kinematics can be checked by hand."""

from __future__ import annotations

import dataclasses
import math

from armd.spec import ArmSpec, Comfort, JointSpec, Limits, Origin, ToolSpec


def revolute(name: str, xyz=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), rpy=(0.0, 0.0, 0.0), limit=math.pi) -> JointSpec:
    """A revolute joint with symmetric limits [−limit, limit]."""
    return JointSpec(name, "revolute", Origin(tuple(xyz), tuple(rpy)), tuple(axis), Limits(-limit, limit, 2.0, 5.0))


def prismatic(name: str, xyz=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), lower=0.0, upper=0.2) -> JointSpec:
    """A prismatic joint along ``axis`` with limits [lower, upper] [m]."""
    return JointSpec(name, "prismatic", Origin(tuple(xyz)), tuple(axis), Limits(lower, upper, 0.1, 0.5))


def planar_two_link(l1: float = 0.3, l2: float = 0.2, limit: float = math.pi) -> ArmSpec:
    """Two revolute joints about z, links of length l1 and l2 along x: the textbook planar arm."""
    joints = (revolute("shoulder", limit=limit), revolute("elbow", xyz=(l1, 0, 0), limit=limit))
    return ArmSpec("planar", joints, tool=ToolSpec(origin=Origin((l2, 0.0, 0.0))), rest=(0.3, 0.6))


def skewed_six() -> ArmSpec:
    """Six revolute joints with tilted origins and mixed axes: no symmetry to hide mistakes."""
    axes = [(0, 0, 1), (0, 1, 0), (0, 1, 0), (1, 0, 0), (0, 1, 0), (1, 0, 0)]
    joints = tuple(
        revolute(f"j{i}", xyz=(0.02 * i, 0.01, 0.08), axis=axis, rpy=(0.1 * i, -0.05 * i, 0.2))
        for i, axis in enumerate(axes)
    )
    return ArmSpec("skewed", joints, tool=ToolSpec(origin=Origin((0.05, 0.0, 0.02), (0.0, 0.3, 0.0))), rest=(0.0,) * 6)


def without_comfort(spec: ArmSpec) -> ArmSpec:
    """``spec`` with no comfortable ranges: for tests of the nearest-solution rule alone (comfort
    outranks nearness by design, so a seed outside comfort would be answered farther away)."""
    return dataclasses.replace(spec, joints=tuple(dataclasses.replace(joint, comfort=None) for joint in spec.joints))


def with_comfort(spec: ArmSpec, **ranges: tuple[float, float]) -> ArmSpec:
    """``spec`` with comfortable ranges (lower, upper) for the joints named."""
    joints = tuple(
        dataclasses.replace(joint, comfort=Comfort(*ranges[joint.name])) if joint.name in ranges else joint
        for joint in spec.joints
    )
    return dataclasses.replace(spec, joints=joints)
