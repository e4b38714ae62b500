"""Batch IK with the LM method on many targets at once, vectorised over the batch (``ik_batch(method="lm")``).

The same objective and the same iteration as ``armd.ik.lm`` (see there and ``armd.ik.objective``),
written on arrays (N, ...) with the chain's batched FK (``UnrolledChain.pose_and_jacobian_batch``):
one Python loop over iterations, none over targets. Each target has its own damping ν, stall
counter and convergence mask; a converged target leaves the working set, a stalled one restarts
from the next start (the named poses, then the same seeded random configurations as the single
solve), so the answer is reproducible. When only a handful of hard targets are left, the single
solver finishes them (its iteration costs far less than a vectorised one over a few rows).
Targets are position only (``rotations=None``) or full poses. For workspace maps and path checks.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from armd.ik.clearance import settle, violating_rows
from armd.ik.limits import JointLimits
from armd.ik.lm import (
    NU_DECREASE,
    NU_INCREASE,
    NU_MAX,
    NU_MIN,
    NU_START,
    STALL_FRACTION,
    STALL_PATIENCE,
    hold_joints,
    solve_lm,
)
from armd.ik.model import KinematicModel
from armd.ik.objective import (
    LAMBDA_FLOOR,
    LIMIT_GAIN,
    MAX_HALVINGS,
    Objective,
)
from armd.ik.result import BatchIKResult
from armd.ik.rotations import inverse_right_coefficients_batch, rotation_vectors
from armd.ik.solve import finish, run_attempts
from armd.ik.target import POSE, POSITION, Target

STRAGGLERS = 16  # at most this many unsolved rows are finished one by one by the single solver,
STRAGGLER_SHARE = 8  # and at most this fraction (1/8) of the batch: a vectorised iteration over a few
# rows costs about as much as over a thousand, a single-target one some thirty microseconds.


class _Batch:
    """The task of a batch of targets: residuals, Jacobians and errors for rows of q at once."""

    def __init__(self, model: KinematicModel, points: np.ndarray, matrices: np.ndarray | None) -> None:
        self.chain = model.chain
        self.points = points
        self.matrices = matrices
        self.settings = model.settings

    def evaluate(self, q: np.ndarray, rows: np.ndarray):
        """For targets ``rows`` at configurations q (n, dof): residual (n, k), Jr (n, k, dof),
        position and rotation errors (n,), cost ½‖r‖² (n,), converged (n,)."""
        rotation, position, jacobian = self.chain.unrolled.pose_and_jacobian_batch(q)
        delta = self.points[rows] - position
        position_error = np.linalg.norm(delta, axis=1)
        wp, wr = self.settings.position_weight, self.settings.rotation_weight
        if self.matrices is None:
            residual = wp * delta
            weighted = wp * jacobian[:, :3]
            rotation_error = np.zeros(len(rows))
        else:
            error, rotation_error = rotation_vectors(self.matrices[rows] @ rotation.transpose(0, 2, 1))
            # J_r⁻¹(e) ω = a ω + ½ e × ω + b e (e·ω) (see rotations.inverse_right_coefficients).
            a, beta = inverse_right_coefficients_batch(rotation_error)
            omega = jacobian[:, 3:]
            ex, ey, ez = error[:, 0, None], error[:, 1, None], error[:, 2, None]
            ox, oy, oz = omega[:, 0], omega[:, 1], omega[:, 2]
            crossed = np.stack([ey * oz - ez * oy, ez * ox - ex * oz, ex * oy - ey * ox], axis=1)
            along = np.einsum("ni,nij->nj", error, omega)
            angular = a[:, None, None] * omega + 0.5 * crossed + (beta[:, None] * along)[:, None, :] * error[:, :, None]
            residual = np.concatenate([wp * delta, wr * error], axis=1)
            weighted = np.concatenate([wp * jacobian[:, :3], wr * angular], axis=1)
        cost = 0.5 * np.einsum("ni,ni->n", residual, residual)
        converged = (position_error <= self.settings.position_tolerance) & (
            rotation_error <= self.settings.rotation_tolerance
        )
        return residual, weighted, position_error, rotation_error, cost, converged


def _soft_cost(limits: JointLimits, q: np.ndarray, q_ref: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Row-wise ½ λ_k (‖q − q_ref‖² + G‖v(q)‖²)."""
    offset = q - q_ref
    total = np.einsum("ni,ni->n", offset, offset)
    violation = limits.violation(q)
    if violation is not None:
        total += LIMIT_GAIN * np.einsum("ni,ni->n", violation, violation)
    return 0.5 * weight * total


