"""Arms for the tests of the IK's kinematics: the same chain without collision shapes, so no clearance constraint."""

from __future__ import annotations

import dataclasses

from armd import Arm, load_arm
from armd.spec import ArmSpec, CollisionSpec, WorkspaceSpec


def kinematic_arm(name: str) -> Arm:
    """The bundled arm ``name`` without collision shapes or obstacles: its IK answers arbitrary poses
    (some through the table) on the kinematics alone. The clearance constraint has tests of its own."""
    return without_collisions(load_arm(name).spec)


def without_collisions(spec: ArmSpec) -> Arm:
    """The arm of ``spec`` with no collision shapes and no obstacles (see ``kinematic_arm``)."""
    return Arm(dataclasses.replace(spec, collision=CollisionSpec(), workspace=WorkspaceSpec()))
