"""Task priority for an orientation the arm cannot take: position first, orientation in its null space.

The combined objective weighs a metre of position against ``1 / rotation_weight`` radians, so when
the orientation cannot be met its minimum trades position away for angle (a 4-DOF arm asked to
point sideways at a point in front of it moves the tool 0.19 m off to turn it by 80°). A user
asking "put the gripper there, pointing as close to sideways as it can" wants the position met.
This stage gives that: each step is the damped least-squares step of the position task, plus the
damped least-squares step of the orientation task restricted to the motions the position task
leaves free, and corrected for what the position step already does to the orientation
(Siciliano and Slotine's prioritised scheme):

    dq = dq_p + N z,   z = argmin ‖r_o − J_o dq_p − J_o N z‖² + μ ‖z‖²

with N an orthonormal basis of those free motions: the null space of J_p once the position is
met, of the Hessian of ½‖r_p‖² while it is not (``_position_step`` says why). A step is taken if
it is better in that order (``PriorityOrder``): a position outside the band around the target
must come nearer, one inside it may move within it while the angle decreases. ``solve.finish``
runs this stage on a target with an orientation that no attempt met.
"""

from __future__ import annotations

import time

import numpy as np

from armd.ik.lm import NU_DECREASE, NU_INCREASE, NU_MAX, NU_START
from armd.ik.objective import LAMBDA_FLOOR, MAX_HALVINGS, Attempt, Evaluation, Objective
from armd.ik.polish import forward_hessian

NULL_TOLERANCE = 1e-6  # singular values below this fraction of the largest count as the null space
FLAT_TOLERANCE = 1e-5  # Hessian eigenvalues below this fraction of the largest count as flat (above
# the forward difference's round-off, some 1e-7 of the largest)
NU_FLOOR = 1e-6  # ν's floor here: the position is met at a Gauss–Newton rate, not LM's safe one
BAND = 0.1  # a position within BAND × position_tolerance of the target counts as met while turning
POSITION_SLACK = 1e-9  # [m] outside the band, a step that turns the tool may lose no more than this
SETTLED_STEP = 1e-9  # [rad or m] the stage ends when no joint moves more than this


class PriorityOrder:
    """Which of two evaluations is better, position first and orientation second (see the module)."""

    def __init__(self, objective: Objective) -> None:
        self.band = BAND * objective.position_tolerance

    def better(self, trial: Evaluation, now: Evaluation) -> bool:
        """Whether ``trial`` improves on ``now``: nearer the target position, or as near and the rest of
        the task (the orientation, a plane: the rows after the position's) nearer met."""
        if trial.position_error <= self.band and now.position_error <= self.band:
            return _secondary(trial) < _secondary(now)
        if trial.position_error < now.position_error:
            return True
        return trial.position_error <= now.position_error + POSITION_SLACK and _secondary(trial) < _secondary(now)


def _secondary(evaluation: Evaluation) -> float:
    """‖r_o‖²: what is left of the task beyond the position (the residual's rows after the first three)."""
    rest = evaluation.residual[3:]
    return float(rest.dot(rest))


def _damped(jacobian: np.ndarray, residual: np.ndarray, damping: float) -> np.ndarray:
    """argmin_x ‖residual − jacobian x‖² + damping ‖x‖², by the SVD (exact when damping is 0)."""
    left, singular, rows = np.linalg.svd(jacobian, full_matrices=False)
    return rows.T.dot(singular / (singular * singular + damping) * left.T.dot(residual))


def _position_gradient(evaluation: Evaluation, keep: np.ndarray) -> np.ndarray:
    """∇ ½‖r_p‖² (the position rows of the residual), zero for the joints not in ``keep``."""
    return -evaluation.jacobian[:3].T.dot(evaluation.residual[:3]) * keep


