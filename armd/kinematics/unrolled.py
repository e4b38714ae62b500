"""Forward kinematics and Jacobian written out entry by entry: the IK's inner loops.

For a single configuration NumPy's per-call overhead (about a microsecond per operation on 3×3
arrays) costs several times the arithmetic, so this walks the chain on plain floats instead. The
very same code runs on a batch with one NumPy array (N,) per matrix entry ("structure of
arrays"), which avoids stacks of tiny 3×3 products and is several times faster than them too.
The constant parts are folded in advance, and the common joint kinds take short cuts: a revolute
joint about a coordinate axis whose origin has no rotation (nearly every arm's URDF) changes only
two columns of the running rotation (12 products instead of 27 for a 3×3 product), and an origin
offset along one axis moves the position by one column (3 products instead of 9).

One configuration's frames alone (the collision check's hot path) go further: the same walk is
traced once into straight-line Python (``traced``), the loop over the joints and every product
with a constant zero gone, for a finite configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property

import numpy as np

from armd.kinematics.frame_columns import FrameColumns
from armd.kinematics.traced import written_out

Columns = list[tuple[float, float, float, float, float, float]]  # per joint; arrays (N,) for a batch
_EXACT = 0.0  # constant rotations and axes are matched exactly: a short cut must not change a result


def _matrix9(m: np.ndarray) -> tuple[float, ...]:
    """A 3×3 matrix as nine floats, row by row."""
    return tuple(float(v) for v in np.asarray(m, dtype=float).ravel())


def _product(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    """The product of two 3×3 matrices given as nine floats each, row by row."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = b
    return (
        a00 * b00 + a01 * b10 + a02 * b20,
        a00 * b01 + a01 * b11 + a02 * b21,
        a00 * b02 + a01 * b12 + a02 * b22,
        a10 * b00 + a11 * b10 + a12 * b20,
        a10 * b01 + a11 * b11 + a12 * b21,
        a10 * b02 + a11 * b12 + a12 * b22,
        a20 * b00 + a21 * b10 + a22 * b20,
        a20 * b01 + a21 * b11 + a22 * b21,
        a20 * b02 + a21 * b12 + a22 * b22,
    )


