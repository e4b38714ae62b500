"""The joint limits as the solvers use them: the hard projection, and the soft margin band.

Works on one configuration (dof,) or a batch (N, dof) alike, by broadcasting.
"""

from __future__ import annotations

import math

import numpy as np

WRAP_GAP = math.radians(1.0)  # a revolute range this close to a full turn is treated as continuous
_TURN = 2.0 * math.pi


class JointLimits:
    """Limits [lower, upper] per joint, which joints wrap round, and the margin band inside them.

    Args:
        lower, upper: (dof,) limits [rad or m].
        revolute: (dof,) which joints are revolute (only those can wrap).
        margin: width of the band inside each limit where the soft penalty acts [rad or m]; 0: none.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray, revolute: np.ndarray, margin: float) -> None:
        self.lower = lower
        self.upper = upper
        self._lower = lower.tolist()
        self._upper = upper.tolist()
        self.wraps = revolute & (upper - lower >= _TURN - WRAP_GAP)
        self.any_wrap = bool(self.wraps.any())
        margin = min(margin, 0.25 * float(np.min(upper - lower)))
        self.has_margin = margin > 0.0
        self.band_lower = lower + margin
        self.band_upper = upper - margin

    def holding(self, q: np.ndarray, held: np.ndarray) -> JointLimits:
        """These limits with the ``held`` joints pinned at their value in q (lower = upper): a solve
        that must not move them. A pinned range leaves no room for a margin band, so it has none."""
        lower, upper = np.where(held, q, self.lower), np.where(held, q, self.upper)
        return JointLimits(lower, upper, self.wraps, 0.0)

    def project(self, q: np.ndarray) -> np.ndarray:
        """q brought into the limits (the hard constraint): clipped, or wrapped by a turn.

        A revolute joint whose range misses a full turn by less than WRAP_GAP (a waist or a wrist
        roll at ±179.9°) is continuous for the task: stepping past one limit is turning on round
        to the other side, so the value wraps by 2π (and is clipped into the small gap). Without
        that, a solver stalls against a limit that the target lies just beyond.
        """
        clipped = np.minimum(np.maximum(q, self.lower), self.upper)
        if self.any_wrap:
            left = (clipped != q) & self.wraps
            if left.any():
                turned = np.minimum(np.maximum(q - np.copysign(_TURN, q - clipped), self.lower), self.upper)
                clipped = np.where(left, turned, clipped)
        return clipped

    def project_one(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """``project`` for one configuration (dof,), and whether a joint ends on a limit.

        Written on floats: inside the solvers' loops most steps stay within the limits, and
        then this returns q itself after a few comparisons.
        """
        on_limit = outside = False
        for value, low, high in zip(q.tolist(), self._lower, self._upper, strict=True):
            if value <= low or value >= high:
                on_limit = True
                if value < low or value > high:
                    outside = True
                    break
        if not outside:
            return q, on_limit
        projected = self.project(q)
        return projected, True

    def on_limit(self, q: np.ndarray) -> bool:
        """Whether any joint of q sits on one of its limits."""
        return bool(((q <= self.lower) | (q >= self.upper)).any())

    def pushed_out(self, q: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Joints sitting on a limit that ``step`` pushes outward, wrapping or not: clipping would undo their move."""
        return ((q <= self.lower) & (step < 0.0)) | ((q >= self.upper) & (step > 0.0))

    def held(self, q: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Joints sitting on a limit that ``step`` pushes outward: the projection would undo their move.

        A joint that wraps is never held: ``project`` turns it round instead.
        """
        return self.pushed_out(q, step) & ~self.wraps

    def violation(self, q: np.ndarray) -> np.ndarray | None:
        """v(q): how far each joint is inside its margin band (signed), or None without a margin."""
        if not self.has_margin:
            return None
        return q - np.minimum(np.maximum(q, self.band_lower), self.band_upper)