def _position_step(objective: Objective, evaluation: Evaluation, nu: float, keep: np.ndarray):
    """The position task's step and an orthonormal basis (rows) of the motions it leaves free.

    Met (within the tolerance), the nearby positions that meet it form a smooth set whose tangent
    is the null space of J_p: a damped least-squares step, and that null space. Not met, perhaps
    out of reach, J_p's null space is not free at all (bending a stretched arm shortens its reach
    at second order, and J_p's null space holds that bend): a Newton step on ½‖r_p‖² with its
    whole Hessian (as ``armd.ik.polish``), and the Hessian's null space, the truly flat motions.
    """
    jacobian = evaluation.jacobian[:3] * keep
    residual = evaluation.residual[:3]
    damping = nu * float(residual.dot(residual)) + LAMBDA_FLOOR
    if evaluation.position_error <= objective.position_tolerance:
        left, singular, rows = np.linalg.svd(jacobian)
        step = rows[: singular.size].T.dot(singular / (singular * singular + damping) * left.T.dot(residual))
        rank = int(np.count_nonzero(singular > NULL_TOLERANCE * singular[0]))
        return step, rows[rank:]
    gradient = _position_gradient(evaluation, keep)
    hessian = forward_hessian(lambda q: _position_gradient(objective.evaluate(q), keep), evaluation.q, gradient)
    hessian *= keep[:, None] * keep[None, :]
    values, vectors = np.linalg.eigh(hessian)
    curvature = np.abs(values)
    used = curvature > FLAT_TOLERANCE * curvature.max()
    step = -vectors[:, used].dot(vectors[:, used].T.dot(gradient) / (curvature[used] + damping))
    return step, vectors[:, ~used].T


def prioritised_step(objective: Objective, evaluation: Evaluation, nu: float, held: np.ndarray) -> np.ndarray:
    """dq of the module's scheme at one evaluation, with the ``held`` joints kept still."""
    keep = ~held
    step, null = _position_step(objective, evaluation, nu, keep)
    null = null * keep  # a held joint does not move the tool, so it spans a free motion: drop it
    if null.shape[0]:
        rotation_jacobian = evaluation.jacobian[3:] * keep
        rotation_residual = evaluation.residual[3:]
        damping = nu * float(rotation_residual.dot(rotation_residual)) + LAMBDA_FLOOR
        remaining = rotation_residual - rotation_jacobian.dot(step)
        step = step + null.T.dot(_damped(rotation_jacobian.dot(null.T), remaining, damping))
    return step


def _ordered_search(
    objective: Objective, order: PriorityOrder, evaluation: Evaluation, step: np.ndarray
) -> tuple[Evaluation | None, int]:
    """Backtracking as ``objective.line_search``, accepting what ``order`` finds better; (None, n) if nothing."""
    alpha = 1.0
    for halving in range(MAX_HALVINGS + 1):
        trial = objective.evaluate(objective.project(evaluation.q + alpha * step))
        if order.better(trial, evaluation):
            return trial, halving
        alpha *= 0.5
    return None, MAX_HALVINGS + 1


def prioritise(objective: Objective, q0: np.ndarray, max_iterations: int, deadline: float) -> Attempt:
    """Run the prioritised iteration from q0 (within limits) until it settles or the budget ends.

    Only for targets with an orientation or a plane (the residual's position rows, then the others).
    """
    order = PriorityOrder(objective)
    evaluation = objective.evaluate(q0)
    nu = NU_START
    iterations = 0
    no_joint = np.zeros(q0.size, dtype=bool)
    while not evaluation.converged and iterations < max_iterations:
        if time.perf_counter() > deadline:
            return Attempt(evaluation, iterations, timed_out=True)
        iterations += 1
        q = evaluation.q
        step = prioritised_step(objective, evaluation, nu, no_joint)
        held = objective.limits.held(q, step)
        if held.any():
            step = prioritised_step(objective, evaluation, nu, held)
        trial, halvings = _ordered_search(objective, order, evaluation, step)
        if trial is None:
            break  # no step along dq is better: the prioritised optimum, to what the steps resolve
        nu = max(nu * NU_DECREASE, NU_FLOOR) if halvings == 0 else min(nu * NU_INCREASE, NU_MAX)
        settled = float(np.abs(trial.q - q).max()) < SETTLED_STEP
        evaluation = trial
        if settled:
            break
    return Attempt(evaluation, iterations)
