"""Arms for the tests of the IK's kinematics: the same chain without collision shapes, so no clearance constraint."""

from __future__ import annotations

import dataclasses

from armd import Arm, load_arm
from armd.spec import CollisionSpec, WorkspaceSpec


def kinematic_arm(name: str) -> Arm:
    """The bundled arm ``name`` without collision shapes or obstacles: its IK answers arbitrary poses
    (some through the table) on the kinematics alone. The clearance constraint has tests of its own."""
    spec = load_arm(name).spec
    return Arm(dataclasses.replace(spec, collision=CollisionSpec(), workspace=WorkspaceSpec()))
