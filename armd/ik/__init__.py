"""Inverse kinematics: ``solve`` (one target, restarts) and ``solve_batch`` (many, vectorised).

Both take a ``KinematicModel`` (the chain, limits, poses and settings; ``Arm`` owns one) and
refuse malformed input with ``IKInputError`` (a ``ValueError`` naming the argument).

All methods minimise the same objective, described in ``armd.ik.objective``.
"""

from armd.ik.batch import solve_batch
from armd.ik.model import KinematicModel
from armd.ik.result import BatchIKResult, IKResult
from armd.ik.solve import METHODS, solve
from armd.ik.target import IKInputError

__all__ = ["METHODS", "BatchIKResult", "IKInputError", "IKResult", "KinematicModel", "solve", "solve_batch"]
