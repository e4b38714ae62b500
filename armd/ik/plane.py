"""The plane constraint: chosen joint origins kept in a plane, a task term with its Jacobian.

For a plane through p0 with unit normal n and the origins p_i(q) of the chosen joints, each point
adds one row to the task residual of ``armd.ik.objective``:

    e_i(q) = −n·(p_i(q) − p0)   [m], weighted like the position (position_weight),
    ∂e_i/∂q = −nᵀ J_i(q),       J_i the linear Jacobian of the point p_i:

column j of J_i is a_j × (p_i − p_j) for a revolute joint j before i (a_j its world axis, p_j its
origin), a_j for a prismatic joint j up to i, and zero otherwise (a joint does not move its own
origin by turning). The plane is met when every |n·(p_i − p0)| is within the position tolerance.

``plane: arm`` is the vertical plane through the base axis and the target: n = a_0 × (t − p_0)
normalised, through p_0 (the first joint's axis a_0 and origin p_0, which no joint moves). It keeps
a WidowX-style arm from rotating wildly: elbow and wrist stay in the plane the waist aims at the
target. A target on the base axis lies in every such plane: then there is none to keep.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armd.ik.target import IKInputError
from armd.kinematics.chain import Chain
from armd.spec import PlaneSpec

AXIS_DISTANCE = 1e-9  # [m] a target this close to the base axis defines no vertical plane


def arm_points(dof: int) -> tuple[int, ...]:
    """The joints whose origins ``plane: arm`` keeps in the plane: from the third (the elbow) to the
    one before the last (the wrist; the last itself on a 4-DOF arm), e.g. the wx250s' elbow,
    forearm_roll and wrist_angle, the OpenMANIPULATOR-X's joint3 and joint4."""
    return tuple(range(2, min(max(dof - 1, 4), dof)))


def chosen_points(plane: PlaneSpec, joint_names: Sequence[str]) -> tuple[int, ...]:
    """The joint indices the plane constrains: its ``links`` by name, else ``arm_points``."""
    if not plane.links:
        return arm_points(len(joint_names))
    unknown = [name for name in plane.links if name not in joint_names]
    if unknown:
        raise IKInputError("plane", f"unknown link {unknown[0]!r}; expected joint names: {', '.join(joint_names)}")
    return tuple(joint_names.index(name) for name in plane.links)


class PlaneTask:
    """The plane rows of the residual for one target: see the module's equation."""

    def __init__(self, chain: Chain, normal: np.ndarray, point: np.ndarray, points: tuple[int, ...]) -> None:
        self.chain = chain
        self.normal = normal
        self.point = point
        self.points = points
        self._revolute = chain.revolute.tolist()

    def rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The signed distances n·(p_i − p0) (m,) [m] and their gradients nᵀ J_i, (m, dof).

        Written on floats (a few points of a short chain: NumPy's per-call cost would be most of it).
        """
        frames = self.chain.unrolled.axes_and_origins(q)
        nx, ny, nz = self.normal.tolist()
        px, py, pz = self.point.tolist()
        # n·(a_j × (p_i − p_j)) = (p_i − p_j)·(n × a_j) for a revolute joint, n·a_j for a prismatic one
        crossed = [(ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax) for ax, ay, az, *_ in frames]
        along = [nx * ax + ny * ay + nz * az for ax, ay, az, *_ in frames]
        distances, gradients = [], []
        for i in self.points:
            ox, oy, oz = frames[i][3:]
            distances.append(nx * (ox - px) + ny * (oy - py) + nz * (oz - pz))
            row = []
            for j, (frame, (cx, cy, cz), revolute) in enumerate(zip(frames, crossed, self._revolute, strict=True)):
                if revolute:
                    jx, jy, jz = frame[3:]
                    row.append(cx * (ox - jx) + cy * (oy - jy) + cz * (oz - jz) if j < i else 0.0)
                else:
                    row.append(along[j] if j <= i else 0.0)
            gradients.append(row)
        return np.array(distances), np.array(gradients).reshape(len(self.points), len(frames))


def plane_task(chain: Chain, plane: PlaneSpec, joint_names: Sequence[str], target: np.ndarray) -> PlaneTask | None:
    """The PlaneTask of ``plane`` for a target position (None: ``plane: arm`` with the target on the base axis)."""
    points = chosen_points(plane, joint_names)
    if plane.normal is not None:
        return PlaneTask(chain, np.asarray(plane.normal, dtype=float), np.asarray(plane.point, dtype=float), points)
    pose = chain.pose(np.zeros((1, chain.dof)))
    axis, base = pose.joint_axes[0, 0], pose.joint_origins[0, 0]
    normal = np.cross(axis, target - base)
    length = float(np.linalg.norm(normal))
    if length < AXIS_DISTANCE:
        return None
    return PlaneTask(chain, normal / length, base, points)
