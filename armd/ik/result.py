"""What a solve returns: IKResult for one target, BatchIKResult for many, and Answer, the fields of either's row."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np


class Answer(NamedTuple):
    """One target's answer as the solver found it: the fields a batch row keeps (BatchIKResult's, in its
    order), stored straight into its arrays where building an IKResult costs a small batch more, and
    ``outcome``, IKResult's other fields but ``uncomfortable`` (``method``, ``restarts``, ...). ``q`` may be
    the solver's own array (the seed, say): whoever keeps it copies it."""

    q: np.ndarray
    success: bool
    position_error: float
    rotation_error: float
    iterations: int
    outcome: dict[str, Any]


@dataclass(frozen=True)
class IKResult:
    """The outcome of one IK solve.

    Attributes:
        q: joint values (dof,) [rad or m], always within the joint limits.
        success: every error of ``q`` is within its tolerance (the plane's: the position tolerance).
        position_error: distance from the tool to the target position [m].
        rotation_error: remaining orientation angle [rad]: of the full rotation, or between the
            approach axis and the target axis; 0.0 when no orientation was asked.
        plane_error: the largest distance of a point kept in the plane from it [m]; 0.0 when no
            plane was asked. Unmet (over the position tolerance) like an unmet orientation: success
            is False and q is the closest pose, the position met first.
        iterations: iterations of the local method, summed over all attempts.
        restarts: attempts after the first (named poses, then seeded random configurations).
        method: what answered: a local method (``lm``, ``jt``, ``ccd``, ``scipy``), or for
            ``method="auto"`` the closed form (``closed_form``) or the Gauss–Newton approach
            from the seed (``gauss_newton``), falling back to ``lm``.
        timed_out: the wall-clock cap cut the restarts short (a pathological case).
        uncomfortable: the joints (by name) that ``q`` puts outside their comfortable range
            (``comfort:`` in the config); empty when every joint is comfortable. The solver
            returns such a q only when it found no comfortable one as good.
        reason: why a failed answer fell short when a constraint kept it from the target:
            ``collision`` (every pose meeting it collides); None otherwise.
        pair: the checked pair (link or obstacle names) that blocked it, with ``reason``.
    """

    q: np.ndarray
    success: bool
    position_error: float
    rotation_error: float
    iterations: int
    restarts: int = 0
    method: str = "lm"
    timed_out: bool = False
    uncomfortable: tuple[str, ...] = ()
    plane_error: float = 0.0
    reason: str | None = None
    pair: tuple[str, str] | None = None

    @property
    def comfortable(self) -> bool:
        """Every joint of ``q`` lies within its comfortable range."""
        return not self.uncomfortable


@dataclass(frozen=True)
class BatchIKResult:
    """The outcome of a batch solve: one row per target.

    Attributes:
        q: (N, dof) joint values, within the limits.
        success: (N,) bool.
        position_error: (N,) [m].
        rotation_error: (N,) [rad]; zeros when no orientation was asked.
        iterations: (N,) iterations until each target converged (or the budget ran out).
    """

    q: np.ndarray
    success: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    iterations: np.ndarray

    @property
    def solve_rate(self) -> float:
        """Fraction of the targets solved to tolerance."""
        return float(np.mean(self.success)) if self.success.size else 1.0
