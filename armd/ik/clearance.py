"""Clearance as a constraint of every IK method: d(q) ≥ 0, an active-set row of the one objective.

d(q) is the arm's clearance (``CollisionModel.clearance``: the least signed distance over the
checked pairs minus ``collision.margin``), ∇d its gradient from the distance Jacobian of the
closest pair. The solver treats every constraint c(q) ≥ 0 it is given (the clearance first among
them) with an active set:

* Inactive: the objective is the task's alone (``armd.ik.objective``), and a constraint is only
  checked where an attempt ends converged. Far from any contact that is the whole cost: one d(q)
  per answer, so a collision-aware solve costs about what a plain one does.
* Active: once an answer violates it, the constraint joins the objective of that solve for good
  (``Rows``): one more residual row per constraint,

      r_c(q) = w (β − c(q))₊,  Jacobian row w ∇c(q)   (r(q + dq) ≈ r(q) − Jr dq),

  a one-sided quadratic penalty ½ w² (β − c)₊² that is zero (inactive) at a clearance of β = BAND
  or more, and pushes the arm out of contact below it with the weight of w = WEIGHT metres of
  position error per metre of clearance. Every method (lm, jt, ccd, scipy, the polish, the
  priority stage) minimises residual rows, so all of them see it without a line of their own, and
  an evaluation counts as converged only where every constraint holds (c ≥ 0).

Why not a barrier: a log barrier needs a feasible start, and the seed (the arm put there by hand)
may be in contact; and it would act at every iterate, where d(q) costs more than the rest of an
iteration. Why a penalty row is enough: the rows only decide where the iterates go, success is
decided by c(q) ≥ 0 itself, and a target whose nearby solutions all collide is left to the
restarts (the penalty keeps each attempt out of the colliding basin).

A target that only colliding poses meet gets the closest collision-free pose, with ``success=False``
and the reason ``collision`` naming the pair that blocks it. "Closest collision-free" means here: the
pose the solve judged closest (``armd.ik.solve.preferred``) moved out of contact by the shortest
joint steps on the clearance alone (``clear_out``); where those cannot free it, the free pose
nearest the target among the seed, the nearest free pose an attempt ended at, and the last free
point of the straight joint path from each of the two toward the colliding one (``closest_free``). It is a
collision-free pose the solver has seen, not a proven optimum; a colliding pose never comes back
(but for a seed in contact with nothing free found: the arm stays where it is).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armd.collision.model import CollisionModel
from armd.ik.objective import Attempt, Evaluation, Objective
from armd.spec import ArmSpec

BAND = 0.005  # [m] of clearance beyond the margin below which an active constraint's row pushes
WEIGHT = 10.0  # a metre of clearance short of BAND weighs as ten metres of position error
CLEAR_STEPS = 8  # Gauss–Newton steps on the clearance alone that ``clear_out`` takes at most
CLEAR_EXTRA = 1e-4  # [m] how far past the boundary ``clear_out`` aims (round-off must not leave it at −0)
FREE_BISECTIONS = 12  # halvings of a path from a free pose toward a colliding one (``free_side``): 1/4096 of it
COLLISION = "collision"  # IKResult.reason of an answer that only a collision kept from the target


class Clearance:
    """The clearance constraint c(q) = d(q) of one arm (an ``armd.ik.nearest.Inequality``), with the pair it names."""

    reason = COLLISION

    def __init__(self, model: CollisionModel) -> None:
        self.model = model
        # The last q asked, as one tuple (threads may share the constraint): (key, value, pair), (key, value, gradient).
        self._last: tuple[bytes, float, int] = (b"", 0.0, -1)
        self._last_gradient: tuple[bytes, float, np.ndarray] = (b"", 0.0, np.zeros(model.spec.dof))

    def _remembered(self, q: np.ndarray) -> tuple[bytes, float, int]:
        """(key, d(q), closest pair) of q, computed unless q was the last one asked."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        last = self._last
        if last[0] != key:
            found = self.model.clearance(q[None])
            last = self._last = (key, float(found.value[0]), int(found.pair[0]))
        return last

    def value(self, q: np.ndarray) -> float:
        """d(q) [m]: ≥ 0 where the arm is clear of everything by the margin."""
        return self._remembered(q)[1]

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """∇d(q) (dof,), from the distance Jacobian of the closest pair."""
        return self.value_and_gradient(q)[1]

    def value_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """d(q) and ∇d(q) from one evaluation (what an active row needs)."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        last = self._last_gradient
        if last[0] != key:
            value, gradient, pair = self.model.clearance_gradient(q)
            self._last = (key, float(value[0]), int(pair[0]))
            last = self._last_gradient = (key, float(value[0]), gradient[0])
        return last[1], last[2]

    def values(self, q: np.ndarray) -> np.ndarray:
        """d(q) (N,) of a batch q (N, dof) at once."""
        return self.model.clearance(q).value

    def pair(self, q: np.ndarray) -> tuple[str, str] | None:
        """The closest checked pair at q (the one that binds), or None without pairs."""
        index = self._remembered(q)[2]
        return self.model.pairs[index] if index >= 0 else None


def clearance_of(spec: ArmSpec) -> Clearance | None:
    """The arm's clearance constraint, or None when it has no collision pairs to check."""
    model = CollisionModel(spec)
    return Clearance(model) if model.pairs else None


