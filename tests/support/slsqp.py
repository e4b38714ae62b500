"""The reference the nearest solution is measured against: SLSQP on the same weighted distance."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from armd import Arm
from armd.kinematics.transforms import rotation_log


def slsqp_nearest(arm: Arm, pose: np.ndarray, kind: str, q_ref: np.ndarray) -> np.ndarray | None:
    """SLSQP's local minimum of ‖q − q_ref‖²_w subject to the task (``kind`` position, or a full
    pose), started at q_ref; None when it does not meet the position."""
    weights = arm.model.distance_weights

    def task(q: np.ndarray) -> np.ndarray:
        reached = arm.fk(q)
        error = reached[:3, 3] - pose[:3, 3]
        return error if kind == "position" else np.concatenate([error, rotation_log(pose[:3, :3].T @ reached[:3, :3])])

    found = minimize(
        lambda q: float((q - q_ref) @ (weights * (q - q_ref))),
        q_ref,
        jac=lambda q: 2.0 * weights * (q - q_ref),
        method="SLSQP",
        bounds=list(zip(arm.lower, arm.upper, strict=True)),
        constraints=[{"type": "eq", "fun": task}],
        options={"ftol": 1e-12, "maxiter": 500},
    )
    met = found.success and np.linalg.norm(task(found.x)[:3]) <= arm.spec.ik.position_tolerance
    return found.x if met else None