class _Rows:
    """Per-target arrays of a batch: configuration and its evaluation (see ``_Batch.evaluate``)."""

    FIELDS = ("q", "residual", "jacobian", "position_error", "rotation_error", "cost", "converged")

    def __init__(self, q: np.ndarray, evaluation: tuple[np.ndarray, ...]) -> None:
        self.q = q
        self.residual, self.jacobian, self.position_error, self.rotation_error, self.cost, self.converged = evaluation

    def take(self, rows: np.ndarray) -> _Rows:
        """A copy of some rows."""
        taken = object.__new__(_Rows)
        for name in self.FIELDS:
            setattr(taken, name, getattr(self, name)[rows])
        return taken

    def put(self, rows: np.ndarray, other: _Rows, which: np.ndarray | slice = slice(None)) -> None:
        """Overwrite ``rows`` with ``other``'s rows ``which``."""
        for name in self.FIELDS:
            getattr(self, name)[rows] = getattr(other, name)[which]


def _line_search(
    task: _Batch,
    limits: JointLimits,
    rows: np.ndarray,
    now: _Rows,
    step: np.ndarray,
    q_ref: np.ndarray,
    weight: np.ndarray,
) -> tuple[_Rows, np.ndarray]:
    """Backtracking on every row: α = 1, halved until f_k decreases (as ``objective.line_search``).

    The rows that fail at α = 1 try all the halved lengths in one batched evaluation and take
    the first that decreases f_k: the same answer as halving one by one, in one call instead of
    up to MAX_HALVINGS small ones. Returns the new rows and each row's halvings
    (MAX_HALVINGS + 1: no decrease, the row stays).
    """
    f_now = now.cost + _soft_cost(limits, now.q, q_ref, weight)
    trial_q = limits.project(now.q + step)
    trial = _Rows(trial_q, task.evaluate(trial_q, rows))
    halvings = np.zeros(len(rows), dtype=int)
    failed = np.flatnonzero(trial.cost + _soft_cost(limits, trial_q, q_ref, weight) >= f_now)
    if failed.size:
        alphas = 0.5 ** np.arange(1, MAX_HALVINGS + 1)
        shorter = now.q[failed, None, :] + alphas[None, :, None] * step[failed, None, :]
        shorter_q = limits.project(shorter.reshape(-1, now.q.shape[1]))
        repeated = np.repeat(failed, MAX_HALVINGS)
        candidates = _Rows(shorter_q, task.evaluate(shorter_q, rows[repeated]))
        f_candidates = candidates.cost + _soft_cost(limits, shorter_q, q_ref[repeated], weight[repeated])
        decreases = (f_candidates < f_now[repeated]).reshape(failed.size, MAX_HALVINGS)
        first = np.argmax(decreases, axis=1)
        found = decreases[np.arange(failed.size), first]
        halvings[failed] = np.where(found, first + 1, MAX_HALVINGS + 1)
        trial.put(failed[found], candidates, np.flatnonzero(found) * MAX_HALVINGS + first[found])
        trial.put(failed[~found], now, failed[~found])
    return trial, halvings


