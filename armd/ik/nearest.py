"""The nearest solution: once the task is met, slide along its solutions to the one nearest q_ref.

A redundant target (a 6-DOF arm asked for a position, a 7-DOF one for a pose) has a whole family
of solutions, and a local method returns whichever it reached first: on the wx250s that can be a
forearm roll of 105° where 0° would do. Among the task's solutions the answer should minimise
the weighted distance ‖q − q_ref‖_w (q_ref: the seed, i.e. the current pose, or rest; w: the
model's ``distance_weights``), at least locally. All of the below works in the scaled coordinates
u = √w q, where that distance is Euclidean. From a converged solution, projected gradient with a
retraction:

1. The tangent step: with A = Jr/√w, the motions that keep the task to first order are the null
   space of A, and the step to the nearest point of that tangent plane is g = N (u_ref − u),
   N = I − Aᵀ(A Aᵀ)⁻¹A (the projection onto it, written with the small Gram matrix A Aᵀ).
   Joints on a limit that g pushes outward are held (their columns dropped; a joint that wraps
   too, since the slide clips and never goes round),
   and so are the directions of active caller constraints that g would violate (see below).
2. The retraction: back onto the task's solutions with up to RETRACTIONS minimum-norm
   Gauss–Newton steps du = (Jr/√w)⁺ r (quadratic convergence, so one or two suffice).
   Steps are clipped into the limits, never wrapped round (``unwrapped`` undoes, once, a wrap
   a solver made on the way to the first solution).
3. The length: the tangent step is right for flat solutions; where they curve, the distance's
   curvature along it differs from 1 and the step overshoots or stops short, so it is rescaled by
   Newton's rule (``curved_step``: the Lagrangian's curvature along it, one more evaluation). A
   joint's limit met on the way stops the step there, the joint exactly on it (the next step holds it).
4. Accepted if the task is met again well within its tolerances (``_settled``: a point merely
   within them can lie nearer q_ref than the optimum on the solutions proper, and then no true
   step seems to gain), every constraint holds and q came nearer q_ref; else the step is halved
   (at most MAX_HALVINGS times).

It ends when the projected gradient ‖g‖ falls under GRADIENT_TOLERANCE, or a step gains under
GAIN_TOLERANCE: a local optimum of the distance on the task's solutions, within the limits and
the constraints. The distance has several, and where a slide starts decides which one it reaches:
``nearest_from_starts`` slides from the approach's solution, from LM's and from LM's with the
heavily weighted joints held at q_ref, and keeps the nearest end.

Constraints (the hook for clearance and the like): any object with ``value(q) -> float``
(satisfied when ≥ 0, e.g. a clearance minus its margin) and ``gradient(q) -> (dof,)``. A
constraint whose value is under ACTIVE_BAND is active: the tangent step loses its component
along −∇c, so it slides along the constraint's boundary instead of crossing it, and a trial that
violates any constraint is refused like one that misses the task.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np
from scipy.linalg.lapack import dposv

from armd.ik.lm import solve_lm
from armd.ik.objective import MAX_HALVINGS, Evaluation, Objective
from armd.ik.polish import DIFFERENCE_STEP

GRADIENT_TOLERANCE = 1e-6  # [rad] the projected gradient's norm at which q counts as the nearest,
GAIN_TOLERANCE = 1e-5  # [rad] or a step gaining under 1 % of the 1e-3 rad that matters (a zig-zag on a limit)
GRAM_DAMPING = 1e-12  # ε of ``_shortest``, relative to the trace of A Aᵀ: below round-off of what matters
GRAM_FLOOR = 1e-300  # keeps ε positive for an all-zero A
RETRACTIONS = 3  # Gauss–Newton steps back onto the task after a tangent step, at most,
SETTLED = 1e-2  # until both errors are within this fraction of their tolerances
MAX_STEPS = 40  # tangent steps at most (a few usually suffice: each goes to the tangent plane's nearest point)
MAX_STEP = 0.5  # [rad or m] the largest joint move of a tangent step tried first; the curvature is felt beyond it
ACTIVE_BAND = 1e-3  # a constraint below this value steers the tangent step
CURVATURE_FLOOR = 1e-2  # a curvature along the tangent step under this (flat solutions: 1) leaves the step as it is
SAME_OPTIMUM = 0.1  # [rad] a later slide this near an earlier one's start or end is heading for the same optimum
SECOND_START_ITERATIONS = 8  # LM's iterations for the second start at most: 4-7 from a seed 0.5 rad from a solution
HELD_START_ITERATIONS = 12  # and for the held start (3-6 when it converges; a stall ends a hopeless one at 5-8),
HELD_SHARE = 0.5  # tried where the held joints carry over this share of the best end's squared distance
APPROACH_ITERATIONS = 12  # Gauss–Newton steps ``approach`` may take from q_ref to the task: it converges
APPROACH_HALVINGS = 2  # in a few near the seed; a step shortened more often than this means it is not near
APPROACH_PROGRESS = 0.5  # a step toward q_ref leaving more than this fraction of the task cost is not converging


class Inequality(Protocol):
    """A constraint c(q) ≥ 0 the caller adds to the solve (a clearance, say), with its gradient."""

    def value(self, q: np.ndarray) -> float:
        """c(q): ≥ 0 where the constraint holds."""
        ...

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """∇c(q), (dof,)."""
        ...


def _gram_solve(matrix: np.ndarray, target: np.ndarray) -> np.ndarray | None:
    """(A Aᵀ + ε I)⁻¹ b, ε = GRAM_DAMPING · trace (a rank-deficient A, e.g. more task rows than
    joints, gets the damped least-squares answer instead of a blow-up); None for an all-zero A.
    LAPACK's dposv directly: numpy's lstsq and svd cost several times the arithmetic at this size."""
    gram = matrix.dot(matrix.T)
    gram.flat[:: gram.shape[0] + 1] += GRAM_DAMPING * max(float(np.trace(gram)), GRAM_FLOOR)
    _, solved, info = dposv(gram, target)
    return solved if info == 0 else None  # not numerically definite: only for an all-zero A


def _shortest(matrix: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The shortest x with A x ≈ b: Aᵀ (A Aᵀ + ε I)⁻¹ b (zero for an all-zero A, which moves nothing)."""
    solved = _gram_solve(matrix, target)
    return np.zeros(matrix.shape[1]) if solved is None else matrix.T.dot(solved)


