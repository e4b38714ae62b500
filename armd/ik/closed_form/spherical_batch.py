"""The spherical-wrist closed form on a batch of full poses at once, on arrays: the same branches, the same choice.

``branches`` is ``SphericalWrist.branches`` (see ``armd.ik.closed_form.spherical``) with the
targets along the last array axis and the branches (yaw × elbow × wrist) in front of it: the same
products of complex numbers in the arm plane's and the wrist's frames. ``choose`` is
``choice.exact_branch`` for every row: per pass (the comfortable ranges, then the limits) the seed
when it meets its pose near the pass's nearest branch, then the branches nearest the seed first;
the first a row's FK check settles and the constraints accept answers it. The rows go through their
candidates in rounds, the k-th candidate of every row still open at once, so each constraint is
evaluated batched (``values``) on the candidates that need it only. Rows left open (a branch that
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
    """Every branch (N, 8, 6) of N poses, which exist (N, 8), and which rows meet a wrist singularity (N,)
    (their wrist angles are not ``branches``' there: those rows are the caller's to solve one by one)."""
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
    found = np.stack([*arm, q4, q5, q6], axis=-1)  # (2, 2, 2, N, 6)
    exists = arm_exists[:, None, None] & wrist_exists
    count = len(positions)
    return (
        np.moveaxis(found, 3, 0).reshape(count, 8, 6),
        np.moveaxis(np.broadcast_to(exists, shape), 3, 0).reshape(count, 8),
        (singular & exists).reshape(8, count).any(axis=0),
    )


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
    """``geometry.into_limits`` on arrays: q (N, B, dof) moved by whole turns into the limits nearest
    the seeds (N, dof), clipped by at most GEOMETRY_TOLERANCE; and which branches can be (N, B).

    The turn nearest the seed is the answer when it is within the limits; else the next turn back
    toward them is (a range of at most two turns), or none is.
    """
    seeds = seeds[:, None, :]
    nearest = q + TURN * np.round((seeds - q) / TURN)
    nearest = np.where(nearest > upper + GEOMETRY_TOLERANCE, nearest - TURN, nearest)
    nearest = np.where(nearest < lower - GEOMETRY_TOLERANCE, nearest + TURN, nearest)
    inside = (nearest >= lower - GEOMETRY_TOLERANCE) & (nearest <= upper + GEOMETRY_TOLERANCE)
    return np.clip(nearest, lower, upper), inside.all(axis=-1)


def _candidates(found, exists, passes, weights, seeds):
    """Each row's candidates in the order ``exact_branch`` judges them: per pass the seed (slot 0, where
    the pass's nearest branch lies within SEED_BAND of it and no pass before judged it), then its branches
    within the pass's limits, nearest the seed first. Returns the candidate configurations (N, S, dof),
    each row's slots in that order (N, S), how many it has (N,), and which slots are seeds (S,)."""
    count, width = len(found), found.shape[1] + 1
    blocks, orders, valid = [], [], []
    seed_judged = np.zeros(count, dtype=bool)
    for index, (lower, upper) in enumerate(passes):
        placed, fits = into_limits(found, lower, upper, seeds)
        offset = placed - seeds[:, None]
        distance = np.where(exists & fits, np.einsum("nbi,i,nbi->nb", offset, weights, offset), np.inf)
        seed_slot = (distance.min(axis=1) <= SEED_BAND * SEED_BAND) & ~seed_judged
        seed_judged |= seed_slot
        keys = np.concatenate([np.where(seed_slot, -1.0, np.inf)[:, None], distance], axis=1)
        order = np.argsort(keys, axis=1, kind="stable")
        blocks.append(np.concatenate([seeds[:, None], placed], axis=1))
        orders.append(order + index * width)
        valid.append(np.isfinite(np.take_along_axis(keys, order, axis=1)))
    order, valid_slots = np.concatenate(orders, axis=1), np.concatenate(valid, axis=1)
    packed = np.argsort(~valid_slots, axis=1, kind="stable")  # the valid slots first, in order
    is_seed = np.zeros(len(passes) * width, dtype=bool)
    is_seed[::width] = True
    return np.concatenate(blocks, axis=1), np.take_along_axis(order, packed, axis=1), valid_slots.sum(axis=1), is_seed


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
    ``exact_branch``'s answer for each row (see the module doc); an open row's entries are unset."""
    count = len(positions)
    found, exists, singular = branches(skeleton, positions, rotations, seeds)
    configurations, order, available, is_seed = _candidates(found, exists, passes, weights, seeds)
    q = np.zeros((count, found.shape[2]))
    position_error, rotation_error = np.zeros(count), np.zeros(count)
    answered = np.zeros(count, dtype=bool)
    open_rows = np.flatnonzero(~singular & (available > 0))
    rank = 0
    while open_rows.size:
        slots = order[open_rows, rank]
        trial = configurations[open_rows, slots]
        missed_position, missed_rotation = errors(chain, trial, positions[open_rows], rotations[open_rows])
        seed = is_seed[slots]
        met = (missed_position <= settings.position_tolerance) & (missed_rotation <= settings.rotation_tolerance)
        settled = (missed_position <= SETTLED * settings.position_tolerance) & (
            missed_rotation <= SETTLED * settings.rotation_tolerance
        )
        # A seed that misses its pose is passed over; a branch that needs the polish leaves the row open.
        checked = np.where(seed, met, settled)
        accepted = checked.copy()
        if constraints and checked.any():
            accepted[checked] = ~violating_rows(trial[checked], constraints)
        done = open_rows[accepted]
        q[done], answered[done] = trial[accepted], True
        position_error[done], rotation_error[done] = missed_position[accepted], missed_rotation[accepted]
        rank += 1
        keep = ~accepted & (seed | settled) & (available[open_rows] > rank)
        open_rows = open_rows[keep]
    return q, answered, position_error, rotation_error


def errors(chain: Chain, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray):
    """Position [m] and rotation [rad] errors (N,), (N,) of configurations q (N, dof) against the poses."""
    reached_rotation, reached_position, _ = chain.unrolled.pose_and_jacobian_batch(q)
    position_error = np.linalg.norm(positions - reached_position, axis=1)
    _, rotation_error = rotation_vectors(rotations @ np.swapaxes(reached_rotation, 1, 2))
    return position_error, rotation_error