def solve_lm_batch(
    model: KinematicModel,
    points: np.ndarray,
    matrices: np.ndarray | None,
    q_ref: np.ndarray,
    default_seed: bool,
    constraints: Sequence = (),
) -> BatchIKResult:
    """Solve N validated targets with vectorised LM: points (N, 3), rotations (N, 3, 3) or None, seeds (N, dof).

    Each row gets what ``armd.ik.solve`` with method ``lm`` would do up to its first solution: the
    same objective, the same restarts (counted), the same tolerances from the model's settings
    (no slide to the nearest solution); rows are independent. ``default_seed``: no seeds were
    given (every row starts at rest, which the restarts then skip). ``constraints`` (the clearance,
    say) are checked on every solved row at once; a row whose answer violates one is finished by the
    single solver with them (``armd.ik.clearance``).
    """
    settings = model.settings
    count, dof = q_ref.shape
    limits = model.limits(settings.limit_margin)
    task = _Batch(model, points, matrices)
    restart_table = _restart_table(model, default_seed, settings.restarts)

    state = _Rows(q_ref.copy(), task.evaluate(q_ref, np.arange(count)))
    best = state.take(np.arange(count))
    nu = np.full(count, NU_START)
    slow = np.zeros(count, dtype=int)
    attempt_iterations = np.zeros(count, dtype=int)
    restarts_used = np.zeros(count, dtype=int)
    first_q = q_ref.copy()  # where each row's first attempt (from its seed) ended
    iterations = np.zeros(count, dtype=int)
    working = ~state.converged
    diagonal = np.arange(dof)

    while working.any():
        rows = np.flatnonzero(working)
        if len(rows) <= min(STRAGGLERS, count // STRAGGLER_SHARE):
            break
        now = state.take(rows)
        weight = settings.regularization * 2.0 * now.cost + LAMBDA_FLOOR
        transposed = now.jacobian.transpose(0, 2, 1)
        normal = transposed @ now.jacobian
        normal[:, diagonal, diagonal] += (weight + nu[rows] * 2.0 * now.cost)[:, None]
        gradient = np.einsum("nij,nj->ni", transposed, now.residual) - weight[:, None] * (now.q - q_ref[rows])
        violation = limits.violation(now.q)
        if violation is not None:
            normal[:, diagonal, diagonal] += (weight[:, None] * LIMIT_GAIN) * (violation != 0.0)
            gradient -= (weight[:, None] * LIMIT_GAIN) * violation
        step = np.linalg.solve(normal, gradient[..., None])[..., 0]
        held = limits.held(now.q, step)
        if held.any():
            normal, gradient = hold_joints(normal, gradient, held)
            step = np.linalg.solve(normal, gradient[..., None])[..., 0]
        trial, halvings = _line_search(task, limits, rows, now, step, q_ref[rows], weight)
        nu[rows] = np.where(
            halvings == 0, np.maximum(nu[rows] * NU_DECREASE, NU_MIN), np.minimum(nu[rows] * NU_INCREASE, NU_MAX)
        )
        slow[rows] = np.where(trial.cost > (1.0 - STALL_FRACTION) * now.cost, slow[rows] + 1, 0)
        state.put(rows, trial)
        iterations[rows] += 1
        attempt_iterations[rows] += 1

        # Keep each row's best pose; end the attempts that converged, stalled or ran out.
        improved = trial.converged | (~best.converged[rows] & (trial.cost < best.cost[rows]))
        best.put(rows[improved], trial, improved)
        working[rows[trial.converged]] = False
        stuck = (halvings > MAX_HALVINGS) | (slow[rows] >= STALL_PATIENCE)
        ended = rows[~trial.converged & (stuck | (attempt_iterations[rows] >= settings.max_iterations))]
        first_ended = ended[restarts_used[ended] == 0]
        first_q[first_ended] = state.q[first_ended]
        fresh = _restart(ended, restart_table, restarts_used, working, state.q)
        if fresh.size:
            nu[fresh], slow[fresh], attempt_iterations[fresh] = NU_START, 0, 0
            restarted = _Rows(state.q[fresh], task.evaluate(state.q[fresh], fresh))
            state.put(fresh, restarted)
            done = restarted.converged
            best.put(fresh[done], restarted, done)
            working[fresh[done]] = False

    _reopen_violating(best, working, constraints)
    for row in np.flatnonzero(~best.converged):
        # A handful of hard targets left, or targets no start met: the single solver finishes them
        # (its iteration is far cheaper for a few rows), with the same end-game as a single solve.
        target = Target(
            POSITION if matrices is None else POSE, points[row], None if matrices is None else matrices[row]
        )
        objective = Objective(model.chain, target, settings, limits, q_ref=q_ref[row])
        objective.constraints = tuple(constraints)
        if working[row]:  # a straggler: its attempts go on where the batch left them
            earlier = None
            if restarts_used[row]:
                earlier = objective.evaluate(first_q[row]), objective.evaluate(best.q[row])
            starts = [state.q[row], *restart_table[restarts_used[row] :]]
            outcome = run_attempts(objective, starts, solve_lm, settings.max_iterations, earlier)
            found, spent = outcome.best, outcome.iterations
        else:  # every start tried: converge the first attempt's pose and the closest one, and choose
            deadline = time.perf_counter() + settings.time_limit
            first, closest = objective.evaluate(first_q[row]), objective.evaluate(best.q[row])
            found, spent, _ = finish(objective, first, closest, solve_lm, settings.max_iterations, deadline)
        found = settle(objective, found)
        iterations[row] += spent
        best.q[row], best.converged[row] = found.q, found.converged
        best.position_error[row], best.rotation_error[row] = found.position_error, found.rotation_error
    return BatchIKResult(best.q, best.converged, best.position_error, best.rotation_error, iterations)


def _reopen_violating(best: _Rows, working: np.ndarray, constraints: Sequence) -> None:
    """Mark the solved rows whose answer violates a constraint unsolved and still working (in place):
    the single solver goes on from them with the constraints active."""
    solved = np.flatnonzero(best.converged)
    if not constraints or not solved.size:
        return
    reopened = solved[violating_rows(best.q[solved], constraints)]
    best.converged[reopened] = False
    working[reopened] = True


def _restart_table(model: KinematicModel, default_seed: bool, restarts: int) -> np.ndarray:
    """The restart starts (restarts, dof) shared by every row: named poses, then seeded random ones.

    With no seeds given every row started from the rest pose, so the rest pose is not repeated.
    """
    named = [pose for pose in model.named if not (default_seed and np.array_equal(pose, model.rest))]
    table = [*named[:restarts], *(model.random_start(i) for i in range(max(0, restarts - len(named))))]
    return np.array(table).reshape(len(table), model.dof)


def _restart(rows: np.ndarray, table: np.ndarray, used: np.ndarray, working: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Move the ended ``rows`` to their next start (returned), or out of the working set if none is left."""
    left = used[rows] < len(table)
    working[rows[~left]] = False
    again = rows[left]
    q[again] = table[used[again]]
    used[again] += 1
    return again
