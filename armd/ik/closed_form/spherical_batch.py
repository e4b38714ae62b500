"""The spherical-wrist closed form on a batch of full poses at once, on arrays: the same branches, the same choice.

``branches`` is ``SphericalWrist.branches`` (see ``armd.ik.closed_form.spherical``) with the
targets along the last array axis and the branches (yaw × elbow × wrist) in front of it: the same
products of complex numbers in the arm plane's and the wrist's frames. ``choose`` is
``choice.exact_branch`` for every row: per pass (the comfortable ranges, then the limits) the seed
when it meets its pose near the pass's nearest branch, then the branches nearest the seed first;
the first a row's FK check settles and the constraints accept answers it. The rows go through a
pass's candidates in rounds, the k-th candidate of every row still open at once, so each constraint
is evaluated batched (``values``) on the candidates that need it only; a pass takes only the rows
the passes before did not settle. Rows left open (a branch that
needs the polish, a wrist singularity, no branch that qualifies) are for the caller to solve one by one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armd.ik.clearance import violating_rows
from armd.ik.closed_form.choice import SEED_BAND
from armd.ik.closed_form.geometry import DEGENERATE, GEOMETRY_TOLERANCE, TURN
from armd.ik.closed_form.spherical import SphericalWrist
from armd.ik.nearest import SETTLED
from armd.ik.rotations import rotation_vectors
from armd.kinematics.chain import Chain
from armd.spec import IKSettings


def _turned_in(angle: np.ndarray) -> np.ndarray:
    """``geometry.turned_in`` on arrays: angles within a turn of (−π, π] turned into it."""
    return np.where(angle > np.pi, angle - TURN, np.where(angle <= -np.pi, angle + TURN, angle))


def branches(
    skeleton: SphericalWrist, positions: np.ndarray, rotations: np.ndarray, seeds: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every branch of N poses joint by joint (6, 8, N), which exist (8, N), and which rows meet a wrist
    singularity (N,) (their wrist angles are not ``branches``' there: those rows are the caller's to solve one
    by one). Joint by joint, so that each joint's limits apply to one long row of angles at a time."""
    to_plane = np.array(skeleton.to_plane).reshape(3, 3)
    in_plane = to_plane @ rotations  # (N, 3, 3)
    sx, sy, sz = (in_plane @ np.array(skeleton.sixth_in_tool)).T
    rx, ry, rz = (in_plane @ np.array(skeleton.reference_in_tool)).T
    x, y, height = (positions @ to_plane.T + in_plane @ np.array(skeleton.wrist_in_tool) - skeleton.base_in_plane).T
    reach = np.hypot(x, y)
    regular = reach > DEGENERATE
    yaw = np.where(regular, np.arctan2(y, x), seeds[:, 0])
    safe = np.where(regular, reach, 1.0)
    undo_yaw = np.where(regular, x / safe, np.cos(yaw)) - 1j * np.where(regular, y / safe, np.sin(yaw))
    side = np.array([1.0, -1.0])[:, None]  # (2, 1): facing the wrist centre, reaching over backwards
    q1 = np.stack([yaw, _turned_in(yaw + np.pi)])  # (2, N)
    u = side * ((sx + 1j * sy) * undo_yaw)
    v = side * ((rx + 1j * ry) * undo_yaw)
    point = side * reach - 1j * height - skeleton.shoulder
    links = skeleton.links
    cosine = (point.real**2 + point.imag**2 - links.lengths) / (2.0 * links.rho)
    arm_exists = np.abs(cosine) <= 1.0 + GEOMETRY_TOLERANCE
    bend = np.arccos(np.clip(cosine, -1.0, 1.0))
    phi = np.stack([bend - links.beta, -bend - links.beta], axis=1)  # (2, 2, N): yaw × elbow
    reached = links.first + np.exp(1j * phi) * links.second
    q2 = _turned_in(np.angle(point)[:, None] - np.angle(reached))
    q3 = skeleton.elbow_sign * _turned_in(phi)
    undo_pitch = np.exp(1j * (q2 + skeleton.elbow_sign * q3))
    pointing = (u.real[:, None] + 1j * sz) * undo_pitch
    wanted = (v.real[:, None] + 1j * rz) * undo_pitch
    q4, q5, q6, wrist_exists, singular = _wrist(
        skeleton,
        (pointing.real, np.broadcast_to(u.imag[:, None], pointing.shape), pointing.imag),
        (wanted.real, np.broadcast_to(v.imag[:, None], wanted.shape), wanted.imag),
    )
    shape = q4.shape  # (2, 2, 2, N): yaw × elbow × wrist
    arm = [np.broadcast_to(q[..., None, :], shape) for q in (q1[:, None], q2, q3)]
    found = np.stack([*arm, q4, q5, q6])  # (6, 2, 2, 2, N)
    exists = np.broadcast_to(arm_exists[:, None, None] & wrist_exists, shape)
    count = len(positions)
    return found.reshape(6, 8, count), exists.reshape(8, count), (singular & exists).reshape(8, count).any(axis=0)


