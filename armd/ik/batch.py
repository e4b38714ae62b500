"""Batch IK: many targets in one call, each row answered as ``armd.ik.solve`` would answer it.

The method choice is the single solve's (``method="auto"`` by default): where the closed form
applies to every row at once (full poses on a spherical-wrist arm, the wx250s) it runs vectorised
over the batch (``armd.ik.closed_form.spherical_batch``: the same branches, the same choice, the
comfortable ranges first and the constraints checked batched) from VECTORISED_ROWS rows on (below,
its fixed cost exceeds the solves'); the rows it leaves (out of reach, no branch that qualifies, a
branch that needs the polish, a wrist singularity) and every row on other arms or target kinds go
one by one through ``solve``'s own work (``armd.ik.solve.solve_answer``, the method and settings
checked once per batch), their fields stored straight into the batch's arrays where a loop of
``solve`` builds an IKResult per row: the same answers, and a batch is no slower than the loop.
``method="lm"`` instead runs LM vectorised over the batch (``armd.ik.batch_lm``: the rows are LM's
first solutions, without the slide to the nearest), for large workspace maps. Targets are positions
only (``rotations=None``) or full poses. A plane (the call's ``plane`` or the config's ``ik.plane``)
or ``prefer="known"`` changes each row's task or reference in ways neither vectorised path models,
so then every row goes one by one with them, whatever the method.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from armd.ik.batch_lm import solve_lm_batch
from armd.ik.closed_form import SphericalWrist
from armd.ik.closed_form.spherical_batch import choose
from armd.ik.model import KinematicModel
from armd.ik.result import BatchIKResult
from armd.ik.solve import AUTO, PREFER_SEED, check_method, solve_answer
from armd.ik.target import ROTATION_TOLERANCE, IKInputError, make_seed, make_settings, make_target
from armd.spec import IKSettings

VECTORISED_LM = "lm"  # the method ik_batch runs vectorised over the batch instead of row by row
VECTORISED_ROWS = 16  # from this many rows the vectorised closed form beats solving them one by one (not at 4)


def _array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape``, or IKInputError naming ``name``."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise IKInputError(name, f"expected numbers of shape {shape}, got {type(value).__name__}") from error
    if array.shape != shape:
        raise IKInputError(name, f"expected shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise IKInputError(name, "contains NaN or infinity")
    return array


def _determinants(matrices: np.ndarray) -> np.ndarray:
    """det of 3×3 matrices (N, 3, 3) by cofactors: numpy's LU per matrix costs far more at this size."""
    (a, b, c), (d, e, f), (g, h, i) = np.moveaxis(matrices, 0, -1)
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def _validate(
    model: KinematicModel, positions: Any, rotations: Any, seeds: Any
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Positions (N, 3), rotations (N, 3, 3) or None, seeds (N, dof) clipped into the limits."""
    count = _count(positions)
    points = _array(positions, (count, 3), "positions")
    matrices = None
    if rotations is not None:
        matrices = _array(rotations, (count, 3, 3), "rotations")
        residue = np.abs(matrices @ matrices.transpose(0, 2, 1) - np.eye(3)).reshape(count, 9).max(axis=1, initial=0.0)
        bad = np.flatnonzero((residue > ROTATION_TOLERANCE) | (_determinants(matrices) <= 0.0))
        if bad.size:
            raise IKInputError("rotations", f"not rotation matrices at rows {bad[:10].tolist()}")
    dof = model.dof
    if seeds is None:
        starts = np.broadcast_to(model.rest, (count, dof))
    elif np.shape(seeds) == (dof,):  # one seed (the current pose) for every target
        starts = np.broadcast_to(_array(seeds, (dof,), "seeds"), (count, dof))
    else:
        starts = _array(seeds, (count, dof), "seeds")
    return points, matrices, np.clip(starts, model.lower, model.upper)


def solve_batch(
    model: KinematicModel,
    positions: Any,
    rotations: Any = None,
    *,
    seeds: Any = None,
    method: str = AUTO,
    constraints: Sequence = (),
    plane: Any = None,
    prefer: str | None = None,
    known: Sequence[np.ndarray] | None = None,
) -> BatchIKResult:
    """Solve N targets: positions (N, 3) [m], rotations (N, 3, 3) or None, seeds (N, dof) or (dof,).

    ``method``: as ``armd.ik.solve`` (default ``auto``: each row gets what ``solve`` gives it, the
    closed form vectorised where it applies); ``lm`` runs LM vectorised (see the module doc).
    ``constraints`` (the clearance, say) as ``solve``'s: a vectorised row that violates one is solved
    again one by one with them. ``plane``, ``prefer`` (None: the config's) and ``known`` as ``solve``'s,
    for every row.

    Raises:
        IKInputError (a ValueError): naming ``positions``, ``rotations``, ``seeds``, ``method``, ``plane``
            or ``prefer`` when malformed.
    """
    check_method(method)
    settings = model.settings
    if plane is not None or prefer is not None:
        given = {"plane": plane, "prefer": prefer}
        settings = make_settings(settings, {name: value for name, value in given.items() if value is not None})
    count = _count(positions)
    if settings.plane is None and settings.prefer == PREFER_SEED:  # else each row's task or reference is its own
        if method == VECTORISED_LM:
            points, matrices, q_ref = _validate(model, positions, rotations, seeds)
            return solve_lm_batch(model, points, matrices, q_ref, seeds is None, constraints)
        vectorised = count >= VECTORISED_ROWS and method == AUTO and rotations is not None  # (the cheap tests first)
        if vectorised and isinstance(model.closed_form, SphericalWrist):
            return _closed_form_batch(model, settings, positions, rotations, seeds, constraints)
    return _one_by_one(model, count, positions, rotations, seeds, method, constraints, settings, known)


def _closed_form_batch(
    model: KinematicModel,
    settings: IKSettings,
    positions: Any,
    rotations: Any,
    seeds: Any,
    constraints: Sequence,
) -> BatchIKResult:
    """Full poses through the vectorised closed form (``spherical_batch.choose``); the rows it leaves one by one."""
    points, matrices, q_ref = _validate(model, positions, rotations, seeds)
    closed_form = model.closed_form
    assert matrices is not None and isinstance(closed_form, SphericalWrist)  # the vectorised case
    limits = model.limits(settings.limit_margin)
    passes = [(limits.lower, limits.upper)]
    if model.comfort is not None:  # ``solve`` looks for a comfortable branch first
        passes.insert(0, (model.comfort.lower, model.comfort.upper))
    q, answered, position_error, rotation_error = choose(
        closed_form, model.chain, settings, passes, model.distance_weights, points, matrices, q_ref, constraints
    )
    distance = np.linalg.norm(points - model.base_point, axis=1)
    answered &= (distance <= model.reach) & (distance >= model.inner_reach)  # ``model.out_of_reach``: lm's rows
    success = answered.copy()
    iterations = np.zeros(len(points), dtype=int)
    left = np.flatnonzero(~answered)  # out of reach, no branch that qualifies, one to polish: ``solve``'s
    if left.size:
        rows = _one_by_one(model, left.size, points[left], matrices[left], q_ref[left], AUTO, constraints, settings)
        q[left], success[left], iterations[left] = rows.q, rows.success, rows.iterations
        position_error[left], rotation_error[left] = rows.position_error, rows.rotation_error
    return BatchIKResult(q, success, position_error, rotation_error, iterations)


BATCH_NAMES = {"position": "positions", "rotation": "rotations", "seed": "seeds"}  # solve's names → the batch's


def _shape(value: Any) -> tuple[int, ...]:
    """``np.shape(value)``, read straight off an array (``np.shape`` costs a small batch's row a microsecond)."""
    return value.shape if isinstance(value, np.ndarray) else np.shape(value)


def _count(positions: Any) -> int:
    """The number of rows of ``positions`` (N, 3), or IKInputError naming it."""
    try:
        shape = _shape(positions)
    except ValueError as error:  # ragged nesting
        raise IKInputError("positions", "expected shape (N, 3), got a ragged sequence") from error
    if len(shape) != 2 or shape[1] != 3:
        raise IKInputError("positions", f"expected shape (N, 3), got {shape}")
    return shape[0]


def _one_by_one(
    model: KinematicModel,
    count: int,
    positions: Any,
    rotations: Any,
    seeds: Any,
    method: str,
    constraints: Sequence,
    settings: IKSettings,
    known: Sequence[np.ndarray] | None = None,
) -> BatchIKResult:
    """Each of the ``count`` rows solved in turn as ``solve`` solves it (``solve_answer``, with the method and
    ``settings`` the batch checked once): its own checks, their errors naming the batch's argument and the row.

    The shapes are checked first; a row's content when its turn comes (nothing is changed by the rows before).
    """
    dof = model.dof
    if rotations is not None and _shape(rotations) != (count, 3, 3):
        raise IKInputError("rotations", f"expected shape {(count, 3, 3)}, got {np.shape(rotations)}")
    seeds_shape = None if seeds is None else _shape(seeds)
    one_seed = seeds_shape is None or seeds_shape == (dof,)
    if not one_seed and seeds_shape != (count, dof):
        raise IKInputError("seeds", f"expected shape ({count}, {dof}) or ({dof},), got {seeds_shape}")
    lower, upper, rest = model.lower, model.upper, model.rest
    q, position_error, rotation_error = np.empty((count, dof)), np.empty(count), np.empty(count)
    success, iterations = np.empty(count, dtype=bool), np.empty(count, dtype=int)
    start = None
    for row in range(count):
        try:
            target = make_target(positions[row], None if rotations is None else rotations[row])
            if start is None or not one_seed:  # one seed for all: checked once, after the first row's target
                start = make_seed(seeds if one_seed else seeds[row], lower, upper, rest)
            answer = solve_answer(model, target, settings, start, method, constraints, known)
        except IKInputError as error:
            name = BATCH_NAMES.get(error.argument, error.argument)
            raise IKInputError(name, f"row {row}: {error.reason}") from error
        q[row], success[row], position_error[row], rotation_error[row], iterations[row] = answer[:5]  # a batch row
    return BatchIKResult(q, success, position_error, rotation_error, iterations)
