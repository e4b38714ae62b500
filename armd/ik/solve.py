"""One IK solve: validate, run the chosen local method from the seed, restart when it stalls.

Restarts are what make a local method a solver: a stalled attempt (a local minimum, a singular
start) is retried from the config's named poses, then from random configurations within the
limits drawn from a generator with a fixed seed, up to ``restarts`` more attempts (with ``auto``, a
full pose from the pooled ones whose tool pose lies nearest it, ``KinematicModel.starts_near``; a
position out of reach from those pointing at it first, ``starts_toward``); once an attempt's
solution collides (the clearance becomes active, ``armd.ik.clearance``), BLOCKED_RESTARTS more at
most: a free solution near the target is found in those, and a target whose every solution collides
does not pay for all the restarts with the clearance's gradient at each step. Everything is
counted, nothing depends on the clock, so the same inputs give the same q on any machine. The
wall-clock cap ``time_limit`` only cuts pathological cases short, and the result says so.

A target no attempt met gets an end-game (``finish``): the first attempt's pose and the closest
one converged in full (``armd.ik.polish``), with an orientation also the prioritised stage
(``armd.ik.priority``), and one rule (``preferred``) picks the answer: position first, then
orientation, then nearness to the seed.

Two choices among solutions come last (``comfortable``, ``reference``): an answer that puts a
joint outside its comfortable range is replaced by a comfortable one where there is one as good,
and with ``prefer="known"`` the pose preferred among solutions is the known good pose nearest
the target rather than the seed.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from armd.ik.ccd import solve_ccd
from armd.ik.clearance import admitted, blocking, settle, violated
from armd.ik.closed_form import best_branch
from armd.ik.closed_form.check import PoseCheck
from armd.ik.closed_form.choice import Met, box_of, exact_branch
from armd.ik.jt import solve_jt
from armd.ik.least_squares import import_least_squares, solve_scipy
from armd.ik.limits import JointLimits
from armd.ik.lm import solve_lm
from armd.ik.model import KinematicModel
from armd.ik.nearest import Inequality, approach, feasible, held_start, nearest, nearest_from_starts
from armd.ik.objective import Attempt, Evaluation, Objective
from armd.ik.plane import plane_task
from armd.ik.priority import prioritise
from armd.ik.result import Answer, IKResult
from armd.ik.target import POSE, POSITION, IKInputError, Target, make_seed, make_settings, make_target
from armd.spec import IKSettings

LocalMethod = Callable[..., Attempt]  # (objective, q0, max_iterations, deadline, polish=False)

# The local methods and how many of the settings' max_iterations each may take per attempt: the
# first-order methods need many more (cheaper) iterations than LM for the same tolerance.
METHODS: dict[str, tuple[LocalMethod, int]] = {
    "lm": (solve_lm, 1),
    "jt": (solve_jt, 20),
    "ccd": (solve_ccd, 5),
    "scipy": (solve_scipy, 1),
}
AUTO = "auto"  # the closed form where the arm and the target kind have one, else lm
CLOSED_FORM = "closed_form"  # what IKResult.method says when the closed form answered,
GAUSS_NEWTON = "gauss_newton"  # and when auto's approach from the seed did (``armd.ik.nearest.approach``)
CLOSEST_IMPROVEMENT = 1e-3  # [m] a pose farther from q_ref must come this much nearer the target
COMFORT_RESTARTS = 10  # restarts within the comfortable range when the first answer is uncomfortable
COMFORT_SLACK = 1e-9  # [rad or m] how far outside its comfortable range a joint may be and still count as inside
PREFER_SEED, PREFER_KNOWN = "seed", "known"
BLOCKED_RESTARTS = 10  # attempts after the one whose solution collided: a free solution, if any, is found in them


def _distance(evaluation: Evaluation, q_ref: np.ndarray) -> float:
    """How far an evaluation's q lies from q_ref (joint space, Euclidean)."""
    return float(np.linalg.norm(evaluation.q - q_ref))


