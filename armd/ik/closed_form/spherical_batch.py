"""The spherical-wrist closed form on a batch of full poses at once, on numpy arrays (N, ...).

The same arithmetic as ``SphericalWrist.branches`` (see ``armd.ik.closed_form.spherical``) with one
array axis over the targets and one over the 8 branches, and the same choice as
``armd.ik.closed_form.choice`` for a batch without constraints: each branch moved into the limits
by whole turns nearest the seed (or dropped), the nearest the seed (weighted) taken, FK confirming
it; a seed that meets its pose, near the nearest branch, kept as it is (``choice.at_seed``). Rows
left without an answer (out of reach, outside the limits, a branch that would need polishing) are
for the caller to solve one by one.
"""

from __future__ import annotations

import numpy as np

from armd.ik.closed_form.choice import SEED_BAND
from armd.ik.closed_form.geometry import DEGENERATE, GEOMETRY_TOLERANCE, TURN
from armd.ik.closed_form.spherical import SphericalWrist
from armd.ik.rotations import rotation_vectors
from armd.kinematics.chain import Chain
from armd.spec import IKSettings

SETTLED = 1e-2  # a branch is taken as it is when both errors are within this fraction of the tolerances


def _turned_back(axis: np.ndarray, angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rot(axis, angle)ᵀ v for vectors v (..., 3) and angles (...) (Rodrigues, turning by −angle)."""
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    across = np.cross(np.broadcast_to(axis, v.shape), v)
    return v * c - across * s + axis * ((v @ axis)[..., None] * (1.0 - c))


def _turn_angles(axis: np.ndarray, start: np.ndarray, end: np.ndarray, default: np.ndarray) -> np.ndarray:
    """``geometry.turn_angle`` on arrays (..., 3): the angle about ``axis`` turning start toward end."""
    start = start - np.einsum("...i,i->...", start, axis)[..., None] * axis
    end = end - np.einsum("...i,i->...", end, axis)[..., None] * axis
    sine = np.einsum("...i,i->...", np.cross(start, end), axis)
    angle = np.arctan2(sine, np.einsum("...i,...i->...", start, end))
    degenerate = (np.einsum("...i,...i->...", start, start) < DEGENERATE**2) | (
        np.einsum("...i,...i->...", end, end) < DEGENERATE**2
    )
    return np.where(degenerate, default, angle)


def branches(skeleton: SphericalWrist, positions: np.ndarray, rotations: np.ndarray, seeds: np.ndarray):
    """Every branch (N, 8, 6) of N poses, and which exist (N, 8): yaw × elbow × wrist, as ``branches``."""
    plane = skeleton.plane
    axes = np.array(skeleton.axes)
    a1, a2, _, a4, a5, a6 = axes
    base, forward = np.array(plane.base), np.array(plane.forward)
    total = rotations @ skeleton.tool_rotation.T  # R R₀ᵀ
    offset = positions + rotations @ np.array(skeleton.wrist_in_tool) - base
    x, y, height = offset @ forward, offset @ a2, offset @ a1
    reach = np.hypot(x, y)
    yaw = np.where(reach > DEGENERATE, np.arctan2(y, x), seeds[:, 0])
    q1 = np.stack([yaw, yaw + np.pi], axis=1)  # (N, 2): facing the wrist centre, reaching over backwards
    target = np.stack([reach, -reach], axis=1) - 1j * height[:, None] - skeleton.shoulder
    links = skeleton.links
    first, second = links.first, links.second
    cosine = (np.abs(target) ** 2 - links.lengths) / (2.0 * links.rho)
    bend = np.arccos(np.clip(cosine, -1.0, 1.0))
    phi = np.stack([bend, -bend], axis=2) - links.beta  # (N, 2, 2): yaw × elbow
    reached = first + np.exp(1j * phi) * second
    q2 = np.angle(target)[:, :, None] - np.angle(reached)
    q3 = skeleton.elbow_sign * phi
    arm_exists = np.broadcast_to((np.abs(cosine) <= 1.0 + GEOMETRY_TOLERANCE)[:, :, None], phi.shape)
    q1 = np.broadcast_to(q1[:, :, None], phi.shape)
    # The wrist: Q = (E₁E₂E₃)ᵀ R R₀ᵀ = E₄E₅E₆ for each of the 4 arm branches, applied to a6 and the reference.
    reference = np.array(skeleton.roll_reference)
    pitch = q2 + skeleton.elbow_sign * q3

    def undone(v: np.ndarray) -> np.ndarray:
        """Q v (N, 2, 2, 3) for one vector v."""
        yawed = _turned_back(a1, q1[:, :, 0], np.broadcast_to((total @ v)[:, None], (len(total), 2, 3)))
        return _turned_back(a2, pitch, np.broadcast_to(yawed[:, :, None], (*pitch.shape, 3)))

    pointing, wanted = undone(a6), undone(reference)
    normal = np.cross(a4, a5)
    gram, sixth = float(a4 @ a5), float(a5 @ a6)
    along = pointing @ a4
    determinant = 1.0 - gram * gram
    alpha = (along - gram * sixth) / determinant
    beta = (sixth - gram * along) / determinant
    squared = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * gram) / float(normal @ normal)
    gamma = np.sqrt(np.maximum(squared, 0.0))
    signs = np.array([1.0, -1.0])
    middle = (alpha[..., None, None] * a4 + beta[..., None, None] * a5) + (gamma[..., None] * signs)[
        ..., None
    ] * normal  # (N, 2, 2, 2, 3)
    pointing = np.broadcast_to(pointing[..., None, :], middle.shape)
    shape = middle.shape[:-1]
    seed = seeds[:, :, None, None, None]  # singular joints take the seed's value, as ``branches``
    q4 = _turn_angles(a4, middle, pointing, seed[:, 3])
    q5 = _turn_angles(a5, a6, middle, seed[:, 4])
    wanted = np.broadcast_to(wanted[..., None, :], middle.shape)
    turned = _turned_back(a5, q5, _turned_back(a4, q4, wanted))
    q6 = _turn_angles(a6, reference, turned, seed[:, 5])
    exists = arm_exists[..., None] & (squared >= -GEOMETRY_TOLERANCE)[..., None]
    # A wrist exactly at its singularity (γ = 0) has one branch, not two: the copy stays as a twin.
    exists = np.broadcast_to(exists, shape)
    stacked = [np.broadcast_to(q[..., None], shape) for q in (q1, q2, q3)] + [q4, q5, q6]
    count = len(positions)
    return np.stack(stacked, axis=-1).reshape(count, 8, 6), exists.reshape(count, 8)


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


def solve_poses(
    skeleton: SphericalWrist,
    chain: Chain,
    settings: IKSettings,
    limits: tuple[np.ndarray, np.ndarray],
    weights: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    seeds: np.ndarray,
):
    """The chosen branch per row (N, dof), which rows have one (N,), and their errors (N,), (N,)."""
    lower, upper = limits
    found, exists = branches(skeleton, positions, rotations, seeds)
    placed, fits = into_limits(found, lower, upper, seeds)
    offset = placed - seeds[:, None]
    distance = np.where(exists & fits, np.einsum("nbi,i,nbi->nb", offset, weights, offset), np.inf)
    rows = np.arange(len(placed))
    chosen = np.argmin(distance, axis=1)
    q, nearest = placed[rows, chosen], distance[rows, chosen]
    position_error, rotation_error = errors(chain, q, positions, rotations)
    # As ``choice.at_seed``: a seed near the nearest branch that meets its pose is kept as it is.
    near = np.flatnonzero(nearest <= SEED_BAND * SEED_BAND)
    seed_position, seed_rotation = errors(chain, seeds[near], positions[near], rotations[near])
    kept = near[(seed_position <= settings.position_tolerance) & (seed_rotation <= settings.rotation_tolerance)]
    met = (seed_position <= settings.position_tolerance) & (seed_rotation <= settings.rotation_tolerance)
    q[kept], position_error[kept], rotation_error[kept] = seeds[kept], seed_position[met], seed_rotation[met]
    settled = (position_error <= SETTLED * settings.position_tolerance) & (
        rotation_error <= SETTLED * settings.rotation_tolerance
    )
    answered = np.isfinite(nearest) & settled
    answered[kept] = True
    return q, answered, position_error, rotation_error


def errors(chain: Chain, q: np.ndarray, positions: np.ndarray, rotations: np.ndarray):
    """Position [m] and rotation [rad] errors (N,), (N,) of configurations q (N, dof) against the poses."""
    reached_rotation, reached_position, _ = chain.unrolled.pose_and_jacobian_batch(q)
    position_error = np.linalg.norm(positions - reached_position, axis=1)
    _, rotation_error = rotation_vectors(rotations @ np.swapaxes(reached_rotation, 1, 2))
    return position_error, rotation_error
