"""The reference method: ``scipy.optimize.least_squares`` (trust-region reflective) on the same residual.

scipy minimises one fixed function, so it gets f_k at its converged end, λ_k = 0: ½‖r(q)‖²
within the joint limits, which it takes as bounds (its own trust region plays the damping's part
and its reflective steps the projection's). Only the task residual is handed over; the margin
band and q_ref, which fade to nothing at a solution anyway, act through the seed alone.
"""

from __future__ import annotations

import importlib
import time

import numpy as np

from armd.ik.objective import Attempt, Objective

_STEP_TOLERANCE = 1e-12  # scipy's xtol/ftol/gtol: stop on our tolerances (checked after), not theirs


def import_least_squares() -> None:
    """Import scipy.optimize ahead of a solve: cold, it takes a third of a second, which must not
    count against the solve's ``time_limit``."""
    importlib.import_module("scipy.optimize")


def solve_scipy(
    objective: Objective, q0: np.ndarray, max_iterations: int, deadline: float, polish: bool = False
) -> Attempt:
    """Run scipy's bounded least squares from q0; evaluations are cached for the Jacobian call.

    scipy always runs to its own convergence, so ``polish`` changes nothing, and the deadline is
    only checked before and after (scipy cannot be interrupted); ``max_iterations`` bounds its
    function evaluations instead.
    """
    from scipy.optimize import least_squares  # imported ahead by import_least_squares

    cache: dict[bytes, object] = {}

    def evaluate(q: np.ndarray):
        key = q.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = objective.evaluate(objective.project(q))
        return cache[key]

    evaluation = objective.evaluate(q0)
    if evaluation.converged:
        return Attempt(evaluation, 0)
    if time.perf_counter() > deadline:
        return Attempt(evaluation, 0, timed_out=True)
    # scipy's residual is fun(x) ≈ fun(x0) + J (x − x0): ours with the sign of its Jacobian flipped.
    solution = least_squares(
        lambda q: -evaluate(q).residual,
        q0,
        jac=lambda q: evaluate(q).jacobian,
        bounds=(objective.lower, objective.upper),
        method="trf",
        xtol=_STEP_TOLERANCE,
        ftol=_STEP_TOLERANCE,
        gtol=_STEP_TOLERANCE,
        max_nfev=max_iterations,
    )
    final = objective.evaluate(objective.project(solution.x))
    return Attempt(final, int(solution.nfev), timed_out=time.perf_counter() > deadline)
