"""The one objective every IK method minimises, and its residual and Jacobian at a configuration.

    f_k(q) = ½‖r(q)‖² + ½ λ_k ‖q − q_ref‖² + ½ λ_k G ‖v(q)‖² + ½ λ_k C ‖d(q)‖²

* r(q) = W e(q) is the weighted task residual: e stacks the position error p_target − p(q) [m]
  and, when asked, the orientation error [rad] — the rotation vector log(R_target R(q)ᵀ) for a
  full rotation, or for an ``axis`` target the rotation vector that turns the tool's approach axis
  (in the world) onto the target direction (its length is the angle between them; the component
  about the approach axis itself is free). W is diag(position_weight, rotation_weight): 1 rad of
  orientation weighs as much as ``rotation_weight`` metres. With a plane constraint, the rows
  −n·(p_i(q) − p0) [m] of ``armd.ik.plane`` (one per point kept in the plane, weighted like the
  position, Jacobian rows nᵀ J_i) come last: a task term like the orientation, met to the
  position tolerance.
* q_ref is the seed (the caller's current pose) or the rest pose: among many solutions the solver
  prefers the nearest.
* v(q) is how far each joint has entered the margin band [lower, lower + m] ∪ [upper − m, upper];
  it is zero elsewhere, so with the default margin 0 the penalty never acts. The joint limits
  themselves are hard: every method projects its iterates into [lower, upper], so a returned q is
  always within limits. (A projection is the limit of an infinitely steep penalty beyond the
  limits; a finite one would let q out, a stiff one makes the problem ill-conditioned.)
* d(q) is how far each joint lies outside its comfortable range (``comfort:`` in the config,
  ``KinematicModel.comfort``), zero inside it and for arms that declare none; C = COMFORT_GAIN.
  Like the others it is a soft term, weaker than the task: it steers the descent and the
  closest-approach end-game toward comfortable poses but never stops a target from being met.
  Among solutions, comfort is then chosen outright (``armd.ik.solve.comfortable``).
* λ_k = λ ‖r(q)‖² is the weight of the soft terms at iteration k, λ the settings'
  ``regularization`` (default 1e-4: a radian from q_ref costs 1e-4 of the task cost). It fades
  with the task error, so no soft term can stop a reachable target from being met to
  tolerance, not even one that needs a joint next to its limit: at a solution r = 0 and so
  λ_k = 0, f_k's minimum is the task's. While the target is far, or when it cannot be met, the
  terms still act, and with the restart rule in ``solve`` (a farther pose must gain a real
  distance) they keep the solver from wild angles bought for a millimetre.
* Redundancy (several solutions, e.g. a 6-DOF arm asked only for a position) is resolved toward
  q_ref: every method starts at the seed and takes small, damped steps, so it ends at the
  solution it reaches first, the one near the seed; the regularisation also pulls in the null
  space of the task while the error is not yet zero (see ``armd.ik.lm``).

* Constraints c(q) ≥ 0 (the clearance d(q) first): an active set. While none binds they cost
  nothing here; once an answer violates one, each becomes a one-sided penalty row of r (zero at a
  clearance of a few millimetres and beyond), and an evaluation is converged only where all hold.
  ``armd.ik.clearance`` says why this and not a barrier.

The residual's Jacobian Jr is oriented so that r(q + dq) ≈ r(q) − Jr dq.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from armd.ik.limits import JointLimits
from armd.ik.plane import PlaneTask
from armd.ik.rotations import (
    AXIS_SERIES_SIN,
    JR_INV_LIMIT,
    axis_error,
    inverse_right_coefficients,
    rotation_vector,
    times_transposed,
)
from armd.ik.target import POSE, POSITION, Target
from armd.kinematics.chain import Chain
from armd.spec import IKSettings

LIMIT_GAIN = 100.0  # G: a joint at its limit (v = m) costs as much as being 10·m away from q_ref
COMFORT_GAIN = 10.0  # C: a radian outside the comfortable range costs as much as 3.2 rad from q_ref
LAMBDA_FLOOR = 1e-12  # keeps the normal equations definite when the error is exactly zero


class Evaluation:
    """The task at one configuration: residual r (k,), Jacobian Jr (k, dof), errors, ½‖r‖².

    ``plane_error`` [m] is the largest distance of a constrained point from the plane (0.0 without one).
    """

    __slots__ = (
        "columns", "converged", "cost", "jacobian", "on_limit", "plane_error", "position_error", "q", "residual",
        "rotation_error",
    )  # fmt: skip

    def __init__(self, q, residual, jacobian, position_error, rotation_error, converged, plane_error=0.0) -> None:
        self.q = q
        self.residual = residual
        self.jacobian = jacobian
        self.position_error = position_error
        self.rotation_error = rotation_error
        self.plane_error = plane_error
        self.converged = converged
        self.cost = 0.5 * float(residual.dot(residual))
        self.on_limit = True  # whether a joint may sit on a limit; line_search clears it when none does
        self.columns: list | None = None  # a position target's Jacobian columns (``Objective.task_hessian``)


@functools.cache
def _upper_triangle(size: int) -> np.ndarray:
    """The mask (size, size) of the entries on and above the diagonal."""
    return np.triu(np.ones((size, size), dtype=bool))


def _matrix(flat: list[float], columns: int, rows: int) -> np.ndarray:
    """A (rows, columns) matrix from its entries listed column by column (fromiter is the fastest way)."""
    return np.fromiter(flat, float, columns * rows).reshape(columns, rows).T


class Objective:
    """f_k for one target and one chain: evaluates the task and the soft terms (see the module doc)."""

    def __init__(
        self,
        chain: Chain,
        target: Target,
        settings: IKSettings,
        limits: JointLimits,
        q_ref: np.ndarray,
        comfort: JointLimits | None = None,
        plane: PlaneTask | None = None,
    ) -> None:
        self.kind = target.kind
        self.comfort = comfort
        self.plane = plane
        self.chain = chain
        self.target = target
        self.lower = limits.lower
        self.upper = limits.upper
        self.q_ref = q_ref
        self.settings = settings
        self.position_tolerance = settings.position_tolerance
        self.rotation_tolerance = settings.rotation_tolerance
        self.position_weight = settings.position_weight
        self.rotation_weight = settings.rotation_weight
        self.regularization = settings.regularization
        self.limits = limits
        self.project = self.limits.project
        self.violation = self.limits.violation
        self._unrolled = chain.unrolled
        self._target_xyz = tuple(target.position.tolist())
        # The rotation (POSE) and the axis (AXIS) are read only for their kind; placeholders otherwise.
        rotation = np.eye(3) if target.rotation is None else target.rotation
        self._target_rotation9: tuple[float, ...] = tuple(rotation.ravel().tolist())
        self._target_axis: np.ndarray = np.zeros(3) if target.axis is None else target.axis
        self._target_axis_xyz = None if target.axis is None else tuple(target.axis.tolist())
        self._approach_xyz = tuple(chain.approach.tolist())
        # Inequalities c(q) ≥ 0 an answer must meet (the clearance), and their residual rows once they
        # are active (``armd.ik.clearance``: an active set, None while none binds).
        self.constraints: tuple = ()
        self.rows: Any = None

    def position_only(self) -> Objective:
        """The same objective for the target's position alone (the primary task of ``armd.ik.priority``)."""
        target = Target(POSITION, self.target.position)
        return self._sharing_constraints(
            Objective(self.chain, target, self.settings, self.limits, self.q_ref, self.comfort)
        )

    def within(self, limits: JointLimits) -> Objective:
        """The same objective with ``limits`` as the hard limits (the comfortable range, say)."""
        return self._sharing_constraints(
            Objective(self.chain, self.target, self.settings, limits, self.q_ref, self.comfort, self.plane)
        )

    def _sharing_constraints(self, objective: Objective) -> Objective:
        """``objective`` (one derived from this) with this one's constraints and active rows."""
        objective.constraints, objective.rows = self.constraints, self.rows
        return objective

    def discomfort(self, q: np.ndarray) -> np.ndarray | None:
        """d(q): how far each joint lies outside its comfortable range (signed), or None without one."""
        if self.comfort is None:
            return None
        return q - np.minimum(np.maximum(q, self.comfort.lower), self.comfort.upper)

    def evaluate(self, q: np.ndarray) -> Evaluation:
        """The task at q (``task``), with the active constraints' rows appended when there are any."""
        evaluation = self.task(q)
        return evaluation if self.rows is None else self.rows.extend(evaluation)

    def task(self, q: np.ndarray) -> Evaluation:
        """Residual, Jacobian and errors of the task at q (dof,): the target's rows, then the plane's."""
        evaluation = self._target_rows(q)
        return evaluation if self.plane is None else self._with_plane(evaluation)

    def _with_plane(self, evaluation: Evaluation) -> Evaluation:
        """``evaluation`` with the plane's rows appended (``armd.ik.plane``), weighted like the position."""
        assert self.plane is not None  # only called with a plane
        distances, gradients = self.plane.rows(evaluation.q)
        wp = self.position_weight
        residual = np.concatenate((evaluation.residual, -wp * distances))
        jacobian = np.vstack((evaluation.jacobian, wp * gradients))
        plane_error = float(np.max(np.abs(distances))) if distances.size else 0.0
        converged = evaluation.converged and plane_error <= self.position_tolerance
        return Evaluation(
            evaluation.q, residual, jacobian, evaluation.position_error, evaluation.rotation_error, converged,
            plane_error,
        )  # fmt: skip

    def _target_rows(self, q: np.ndarray) -> Evaluation:
        """Residual, Jacobian and errors of the target at q (dof,), computed on scalars for speed."""
        rotation, (px, py, pz), columns = self._unrolled.pose_and_columns(q)
        tx, ty, tz = self._target_xyz
        dx, dy, dz = tx - px, ty - py, tz - pz
        position_error = math.sqrt(dx * dx + dy * dy + dz * dz)
        wp = self.position_weight
        if self.kind == POSITION:
            residual = np.array((wp * dx, wp * dy, wp * dz))
            flat = [wp * value for column in columns for value in column[:3]]
            converged = position_error <= self.position_tolerance
            evaluation = Evaluation(q, residual, _matrix(flat, len(columns), 3), position_error, 0.0, converged)
            evaluation.columns = columns
            return evaluation
        wr = self.rotation_weight
        if self.kind == POSE:
            # e = log(R_t Rᵀ); a tool rotation ω changes it by −J_r⁻¹(e) ω (inverse_right_coefficients).
            ex, ey, ez, angle = rotation_vector(times_transposed(self._target_rotation9, rotation))
            a, b = inverse_right_coefficients(angle)
            a, h, b = wr * a, 0.5 * wr, wr * b
            flat = []
            for lx, ly, lz, ox, oy, oz in columns:
                along = b * (ex * ox + ey * oy + ez * oz)
                flat.extend((
                    wp * lx, wp * ly, wp * lz,
                    a * ox + h * (ey * oz - ez * oy) + along * ex,
                    a * oy + h * (ez * ox - ex * oz) + along * ey,
                    a * oz + h * (ex * oy - ey * ox) + along * ez,
                ))  # fmt: skip
        else:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation
            ux, uy, uz = self._approach_xyz
            cx, cy, cz = r00 * ux + r01 * uy + r02 * uz, r10 * ux + r11 * uy + r12 * uz, r20 * ux + r21 * uy + r22 * uz
            ex, ey, ez, angle = axis_error((cx, cy, cz), self._target_axis)
            a, b, c, (nx, ny, nz), (vx, vy, vz) = self._axis_coefficients(cx, cy, cz, ex, ey, ez, angle)
            flat = []
            for lx, ly, lz, ox, oy, oz in columns:
                across = b * (nx * ox + ny * oy + nz * oz)
                toward = c * (vx * ox + vy * oy + vz * oz)
                flat.extend((
                    wp * lx, wp * ly, wp * lz,
                    a * ox + across * nx + toward * cx,
                    a * oy + across * ny + toward * cy,
                    a * oz + across * nz + toward * cz,
                ))  # fmt: skip
        residual = np.array((wp * dx, wp * dy, wp * dz, wr * ex, wr * ey, wr * ez))
        converged = position_error <= self.position_tolerance and angle <= self.rotation_tolerance
        return Evaluation(q, residual, _matrix(flat, len(columns), 6), position_error, angle, converged)

    def _axis_coefficients(self, cx, cy, cz, ex, ey, ez, angle):
        """(a, b, c, n, v) with −∂e/∂q = a ω + b n (n·ω) + c c_axis (v·ω) for the axis error (× wr).

        With c the approach axis, w the target, n = e/θ: a rotation ω moves c by ω × c, so
        dθ = −n·ω and de = −n (n·ω) + (θ/sin θ)(I − n nᵀ)(c (w·ω) − cos θ ω): a = k cos θ,
        b = 1 − k cos θ, c = −k, v = w with k = θ/sin θ. Near θ = 0 that is (I − c cᵀ) ω (only the
        part of ω across c turns it), also used near π, where n is ill-defined.
        """
        wr = self.rotation_weight
        sin_angle = math.sin(angle)
        if sin_angle < AXIS_SERIES_SIN or angle > JR_INV_LIMIT:
            return wr, 0.0, -wr, (0.0, 0.0, 0.0), (cx, cy, cz)
        k = angle / sin_angle
        kc = k * math.cos(angle)
        return wr * kc, wr * (1.0 - kc), -wr * k, (ex / angle, ey / angle, ez / angle), self._target_axis_xyz

    def task_hessian(self, evaluation: Evaluation) -> np.ndarray | None:
        """The exact Hessian of ½‖r‖² at an evaluation of a position target (no plane, no active constraint
        rows), else None.

        JrᵀJr − w_p Σ_k r_k ∇²p_k, with ∂²p/∂q_i∂q_j = ω_i × ∂p/∂q_j for i ≤ j (ω_i the axis of a
        revolute joint, zero for a prismatic one): from the evaluation's own Jacobian columns, where
        differences of the gradient take dof more evaluations.
        """
        columns = evaluation.columns
        if columns is None or self.plane is not None or self.rows is not None:
            return None
        rx, ry, rz = evaluation.residual.tolist()
        turned = np.array([(ry * oz - rz * oy, rz * ox - rx * oz, rx * oy - ry * ox) for *_, ox, oy, oz in columns])
        jacobian = evaluation.jacobian
        curvature = turned.dot(jacobian)  # [i, j] = w_p (r × ω_i) · l_j = w_p r · (ω_i × l_j), wanted where i ≤ j
        upper = _upper_triangle(len(columns))
        return jacobian.T.dot(jacobian) - np.where(upper, curvature, curvature.T)

    def soft_cost(self, q: np.ndarray, weight: float) -> float:
        """½ λ_k (‖q − q_ref‖² + G‖v(q)‖² + C‖d(q)‖²) with λ_k = ``weight``."""
        offset = q - self.q_ref
        total = float(offset.dot(offset))
        violation = self.violation(q)
        if violation is not None:
            total += LIMIT_GAIN * float(violation.dot(violation))
        discomfort = self.discomfort(q)
        if discomfort is not None:
            total += COMFORT_GAIN * float(discomfort.dot(discomfort))
        return 0.5 * weight * total

    def soft_weight(self, evaluation: Evaluation) -> float:
        """λ_k = λ ‖r(q_k)‖² (+ a floor that only keeps the algebra definite)."""
        return self.regularization * 2.0 * evaluation.cost + LAMBDA_FLOOR