def _wrist(skeleton: SphericalWrist, pointing: tuple, wanted: tuple) -> tuple:
    """``WristFrame.angles`` on arrays (2, 2, N) of the pointing and wanted vectors (x, y, z in the arm
    plane's coordinates): q4, q5, q6 and which exist (2, 2, 2, N), and which are singular (the seed's)."""
    frame = skeleton.wrist
    to_wrist = np.array(frame.to_wrist).reshape(3, 3)
    p1, p2, p3 = (sum(to_wrist[row, col] * pointing[col] for col in range(3)) for row in range(3))
    w1, w2, w3 = (sum(to_wrist[row, col] * wanted[col] for col in range(3)) for row in range(3))
    m2 = (frame.sixth_along_fifth - frame.gram * p1) / frame.across
    across_fourth = p2 * p2 + p3 * p3
    rest = across_fourth - m2 * m2
    exists = np.broadcast_to(rest >= -GEOMETRY_TOLERANCE * frame.across * frame.across, (2, *rest.shape))
    height = np.sqrt(np.maximum(rest, 0.0))
    m3 = np.stack([height, -height])  # (2, 2, 2, N), the wrist's two branches first
    z1, z2, z3 = frame.fifth_turn
    turn = z1 * p1 + z2 * m2 + z3 * m3
    q5 = np.angle(turn)
    q4 = np.angle((m2 - 1j * m3) * (p2 + 1j * p3))
    unit = turn / np.maximum(np.abs(turn), DEGENERATE)  # never that short where the wrist exists
    a, b, c = frame.sixth_turn
    q6 = np.angle((w1 - 1j * (p2 * w3 - p3 * w2)) * (a + b * unit.real + c * unit.imag))
    singular = (across_fourth < DEGENERATE * DEGENERATE) | (m2 * m2 + m3 * m3 < DEGENERATE * DEGENERATE)
    return tuple(np.moveaxis(array, 0, 2) for array in (q4, q5, q6, exists, singular))  # yaw × elbow × wrist


def into_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, seeds: np.ndarray):
    """``geometry.into_limits`` on arrays: q (dof, B, N) moved by whole turns into the limits (dof,) nearest
    the seeds (dof, N), clipped by at most GEOMETRY_TOLERANCE; and which branches can be (B, N).

    The turn nearest the seed is the answer when it is within the limits; else the next turn back
    toward them is (a range of at most two turns), or none is.
    """
    low, high = (lower - GEOMETRY_TOLERANCE)[:, None, None], (upper + GEOMETRY_TOLERANCE)[:, None, None]
    seeds = seeds[:, None, :]
    nearest = q + TURN * np.round((seeds - q) / TURN)
    nearest = np.where(nearest > high, nearest - TURN, nearest)
    nearest = np.where(nearest < low, nearest + TURN, nearest)
    inside = ((nearest >= low) & (nearest <= high)).all(axis=0)
    return np.clip(nearest, lower[:, None, None], upper[:, None, None]), inside


def _candidates(found, exists, limits, weights, seeds, seed_judged):
    """One pass's candidates per row, in the order ``exact_branch`` judges them: the seed (slot 0, where the
    nearest branch within ``limits`` (lower, upper) lies within SEED_BAND of it and no pass before judged it),
    then the branches within the limits, nearest the seed first.

    Takes the rows' branches (dof, B, n), which exist (B, n), their seeds (n, dof) and which seeds a pass
    before judged (n,). Returns the candidate configurations joint by joint (dof, B + 1, n), each row's slots
    in that order (n, B + 1), how many it has (n,), and which rows' seeds are judged in this pass (n,).
    """
    dof = found.shape[0]
    columns = np.ascontiguousarray(seeds.T)  # (dof, n)
    placed, fits = into_limits(found, *limits, columns)
    offset = placed - columns[:, None]
    squared = weights.dot((offset * offset).reshape(dof, -1)).reshape(fits.shape)
    distance = np.where(exists & fits, squared, np.inf).T  # (n, B)
    seed_slot = (distance.min(axis=1, initial=np.inf) <= SEED_BAND * SEED_BAND) & ~seed_judged
    keys = np.concatenate([np.where(seed_slot, -1.0, np.inf)[:, None], distance], axis=1)
    order = np.argsort(keys, axis=1, kind="stable")  # the candidates (finite keys) first
    available = np.isfinite(keys).sum(axis=1)
    return np.concatenate([columns[:, None], placed], axis=1), order, available, seed_slot


