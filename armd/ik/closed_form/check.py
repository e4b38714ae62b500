"""The FK check of a closed form's branch for a full pose, on floats: its errors, as ``Objective.evaluate`` has them.

A branch is exact to round-off, so the check is all it needs before it answers: no Gauss–Newton
step when both errors are well within the tolerances (``settled``, the polish's own criterion in
``armd.ik.nearest``). Written on floats for one configuration: the Objective's residual and
Jacobian arrays cost more than the FK itself, and the errors are the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from armd.ik.nearest import SETTLED
from armd.ik.rotations import rotation_vector, times_transposed
from armd.ik.target import POSE, Target
from armd.kinematics.chain import Chain
from armd.spec import IKSettings


class PoseCheck:
    """A full pose's errors at a configuration, and whether they meet (or are well within) the tolerances."""

    def __init__(self, chain: Chain, target: Target, settings: IKSettings) -> None:
        assert target.kind == POSE and target.rotation is not None  # the check of a full pose
        self._unrolled = chain.unrolled
        self._position = tuple(target.position.tolist())
        self._rotation = tuple(target.rotation.ravel().tolist())
        self.position_tolerance = settings.position_tolerance
        self.rotation_tolerance = settings.rotation_tolerance

    def errors(self, q: np.ndarray) -> tuple[float, float]:
        """The position error [m] and the rotation error [rad] of the tool at q (dof,)."""
        rotation, (px, py, pz), _ = self._unrolled.pose_and_columns(q)
        tx, ty, tz = self._position
        dx, dy, dz = tx - px, ty - py, tz - pz
        return math.sqrt(dx * dx + dy * dy + dz * dz), rotation_vector(times_transposed(self._rotation, rotation))[3]

    def met(self, position_error: float, rotation_error: float) -> bool:
        """Whether both errors are within their tolerances (the target is met)."""
        return position_error <= self.position_tolerance and rotation_error <= self.rotation_tolerance

    def settled(self, position_error: float, rotation_error: float) -> bool:
        """Whether both errors are within SETTLED of their tolerances (no polish would move q)."""
        return (
            position_error <= SETTLED * self.position_tolerance and rotation_error <= SETTLED * self.rotation_tolerance
        )
