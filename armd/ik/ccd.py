"""Cyclic coordinate descent on f_k: one joint at a time, each with the shared line search.

For joint i the step is the Newton step of f_k's Gauss–Newton model along that coordinate alone,

    dq_i = (Jr_iᵀ r − λ_k (q_i − q_ref,i) − λ_k G v_i) / (‖Jr_i‖² + λ_k (1 + G d_i)),

then α = 1 halved until f_k decreases. One iteration is a sweep over all joints (dof FK
evaluations). Simple and robust far from the target, slow near it: a reference.
"""

from __future__ import annotations

import numpy as np

from armd.ik.objective import LIMIT_GAIN, Attempt, Evaluation, Objective, descend, line_search


def solve_ccd(
    objective: Objective, q0: np.ndarray, max_iterations: int, deadline: float, polish: bool = False
) -> Attempt:
    """Run coordinate sweeps from q0 until the tolerances are met, it stalls, or the budget ends."""
    return descend(objective, q0, max_iterations, deadline, polish, sweep)


def sweep(objective: Objective, evaluation: Evaluation) -> Evaluation:
    """One sweep over the joints, each a Newton step along its own coordinate with the line search."""
    dof = evaluation.q.size
    for joint in range(dof):
        q, column = evaluation.q, evaluation.jacobian[:, joint]
        weight = objective.soft_weight(evaluation)
        slope = float(column.dot(evaluation.residual)) - weight * (q[joint] - objective.q_ref[joint])
        curvature = float(column.dot(column)) + weight
        violation = objective.violation(q)
        if violation is not None and violation[joint] != 0.0:
            slope -= weight * LIMIT_GAIN * violation[joint]
            curvature += weight * LIMIT_GAIN
        step = np.zeros(dof)
        step[joint] = slope / curvature
        if objective.limits.held(q, step)[joint] or step[joint] == 0.0:
            continue
        trial, _ = line_search(objective, evaluation, step, weight)
        if trial is not None:
            evaluation = trial
        if evaluation.converged:
            break
    return evaluation
