"""What a skeleton's closed form answers for one target: its branches, and what they are."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Solutions:
    """The branches (joint vectors, angles before the limits' whole turns) a skeleton found for a target.

    ``closest``: the arm cannot take every orientation of this target kind, so the branches put the
    tool at the position exactly and turn it as close to the orientation as the arm goes from there
    (exactly onto it when it can). ``family``: the target leaves joints free (a position on a 4-DOF
    arm: the tool pitch), so the branches sample a family of solutions and the answer slides along
    it to the nearest (``armd.ik.nearest``).
    """

    branches: list[list[float]]
    closest: bool = False
    family: bool = False
