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


def yaw_pitches_roll() -> ArmSpec:
    """A 5-DOF PincherX/ReactorX-class arm: waist, shoulder, elbow, wrist pitch, then a wrist roll
    about the forearm through the tool point (the closed form's ``planar`` skeleton with a roll)."""
    joints = (
        revolute("waist", xyz=(0.0, 0.0, 0.065), limit=math.pi),
        revolute("shoulder", xyz=(0.0, 0.0, 0.039), axis=(0, 1, 0), limit=1.9),
        revolute("elbow", xyz=(0.05, 0.0, 0.2), axis=(0, 1, 0), limit=2.0),
        revolute("wrist_angle", xyz=(0.2, 0.0, 0.0), axis=(0, 1, 0), limit=1.8),
        revolute("wrist_rotate", xyz=(0.065, 0.0, 0.0), axis=(1, 0, 0), limit=math.pi),
    )
    tool = ToolSpec(origin=Origin((0.1, 0.0, 0.0)), approach=(1.0, 0.0, 0.0))
    return ArmSpec("yaw_pitches_roll", joints, tool=tool, rest=(0.0, -0.5, 0.5, 0.3, 0.0))


def changed_joint(spec: ArmSpec, index: int, **changes) -> ArmSpec:
    """The spec with one joint's origin ``xyz``, origin ``rpy`` or ``axis`` replaced (a near miss, a variant)."""
    joint = spec.joints[index]
    origin = dataclasses.replace(
        joint.origin, **{key: value for key, value in changes.items() if key in ("xyz", "rpy")}
    )
    joints = list(spec.joints)
    joints[index] = dataclasses.replace(joint, origin=origin, axis=changes.get("axis", joint.axis))
    return dataclasses.replace(spec, joints=tuple(joints))


def changed_tool(spec: ArmSpec, xyz) -> ArmSpec:
    """The spec with the tool point moved to ``xyz`` in the last joint's frame."""
    return dataclasses.replace(spec, tool=dataclasses.replace(spec.tool, origin=Origin(tuple(xyz))))
