"""Levenberg–Marquardt (damped least squares) on the objective f_k, with a backtracking line search.

Each iteration solves the Gauss–Newton model of f_k with its soft terms, plus a Levenberg damping:

    (Jrᵀ Jr + (λ_k + μ_k) I + λ_k G D + λ_k C E) dq = Jrᵀ r − λ_k (q − q_ref) − λ_k G v(q) − λ_k C d(q)

with λ_k = λ ‖r‖² the soft terms' weight (``armd.ik.objective``), μ_k = ν_k ‖r‖² the damping,
D marking the joints inside their margin band and E those outside their comfortable range.
Both weights fade with ‖r‖² (Sugihara's choice of a damping ∝ ‖r‖²): far from the target the
step is short and safe, near it the method becomes Gauss–Newton and converges quadratically;
neither leaves a bias at the solution. In the null space of Jr the step is
−λ_k/(λ_k + μ_k) (q − q_ref), a pull toward the preferred pose that does not disturb the task.
ν_k adapts: multiplied after a step that had to be shortened, divided after a full one, never
below NU_MIN (which keeps that pull small enough not to slow the end).

The step then goes through the shared line search (α = 1, halve until f_k decreases). A joint
sitting on a limit with the step pushing it outward is held there and the step re-solved without
it, so that the projection does not waste the step.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.linalg.lapack import dposv

from armd.ik.objective import COMFORT_GAIN, LIMIT_GAIN, Attempt, Objective, Progress, line_search
from armd.ik.polish import polish as polish_newton

NU_START = 0.1  # initial ν: μ_0 = 0.1 ‖r_0‖², a light damping (tuned on the bundled arms)
NU_DECREASE = 0.25  # after a full step
NU_INCREASE = 4.0  # after a shortened step
NU_MAX = 1e6
NU_MIN = 0.1  # the floor: lower makes the null-space pull (λ/(λ + μ) of it per step) slow the end
STALL_FRACTION = 0.05  # an iteration lowering the task cost by less than 5 % makes little progress,
STALL_PATIENCE = 2  # and two in a row end the attempt: converging, LM gains far more per iteration


def hold_joints(normal: np.ndarray, gradient: np.ndarray, held: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The normal equations with the ``held`` joints fixed: their rows and columns become the identity's
    and their gradient zero, so they get dq = 0 and the others solve the reduced system exactly.
    Works on one system (dof, dof) or a batch (N, dof, dof)."""
    keep = ~held
    normal = normal * keep[..., :, None] * keep[..., None, :]
    index = np.arange(held.shape[-1])
    normal[..., index, index] += held
    return normal, gradient * keep


def _solve_normal(normal: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """dq from the (symmetric, positive definite) normal equations; LAPACK's dposv directly, as
    numpy.linalg.solve's checks cost four times the arithmetic at this size."""
    _, step, info = dposv(normal, gradient)
    if info != 0:  # not numerically definite (only with zero damping): least squares instead
        step = np.linalg.lstsq(normal, gradient, rcond=None)[0]
    return step


def solve_lm(
    objective: Objective, q0: np.ndarray, max_iterations: int, deadline: float, polish: bool = False
) -> Attempt:
    """Run LM from q0 (within limits) until the tolerances are met, it stalls, or the budget ends.

    ``polish``: the final run on a target no attempt met; LM's model of the Hessian fails there
    (see ``armd.ik.polish``), so Newton's method with the whole Hessian runs instead.
    """
    if polish:
        return polish_newton(objective, q0, max_iterations, deadline)
    q_ref = objective.q_ref
    dof = q0.size
    diagonal = slice(None, None, dof + 1)  # the diagonal of a (dof, dof) matrix, as a view of .flat
    evaluation = objective.evaluate(q0)
    nu = NU_START
    progress = Progress(STALL_FRACTION, STALL_PATIENCE)
    iterations = 0
    while not evaluation.converged and iterations < max_iterations:
        if time.perf_counter() > deadline:
            return Attempt(evaluation, iterations, timed_out=True)
        iterations += 1
        q, jacobian, cost = evaluation.q, evaluation.jacobian, evaluation.cost
        weight = objective.soft_weight(evaluation)
        transposed = jacobian.T
        normal = transposed.dot(jacobian)
        normal.flat[diagonal] += weight + nu * 2.0 * cost
        gradient = transposed.dot(evaluation.residual) - weight * (q - q_ref)
        violation = objective.violation(q)
        if violation is not None:
            normal.flat[diagonal] += weight * LIMIT_GAIN * (violation != 0.0)
            gradient -= weight * LIMIT_GAIN * violation
        discomfort = objective.discomfort(q)
        if discomfort is not None:
            normal.flat[diagonal] += weight * COMFORT_GAIN * (discomfort != 0.0)
            gradient -= weight * COMFORT_GAIN * discomfort
        step = _solve_normal(normal, gradient)
        if evaluation.on_limit:
            held = objective.limits.held(q, step)
            if held.any():
                step = _solve_normal(*hold_joints(normal, gradient, held))
        trial, halvings = line_search(objective, evaluation, step, weight)
        if trial is None:
            break  # no descent along dq: a stationary point of f_k
        nu = max(nu * NU_DECREASE, NU_MIN) if halvings == 0 else min(nu * NU_INCREASE, NU_MAX)
        stalled = progress.stalled(evaluation, trial)
        evaluation = trial
        if stalled:
            break
    return Attempt(evaluation, iterations)