def choose(
    skeleton: SphericalWrist,
    chain: Chain,
    settings: IKSettings,
    passes: Sequence[tuple[np.ndarray, np.ndarray]],
    weights: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    seeds: np.ndarray,
    constraints: Sequence,
):
    """The chosen configuration per row (N, dof), which rows have one (N,), and their errors (N,), (N,):
    ``exact_branch``'s answer for each row (see the module doc); an open row's entries are unset.

    A pass's candidates are placed only for the rows that no pass before answered or left open."""
    count = len(positions)
    found, exists, singular = branches(skeleton, positions, rotations, seeds)
    chosen = np.zeros((count, found.shape[0])), np.zeros(count, dtype=bool), np.zeros(count), np.zeros(count)
    rows = np.flatnonzero(~singular)  # the rows that a later pass may still answer
    seed_judged = np.zeros(count, dtype=bool)
    for limits in passes:
        if not rows.size:
            break
        if rows.size == count:  # every row (the first pass, no singular row): the arrays as they are, not a copy
            subset = found, exists, limits, weights, seeds, seed_judged
        else:
            subset = found[:, :, rows], exists[:, rows], limits, weights, seeds[rows], seed_judged[rows]
        configurations, order, available, seed_slot = _candidates(*subset)
        seed_judged[rows] |= seed_slot
        rows = _judge(chain, settings, constraints, positions, rotations, rows, configurations, order, available,
                      chosen)  # fmt: skip
    return chosen


def _judge(chain, settings, constraints, positions, rotations, rows, configurations, order, available, chosen):
    """One pass's rounds: the k-th candidate of every row still open at once, the first that the FK check
    settles (a seed: meets) and the constraints accept written into ``chosen`` (q, answered, errors).
    Returns the rows whose candidates ran out (the next pass's); a row whose branch needs the polish is left open.
    """
    q, answered, position_error, rotation_error = chosen
    open_rows = np.flatnonzero(available > 0)  # into ``rows``
    ran_out = [np.flatnonzero(available == 0)]
    rank = 0
    while open_rows.size:
        slots = order[open_rows, rank]
        trial = configurations[:, slots, open_rows].T
        target_rows = rows[open_rows]
        missed_position, missed_rotation = errors(chain, trial, positions[target_rows], rotations[target_rows])
        seed = slots == 0
        met = (missed_position <= settings.position_tolerance) & (missed_rotation <= settings.rotation_tolerance)
        settled = (missed_position <= SETTLED * settings.position_tolerance) & (
            missed_rotation <= SETTLED * settings.rotation_tolerance
        )
        # A seed that misses its pose is passed over; a branch that needs the polish leaves the row open.
        checked = np.where(seed, met, settled)
        accepted = checked.copy()
        if constraints and checked.any():
            accepted[checked] = ~violating_rows(trial[checked], constraints)
        done = target_rows[accepted]
        q[done], answered[done] = trial[accepted], True
        position_error[done], rotation_error[done] = missed_position[accepted], missed_rotation[accepted]
        rank += 1
        going_on = ~accepted & (seed | settled)
        ran_out.append(open_rows[going_on & (available[open_rows] == rank)])
        open_rows = open_rows[going_on & (available[open_rows] > rank)]
    return rows[np.sort(np.concatenate(ran_out))]


def errors(chain: Chain, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray):
    """Position [m] and rotation [rad] errors (N,), (N,) of configurations q (N, dof) against the poses
    (the tool's frames alone, ``UnrolledChain.frames``: no Jacobian)."""
    tool = chain.unrolled.frames(q)[-1]  # (3, 4, N): [R | p] of each configuration's tool
    position_error = np.linalg.norm(positions - tool[:, 3].T, axis=1)
    _, rotation_error = rotation_vectors(rotations @ tool[:, :3].transpose(2, 1, 0))
    return position_error, rotation_error
