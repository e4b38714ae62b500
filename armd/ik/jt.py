"""Steepest descent on f_k (the "Jacobian-transpose" method), with the shared line search.

The direction is −∇f_k = Jrᵀ r − λ_k (q − q_ref) − λ_k G v(q); for the task term alone that is the
classic Jacobian-transpose step Jᵀ Wᵀ W (x_target − x(q)). Its length has no natural scale, so it
is scaled to the minimiser along it of f_k's Gauss–Newton model, s = ‖g‖² / gᵀHg with
H = JrᵀJr + λ_k (I + G D), before the line search tries α = 1 and halves. Cheap iterations,
linear convergence: a reference.
"""

from __future__ import annotations

import numpy as np

from armd.ik.objective import LIMIT_GAIN, Attempt, Evaluation, Objective, descend, line_search


def solve_jt(
    objective: Objective, q0: np.ndarray, max_iterations: int, deadline: float, polish: bool = False
) -> Attempt:
    """Run steepest descent from q0 until the tolerances are met, it stalls, or the budget ends."""
    return descend(objective, q0, max_iterations, deadline, polish, steepest_step)


def steepest_step(objective: Objective, evaluation: Evaluation) -> Evaluation | None:
    """One scaled steepest-descent step with the line search, or None when there is no descent direction."""
    q, jacobian = evaluation.q, evaluation.jacobian
    weight = objective.soft_weight(evaluation)
    direction = jacobian.T.dot(evaluation.residual) - weight * (q - objective.q_ref)
    violation = objective.violation(q)
    if violation is not None:
        direction -= weight * LIMIT_GAIN * violation
    direction[objective.limits.held(q, direction)] = 0.0
    squared = float(direction.dot(direction))
    if squared == 0.0:
        return None
    # gᵀ H g of the Gauss–Newton model H = JrᵀJr + λ_k (I + G D), D the joints in their band.
    along = jacobian.dot(direction)
    curvature = float(along.dot(along)) + weight * squared
    if violation is not None:
        banded = direction[violation != 0.0]
        curvature += weight * LIMIT_GAIN * float(banded.dot(banded))
    trial, _ = line_search(objective, evaluation, direction * (squared / curvature), weight)
    return trial
