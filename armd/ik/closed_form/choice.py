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
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from armd.ik.closed_form.geometry import into_limits
from armd.ik.closed_form.solutions import Solutions
from armd.ik.nearest import Inequality, feasible, nearest, retract
from armd.ik.objective import Evaluation, Objective
from armd.ik.priority import prioritise

SEED_BAND = 0.05  # [rad, weighted] a seed meeting the target within its tolerances lies this near a branch


def acceptable(evaluation: Evaluation, constraints: Sequence[Inequality]) -> bool:
    """Whether a branch within the limits may answer: every constraint holds (the branch filter)."""
    return feasible(evaluation.q, constraints)


def ranked(solutions: Solutions, objective: Objective, weights: np.ndarray) -> list[tuple[float, list[float]]]:
    """The branches within the limits (moved by whole turns) with their squared weighted distances
    to q_ref, nearest first."""
    lower, upper, seed = objective.limits.lower.tolist(), objective.limits.upper.tolist(), objective.q_ref.tolist()
    w = weights.tolist()
    placed = []
    for branch in solutions.branches:
        q = into_limits(branch, lower, upper, seed)
        if q is not None:
            placed.append((sum(wi * (x - x_ref) ** 2 for wi, x, x_ref in zip(w, q, seed, strict=True)), q))
    placed.sort(key=lambda entry: entry[0])
    return placed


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