def preferred(candidate: Evaluation, incumbent: Evaluation, objective: Objective) -> bool:
    """Whether ``candidate`` should replace ``incumbent`` as the answer to a target no attempt met.

    The rule, in order:

    1. Position first. A pose within the position tolerance beats one outside it. Between two
       outside it, the nearer the target wins when it is nearer by more than a margin: the
       position tolerance, or CLOSEST_IMPROVEMENT (1 mm) when it is the one farther from q_ref
       (no wild angles for a millimetre).
    2. Then orientation: the smaller remaining angle wins when smaller by more than the rotation
       tolerance; then a plane constraint's: the smaller distance from the plane wins when smaller
       by more than the position tolerance.
    3. Then the pose nearer q_ref (the seed).

    So an orientation the arm cannot take never costs position when the position alone is
    reachable, and when it is not, the closest position wins and the orientation comes second.
    """
    tolerance = objective.position_tolerance
    met = candidate.position_error <= tolerance
    if met != (incumbent.position_error <= tolerance):
        return met
    nearer_ref = _distance(candidate, objective.q_ref) < _distance(incumbent, objective.q_ref)
    gain = incumbent.position_error - candidate.position_error
    if not met:
        closer_is_farther_from_ref = (gain > 0.0) != nearer_ref
        margin = CLOSEST_IMPROVEMENT if closer_is_farther_from_ref else tolerance
        if abs(gain) > margin:
            return gain > 0.0
    turn = incumbent.rotation_error - candidate.rotation_error
    if abs(turn) > objective.rotation_tolerance:
        return turn > 0.0
    toward_plane = incumbent.plane_error - candidate.plane_error
    if abs(toward_plane) > tolerance:
        return toward_plane > 0.0
    return nearer_ref


def finish(
    objective: Objective,
    first: Evaluation,
    best: Evaluation,
    local: LocalMethod,
    max_iterations: int,
    deadline: float,
    closest_only: bool = False,
) -> tuple[Evaluation, int, bool]:
    """The answer to a target no attempt met, from the first attempt's pose and the closest one.

    Attempts end early when they stall, so both are converged in full (the method's polish).
    A target with an orientation or a plane then also gets the prioritised stage (``armd.ik.priority``:
    the position met first, the orientation and the plane as close as they then go) from the seed and from
    both polished poses. ``preferred`` picks among all of them, the polished first attempt being
    the incumbent. ``closest_only`` (restarts agreed on the closest pose): that pose alone is polished.
    Returns the chosen evaluation, the iterations spent and whether the deadline cut in.
    """
    iterations = 0
    timed_out = False
    polished = []
    for candidate in (best,) if closest_only or best is first else (first, best):
        attempt = local(objective, candidate.q, max_iterations, deadline, polish=True)
        iterations += attempt.iterations
        timed_out |= attempt.timed_out
        polished.append(attempt.evaluation if attempt.evaluation.cost <= candidate.cost else candidate)
    candidates = list(polished)
    if objective.kind != POSITION or objective.plane is not None:
        # The position alone, converged from the polished first attempt: where an unreachable
        # position is closest, and the orientation can turn only in what that leaves free.
        closest = local(objective.position_only(), polished[0].q, max_iterations, deadline, polish=True)
        iterations += closest.iterations
        for start in (objective.q_ref, closest.evaluation.q, *(evaluation.q for evaluation in polished)):
            attempt = prioritise(objective, start, max_iterations, deadline)
            iterations += attempt.iterations
            timed_out |= attempt.timed_out
            candidates.append(attempt.evaluation)
    chosen = candidates[0]
    for candidate in candidates[1:]:
        if preferred(candidate, chosen, objective):
            chosen = candidate
    return chosen, iterations, timed_out


@dataclass
class Outcome:
    """The best pose over a sequence of attempts, and what it took; ``ends``: where the attempts that met
    no target ended (the free ones among them are a fall-back for an answer in contact)."""

    best: Evaluation
    iterations: int
    attempts: int
    timed_out: bool
    ends: tuple[Evaluation, ...] = ()


