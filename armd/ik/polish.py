"""The final polish of a target no attempt met: Newton's method on f with the soft weight held fixed.

An unmet target leaves a residual that does not vanish, and there Gauss–Newton's model JrᵀJr of
the Hessian misses the term that matters: Σ r_i ∇²r_i, the curvature of the tool's path weighted
by the remaining error. At an arm stretched toward a point out of reach, JrᵀJr is nearly zero in
the bending direction while the true curvature is not; and in the directions the task does not
feel (a forearm roll with the wrist straight) the only curvature is the regularisation's λ, far
below any Levenberg damping. LM then crawls (and its stall test stops it millimetres short, or
leaves a roll wherever a restart put it). Newton with the whole Hessian converges both: the reach
to its maximum and the free joints to q_ref.

The minimised function is f(q) = ½‖r(q)‖² + ½ λ_p (‖q − q_ref‖² + G‖v(q)‖² + C‖d(q)‖²) with λ_p the soft
weight λ‖r‖² at the start (``armd.ik.objective``), held fixed so that f is one function. Its
gradient is exact (the chain's Jacobian); so is its Hessian for a position target, from the same
Jacobian's columns (``Objective.task_hessian``), and for the others it is the forward difference of
the gradient, dof extra evaluations per iteration. Curvatures are taken in absolute value and at least λ_p
(a saddle-free Newton step, always a descent direction), joints pushed against a limit are held,
and the step goes through the shared line search.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from armd.ik.objective import COMFORT_GAIN, LIMIT_GAIN, Attempt, Evaluation, Objective, line_search

DIFFERENCE_STEP = 1e-7  # [rad or m] the forward difference of the gradient: round-off below 1e-8 relative
SETTLED_STEP = 1e-9  # [rad or m] the polish ends when no joint moves more than this


def _gradient(objective: Objective, evaluation: Evaluation, weight: float) -> np.ndarray:
    """∇f at the evaluation's q, f with the soft weight λ_p = ``weight``."""
    q = evaluation.q
    gradient = weight * (q - objective.q_ref) - evaluation.jacobian.T.dot(evaluation.residual)
    violation = objective.violation(q)
    if violation is not None:
        gradient += weight * LIMIT_GAIN * violation
    discomfort = objective.discomfort(q)
    if discomfort is not None:
        gradient += weight * COMFORT_GAIN * discomfort
    return gradient


def forward_hessian(gradient_at: Callable[[np.ndarray], np.ndarray], q: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """A Hessian at q by forward differences of its exact gradient ``gradient_at`` (``gradient`` at q), symmetrised."""
    dof = gradient.size
    hessian = np.empty((dof, dof))
    for joint in range(dof):
        shifted = q.copy()
        shifted[joint] += DIFFERENCE_STEP
        hessian[:, joint] = (gradient_at(shifted) - gradient) / DIFFERENCE_STEP
    return 0.5 * (hessian + hessian.T)


def hessian_at(objective: Objective, evaluation: Evaluation, weight: float, gradient: np.ndarray) -> np.ndarray:
    """∇²f at the evaluation's q (``gradient``: ∇f there): for a position target the task's exact Hessian
    (``Objective.task_hessian``) plus the soft terms' diagonal, else forward differences of the gradient."""
    q = evaluation.q
    hessian = objective.task_hessian(evaluation)
    if hessian is None:
        return forward_hessian(lambda x: _gradient(objective, objective.evaluate(x), weight), q, gradient)
    soft = np.ones(q.size)
    violation = objective.violation(q)
    if violation is not None:
        soft += LIMIT_GAIN * (violation != 0.0)
    discomfort = objective.discomfort(q)
    if discomfort is not None:
        soft += COMFORT_GAIN * (discomfort != 0.0)
    hessian.flat[:: q.size + 1] += weight * soft
    return hessian


def newton_step(hessian: np.ndarray, gradient: np.ndarray, floor: float) -> np.ndarray:
    """−|H|⁻¹ g, with |H| the Hessian's eigenvalues in absolute value and at least ``floor``."""
    values, vectors = np.linalg.eigh(hessian)
    return -vectors.dot(vectors.T.dot(gradient) / np.maximum(np.abs(values), floor))


def polish(objective: Objective, q0: np.ndarray, max_iterations: int, deadline: float) -> Attempt:
    """Converge f from q0 (within limits) with Newton steps until q stops moving or the budget ends."""
    evaluation = objective.evaluate(q0)
    weight = objective.soft_weight(evaluation)
    iterations = 0
    while not evaluation.converged and iterations < max_iterations:
        if time.perf_counter() > deadline:
            return Attempt(evaluation, iterations, timed_out=True)
        iterations += 1
        gradient = _gradient(objective, evaluation, weight)
        hessian = hessian_at(objective, evaluation, weight, gradient)
        step = newton_step(hessian, gradient, weight)
        held = objective.limits.held(evaluation.q, step)
        if held.any():
            free = ~held
            step = np.zeros_like(step)
            step[free] = newton_step(hessian[np.ix_(free, free)], gradient[free], weight)
        trial, _ = line_search(objective, evaluation, step, weight)
        if trial is None:
            break  # no descent along the step: f is at its minimum to round-off
        settled = float(np.abs(trial.q - evaluation.q).max()) < SETTLED_STEP
        evaluation = trial
        if settled:
            break
    return Attempt(evaluation, iterations)
