"""Every planned motion is checked for collisions before its first setpoint (a conservative continuous check).

The trajectory is checked as if sampled at a time step small enough that no point of any collision
shape travels more than ``RESOLUTION`` between two samples (a coarse pass clears the intervals far
from contact, see ``check_trajectory``): with R_j the reach of joint j over the shapes it moves
(``CollisionModel.travel_bounds``) and v_j the fastest joint j moves in this motion (a joint
profile's own peak, ``peak_speeds``; else its velocity limit, which no planned motion exceeds),
Σ R_j v_j dt ≤ RESOLUTION. Between two samples that keep the margin
the signed distance of any pair can drop by at most RESOLUTION, so with the default 5 mm margin a
motion that passes never touches. A motion that starts in collision (the arm was put there by hand)
is allowed only while its clearance never decreases, until it is free, and stays free after that.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Protocol

import numpy as np

from armd.collision.model import CollisionModel
from armd.errors import CollisionError

if TYPE_CHECKING:
    from armd.arm import Arm

RESOLUTION = 0.002  # the most any shape point moves between two checked samples [m]
MAX_SAMPLES = 200_000  # a motion that needs more fine samples than this is refused as too long to check
NON_DECREASING = 1e-12  # [m] clearance may wobble by this much and still count as not decreasing
COARSE = 25  # a first pass samples every COARSE-th time; only the intervals it cannot clear are refined
CHUNK = 2000  # fine samples evaluated per batch (a motion that starts free stops at its first contact)


class Trajectory(Protocol):
    """What is checked: a motion's duration [s] and its setpoints in time (profiles and lines are such)."""

    @property
    def duration(self) -> float: ...

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...


_models: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def collision_model(arm: Arm) -> CollisionModel:
    """The arm's collision model (built once per arm, with the config's obstacles)."""
    model = _models.get(arm)
    if model is None:
        model = _models[arm] = CollisionModel(arm.spec)
    return model


def sample_times(duration: float, speed: float, resolution: float = RESOLUTION) -> np.ndarray:
    """Times [s] along a motion of ``duration`` close enough that no shape point, moving at most
    ``speed`` [m/s], moves more than ``resolution`` between two."""
    count = int(min(np.ceil(duration * speed / resolution), MAX_SAMPLES)) + 1
    return np.linspace(0.0, duration, max(count, 2))


def joint_speeds(arm: Arm, trajectory: Trajectory) -> np.ndarray:
    """The fastest each joint moves along ``trajectory`` (dof,) [rad/s or m/s]: its own peak where it
    knows it (a joint profile), else the joints' velocity limits, which no planned motion exceeds."""
    peak_speeds = getattr(trajectory, "peak_speeds", None)
    if peak_speeds is not None:
        return np.asarray(peak_speeds(), dtype=float)
    return np.array([j.limits.velocity for j in arm.spec.joints])


def _configurations(trajectory: Trajectory, times: np.ndarray) -> np.ndarray:
    """The trajectory's setpoints at ``times`` (M, dof): all at once where it can (``positions``), else one by one."""
    positions = getattr(trajectory, "positions", None)
    if positions is not None:
        return positions(times)
    return np.array([trajectory.sample(t)[0] for t in times]).reshape(len(times), -1)


def _coarse_pass(model: CollisionModel, speeds: np.ndarray, coarse: np.ndarray, q: np.ndarray) -> tuple:
    """The coarse samples' clearance (K,) and which coarse intervals (K−1,) are as safe as if sampled finely.

    Between two samples Δt apart a pair's distance falls by at most its pair speed · Δt below the
    smaller end, so an interval whose ends keep margin + speed · Δt − RESOLUTION for every pair
    needs no finer look (see ``CollisionModel.pair_speeds``). One evaluation, exact up to the
    largest such cutoff, answers both: a sample's clearance above the cutoff may be a lower bound
    of it, but one above zero, which is all ``_first_refused`` asks of a free sample.
    """
    allowance = model.pair_speeds(speeds) * (coarse[1] - coarse[0]) - RESOLUTION
    distances = model.distances(q, cutoff=model.margin + float(allowance.max(initial=0.0)))
    lowest = np.minimum(distances[:-1], distances[1:]) - model.margin
    return distances.min(axis=1) - model.margin, np.all(lowest >= allowance, axis=1)


def check_trajectory(arm: Arm, trajectory: Trajectory, kind: str, model: CollisionModel | None = None) -> None:
    """Raise CollisionError if the trajectory comes closer than the margin anywhere (see the module doc).

    ``model``: the arm's collision model to check with (default: with the config's obstacles).
    """
    model = collision_model(arm) if model is None else model
    if not model.pairs:
        return
    speeds = joint_speeds(arm, trajectory)
    speed = float(model.travel_bounds() @ speeds)
    coarse = sample_times(trajectory.duration, speed, RESOLUTION * COARSE)
    fine_count = sample_times(trajectory.duration, speed).size
    if fine_count > MAX_SAMPLES:
        raise CollisionError(f"{kind}: the motion is too long to check for collisions; nothing moved", {})
    coarse_clearance, cleared = _coarse_pass(model, speeds, coarse, _configurations(trajectory, coarse))
    step = trajectory.duration / (fine_count - 1)
    unclear = np.flatnonzero(~cleared)
    times, values = [coarse], [coarse_clearance]
    pending = [np.arange(coarse[k] + step, coarse[k + 1], step) for k in unclear] if step > 0 else []
    fine = np.concatenate(pending) if pending else np.zeros(0)
    for begin in range(0, len(fine), CHUNK):
        chunk = fine[begin : begin + CHUNK]
        value = model.clearance(_configurations(trajectory, chunk)).value
        times.append(chunk)
        values.append(value)
        if coarse_clearance[0] >= 0.0 and value.min() < 0.0:
            break
    all_times = np.concatenate(times)
    order = np.argsort(all_times, kind="stable")
    bad = _first_refused(np.concatenate(values)[order])
    if bad is None:
        return
    when = float(all_times[order][bad])
    q = _configurations(trajectory, np.array([when]))
    clearance = model.clearance(q)
    pair = model.pairs[int(clearance.pair[0])]
    depth = -float(clearance.value[0]) * 1000.0
    raise CollisionError(
        f"{kind}: the motion would collide: {pair[0]} with {pair[1]} ({depth:.1f} mm inside the "
        f"{model.margin * 1000:g} mm margin) at t = {when:.2f} s; nothing moved",
        {"pair": list(pair), "time": when, "q": [float(x) for x in q[0]], "clearance": float(clearance.value[0])},
    )


def _first_refused(clearance: np.ndarray) -> int | None:
    """The first sample a motion may not reach: below the margin, unless it only climbs out from its start."""
    free = clearance >= 0.0
    if free.all():
        return None
    if free[0]:
        return int(np.argmin(free))
    exit_index = int(np.argmax(free)) if free.any() else len(clearance)
    falling = np.flatnonzero(np.diff(clearance[: exit_index + 1]) < -NON_DECREASING)
    if falling.size:
        return int(falling[0]) + 1
    later = np.flatnonzero(~free[exit_index:])
    return None if not later.size else exit_index + int(later[0])