def run_attempts(
    objective: Objective,
    starts: Iterable[np.ndarray],
    local: LocalMethod,
    max_iterations: int,
    earlier: tuple[Evaluation, Evaluation] | None = None,
    agreeing: int = 0,
) -> Outcome:
    """Run ``local`` from each start in turn until one meets the tolerances; keep the best pose.

    The wall-clock cap (``time_limit`` of the objective's settings) is checked between attempts
    and inside them; it ends the sequence early and the outcome says so. ``earlier``: where
    earlier attempts (the batch's) left off, (the first attempt's pose, the closest pose), taken
    in as if ``starts`` continued them; by default the first of ``starts`` is the first attempt.
    ``agreeing`` (0: never): that many attempts ending as near the target as the closest one (within
    the position tolerance) end the sequence: restarts converging on the same closest approach.
    """
    deadline = time.perf_counter() + objective.settings.time_limit
    first, best = earlier or (None, None)
    ends: list[Evaluation] = []
    iterations = attempts = 0
    blocked_at: int | None = None  # the attempt whose solution collided (the constraints became active)
    distances: list[float] = []  # each attempt's end's position error, for ``agreeing``
    agreed = False
    timed_out = False
    for q0 in starts:
        if attempts and time.perf_counter() > deadline:
            timed_out = True
            break
        if blocked_at is not None and attempts - blocked_at >= BLOCKED_RESTARTS:
            break
        attempts += 1
        active = objective.rows
        attempt = admitted(objective, local(objective, q0, max_iterations, deadline), local, max_iterations, deadline)
        if objective.rows is not active:
            blocked_at = attempts
            if first is not None and best is not None:
                first, best = objective.evaluate(first.q), objective.evaluate(best.q)  # judged with the constraints now
        iterations += attempt.iterations
        timed_out = attempt.timed_out
        found = attempt.evaluation
        first = first or found
        if best is None or found.converged or found.cost < best.cost:
            best = found
        if found.converged or timed_out:
            break
        ends.append(found)
        distances.append(found.position_error)
        closest = min(distances) + objective.position_tolerance
        agreed = agreeing > 0 and sum(distance <= closest for distance in distances) >= agreeing
        if agreed:
            break
    if first is None or best is None:
        raise ValueError("starts: no start configuration given")
    if not best.converged and not timed_out:
        best, extra, timed_out = finish(objective, first, best, local, max_iterations, deadline, agreed)
        iterations += extra
    return Outcome(best, iterations, attempts, timed_out, tuple(ends))


def solve(
    model: KinematicModel,
    position: Any,
    rotation: Any = None,
    *,
    axis: Any = None,
    seed: Any = None,
    method: str = AUTO,
    constraints: Sequence[Inequality] = (),
    known: Sequence[np.ndarray] | None = None,
    **options: Any,
) -> IKResult:
    """Joint angles putting the tool at ``position`` [m], optionally with ``rotation`` or ``axis``.

    Args:
        model: the arm's kinematic model (its chain, limits, named poses and IK settings).
        position: target tool position (3,) in the base frame [m].
        rotation: target tool orientation, a 3×3 rotation matrix or (roll, pitch, yaw) [rad].
        axis: a direction (3,) in the base frame for the tool's approach axis (e.g. (0, 0, -1)).
        seed: start configuration (dof,), normally the current pose (clipped into the limits);
            default the rest pose. It is also q_ref, the pose preferred among several solutions.
        method: ``auto`` (default: the closed form where the arm and the target kind have one,
            see ``armd.ik.closed_form``; else Gauss–Newton straight from the seed, see
            ``armd.ik.nearest.approach``; else ``lm``), ``lm``, ``jt``, ``ccd`` or ``scipy``.
        constraints: extra inequalities c(q) ≥ 0 (``armd.ik.nearest.Inequality``, e.g. a clearance)
            the nearest-solution stage keeps satisfied.
        known: the known good poses (dof,) for ``prefer="known"``; default the model's (rest and
            the config's named poses).
        **options: any IKSettings field, overriding the model's settings for this call; among them
            ``prefer``: ``seed`` (default) or ``known`` (q_ref is the known good pose whose tool lies
            nearest the target, see ``reference``), and ``plane``: ``"arm"`` (elbow and wrist in the
            vertical plane through the base axis and the target), a plane ``{normal, point[, links]}``
            or six numbers (normal, point) in the base frame, or ``"none"`` (see ``armd.ik.plane``).

    Returns:
        IKResult; for a target it cannot meet the closest pose found, with ``success=False`` and the
        remaining errors: the position met if it can be, the orientation then as close as it
        goes (the rule is ``preferred``'s). ``uncomfortable`` names the joints outside their
        comfortable range when no comfortable answer as good was found (``comfortable``).

    Raises:
        IKInputError (a ValueError): naming the argument that is malformed (shape, NaN/inf, not a rotation, both
            rotation and axis, zero axis, unknown method or option).
    """
    check_method(method)
    target = make_target(position, rotation, axis)
    settings = make_settings(model.settings, options) if options else model.settings
    start = make_seed(seed, model.lower, model.upper, model.rest)
    return _result(model, solve_answer(model, target, settings, start, method, constraints, known))