class Attempt:
    """What one local solve from one start reached: its final evaluation, iterations, timeout."""

    __slots__ = ("evaluation", "iterations", "timed_out")

    def __init__(self, evaluation: Evaluation, iterations: int, timed_out: bool = False) -> None:
        self.evaluation = evaluation
        self.iterations = iterations
        self.timed_out = timed_out


POLISH_FRACTION = 1e-9  # see Progress.polishing
POLISH_PATIENCE = 3
MAX_HALVINGS = 6  # α down to 2⁻⁶ = 1/64; if f_k still does not decrease there, the attempt is stuck


def line_search(objective: Objective, evaluation: Evaluation, step: np.ndarray, weight: float):
    """Backtracking: α = 1, halved until f_k(Π(q + α dq)) < f_k(q); Π projects into the limits.

    Returns the accepted evaluation and the number of halvings, or (None, halvings) when none
    decreases f_k. ``weight`` is λ_k, held fixed during the search so that f_k is one function.
    """
    q = evaluation.q
    f_now = evaluation.cost + objective.soft_cost(q, weight)
    alpha = 1.0
    for halving in range(MAX_HALVINGS + 1):
        projected, on_limit = objective.limits.project_one(q + alpha * step)
        trial = objective.evaluate(projected)
        if trial.cost + objective.soft_cost(projected, weight) < f_now:
            trial.on_limit = on_limit
            return trial, halving
        alpha *= 0.5
    return None, MAX_HALVINGS + 1