class Rows:
    """The active constraints' residual rows, appended to every evaluation of an objective (see the module doc)."""

    def __init__(self, constraints: Sequence, weight: float) -> None:
        self.constraints = tuple(constraints)
        self.weight = weight

    def extend(self, evaluation: Evaluation) -> Evaluation:
        """The evaluation with one row per constraint, converged only where every constraint holds."""
        q = evaluation.q
        values, rows = [], []
        for constraint in self.constraints:
            both = getattr(constraint, "value_and_gradient", None)
            value, gradient = both(q) if both is not None else (constraint.value(q), None)
            if value < BAND and gradient is None:
                gradient = constraint.gradient(q)
            values.append(value)
            rows.append(self.weight * gradient if value < BAND and gradient is not None else np.zeros(q.size))
        residual = np.concatenate([evaluation.residual, [self.weight * max(BAND - v, 0.0) for v in values]])
        jacobian = np.vstack([evaluation.jacobian, *rows])
        converged = evaluation.converged and min(values) >= 0.0
        extended = Evaluation(
            q, residual, jacobian, evaluation.position_error, evaluation.rotation_error, converged,
            evaluation.plane_error,
        )  # fmt: skip
        extended.on_limit = evaluation.on_limit
        return extended


def violated(q: np.ndarray, constraints: Sequence) -> list:
    """The constraints that do not hold at q."""
    return [constraint for constraint in constraints if constraint.value(q) < 0.0]


def violating_rows(q: np.ndarray, constraints: Sequence) -> np.ndarray:
    """Which rows of a batch q (N, dof) violate a constraint (N,): batched where a constraint can (``values``)."""
    bad = np.zeros(q.shape[0], dtype=bool)
    for constraint in constraints:
        values = getattr(constraint, "values", None)
        found = values(q) if values is not None else np.array([constraint.value(row) for row in q])
        bad |= found < 0.0
    return bad


def admitted(objective: Objective, attempt: Attempt, local, max_iterations: int, deadline: float) -> Attempt:
    """``attempt``, unless it converged where one of ``objective.constraints`` fails: then the constraints
    become active in the objective (``Rows``) and the local method runs again from there with them."""
    found = attempt.evaluation
    if not found.converged or objective.rows is not None or not violated(found.q, objective.constraints):
        return attempt
    activate(objective, objective.constraints)
    again = local(objective, found.q, max_iterations, deadline)
    return Attempt(again.evaluation, attempt.iterations + again.iterations, again.timed_out)


def activate(objective: Objective, constraints: Sequence) -> None:
    """Make the constraints rows of the objective (and of the objectives derived from it from now on)."""
    objective.rows = Rows(constraints, WEIGHT * objective.position_weight)