def check_method(method: str) -> None:
    """IKInputError naming ``method`` unless it is ``auto`` or one of METHODS."""
    if method != AUTO and method not in METHODS:
        raise IKInputError("method", f"unknown {method!r}; expected one of {', '.join([AUTO, *METHODS])}")


def solve_answer(
    model: KinematicModel,
    target: Target,
    settings: IKSettings,
    start: np.ndarray,
    method: str,
    constraints: Sequence[Inequality],
    known: Sequence[np.ndarray] | None = None,
) -> Answer:
    """``solve``'s answer, as fields, to a target, settings, start (clipped) and method already checked: the
    work of ``solve`` without the checks and the IKResult, which a batch does once or not at all."""
    if settings.prefer == PREFER_KNOWN:
        start = reference(model, target.position, model.named if known is None else known)
    limits = model.limits(settings.limit_margin)
    reachable = not model.out_of_reach(target.position)
    if method == AUTO and reachable:
        answer = closed_form_answer(model, target, settings, start, limits, constraints)
        if answer is not None:
            return answer
    objective = _objective(model, target, settings, limits, start, constraints)
    if method == AUTO and reachable:
        found, spent = approach(objective, np.sqrt(model.distance_weights))
        if found is not None:
            found = nearest_from_starts(objective, found, model.distance_weights, constraints)
            if found.converged and feasible(found.q, constraints):  # else lm and its restarts decide
                return _answer(model, objective, constraints, found, spent, 0, GAUSS_NEWTON, False)
    auto = method == AUTO
    if auto:
        method = "lm"  # no closed form, no direct approach, or out of reach: lm and its restarts decide
    local, iteration_factor = METHODS[method]
    if local is solve_scipy:
        import_least_squares()  # before run_attempts starts the clock
    budget = settings.max_iterations * iteration_factor
    restarts, agreeing = model.restarts_for(target.position, settings.restarts)
    if not reachable:
        starts = model.starts_toward(start, target.position, restarts)
    elif auto and target.rotation is not None:  # a full pose: from the poses near it (``lm`` keeps its own order)
        starts = model.starts_near(start, target.position, target.rotation, restarts)
    else:
        starts = model.starts(start, restarts)
    outcome = run_attempts(objective, starts, local, budget, agreeing=agreeing)
    best = outcome.best
    if best.converged:
        if auto:  # the first attempt was LM's from q_ref: ``lm_start``'s, run to the end
            best = nearest_from_starts(objective, best, model.distance_weights, constraints, (held_start,))
        else:  # a method asked for by name slides from its own answer
            best = nearest(objective, best, model.distance_weights, constraints)
    restarts_made = outcome.attempts - 1
    return _answer(
        model, objective, constraints, best, outcome.iterations, restarts_made, method, outcome.timed_out, outcome.ends
    )