FIRST_ORDER_STALL_FRACTION = 1e-3
FIRST_ORDER_STALL_PATIENCE = 10


class Progress:
    """Stall detection: counts iterations in a row that lower the task cost by under ``fraction``.

    An attempt that stalls ends early so that a restart can try elsewhere; each method says what
    "slow" means for it (LM converging gains far more than 5 % per iteration; the first-order
    methods' linear convergence gains little every time).
    """

    __slots__ = ("fraction", "patience", "slow")

    def __init__(self, fraction: float, patience: int) -> None:
        self.fraction = fraction
        self.patience = patience
        self.slow = 0

    @classmethod
    def polishing(cls) -> Progress:
        """The patient kind, for the final polish of a target that no attempt met: it stops only
        when the cost no longer moves, so the closest pose is converged, not merely approached."""
        return cls(POLISH_FRACTION, POLISH_PATIENCE)

    @classmethod
    def first_order(cls) -> Progress:
        """The kind for jt and ccd: linear convergence gains little per iteration, so only a gain
        under FIRST_ORDER_STALL_FRACTION, FIRST_ORDER_STALL_PATIENCE times in a row, is a stall."""
        return cls(FIRST_ORDER_STALL_FRACTION, FIRST_ORDER_STALL_PATIENCE)

    def stalled(self, before: Evaluation, after: Evaluation) -> bool:
        """Record one iteration; True once ``patience`` slow ones came in a row."""
        self.slow = self.slow + 1 if after.cost > (1.0 - self.fraction) * before.cost else 0
        return self.slow >= self.patience


def descend(
    objective: Objective,
    q0: np.ndarray,
    max_iterations: int,
    deadline: float,
    polish: bool,
    iterate: Callable[[Objective, Evaluation], Evaluation | None],
) -> Attempt:
    """The loop of the first-order methods (jt, ccd): ``iterate`` from q0 until converged, stalled or out of budget.

    ``iterate`` makes one iteration from an evaluation and returns the new one, or None when it
    found no step that lowers f_k.
    """
    evaluation = objective.evaluate(q0)
    progress = Progress.polishing() if polish else Progress.first_order()
    iterations = 0
    while not evaluation.converged and iterations < max_iterations:
        if time.perf_counter() > deadline:
            return Attempt(evaluation, iterations, timed_out=True)
        iterations += 1
        trial = iterate(objective, evaluation)
        if trial is None:
            break
        stalled = progress.stalled(evaluation, trial)
        evaluation = trial
        if stalled:
            break
    return Attempt(evaluation, iterations)
