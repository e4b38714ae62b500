"""Which of a closed form's branches answers: within the limits, acceptable, nearest the seed, polished.

The rules, in order: a seed that meets the target is its own answer (``at_seed``); every branch is
brought into the limits by whole turns (nearest the seed) or dropped; the rest are ranked by the
weighted distance to q_ref; each in turn is polished by Gauss–Newton steps (round-off;
``armd.ik.nearest.retract``) and taken if it meets the target and ``acceptable`` passes it.
``acceptable`` is the one place a branch is refused for what it is (today: the caller's inequality
constraints, e.g. a clearance; a comfort range belongs there too). A family of solutions
(``Solutions.family``) then slides to the nearest one; a target the arm can only come close to
(``Solutions.closest``) with no branch meeting it gets the branch turned closest, the position met,
refined by the prioritised stage (``armd.ik.priority``).

``exact_branch`` is the same choice for the common case, on floats: branches that meet the target
exactly (no family, nothing closest), checked by FK alone (``check.PoseCheck``) where they are
settled, each judged once over the passes (the comfortable ranges, then the limits).
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from operator import itemgetter

import numpy as np

from armd.ik.closed_form.check import PoseCheck
from armd.ik.closed_form.geometry import Box, placed_in
from armd.ik.closed_form.solutions import Solutions
from armd.ik.limits import JointLimits
from armd.ik.nearest import Inequality, feasible, nearest, retract
from armd.ik.objective import Evaluation, Objective
from armd.ik.priority import prioritise

SEED_BAND = 0.05  # [rad, weighted] a seed meeting the target within its tolerances lies this near a branch


def acceptable(evaluation: Evaluation, constraints: Sequence[Inequality]) -> bool:
    """Whether a branch within the limits may answer: every constraint holds (the branch filter)."""
    return feasible(evaluation.q, constraints)


_BOXES: weakref.WeakKeyDictionary[JointLimits, Box] = weakref.WeakKeyDictionary()


def box_of(limits: JointLimits) -> Box:
    """The Box of a JointLimits (the model's, long-lived), made once."""
    box = _BOXES.get(limits)
    if box is None:
        box = _BOXES[limits] = Box.of(limits.lower.tolist(), limits.upper.tolist())
    return box


def placements(
    branches: list[list[float]], box: Box, seed: list[float], weights: list[float]
) -> list[tuple[float, list[float]]]:
    """The branches within the box's limits (moved by whole turns) with their squared weighted distances
    to the seed, nearest first."""
    placed = [found for found in (placed_in(branch, box, seed, weights) for branch in branches) if found is not None]
    placed.sort(key=itemgetter(0))
    return placed


def ranked(solutions: Solutions, objective: Objective, weights: np.ndarray) -> list[tuple[float, list[float]]]:
    """The branches within the objective's limits with their squared weighted distances to q_ref, nearest first."""
    return placements(solutions.branches, box_of(objective.limits), objective.q_ref.tolist(), weights.tolist())


def at_seed(objective: Objective, nearest_distance: float) -> Evaluation | None:
    """The seed itself when it meets the target (its own nearest solution), else None. Only a seed
    within SEED_BAND of the nearest branch is evaluated: one farther away is not on a solution."""
    if nearest_distance > SEED_BAND * SEED_BAND:
        return None
    evaluation = objective.evaluate(objective.q_ref)
    return evaluation if evaluation.converged else None


def best_branch(
    objective: Objective, solutions: Solutions, weights: np.ndarray, constraints: Sequence[Inequality] = ()
) -> Evaluation | None:
    """The answer among the branches (see the module doc), or None when none qualifies (out of reach,
    outside the limits, refused): the numerical solver decides then."""
    scale = np.sqrt(weights)
    placed = ranked(solutions, objective, weights)
    seed = at_seed(objective, placed[0][0]) if placed else None
    if seed is not None and acceptable(seed, constraints):
        return seed
    # A target the arm may only come close to: polish the position alone, the orientation is what it is.
    polishing = objective.position_only() if solutions.closest else objective
    near_misses = []
    for _, q in placed:
        polished = retract(polishing, np.array(q), scale)
        evaluation = objective.evaluate(polished.q) if solutions.closest else polished
        if not acceptable(evaluation, constraints):
            continue
        if evaluation.converged:
            return nearest(objective, evaluation, weights, constraints) if solutions.family else evaluation
        if solutions.closest and polished.converged:
            near_misses.append(evaluation)
    if not near_misses:
        return None
    # As ``solve.preferred``: the smaller angle when smaller by more than the tolerance, then the nearer.
    least = min(evaluation.rotation_error for evaluation in near_misses)
    closest = next(e for e in near_misses if e.rotation_error <= least + objective.rotation_tolerance)
    deadline = time.perf_counter() + objective.settings.time_limit
    refined = prioritise(objective, closest.q, objective.settings.max_iterations, deadline).evaluation
    better = refined.position_error <= objective.position_tolerance and refined.rotation_error < closest.rotation_error
    return refined if better and acceptable(refined, constraints) else closest


@dataclass(frozen=True)
class Met:
    """A configuration that meets the target, and its errors: ``exact_branch``'s answer."""

    q: np.ndarray
    position_error: float
    rotation_error: float


class Unsettled:
    """``exact_branch``'s word that a branch needs the polish: ``best_branch`` decides then."""


UNSETTLED = Unsettled()


def exact_branch(
    branches: list[list[float]],
    passes: Sequence[Box],
    seed: np.ndarray,
    weights: list[float],
    check: PoseCheck,
    constraints: Sequence[Inequality],
) -> Met | Unsettled | None:
    """``best_branch`` over each of ``passes`` in turn (the comfortable ranges, then the limits) for
    branches that meet the target exactly: the seed when it meets the target near the nearest branch
    (``at_seed``), else the nearest branch the constraints accept. A branch is checked by FK alone
    (``check``) and answers as it is when settled; one that is not needs the polish, and then the
    answer is UNSETTLED (``best_branch``'s to give). None: no branch within any pass's limits qualifies.

    Each configuration is judged once: one a pass refused is refused in the next as well.
    """
    seed_list = seed.tolist()
    refused: set[tuple[float, ...]] = set()
    seed_judged = False
    for box in passes:
        placed = placements(branches, box, seed_list, weights)
        if placed and placed[0][0] <= SEED_BAND * SEED_BAND and not seed_judged:
            seed_judged = True
            errors = check.errors(seed_list)
            if check.met(*errors) and feasible(seed, constraints):
                return Met(seed, *errors)
        for _, q in placed:
            key = tuple(q)
            if key in refused:
                continue
            errors = check.errors(q)
            if not check.settled(*errors):
                return UNSETTLED
            array = np.array(q)
            if feasible(array, constraints):
                return Met(array, *errors)
            refused.add(key)
    return None