def reference(model: KinematicModel, position: np.ndarray, known: Sequence[np.ndarray]) -> np.ndarray:
    """The known good pose whose tool lies nearest ``position``: the reference of ``prefer="known"``.

    A target near a known pose most likely wants that pose's family of solutions (elbow up or
    down, the waist turned one way or the other), so the solve starts there and the nearest
    solution is taken to it. Poses of another length are skipped; none left: the rest pose.
    """
    poses = [np.clip(np.asarray(pose, dtype=float), model.lower, model.upper) for pose in known]
    poses = [pose for pose in poses if pose.shape == (model.dof,)] or [model.rest]
    tools = model.chain.fk(np.array(poses))[:, :3, 3]
    return poses[int(np.argmin(np.linalg.norm(tools - position, axis=1)))]


def _objective(
    model: KinematicModel,
    target: Target,
    settings: IKSettings,
    limits: JointLimits,
    start: np.ndarray,
    constraints: Sequence[Inequality],
) -> Objective:
    """The solve's objective: the target, the limits, q_ref = ``start``, the comfortable ranges, the plane
    (``settings.plane``, if any) and the constraints."""
    plane = None
    if settings.plane is not None:
        plane = plane_task(model.chain, settings.plane, model.joint_names, target.position)
    objective = Objective(model.chain, target, settings, limits, q_ref=start, comfort=model.comfort, plane=plane)
    objective.constraints = tuple(constraints)
    return objective


def closed_form_answer(
    model: KinematicModel,
    target: Target,
    settings: IKSettings,
    start: np.ndarray,
    limits: JointLimits,
    constraints: Sequence[Inequality],
) -> Answer | None:
    """The closed form's answer where the arm has one for the target's kind (``armd.ik.closed_form``), else None:
    the best branch within the comfortable ranges when one meets the target, else the best within the limits.
    All branches are enumerated, so a comfortable one is found if any exists.

    A full pose whose branches meet it exactly (no plane asked) is answered on floats (``exact_branch``:
    the FK check, the constraints, no Objective); the rest, and a branch that needs the polish, through
    ``best_branch``.
    """
    if model.closed_form is None:
        return None
    solutions = model.closed_form.solutions(target, start.tolist())
    if solutions is None:
        return None
    weights = model.distance_weights
    if target.kind == POSE and settings.plane is None and not (solutions.closest or solutions.family):
        passes = [box_of(limits)] if model.comfort is None else [box_of(model.comfort), box_of(limits)]
        check = PoseCheck(model.chain, target, settings)
        met = exact_branch(solutions.branches, passes, start, weights.tolist(), check, constraints)
        if met is None:
            return None
        if isinstance(met, Met):
            return Answer(met.q, True, met.position_error, met.rotation_error, 0, {"method": CLOSED_FORM})
    objective = _objective(model, target, settings, limits, start, constraints)
    branch = None
    if model.comfort is not None:
        branch = best_branch(objective.within(model.comfort), solutions, weights, constraints)
    if branch is None or not branch.converged:
        branch = best_branch(objective, solutions, weights, constraints)
    return None if branch is None else _answer(model, objective, constraints, branch, 0, 0, CLOSED_FORM, False)


def outside_comfort(comfort: JointLimits | None, q: np.ndarray) -> np.ndarray:
    """Which joints of q lie outside their comfortable range (none when the arm declares none)."""
    if comfort is None:
        return np.zeros(q.size, dtype=bool)
    return (q < comfort.lower - COMFORT_SLACK) | (q > comfort.upper + COMFORT_SLACK)


