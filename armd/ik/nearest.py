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
3. Accepted if the task is met again well within its tolerances (``_settled``: a point merely
   within them can lie nearer q_ref than the optimum on the solutions proper, and then no true
   step seems to gain), every constraint holds and q came nearer q_ref; else the step is halved
   (at most MAX_HALVINGS times).

It ends when the projected gradient ‖g‖ falls under GRADIENT_TOLERANCE, or a step gains under
GAIN_TOLERANCE: a local optimum of the distance on the task's solutions, within the limits and
the constraints.

Constraints (the hook for clearance and the like): any object with ``value(q) -> float``
(satisfied when ≥ 0, e.g. a clearance minus its margin) and ``gradient(q) -> (dof,)``. A
constraint whose value is under ACTIVE_BAND is active: the tangent step loses its component
along −∇c, so it slides along the constraint's boundary instead of crossing it, and a trial that
violates any constraint is refused like one that misses the task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from scipy.linalg.lapack import dposv

from armd.ik.objective import MAX_HALVINGS, Evaluation, Objective

GRADIENT_TOLERANCE = 1e-6  # [rad] the projected gradient's norm at which q counts as the nearest,
GAIN_TOLERANCE = 1e-5  # [rad] or a step gaining under 1 % of the 1e-3 rad that matters (a zig-zag on a limit)
GRAM_DAMPING = 1e-12  # ε of ``_shortest``, relative to the trace of A Aᵀ: below round-off of what matters
GRAM_FLOOR = 1e-300  # keeps ε positive for an all-zero A
RETRACTIONS = 3  # Gauss–Newton steps back onto the task after a tangent step, at most,
SETTLED = 1e-2  # until both errors are within this fraction of their tolerances
MAX_STEPS = 40  # tangent steps at most (a few usually suffice: each goes to the tangent plane's nearest point)
MAX_STEP = 0.5  # [rad or m] the largest joint move of a tangent step tried first; the curvature is felt beyond it
ACTIVE_BAND = 1e-3  # a constraint below this value steers the tangent step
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


def _shortest(matrix: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The shortest x with A x ≈ b: Aᵀ (A Aᵀ + ε I)⁻¹ b, ε = GRAM_DAMPING · trace (a rank-deficient
    A, e.g. more task rows than joints, gets the damped least-squares answer instead of a blow-up).
    LAPACK's dposv directly: numpy's lstsq and svd cost several times the arithmetic at this size."""
    gram = matrix.dot(matrix.T)
    gram.flat[:: gram.shape[0] + 1] += GRAM_DAMPING * max(float(np.trace(gram)), GRAM_FLOOR)
    _, solved, info = dposv(gram, target)
    if info != 0:  # not numerically definite: only for an all-zero A, which moves nothing
        return np.zeros(matrix.shape[1])
    return matrix.T.dot(solved)


def _minimum_norm(jacobian: np.ndarray, residual: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The dq of least weighted norm ‖√w dq‖ with Jr dq ≈ r (``scale`` = √w)."""
    return _shortest(jacobian / scale, residual) / scale


def feasible(q: np.ndarray, constraints: Sequence[Inequality]) -> bool:
    """Whether every constraint holds at q."""
    return all(constraint.value(q) >= 0.0 for constraint in constraints)


def tangent_step(
    objective: Objective, evaluation: Evaluation, scale: np.ndarray, constraints: Sequence[Inequality] = ()
) -> np.ndarray:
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
            return step
        free &= ~held
        blocked.extend(newly_blocked)
    return np.zeros_like(q)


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
    objective: Objective, solution: Evaluation, weights: np.ndarray, constraints: Sequence[Inequality] = ()
) -> Evaluation:
    """The solution nearest q_ref (distance weighted by ``weights``) reached from ``solution``
    (converged) along the task's solutions (``solution`` itself when no step helps).

    The constraints are checked at the end first: a slide whose end holds them all needs no check
    on the way (a constraint such as the clearance costs more than the rest of a step), and only
    one whose end violates one is redone with them held at every step.
    """
    if constraints:
        free = _slide(objective, solution, weights, ())
        if feasible(free.q, constraints):
            return free
    return _slide(objective, solution, weights, constraints)


def _slide(
    objective: Objective, solution: Evaluation, weights: np.ndarray, constraints: Sequence[Inequality]
) -> Evaluation:
    """``nearest``'s slide, with the constraints held at every step."""
    scale = np.sqrt(weights)
    current = unwrapped(objective, solution, scale)
    current = _settle(objective, current, scale)
    distance = weighted_distance(current.q, objective.q_ref, weights)
    for _ in range(MAX_STEPS):
        step = tangent_step(objective, current, scale, constraints)
        length = float(np.linalg.norm(scale * step))
        if length <= GRADIENT_TOLERANCE:
            break
        alpha = min(1.0, MAX_STEP / float(np.max(np.abs(step))))
        accepted = None
        for _ in range(MAX_HALVINGS + 1):
            trial = retract(objective, _clip(objective, current.q + alpha * step), scale)
            trial_distance = weighted_distance(trial.q, objective.q_ref, weights)
            if _settled(objective, trial) and trial_distance < distance and feasible(trial.q, constraints):
                accepted = trial
                break
            alpha *= 0.5
        if accepted is None:
            break
        gain = distance - trial_distance
        current, distance = accepted, trial_distance
        if gain < GAIN_TOLERANCE:
            break
    return _settle(objective, current, scale)