def _minimum_norm(jacobian: np.ndarray, residual: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The dq of least weighted norm ‖√w dq‖ with Jr dq ≈ r (``scale`` = √w)."""
    return _shortest(jacobian / scale, residual) / scale


def feasible(q: np.ndarray, constraints: Sequence[Inequality]) -> bool:
    """Whether every constraint holds at q."""
    return all(constraint.value(q) >= 0.0 for constraint in constraints)


class Tangent(NamedTuple):
    """``tangent_step``'s answer: the step, and the rows it keeps (the task's, then blocked constraints'; scaled)."""

    step: np.ndarray
    felt: np.ndarray


def tangent_step(
    objective: Objective, evaluation: Evaluation, scale: np.ndarray, constraints: Sequence[Inequality] = ()
) -> Tangent:
    """dq = N (u_ref − u) / √w: toward q_ref in the task's tangent plane, limits and active constraints held."""
    q = evaluation.q
    wanted = scale * (objective.q_ref - q)
    free = np.ones(q.size, dtype=bool)
    blocked: list[np.ndarray] = []
    for _ in range(q.size + len(constraints)):  # each pass holds at least one more joint or direction
        felt = np.vstack([evaluation.jacobian / scale * free, *(row / scale * free for row in blocked)])
        step = (wanted - _shortest(felt, felt.dot(wanted))) * free / scale
        held = objective.limits.pushed_out(q, step) & free  # a wrapping joint too: the slide clips, never wraps
        newly_blocked = [
            constraint.gradient(q)
            for constraint in constraints
            if constraint.value(q) < ACTIVE_BAND and float(constraint.gradient(q).dot(step)) < 0.0
        ]
        if not held.any() and not newly_blocked:
            return Tangent(step, felt)
        free &= ~held
        blocked.extend(newly_blocked)
    return Tangent(np.zeros_like(q), felt)


def curved_step(objective: Objective, evaluation: Evaluation, scale: np.ndarray, tangent: Tangent) -> np.ndarray:
    """The tangent step rescaled by Newton's rule for the distance's curvature along it on the task's solutions.

    The tangent step takes the solutions for flat; where they curve, the distance's curvature along
    a unit tangent z is not 1 but κ = zᵀ(I + Σ μ_i ∇²c_i)z (the Lagrangian's, in the scaled
    coordinates; μ the multipliers with Aᵀμ = u_ref − u), and the tangent step overshoots by 1/κ
    (or undershoots) so that the slide crawls on halvings and stops on the gain test short of the
    optimum. ∇²c_i z is a forward difference of Aᵀμ along z: one evaluation. With κ under
    CURVATURE_FLOOR (the distance does not curve up along z) the tangent step stands.
    """
    q, step = evaluation.q, tangent.step
    length = float(np.linalg.norm(scale * step))
    multipliers = _gram_solve(tangent.felt, tangent.felt.dot(scale * (objective.q_ref - q)))  # least-squares μ
    if multipliers is None or length == 0.0:
        return step
    multipliers = multipliers[: evaluation.jacobian.shape[0]]  # the task's (a blocked constraint is taken flat)
    unit = scale * step / length
    shifted = objective.evaluate(q + DIFFERENCE_STEP * step / length)
    change = (shifted.jacobian - evaluation.jacobian).T.dot(multipliers) / (scale * DIFFERENCE_STEP)
    curvature = 1.0 + float(unit.dot(change))
    return step / curvature if curvature > CURVATURE_FLOOR else step


def _room(objective: Objective, q: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Per joint, the largest α with q + α·step within its limits (inf for a joint the step does not move)."""
    lower, upper = objective.limits.lower, objective.limits.upper
    with np.errstate(all="ignore"):  # a joint the step barely moves has room beyond any float: inf
        return np.where(step < 0.0, (lower - q) / step, np.where(step > 0.0, (upper - q) / step, np.inf))


def _moved(objective: Objective, q: np.ndarray, step: np.ndarray, alpha: float, room: np.ndarray) -> np.ndarray:
    """q + α·step within the limits; the joints whose room is α end exactly on their limit (the next
    tangent step holds them there, where round-off would leave them a hair inside)."""
    moved = _clip(objective, q + alpha * step)
    landing = room <= alpha
    if landing.any():
        moved = np.where(landing, np.where(step < 0.0, objective.limits.lower, objective.limits.upper), moved)
    return moved


def _settled(objective: Objective, evaluation: Evaluation) -> bool:
    """Whether the task is met well within its tolerances (so tangent steps do not accumulate error)."""
    return (
        evaluation.position_error <= SETTLED * objective.position_tolerance
        and evaluation.rotation_error <= SETTLED * objective.rotation_tolerance
        and evaluation.plane_error <= SETTLED * objective.position_tolerance
    )


def _clip(objective: Objective, q: np.ndarray) -> np.ndarray:
    """q clipped into the limits. Never wrapped: a slide toward q_ref does not go the other way round."""
    return np.minimum(np.maximum(q, objective.limits.lower), objective.limits.upper)


def unwrapped(objective: Objective, solution: Evaluation, scale: np.ndarray) -> Evaluation:
    """``solution``, or the same pose the short way round when a solver wrapped a joint through its
    seam (a range within a degree of a full turn) and so left it more than half a turn from q_ref.

    The joint moves by a whole turn back toward q_ref (clipped into the limits: the gap of under a
    degree) and the task is met again; kept if that is a solution nearer q_ref.
    """
    offset = solution.q - objective.q_ref
    far = objective.limits.wraps & (np.abs(offset) > np.pi)
    if not far.any():
        return solution
    turned = _clip(objective, solution.q - np.where(far, np.copysign(2.0 * np.pi, offset), 0.0))
    trial = retract(objective, turned, scale)
    weights = scale * scale
    if trial.converged and weighted_distance(trial.q, objective.q_ref, weights) < weighted_distance(
        solution.q, objective.q_ref, weights
    ):
        return trial
    return solution


def _settle(objective: Objective, solution: Evaluation, scale: np.ndarray) -> Evaluation:
    """``solution`` brought onto the task's solutions proper (well within the tolerances), if it is not:
    the tangent plane is theirs, and a solution met only to tolerance is a tolerance away from it."""
    if _settled(objective, solution):
        return solution
    onto = retract(objective, solution.q, scale)
    return onto if onto.converged else solution


def retract(objective: Objective, q: np.ndarray, scale: np.ndarray) -> Evaluation:
    """The task at q brought back to its solutions by minimum-norm Gauss–Newton steps (within the limits).

    Joints the tangent step left on a limit stay there (as long as the others can make up the
    task): moving them off again would undo the very step that put them there.
    """
    evaluation = objective.evaluate(q)
    lower, upper = objective.limits.lower, objective.limits.upper
    free = (q > lower) & (q < upper)
    for _ in range(RETRACTIONS):
        if _settled(objective, evaluation):
            break
        step = _minimum_norm(evaluation.jacobian * free, evaluation.residual, scale)
        evaluation = objective.evaluate(_clip(objective, evaluation.q + step))
    return evaluation


def _toward_reference(objective: Objective, evaluation: Evaluation, scale: np.ndarray, free: np.ndarray) -> np.ndarray:
    """SLSQP's step on the distance: the dq nearest q_ref − q (in ‖·‖_w) that meets the linearised task,
    moving only the ``free`` joints: du = Δ + A⁺ (r − A Δ), Δ = √w (q_ref − q), A = Jr/√w."""
    matrix = evaluation.jacobian / scale * free
    wanted = scale * (objective.q_ref - evaluation.q) * free
    return (wanted + _shortest(matrix, evaluation.residual - matrix.dot(wanted))) / scale


def approach(objective: Objective, scale: np.ndarray) -> tuple[Evaluation | None, int]:
    """From q_ref straight onto the task by Gauss–Newton steps that keep near q_ref.

    Each step is SLSQP's (``_toward_reference``): of the moves that meet the linearised task, the
    one ending nearest q_ref (in ‖·‖_w), so the iterates keep to q_ref's own family of solutions
    rather than drifting from one step to the next, or wherever a damped method goes. Where the
    task's curvature defeats that step (it leaves more than APPROACH_PROGRESS of the task cost),
    the shortest move that meets the linearised task (``_minimum_norm``) is tried too, and the
    better kept. Steps are capped at MAX_STEP, backtracked on the task cost (at most
    APPROACH_HALVINGS times), clipped into the limits (joints a step pushes out of them held).
    Returns the converged evaluation, or None when it does not converge within
    APPROACH_ITERATIONS (the caller's restarts decide then: the target is not near the seed), and
    the iterations spent.
    """
    evaluation = objective.evaluate(objective.q_ref)
    for iteration in range(APPROACH_ITERATIONS):
        if evaluation.converged:
            return evaluation, iteration
        trial = _descend(objective, evaluation, scale, toward_reference=True)
        if trial is None or trial.cost > APPROACH_PROGRESS * evaluation.cost:
            shortest = _descend(objective, evaluation, scale, toward_reference=False)
            trial = min((t for t in (trial, shortest) if t is not None), key=lambda t: t.cost, default=None)
        if trial is None:
            return None, iteration + 1
        evaluation = trial
    return (evaluation if evaluation.converged else None), APPROACH_ITERATIONS


def _descend(
    objective: Objective, evaluation: Evaluation, scale: np.ndarray, toward_reference: bool
) -> Evaluation | None:
    """One of ``approach``'s steps (SLSQP's, or the shortest), backtracked on the task cost; None if none lowers it."""
    q = evaluation.q

    def direction(free: np.ndarray) -> np.ndarray:
        if toward_reference:
            return _toward_reference(objective, evaluation, scale, free)
        return _minimum_norm(evaluation.jacobian * free, evaluation.residual, scale)

    step = direction(np.ones(q.size, dtype=bool))
    held = objective.limits.pushed_out(q, step)  # clipped below, so a wrapping joint is held too
    if held.any():
        step = direction(~held)
    longest = float(np.max(np.abs(step)))
    alpha = min(1.0, MAX_STEP / longest) if longest > 0.0 else 1.0
    for _ in range(APPROACH_HALVINGS + 1):
        trial = objective.evaluate(_clip(objective, q + alpha * step))
        if trial.cost < evaluation.cost:
            return trial
        alpha *= 0.5
    return None


def weighted_distance(q: np.ndarray, q_ref: np.ndarray, weights: np.ndarray) -> float:
    """‖q − q_ref‖_w = √(Σ w_i (q_i − q_ref,i)²)."""
    offset = q - q_ref
    return float(np.sqrt(offset.dot(weights * offset)))


def nearest(
    objective: Objective,
    solution: Evaluation,
    weights: np.ndarray,
    constraints: Sequence[Inequality] = (),
    rivals: Sequence[np.ndarray] = (),
) -> Evaluation:
    """The solution nearest q_ref (distance weighted by ``weights``) reached from ``solution``
    (converged) along the task's solutions (``solution`` itself when no step helps).

    The constraints are checked at the end first: a slide whose end holds them all needs no check
    on the way (a constraint such as the clearance costs more than the rest of a step), and only
    one whose end violates one is redone with them held at every step.
    """
    if constraints:
        free = _slide(objective, solution, weights, (), rivals)
        if feasible(free.q, constraints):
            return free
    return _slide(objective, solution, weights, constraints, rivals)


def _slide(
    objective: Objective,
    solution: Evaluation,
    weights: np.ndarray,
    constraints: Sequence[Inequality],
    rivals: Sequence[np.ndarray] = (),
) -> Evaluation:
    """``nearest``'s slide, with the constraints held at every step; it gives up on coming within
    SAME_OPTIMUM of any of ``rivals`` (where an earlier slide passed: it is heading for that one's optimum)."""
    scale = np.sqrt(weights)
    current = unwrapped(objective, solution, scale)
    current = _settle(objective, current, scale)
    distance = weighted_distance(current.q, objective.q_ref, weights)
    for _ in range(MAX_STEPS):
        if any(weighted_distance(current.q, rival, weights) < SAME_OPTIMUM for rival in rivals):
            break
        tangent = tangent_step(objective, current, scale, constraints)
        if float(np.linalg.norm(scale * tangent.step)) <= GRADIENT_TOLERANCE:
            break
        step = curved_step(objective, current, scale, tangent)
        room = _room(objective, current.q, step)
        reach = float(np.min(room))
        alpha = min(1.0, MAX_STEP / float(np.max(np.abs(step))), reach)  # a limit stops the step where it meets it,
        stopped = alpha == reach  # and the next step holds that joint: no gain test for this one
        accepted = None
        for _ in range(MAX_HALVINGS + 1):
            moved = _moved(objective, current.q, step, alpha, room)
            trial = retract(objective, moved, scale)
            trial_distance = weighted_distance(trial.q, objective.q_ref, weights)
            if _settled(objective, trial) and trial_distance < distance and feasible(trial.q, constraints):
                accepted = trial
                break
            alpha *= 0.5
            stopped = False
        if accepted is None:
            break
        gain = distance - trial_distance
        current, distance = accepted, trial_distance
        if gain < GAIN_TOLERANCE and not stopped:
            break
    return _settle(objective, current, scale)


class StartFrom(Protocol):
    """A start for another slide (``lm_start``, ``held_start``): a converged solution, or None."""

    def __call__(self, objective: Objective, weights: np.ndarray, best: Evaluation) -> Evaluation | None:
        """A solution of ``objective``'s task (``best``: the nearest end so far), or None."""
        ...


def nearest_from_starts(
    objective: Objective,
    solution: Evaluation,
    weights: np.ndarray,
    constraints: Sequence[Inequality] = (),
    starts: Sequence[StartFrom] | None = None,
) -> Evaluation:
    """The nearest to q_ref of the slides' ends (``nearest``) from ``solution`` (the approach's or
    the restarts') and from each of ``starts`` that converges (default ``lm_start``, ``held_start``).

    The distance has several local optima along the solutions, and where a start lands decides which
    one a slide reaches. A slide that comes within SAME_OPTIMUM of where an earlier one started or
    ended gives up (it follows that one). An end that misses the task or a constraint does not count.
    """
    best = nearest(objective, solution, weights, constraints)
    passed = [solution.q, best.q]
    for start_from in (lm_start, held_start) if starts is None else starts:
        start = start_from(objective, weights, best)
        if start is None:
            continue
        end = nearest(objective, start, weights, constraints, rivals=passed)
        passed += [start.q, end.q]
        if _counts(end, constraints) and (
            not _counts(best, constraints)
            or weighted_distance(end.q, objective.q_ref, weights) < weighted_distance(best.q, objective.q_ref, weights)
        ):
            best = end
    return best


def _counts(end: Evaluation, constraints: Sequence[Inequality]) -> bool:
    """Whether a slide's end is an answer: the task met and every constraint held."""
    return end.converged and feasible(end.q, constraints)


def lm_start(objective: Objective, weights: np.ndarray, best: Evaluation) -> Evaluation | None:
    """LM's first solution from q_ref (at most SECOND_START_ITERATIONS), or None: its damped,
    regularised steps often land in the basin of a nearer optimum than the approach's."""
    iterations = min(objective.settings.max_iterations, SECOND_START_ITERATIONS)
    deadline = time.perf_counter() + objective.settings.time_limit
    start = solve_lm(objective, objective.q_ref, iterations, deadline).evaluation
    return start if start.converged else None


def held_start(objective: Objective, weights: np.ndarray, best: Evaluation) -> Evaluation | None:
    """LM's first solution from q_ref with the joints the distance weighs above the least (the rolls)
    held at q_ref (at most HELD_START_ITERATIONS), or None.

    Such a solution lies in the basin of an optimum that moves them little, which starts moving
    every joint alike often miss. It is a bet worth its cost only where they carry over HELD_SHARE
    of ``best``'s squared distance, and possible only where the other joints are as many as the
    task's rows.
    """
    q_ref = objective.q_ref
    heavy = weights > np.min(weights)
    offset = best.q - q_ref
    squares = weights * offset * offset
    if np.count_nonzero(~heavy) < best.residual.size or squares[heavy].sum() <= HELD_SHARE * squares.sum():
        return None
    held = objective.within(objective.limits.holding(q_ref, heavy))
    iterations = min(objective.settings.max_iterations, HELD_START_ITERATIONS)
    start = solve_lm(held, q_ref, iterations, time.perf_counter() + objective.settings.time_limit).evaluation
    return objective.evaluate(start.q) if start.converged else None