def comfortable(
    model: KinematicModel, objective: Objective, found: Evaluation, constraints: Sequence[Inequality]
) -> tuple[Evaluation, int]:
    """``found``, or a comfortable answer as good when ``found`` puts a joint outside its comfortable range.

    The comfortable range is then taken as the hard limits. For a solution ``found``: lm from
    ``found`` clipped into the range, the seed clipped, then COMFORT_RESTARTS starts spread over
    it; the first solution, slid to the one nearest q_ref within the range, replaces ``found``.
    For a target ``found`` does not meet: the closest pose within the range (``run_attempts``'
    end-game from ``found`` clipped), which replaces ``found`` unless ``found`` is nearer the
    target by more than CLOSEST_IMPROVEMENT: no weird angles for a millimetre. Returns the answer
    and the iterations spent.
    """
    comfort = model.comfort
    if comfort is None or not outside_comfort(comfort, found.q).any():
        return found, 0
    inside = objective.within(comfort)
    clip = partial(np.clip, a_min=comfort.lower, a_max=comfort.upper)
    budget = objective.settings.max_iterations
    if not found.converged:  # the closest pose within the range: one attempt and run_attempts' end-game
        closest = run_attempts(inside, [clip(found.q)], solve_lm, budget)
        better = closest.best.position_error <= found.position_error + CLOSEST_IMPROVEMENT
        return (closest.best if better and feasible(closest.best.q, constraints) else found), closest.iterations
    box = comfort.upper - comfort.lower
    spread = (
        comfort.lower + (model.random_start(index) - model.lower) / (model.upper - model.lower) * box
        for index in range(COMFORT_RESTARTS)
    )
    deadline = time.perf_counter() + objective.settings.time_limit
    spent = 0
    for start in itertools.chain((clip(found.q), clip(objective.q_ref)), spread):
        attempt = solve_lm(inside, start, budget, deadline)
        spent += attempt.iterations
        if attempt.evaluation.converged:
            candidate = nearest(inside, attempt.evaluation, model.distance_weights, constraints)
            if feasible(candidate.q, constraints):
                return candidate, spent
        if attempt.timed_out:
            break
    return found, spent


def _answer(
    model: KinematicModel,
    objective: Objective,
    constraints: Sequence[Inequality],
    found: Evaluation,
    iterations: int,
    restarts: int,
    method: str,
    timed_out: bool,
    ends: Sequence[Evaluation] = (),
) -> Answer:
    """The solve's answer, made comfortable where it can be (``comfortable``; the closed form's answer
    already is, see ``closed_form_answer``), then out of contact (``armd.ik.clearance.settle``, with the
    attempts' ``ends`` to fall back on), and why it fell short if a constraint kept it from the target
    (an answer in contact: the pair that binds there)."""
    chosen, spent = (found, 0) if method == CLOSED_FORM else comfortable(model, objective, found, constraints)
    best = settle(objective, chosen, ends)
    reason, pair = (None, None) if best.converged else blocking(best.q, objective.constraints)
    if not best.converged and reason is None and best is not chosen and violated(chosen.q, objective.constraints):
        reason, pair = blocking(chosen.q, objective.constraints)  # moved out of contact, then far from it
    outcome = {"restarts": restarts, "method": method, "timed_out": timed_out, "plane_error": float(best.plane_error),
               "reason": reason, "pair": pair}  # fmt: skip
    errors = float(best.position_error), float(best.rotation_error)
    return Answer(best.q, bool(best.converged), *errors, iterations + spent, outcome)


def _result(model: KinematicModel, answer: Answer) -> IKResult:
    """The IKResult of an answer, with its own copy of q; ``uncomfortable`` names the joints q puts outside
    their comfortable range (as ``outside_comfort``, on floats)."""
    q = answer.q
    uncomfortable: tuple[str, ...] = ()
    if model.comfort is not None:
        box = box_of(model.comfort)
        joints = zip(model.joint_names, q.tolist(), box.lower, box.upper, strict=True)
        slack = COMFORT_SLACK
        uncomfortable = tuple(name for name, x, low, high in joints if x < low - slack or x > high + slack)
    return IKResult(q.copy(), answer.success, answer.position_error, answer.rotation_error, answer.iterations,
                    uncomfortable=uncomfortable, **answer.outcome)  # fmt: skip
