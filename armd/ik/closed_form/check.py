"""The FK check of a closed form's branch for a full pose, on floats: its errors, as ``Objective.evaluate`` has them.

A branch is exact to round-off, so the check is all it needs before it answers: no Gauss–Newton
step when both errors are well within the tolerances (``settled``, the polish's own criterion in
``armd.ik.nearest``). Written on floats for one configuration: the Objective's residual and
Jacobian arrays cost more than the FK itself, and the errors are the same numbers. The tool's
frame comes from the chain's written-out walk (``UnrolledChain.frame_entries``: the same products
as ``pose_and_columns`` less those by a constant zero, so the same floats), without the Jacobian.
"""

from __future__ import annotations

import math

from armd.ik.nearest import SETTLED
from armd.ik.rotations import rotation_vector, times_transposed
from armd.ik.target import POSE, Target
from armd.kinematics.chain import Chain
from armd.spec import IKSettings


class PoseCheck:
    """A full pose's errors at a configuration, and whether they meet (or are well within) the tolerances."""

    def __init__(self, chain: Chain, target: Target, settings: IKSettings) -> None:
        assert target.kind == POSE and target.rotation is not None  # the check of a full pose
        self._frames = chain.unrolled.frame_entries
        self._position = tuple(target.position.tolist())
        self._rotation = tuple(target.rotation.ravel().tolist())
        self.position_tolerance = settings.position_tolerance
        self.rotation_tolerance = settings.rotation_tolerance

    def errors(self, q: list[float]) -> tuple[float, float]:
        """The position error [m] and the rotation error [rad] of the tool at q (dof finite floats)."""
        r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz = self._frames(q)[-1]
        rotation = (r00, r01, r02, r10, r11, r12, r20, r21, r22)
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