def settle(objective: Objective, evaluation: Evaluation, seen: Sequence[Evaluation] = ()) -> Evaluation:
    """The answer a solve gives for ``evaluation``: itself if every constraint holds there, else the
    constraints become active and it moves out of contact (``clear_out``); where that fails, the closest
    free pose on the way to it (``closest_free``, from the seed and the poses ``seen``)."""
    if not violated(evaluation.q, objective.constraints):
        return evaluation
    if objective.rows is None:
        activate(objective, objective.constraints)
    moved = clear_out(objective, objective.evaluate(evaluation.q), objective.constraints)
    if not violated(moved.q, objective.constraints):
        return moved
    return closest_free(objective, moved, seen)


def _nearness(evaluation: Evaluation) -> tuple[float, float, float]:
    """How far an evaluation is from the target, for sorting: position error, then rotation, then plane."""
    return evaluation.position_error, evaluation.rotation_error, evaluation.plane_error


def closest_free(objective: Objective, colliding: Evaluation, seen: Sequence[Evaluation]) -> Evaluation:
    """The free pose nearest the target (``_nearness``) among the seed, the nearest free pose ``seen``
    and, from each of the two, the last free point of the straight joint path toward ``colliding``
    (``free_side``). Only where no free pose is known (the arm was put in contact by hand and nothing
    free was seen) the seed itself comes back, in contact: the arm stays where it is.
    """
    constraints = objective.constraints
    free = [objective.q_ref] if not violated(objective.q_ref, constraints) else []
    nearest_seen = next((found for found in sorted(seen, key=_nearness) if not violated(found.q, constraints)), None)
    if nearest_seen is not None:
        free.append(nearest_seen.q)
    if not free:
        return objective.evaluate(objective.q_ref)
    candidates = [objective.evaluate(q) for q in free]
    candidates += [objective.evaluate(free_side(q, colliding.q, constraints)) for q in free]
    return min(candidates, key=_nearness)


def free_side(free: np.ndarray, colliding: np.ndarray, constraints: Sequence) -> np.ndarray:
    """The free end of the straight path from ``free`` (where every constraint holds) to ``colliding``
    (where one fails), bisected FREE_BISECTIONS times: a free pose as far along it as that resolves."""
    inside, outside = 0.0, 1.0
    for _ in range(FREE_BISECTIONS):
        middle = 0.5 * (inside + outside)
        if violated(free + middle * (colliding - free), constraints):
            outside = middle
        else:
            inside = middle
    return free + inside * (colliding - free)


def clear_out(objective: Objective, evaluation: Evaluation, constraints: Sequence) -> Evaluation:
    """The evaluation moved out of contact: minimum-norm Gauss–Newton steps on the violated constraints alone,
    dq = ∇c (CLEAR_EXTRA − c) / ‖∇c‖² summed over them, within the limits. For a target that only colliding
    poses meet, the closest pose that is free; unchanged if it cannot be freed in CLEAR_STEPS."""
    current = evaluation
    for _ in range(CLEAR_STEPS):
        failing = violated(current.q, constraints)
        if not failing:
            return current
        step = np.zeros(current.q.size)
        for constraint in failing:
            gradient = constraint.gradient(current.q)
            norm2 = float(gradient.dot(gradient))
            if norm2 > 0.0:
                step += gradient * (CLEAR_EXTRA - constraint.value(current.q)) / norm2
        if not step.any():
            break
        current = objective.evaluate(objective.project(current.q + step))
    return current if not violated(current.q, constraints) else evaluation


def blocking(q: np.ndarray, constraints: Sequence) -> tuple[str | None, tuple[str, str] | None]:
    """Why an answer at q fell short because of a constraint: (its reason, the pair it names), or (None, None).

    Reported when a constraint is active at q (within BAND of its boundary) or fails there.
    """
    for constraint in constraints:
        if constraint.value(q) < BAND:
            pair = constraint.pair(q) if hasattr(constraint, "pair") else None
            return getattr(constraint, "reason", "constraint"), pair
    return None, None
