"""Closed-form IK for the skeletons that have one, detected from the chain's axes and offsets.

* ``spherical``: a yaw, two parallel pitches and a spherical wrist (the 6-DOF WidowX/ViperX
  family, the bundled wx250s): full poses, up to 8 branches.
* ``planar``: a yaw and three parallel pitches (the OpenMANIPULATOR-X, PincherX-class arms),
  optionally then a wrist roll: position + tool pitch, for positions, poses and approach axes.

``detect`` says whether a chain is exactly (to GEOMETRY_TOLERANCE) one of them; a near miss (an
offset of 1e-6 m, an axis tilted by 1e-6 rad) is not, and takes the numerical solver. The choice
among the branches is ``choice.best_branch``.
"""

from __future__ import annotations

from typing import Protocol

from armd.ik.closed_form.choice import best_branch
from armd.ik.closed_form.planar import PlanarPitches, detect_planar
from armd.ik.closed_form.solutions import Solutions
from armd.ik.closed_form.spherical import SphericalWrist, detect_spherical
from armd.ik.target import Target
from armd.kinematics.chain import Chain


class Skeleton(Protocol):
    """A chain with a closed form: its branches for a target."""

    def solutions(self, target: Target, seed: list[float]) -> Solutions | None:
        """Every branch for the target (seed: the values singular joints take), None where it does not apply."""
        ...


def detect(chain: Chain) -> Skeleton | None:
    """The chain's closed-form skeleton, or None when it has none (the numerical solver's arms)."""
    return detect_spherical(chain) or detect_planar(chain)


__all__ = ["PlanarPitches", "Skeleton", "Solutions", "SphericalWrist", "best_branch", "detect"]
