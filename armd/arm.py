"""The Arm: an ArmSpec with its kinematic chain, the Python API's one object (FK, Jacobian, IK)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from armd.ik import BatchIKResult, IKResult, KinematicModel, solve, solve_batch
from armd.ik.clearance import Clearance, clearance_of
from armd.ik.nearest import Inequality
from armd.kinematics.chain import Chain
from armd.spec import ArmSpec


class Arm:
    """A validated arm description with its forward and inverse kinematics, in SI units."""

    def __init__(self, spec: ArmSpec) -> None:
        self.spec = spec
        self.chain = Chain(spec)

    @cached_property
    def model(self) -> KinematicModel:
        """What the solver works on (``armd.ik`` never sees the Arm), built on the first solve."""
        return KinematicModel(self.spec, self.chain)

    @cached_property
    def clearance(self) -> Clearance | None:
        """The IK's collision constraint d(q) ≥ 0 (config shapes and obstacles), None without collision pairs."""
        return clearance_of(self.spec)

    def _constraints(self, constraints: Sequence[Inequality] | None) -> tuple[Inequality, ...]:
        """The constraints a solve keeps: the given ones, else by default the arm's clearance (if it has one)."""
        if constraints is not None:
            return tuple(constraints)
        return () if self.clearance is None else (self.clearance,)

    @property
    def dof(self) -> int:
        return self.spec.dof

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.spec.joint_names

    @property
    def lower(self) -> np.ndarray:
        return self.spec.lower

    @property
    def upper(self) -> np.ndarray:
        return self.spec.upper

    @property
    def rest(self) -> np.ndarray:
        return np.array(self.spec.rest, dtype=float)

    def _configurations(self, q: Any) -> tuple[np.ndarray, bool]:
        """q as a finite (N, dof) float array, and whether one configuration (dof,) was given."""
        array = np.asarray(q, dtype=float)
        single = array.ndim == 1
        batch = array[None, :] if single else array
        if batch.ndim != 2 or batch.shape[1] != self.dof:
            raise ValueError(f"q: expected shape ({self.dof},) or (N, {self.dof}), got {array.shape}")
        if not np.all(np.isfinite(batch)):
            raise ValueError("q: contains NaN or infinity")
        return batch, single

    def fk(self, q: Any) -> np.ndarray:
        """Tool pose (4, 4) in the base frame; a batch q (N, dof) gives (N, 4, 4)."""
        batch, single = self._configurations(q)
        poses = self.chain.fk(batch)
        return poses[0] if single else poses

    def jacobian(self, q: Any) -> np.ndarray:
        """Geometric Jacobian (6, dof) in the base frame, linear rows first; a batch gives (N, 6, dof)."""
        batch, single = self._configurations(q)
        jacobians = self.chain.jacobian(batch)
        return jacobians[0] if single else jacobians

    def joint_frames(self, q: Any) -> np.ndarray:
        """World frames of the base, each joint and the tool: (dof + 2, 4, 4), or (N, dof + 2, 4, 4)."""
        batch, single = self._configurations(q)
        frames = self.chain.joint_frames(batch)
        return frames[0] if single else frames

    def ik(
        self,
        position: Any,
        rotation: Any = None,
        *,
        axis: Any = None,
        seed: Any = None,
        method: str = "auto",
        constraints: Sequence[Inequality] | None = None,
        **options: Any,
    ) -> IKResult:
        """Joint angles that put the tool at ``position`` [m] (and ``rotation`` or approach ``axis``).

        Collision-aware by default: ``constraints`` None keeps the arm's clearance (a ``success=True``
        answer is free of contact; ``reason="collision"`` names the pair when only colliding poses
        meet the target); pass others, or () for none. See ``armd.ik.solve`` for the objective, the
        methods and the options.
        """
        kept = self._constraints(constraints)
        return solve(self.model, position, rotation, axis=axis, seed=seed, method=method, constraints=kept, **options)

    def ik_batch(
        self,
        positions: Any,
        rotations: Any = None,
        *,
        seeds: Any = None,
        method: str = "auto",
        constraints: Sequence[Inequality] | None = None,
        plane: Any = None,
        prefer: str | None = None,
        known: Sequence[np.ndarray] | None = None,
    ) -> BatchIKResult:
        """Solve many targets, each as ``ik`` would, vectorised where it can be (``armd.ik.solve_batch``);
        constraints, ``plane``, ``prefer`` and ``known`` as ``ik``'s (None: the config's)."""
        kept = self._constraints(constraints)
        return solve_batch(
            self.model, positions, rotations, seeds=seeds, method=method, constraints=kept, plane=plane,
            prefer=prefer, known=known,
        )  # fmt: skip

    def __repr__(self) -> str:
        return f"Arm({self.spec.name!r}, dof={self.dof}, source={self.spec.source!r})"


def load_arm(path: str | Path | None = None, *, base: str | None = None, tip: str | None = None) -> Arm:
    """Load an arm from a YAML path or bundled name, or a URDF (with ``base`` and ``tip`` links).

    With no path, the contract's resolution applies: $ARMD_CONFIG, /etc/armd/arm.yaml, the bundled default.
    """
    if path is not None and str(path).lower().endswith(".urdf"):
        if base is None or tip is None:
            raise ValueError("a .urdf needs base= and tip= link names to choose the chain")
        from armd.description.urdf_reader import load_urdf

        return Arm(load_urdf(path, base=base, tip=tip))
    from armd.description.yaml_reader import load_spec, resolve_config

    return Arm(load_spec(resolve_config(None if path is None else str(path))))
