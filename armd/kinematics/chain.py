"""Forward kinematics and the geometric Jacobian of a serial chain, vectorised over a batch.

The chain is layered from the base outward, as URDF composes it:

    T_tool(q) = T_base · Π_i [ C_i · M_i(q_i) ] · T_tool_origin

where C_i is joint i's constant origin and M_i its motion: a rotation by q_i about the unit axis
a_i (Rodrigues: R = I + sin q K + (1 − cos q) K², K = [a_i]×) or a translation q_i·a_i.

For speed the constant parts are folded in advance. With C_i = (Rc, pc), joint i contributes

    p ← p + R · (pc + q_i · Rc a_i)          (the second term only for prismatic joints)
    R ← R · (Rc + sin q_i · Rc K + (1 − cos q_i) · Rc K²)

so each step is one small matrix product per joint, and the three 3×3 coefficient matrices of
every joint are stacked, making the local rotations of all joints one product for the whole batch.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from armd.kinematics.transforms import transform
from armd.kinematics.unrolled import UnrolledChain
from armd.spec import ArmSpec


def _skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix [v]× with [v]× w = v × w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class ChainPose:
    """Tool pose and joint frames of a batch: rotation (N,3,3), position (N,3), joint axes and origins (N,dof,3)."""

    rotation: np.ndarray
    position: np.ndarray
    joint_axes: np.ndarray
    joint_origins: np.ndarray


class Chain:
    """The kinematic chain of an ArmSpec: FK of every frame and the geometric Jacobian."""

    def __init__(self, spec: ArmSpec) -> None:
        base = transform(spec.base_origin.xyz, spec.base_origin.rpy)
        self.dof = spec.dof
        self._base_rotation = base[:3, :3].copy()
        self._base_position = base[:3, 3].copy()
        rotation_terms = np.zeros((self.dof, 3, 9))
        self._origin_offsets = np.zeros((self.dof, 3))
        self._slide = np.zeros((self.dof, 3))
        self._axes = np.zeros((self.dof, 3))
        self.revolute = np.array([j.type == "revolute" for j in spec.joints])
        origins = np.zeros((self.dof, 4, 4))
        for i, joint in enumerate(spec.joints):
            origin = origins[i] = transform(joint.origin.xyz, joint.origin.rpy)
            rc = origin[:3, :3]
            axis = np.asarray(joint.axis, dtype=float)
            axis = axis / np.linalg.norm(axis)
            self._axes[i] = axis
            self._origin_offsets[i] = origin[:3, 3]
            rotation_terms[i, 0] = rc.ravel()
            if self.revolute[i]:
                k = _skew(axis)
                rotation_terms[i, 1] = (rc @ k).ravel()
                rotation_terms[i, 2] = (rc @ k @ k).ravel()
            else:
                self._slide[i] = rc @ axis
        self._rotation_terms = rotation_terms
        tool = transform(spec.tool.origin.xyz, spec.tool.origin.rpy)
        self._tool_rotation = tool[:3, :3].copy()
        self._tool_position = tool[:3, 3].copy()
        self.approach = np.asarray(spec.tool.approach, dtype=float)
        self.approach = self.approach / np.linalg.norm(self.approach)
        self.unrolled = UnrolledChain(
            self._base_rotation, self._base_position, origins, self._axes, self.revolute,
            self._tool_rotation, self._tool_position,
        )

    def _local_rotations(self, q: np.ndarray) -> np.ndarray:
        """Rc_i · M_i(q_i) for every joint of every configuration: shape (N, dof, 3, 3).

        A prismatic joint's sin and cos terms are zero matrices, so one formula serves both types.
        """
        coefficients = np.stack([np.ones_like(q), np.sin(q), 1.0 - np.cos(q)], axis=-1)
        local = np.einsum("nik,ikj->nij", coefficients, self._rotation_terms)
        return local.reshape(q.shape[0], self.dof, 3, 3)

    def _walk(self, q: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield the world rotation (N,3,3) and origin (N,3) of the base, then of each joint frame."""
        n = q.shape[0]
        local = self._local_rotations(q)
        offsets = self._origin_offsets[None, :, :] + q[:, :, None] * self._slide[None, :, :]
        rotation = np.broadcast_to(self._base_rotation, (n, 3, 3))
        position = np.broadcast_to(self._base_position, (n, 3))
        yield rotation, position
        for i in range(self.dof):
            position = position + np.einsum("nij,nj->ni", rotation, offsets[:, i])
            rotation = rotation @ local[:, i]
            yield rotation, position

    def _tool(self, rotation: np.ndarray, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tool frame from the last joint's frame."""
        return rotation @ self._tool_rotation, position + rotation @ self._tool_position

    def pose(self, q: np.ndarray) -> ChainPose:
        """Layered FK of a batch q (N, dof): tool pose, and every joint's world axis and origin."""
        n = q.shape[0]
        axes = np.empty((n, self.dof, 3))
        origins = np.empty((n, self.dof, 3))
        walk = self._walk(q)
        rotation, position = next(walk)
        for i, (rotation, position) in enumerate(walk):
            axes[:, i] = rotation @ self._axes[i]
            origins[:, i] = position
        return ChainPose(*self._tool(rotation, position), axes, origins)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool poses (N, 4, 4) in the base frame for a batch q (N, dof)."""
        pose = self.pose(q)
        return _homogeneous(pose.rotation, pose.position)

    def joint_frames(self, q: np.ndarray) -> np.ndarray:
        """World frames of the base, every joint (after its motion) and the tool: (N, dof + 2, 4, 4)."""
        frames = [_homogeneous(r, p) for r, p in self._walk(q)]
        frames.append(_homogeneous(*self._tool(*_split(frames[-1]))))
        return np.stack(frames, axis=1)

    def jacobian_of(self, pose: ChainPose) -> np.ndarray:
        """Geometric Jacobian (N, 6, dof), linear rows first, from a pose already computed.

        Revolute column: [z_i × (p_tool − o_i); z_i]; prismatic column: [z_i; 0].
        """
        lever = pose.position[:, None, :] - pose.joint_origins
        linear = np.where(self.revolute[None, :, None], np.cross(pose.joint_axes, lever), pose.joint_axes)
        angular = np.where(self.revolute[None, :, None], pose.joint_axes, 0.0)
        return np.concatenate([linear, angular], axis=2).transpose(0, 2, 1)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (N, 6, dof) in the base frame for a batch q (N, dof)."""
        return self.jacobian_of(self.pose(q))

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool rotation (3,3), position (3,) and Jacobian (6, dof) of one configuration q (dof,).

        The same layered FK as ``pose``, on scalars (``UnrolledChain``): the IK calls it in its inner
        loop, where the batch path's broadcasting costs several times the arithmetic.
        """
        return self.unrolled.pose_and_jacobian(q)


def _homogeneous(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Stack (N,3,3) rotations and (N,3) positions into (N,4,4) transforms."""
    out = np.zeros((*rotation.shape[:-2], 4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = position
    out[..., 3, 3] = 1.0
    return out


def _split(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (N,3,3) and position (N,3) of (N,4,4) transforms."""
    return frames[..., :3, :3], frames[..., :3, 3]