class UnrolledChain:
    """The chain folded for entry-wise evaluation: per joint, its constant origin and its motion kind.

    Args:
        base_rotation, base_position: the base frame in the world.
        origins: (dof, 4, 4) constant joint origins; axes: (dof, 3) unit axes; revolute: (dof,) bool.
        tool_rotation, tool_position: the tool frame in the last joint's frame.
    """

    def __init__(self, base_rotation, base_position, origins, axes, revolute, tool_rotation, tool_position) -> None:
        self._base_rotation = _matrix9(base_rotation)
        self._base_position = tuple(float(v) for v in base_position)
        self._steps = []
        for origin, axis, is_revolute in zip(origins, axes, revolute, strict=True):
            rotation = origin[:3, :3]
            constant = None if np.allclose(rotation, np.eye(3), rtol=0, atol=_EXACT) else _matrix9(rotation)
            coordinate, sign = -1, 1.0
            nonzero = np.flatnonzero(axis)
            if is_revolute and nonzero.size == 1 and abs(axis[nonzero[0]]) == 1.0:
                coordinate, sign = int(nonzero[0]), float(axis[nonzero[0]])
            kind = ("x", "y", "z")[coordinate] if coordinate >= 0 else ("axis" if is_revolute else "slide")
            shift = np.flatnonzero(origin[:3, 3])
            along = int(shift[0]) if shift.size == 1 else -1  # the offset runs along one axis: one column moves p
            self._steps.append(
                (kind, constant, tuple(float(v) for v in origin[:3, 3]), along, tuple(float(v) for v in axis), sign)
            )
        self._tool_rotation = (
            None if np.allclose(tool_rotation, np.eye(3), rtol=0, atol=_EXACT) else _matrix9(tool_rotation)
        )
        self._tool_position = tuple(float(v) for v in tool_position)
        self._columns = FrameColumns(
            self._base_rotation, self._base_position, self._steps, self._tool_rotation, self._tool_position
        )

    def pose_and_columns(self, q: np.ndarray) -> tuple[tuple[float, ...], tuple[float, float, float], Columns]:
        """Tool rotation (nine floats, row by row), tool position, and the Jacobian's columns of q (dof,).

        Each column is (linear x, y, z, angular x, y, z): [z_i × (p_tool − o_i); z_i] for a revolute
        joint, [z_i; 0] for a prismatic one.
        """
        return self._walk(q.tolist(), math.sin, math.cos)

    def frames(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """World frames [R | p] of the base, each joint (after its motion) and the tool for a batch q (N, dof).

        Shape (dof + 2, 3, 4, N): the batch runs last, so each matrix entry is one row over the
        configurations (what the collision kernels consume). One configuration (N = 1, the collision
        check's hot path) walks on floats; a batch walks on column blocks (``FrameColumns``), into
        ``out`` (dof + 2, 4, 3, N) if given: the frames are then a view of it.
        """
        if q.shape[0] == 1 and out is None and math.isfinite(sum(row := q[0].tolist())):
            one = self.frame_entries(row)  # (the written-out walk is for finite floats: NaN and ±inf take the blocks)
            return np.array(one).reshape(len(one), 3, 4, 1)
        return self._columns.columns(q, out).transpose(0, 2, 1, 3)

    def frame_entries(self, q: list[float]) -> list[tuple[float, ...]]:
        """``frames`` of one finite configuration (dof floats) as plain floats: per frame its 12 entries, row by
        row (the walk written out once for this chain, ``traced``)."""
        return self._written_frames(q)

    @cached_property
    def _written_frames(self) -> Callable[[list[float]], list[tuple[float, ...]]]:
        """``_frames`` on floats written out, on the first call (most chains never take one configuration's frames)."""
        return written_out(self._frames, len(self._steps))

    def _frames(self, values, sin, cos) -> list[tuple]:
        """Every frame's 12 entries (see ``frames``) walked on ``values``: floats, arrays (N,) or traced values."""
        recorded: list[tuple] = []
        self._walk(values, sin, cos, recorded, jacobian=False)
        return recorded

    def pose_and_jacobian_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool rotations (N, 3, 3), positions (N, 3) and Jacobians (N, 6, dof) of a batch q (N, dof)."""
        count = q.shape[0]
        rotation, position, columns = self._walk(list(q.T), np.sin, np.cos)
        rotations = np.empty((3, 3, count))
        for index, entry in enumerate(rotation):
            rotations[index // 3, index % 3] = entry  # an entry may still be a constant float
        positions = np.empty((3, count))
        for index, entry in enumerate(position):
            positions[index] = entry
        jacobians = np.empty((6, len(columns), count))
        for joint, column in enumerate(columns):
            for row, entry in enumerate(column):
                jacobians[row, joint] = entry
        return rotations.transpose(2, 0, 1), positions.T, jacobians.transpose(2, 0, 1)

    def axes_and_origins(self, q: np.ndarray) -> list[tuple[float, float, float, float, float, float]]:
        """Per joint of q (dof,), its world axis and origin: (ax, ay, az, ox, oy, oz); a prismatic
        joint's origin after its own slide, as ``Chain.pose`` gives it."""
        joints: list[tuple] = []
        self._joints(q.tolist(), math.sin, math.cos, joints=joints)
        return [(zx, zy, zz, *origin) for zx, zy, zz, origin, _ in joints]

    def _walk(self, values, sin, cos, frames=None, jacobian=True):
        """The layered walk on floats or on arrays (the arithmetic is the same): see pose_and_columns.

        ``frames``: if given, each frame's [R | p] is appended to it as 12 entries, row by row (see ``frames``).
        ``jacobian``: False leaves the Jacobian's columns out (empty), for the frames alone.
        """
        joints: list[tuple] = []
        (r00, r01, r02, r10, r11, r12, r20, r21, r22), (px, py, pz) = self._joints(
            values, sin, cos, frames, joints if jacobian else None
        )
        tx, ty, tz = self._tool_position
        px, py, pz = (
            px + r00 * tx + r01 * ty + r02 * tz,
            py + r10 * tx + r11 * ty + r12 * tz,
            pz + r20 * tx + r21 * ty + r22 * tz,
        )
        columns = []
        for zx, zy, zz, origin, slide in joints:
            if slide:
                zero = 0.0 * zx
                columns.append((zx, zy, zz, zero, zero, zero))
                continue
            lx, ly, lz = px - origin[0], py - origin[1], pz - origin[2]
            columns.append((zy * lz - zz * ly, zz * lx - zx * lz, zx * ly - zy * lx, zx, zy, zz))
        if self._tool_rotation is not None:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _product(
                (r00, r01, r02, r10, r11, r12, r20, r21, r22), self._tool_rotation
            )
        if frames is not None:
            frames.append((r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz))
        return (r00, r01, r02, r10, r11, r12, r20, r21, r22), (px, py, pz), columns

    def _joints(self, values, sin, cos, frames=None, joints=None):
        """The walk up to the last joint's frame: its rotation (nine entries) and position. Per joint
        (axis x, y, z, origin, whether it slides) goes to ``joints`` and the base's and each joint's
        frame to ``frames``, each if given (see ``_walk``)."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._base_rotation
        px, py, pz = self._base_position
        if frames is not None:
            frames.append((r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz))
        for (kind, constant, offset, along, axis, sign), value in zip(self._steps, values, strict=True):
            ox, oy, oz = offset
            # New objects, never in-place: for a batch the arrays are kept as the joint origins.
            if along == 0:
                px, py, pz = px + r00 * ox, py + r10 * ox, pz + r20 * ox
            elif along == 1:
                px, py, pz = px + r01 * oy, py + r11 * oy, pz + r21 * oy
            elif along == 2:
                px, py, pz = px + r02 * oz, py + r12 * oz, pz + r22 * oz
            else:
                px = px + r00 * ox + r01 * oy + r02 * oz
                py = py + r10 * ox + r11 * oy + r12 * oz
                pz = pz + r20 * ox + r21 * oy + r22 * oz
            if constant is not None:
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = _product(
                    (r00, r01, r02, r10, r11, r12, r20, r21, r22), constant
                )
            if kind == "slide":
                ax, ay, az = axis
                zx, zy, zz = (
                    r00 * ax + r01 * ay + r02 * az,
                    r10 * ax + r11 * ay + r12 * az,
                    r20 * ax + r21 * ay + r22 * az,
                )
                px, py, pz = px + zx * value, py + zy * value, pz + zz * value
                if joints is not None:
                    joints.append((zx, zy, zz, (px, py, pz), True))
                if frames is not None:
                    frames.append((r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz))
                continue
            s, c = sign * sin(value), cos(value)
            if kind == "x":  # R·Rx: columns 1 and 2 turn
                zx, zy, zz = sign * r00, sign * r10, sign * r20
                r01, r02 = c * r01 + s * r02, c * r02 - s * r01
                r11, r12 = c * r11 + s * r12, c * r12 - s * r11
                r21, r22 = c * r21 + s * r22, c * r22 - s * r21
            elif kind == "y":  # R·Ry: columns 2 and 0 turn
                zx, zy, zz = sign * r01, sign * r11, sign * r21
                r00, r02 = c * r00 - s * r02, s * r00 + c * r02
                r10, r12 = c * r10 - s * r12, s * r10 + c * r12
                r20, r22 = c * r20 - s * r22, s * r20 + c * r22
            elif kind == "z":  # R·Rz: columns 0 and 1 turn
                zx, zy, zz = sign * r02, sign * r12, sign * r22
                r00, r01 = c * r00 + s * r01, c * r01 - s * r00
                r10, r11 = c * r10 + s * r11, c * r11 - s * r10
                r20, r21 = c * r20 + s * r21, c * r21 - s * r20
            else:  # any axis: R·(I + sin K + (1 − cos) K²) (Rodrigues)
                ax, ay, az = axis
                zx, zy, zz = (
                    r00 * ax + r01 * ay + r02 * az,
                    r10 * ax + r11 * ay + r12 * az,
                    r20 * ax + r21 * ay + r22 * az,
                )
                v = 1.0 - c
                motion = (
                    c + v * ax * ax, v * ax * ay - s * az, v * ax * az + s * ay,
                    v * ax * ay + s * az, c + v * ay * ay, v * ay * az - s * ax,
                    v * ax * az - s * ay, v * ay * az + s * ax, c + v * az * az,
                )
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = _product(
                    (r00, r01, r02, r10, r11, r12, r20, r21, r22), motion
                )
            if joints is not None:
                joints.append((zx, zy, zz, (px, py, pz), False))
            if frames is not None:
                frames.append((r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz))
        return (r00, r01, r02, r10, r11, r12, r20, r21, r22), (px, py, pz)

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool rotation (3, 3), position (3,) and geometric Jacobian (6, dof), linear rows first."""
        rotation, position, columns = self.pose_and_columns(q)
        return np.array(rotation).reshape(3, 3), np.array(position), np.array(columns).T.copy()
