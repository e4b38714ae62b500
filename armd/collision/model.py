"""The arm's collision model: which shape pairs are checked, and the clearance of configurations.

Bodies are the base (shapes in the base frame), one link per joint (in that joint's frame, after
its motion), the tool (in the tool frame; the gripper's shapes ride there too) and the keep-out
obstacles (in the base frame). Checked pairs: every two bodies of the arm that are not neighbours
in the chain, every moving body against every obstacle, the floor and the workspace bounds; minus
the config's ``collision.allow`` list. The base never moves, so it is not checked against the
environment it stands in.

Clearance d(q) = the least signed distance over the checked pairs − ``collision.margin``: ≥ 0 is
free. Its gradient comes from the distance Jacobian of the closest pair: with witness points
w_a, w_b and the unit normal n from b to a, ∂d/∂q = nᵀ (J_a(w_a) − J_b(w_b)), J the point Jacobian.
That is exact while the pair is apart; for overlapping boxes it holds the separating axis fixed
(exact for a face axis, first-order for an edge-cross-edge axis), and crossing segment cores, whose
distance is flat, have a zero gradient.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from armd.collision.layout import GROUPS, BoxShape, Buffers, Segment, ShapeLayout
from armd.collision.single import SingleLayout
from armd.kinematics.chain import Chain
from armd.kinematics.transforms import rpy_to_matrix
from armd.spec import ArmSpec, BoxSpec, CapsuleSpec, ObstacleSpec, Shape, SphereSpec

FLOOR = "floor"
CHUNK = 2048  # configurations evaluated together: per-call overhead spread thin, the arrays still in the cache
ONE_BY_ONE = 8  # batches up to this size run one configuration at a time on floats (``SingleLayout``)
BOUNDS = "bounds"


@dataclass(frozen=True)
class Clearance:
    """Clearance of a batch: d(q) [m] (N,) and, for each, the index of the closest pair into ``pairs``."""

    value: np.ndarray
    pair: np.ndarray


def shape_extent(shape: Shape) -> float:
    """The farthest any point of a shape lies from its body frame's origin [m]."""
    if isinstance(shape, CapsuleSpec):
        return max(float(np.linalg.norm(shape.start)), float(np.linalg.norm(shape.end))) + shape.radius
    if isinstance(shape, SphereSpec):
        return float(np.linalg.norm(shape.center)) + shape.radius
    return float(np.linalg.norm(shape.origin.xyz)) + 0.5 * float(np.linalg.norm(shape.size))


def base_bottom(spec: ArmSpec) -> float:
    """The default floor height: the lowest point of the base's shapes (0 without any) [m]."""
    lows = []
    for shape in spec.collision.shapes.get(spec.base, ()):
        if isinstance(shape, CapsuleSpec):
            lows.append(min(shape.start[2], shape.end[2]) - shape.radius)
        elif isinstance(shape, SphereSpec):
            lows.append(shape.center[2] - shape.radius)
        else:
            rotation = rpy_to_matrix(*shape.origin.rpy)
            lows.append(shape.origin.xyz[2] - 0.5 * float(np.abs(rotation[2]) @ np.asarray(shape.size)))
    return min(lows, default=0.0)


def _finite(q: list[float]) -> bool:
    """Whether every joint value is finite: the floats' path needs it (NaN or ±inf: the batch's NaN answer)."""
    return math.isfinite(sum(q))


class _Shapes:
    """Shapes of all bodies as arrays: segment cores (capsules, spheres) and boxes, each with its body."""

    def __init__(self) -> None:
        self.segments: list[Segment] = []
        self.boxes: list[BoxShape] = []

    def add(self, shape: Shape, body: int) -> tuple[str, int]:
        """Add one shape of ``body``; returns its kind (``segment`` or ``box``) and index among that kind."""
        if isinstance(shape, BoxSpec):
            self.boxes.append(BoxShape(
                np.asarray(shape.origin.xyz, float), rpy_to_matrix(*shape.origin.rpy),
                0.5 * np.asarray(shape.size, float), body,
            ))  # fmt: skip
            return "box", len(self.boxes) - 1
        if isinstance(shape, SphereSpec):
            center = np.asarray(shape.center, float)
            self.segments.append(Segment(center, center, shape.radius, body))
        else:
            start, end = np.asarray(shape.start, float), np.asarray(shape.end, float)
            self.segments.append(Segment(start, end, shape.radius, body))
        return "segment", len(self.segments) - 1


class CollisionModel:
    """Checked pairs and batched clearance of one arm (with its workspace and a set of obstacles)."""

    def __init__(self, spec: ArmSpec, obstacles: tuple[ObstacleSpec, ...] | None = None) -> None:
        self.spec = spec
        self.chain = Chain(spec)
        self.margin = spec.collision.margin
        self.obstacles = tuple(spec.workspace.keep_out if obstacles is None else obstacles)
        self.z_min = spec.workspace.z_min if spec.workspace.z_min is not None else base_bottom(spec)
        arm_bodies = [spec.base, *spec.joint_names, spec.tool.name]
        self.body_names = (*arm_bodies, *(o.name for o in self.obstacles))
        self._frame = np.array([-1, *range(1, spec.dof + 2), *([-1] * len(self.obstacles))])
        self._axes = np.array([np.asarray(j.axis, float) / np.linalg.norm(j.axis) for j in spec.joints])
        shapes = _Shapes()
        placed: dict[int, list[tuple[str, int]]] = {}
        for body, name in enumerate(arm_bodies):
            placed[body] = [shapes.add(s, body) for s in spec.collision.shapes.get(name, ())]
        for offset, obstacle in enumerate(self.obstacles):
            placed[len(arm_bodies) + offset] = [shapes.add(obstacle.shape, len(arm_bodies) + offset)]
        allowed = {frozenset(pair) for pair in spec.collision.allow}
        moving = range(1, len(arm_bodies))
        body_pairs = [(a, b) for a, b in combinations(range(len(arm_bodies)), 2) if b - a > 1]
        body_pairs += [(a, b) for b in range(len(arm_bodies), len(self.body_names)) for a in moving]
        body_pairs = [
            (a, b) for a, b in body_pairs
            if placed[a] and placed[b] and frozenset((self.body_names[a], self.body_names[b])) not in allowed
        ]
        self._planes = self._environment_planes()
        plane_names = sorted({name for name, _, _ in self._planes})
        plane_pairs = [
            (a, name) for name in plane_names for a in moving
            if placed[a] and frozenset((self.body_names[a], name)) not in allowed
        ]
        self.pairs: tuple[tuple[str, str], ...] = (
            *((self.body_names[a], self.body_names[b]) for a, b in body_pairs),
            *((self.body_names[a], name) for a, name in plane_pairs),
        )
        groups = self._shape_pairs(placed, body_pairs, plane_pairs)
        planes = [(normal, offset) for _, normal, offset in self._planes]
        base = self.chain.unrolled.frames(np.zeros((1, spec.dof)))[0, :, :, 0]
        self.layout = ShapeLayout(shapes.segments, shapes.boxes, self._frame, groups, planes, base)
        self._single = SingleLayout(self.layout, self.chain.unrolled.frame_entries([0.0] * spec.dof)[0])
        self._owner = self.layout.owner.tolist()  # each column's checked pair, as plain ints for one configuration
        self._frame_entries = self.chain.unrolled.frame_entries  # one configuration's frames on floats
        self._reach = self._link_reach()
        self._pair_reach = self._pair_reaches()
        self._buffers = threading.local()  # the batch path's arrays, one set per thread (``_batch_buffers``)
        self._order = np.argsort(self.layout.owner, kind="stable")
        self._starts = np.searchsorted(self.layout.owner[self._order], np.arange(len(self.pairs)))

    def with_obstacles(self, obstacles: tuple[ObstacleSpec, ...]) -> CollisionModel:
        """The same arm and workspace with another set of keep-out obstacles (config's plus run-time ones)."""
        return CollisionModel(self.spec, obstacles)

    def _environment_planes(self) -> list[tuple[str, np.ndarray, float]]:
        """The half-spaces a moving body must stay in: above the floor, inside the bounds."""
        planes = [(FLOOR, np.array([0.0, 0.0, 1.0]), self.z_min)]
        bounds = self.spec.workspace.bounds
        if bounds is not None:
            low, high = bounds
            for axis in range(3):
                unit = np.eye(3)[axis]
                planes += [(BOUNDS, unit, low[axis]), (BOUNDS, -unit, -high[axis])]
        return planes

    def _shape_pairs(self, placed: dict, body_pairs: list, plane_pairs: list) -> dict[str, np.ndarray]:
        """Index arrays per kernel: (shape a, shape b or plane, checked pair) rows."""
        groups: dict[str, list[tuple[int, int, int]]] = {key: [] for key in GROUPS}
        for index, (a, b) in enumerate(body_pairs):
            for kind_a, i in placed[a]:
                for kind_b, j in placed[b]:
                    if kind_a == kind_b:
                        groups["ss" if kind_a == "segment" else "bb"].append((i, j, index))
                    else:
                        segment, box = (i, j) if kind_a == "segment" else (j, i)
                        groups["sb"].append((segment, box, index))
        first_plane_pair = len(body_pairs)
        for offset, (a, name) in enumerate(plane_pairs):
            for k, (plane_name, _, _) in enumerate(self._planes):
                if plane_name != name:
                    continue
                for kind, i in placed[a]:
                    groups["sp" if kind == "segment" else "bp"].append((i, k, first_plane_pair + offset))
        return {key: np.array(rows, dtype=int).reshape(-1, 3) for key, rows in groups.items()}

    # -- geometry of a batch ---------------------------------------------------------------------

    def _world(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The chain's frames (F, 3, 4, N) and every shape point in the world (3, K, N) at q (N, dof)."""
        frames = self.chain.unrolled.frames(q)
        return frames, self.layout.world(frames)

    def _batch_buffers(self) -> Buffers:
        """This thread's arrays for the batch path: reused call after call, chunk after chunk (see ``Buffers``)."""
        found = getattr(self._buffers, "buffers", None)
        if found is None:
            found = self._buffers.buffers = Buffers()
        return found

    def _shape_distances(self, q: np.ndarray, cutoff: float | None = None) -> Iterator[tuple[slice, np.ndarray]]:
        """Every shape pair's signed distance (columns, n) chunk by chunk of CHUNK configurations (see ShapeLayout),
        each with its slice of q; a chunk's array is valid until the next one, or the thread's next batch."""
        buffers = self._batch_buffers()
        for begin in range(0, q.shape[0], CHUNK):
            chunk = q[begin : begin + CHUNK]
            columns = buffers.get("frames", (self.spec.dof + 2, 4, 3, chunk.shape[0]))
            frames = self.chain.unrolled.frames(chunk, out=columns)
            world = self.layout.world(frames, buffers)
            yield slice(begin, begin + world.shape[-1]), self.layout.distances(world, cutoff, buffers)

    # -- public queries ---------------------------------------------------------------------------

    def distances(self, q: np.ndarray, cutoff: float = np.inf) -> np.ndarray:
        """Signed distance [m] of every checked pair (N, P) at a batch of configurations q (N, dof).

        Exact up to ``cutoff`` [m]; a pair farther apart may get a lower bound above the cutoff instead.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if not self.pairs:
            return np.zeros((q.shape[0], 0))
        if q.shape[0] <= ONE_BY_ONE:
            distance = np.array([self._one_distances(row, cutoff) for row in q.tolist()]).reshape(q.shape[0], -1)
            return np.minimum.reduceat(distance[:, self._order], self._starts, axis=1)
        out = np.empty((q.shape[0], len(self.pairs)))
        for rows, distance in self._shape_distances(q, cutoff):
            out[rows] = np.minimum.reduceat(distance[self._order], self._starts, axis=0).T
        return out

    def clearance(self, q: np.ndarray) -> Clearance:
        """d(q) = least signed distance − margin (N,) and the closest pair's index, for q (N, dof)."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2:  # (atleast_2d alone costs a streamed check's configuration about a microsecond)
            q = np.atleast_2d(q)
        if not self.pairs:
            return Clearance(np.full(q.shape[0], np.inf), np.full(q.shape[0], -1))
        if q.shape[0] <= ONE_BY_ONE:
            values, pairs = zip(*map(self._one_clearance, q.tolist()), strict=True) if len(q) else ((), ())
            return Clearance(np.array(values), np.array(pairs))
        value, pair = np.empty(q.shape[0]), np.empty(q.shape[0], dtype=int)
        for rows, distance in self._shape_distances(q):
            least = distance.min(axis=0)  # a reduction over rows, and then the first column at it: argmin's
            closest = np.argmin(distance, axis=0) if np.isnan(least).any() else np.argmax(distance == least, axis=0)
            value[rows] = least - self.margin
            pair[rows] = self.layout.owner[closest]
        return Clearance(value, pair)

    def _one_clearance(self, q: list[float]) -> tuple[float, int]:
        """d(q) of one configuration (dof floats) and its closest pair, on floats where it can."""
        found = self._single.clearance(self._frame_entries(q)) if _finite(q) else None
        if found is None:
            distance = self._one_batched(q, None)
            closest = int(np.argmin(distance))
            found = float(distance[closest]), closest
        return found[0] - self.margin, self._owner[found[1]]

    def _one_distances(self, q: list[float], cutoff: float) -> list[float] | np.ndarray:
        """Each column's signed distance at one configuration (dof,), exact up to ``cutoff`` (floats where it can)."""
        found = self._single.distances(self._frame_entries(q), cutoff) if _finite(q) else None
        return self._one_batched(q, cutoff) if found is None else found

    def _one_batched(self, q: list[float], cutoff: float | None) -> np.ndarray:
        """Every column's signed distance (columns,) at one configuration by the batched kernels (see ShapeLayout)."""
        _, distance = next(self._shape_distances(np.array([q]), cutoff))
        return distance[:, 0].copy()  # out of the reused buffer

    def clearance_gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d(q) (N,), its gradient ∂d/∂q (N, dof) and the closest pair (N,), for q (N, dof) or (dof,)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        if not self.pairs:
            return np.full(n, np.inf), np.zeros((n, self.spec.dof)), np.full(n, -1)
        layout = self.layout
        if n == 1 and _finite(q[0].tolist()):  # the closest pair from the floats' broad phase, the contact batched
            entries = self._frame_entries(q[0].tolist())
            frames = np.array(entries).reshape(len(entries), 3, 4, 1)
            world = layout.world(frames)
            found = self._single.clearance(entries)
            closest = np.argmin(layout.distances(world), axis=0) if found is None else np.array([found[1]])
        else:
            frames, world = self._world(q)
            closest = np.argmin(layout.distances(world), axis=0)
        contact = layout.exact(world, closest, np.arange(n))
        velocity_a = self._point_jacobian(frames, contact.point_a, layout.side_a[closest])
        velocity_b = self._point_jacobian(frames, contact.point_b, layout.side_b[closest])
        gradient = np.einsum("ni,nij->nj", contact.normal, velocity_a - velocity_b)
        return contact.distance - self.margin, gradient, layout.owner[closest]

    def _point_jacobian(self, frames: np.ndarray, point: np.ndarray, body: np.ndarray) -> np.ndarray:
        """∂point/∂q (N, 3, dof) of a point (N, 3) fixed to ``body`` (N,) (−1 or static: zero); frames (F, 3, 4, N)."""
        joints = frames[1:-1]  # each joint's frame after its motion: its axis is fixed there
        axes = np.einsum("jabn,jb->nja", joints[:, :, :3], self._axes)
        origins = joints[:, :, 3].transpose(2, 0, 1)
        revolute = self.chain.revolute
        columns = np.where(revolute[None, :, None], np.cross(axes, point[:, None, :] - origins), axes)
        frame = np.where(body >= 0, self._frame[body], -1)
        moved = np.arange(self.spec.dof)[None, :] < frame[:, None]  # joint j moves frames j + 1 and beyond
        return np.where(moved[:, None, :], columns.transpose(0, 2, 1), 0.0)

    def reach(self) -> np.ndarray:
        """R (dof, bodies): joint j moves no shape point of a body faster than R[j, body] · |q̇_j| [m/s].

        Bounded by the chain's link lengths (and prismatic travel) from joint j to the body's frame plus
        the body's farthest shape point; zero for bodies the joint does not move.
        """
        return self._reach.copy()

    def _link_reach(self) -> np.ndarray:
        """``reach``, computed once from the spec."""
        spec = self.spec
        arm_bodies = (*spec.joint_names, spec.tool.name)
        extents = [
            max((shape_extent(s) for s in spec.collision.shapes.get(name, ())), default=0.0) for name in arm_bodies
        ]
        links = [float(np.linalg.norm(j.origin.xyz)) for j in spec.joints[1:]]
        links.append(float(np.linalg.norm(spec.tool.origin.xyz)))
        slides = [0.0 if j.type == "revolute" else max(abs(j.limits.lower), abs(j.limits.upper)) for j in spec.joints]
        reach = np.zeros((spec.dof, len(self.body_names)))
        for j, joint in enumerate(spec.joints):
            length = 0.0
            for link in range(j, spec.dof + 1):  # link j is joint j's body (index j + 1); link dof is the tool
                reach[j, link + 1] = 1.0 if joint.type != "revolute" else length + extents[link]
                if link < spec.dof:
                    length += links[link] + (slides[link + 1] if link + 1 < spec.dof else 0.0)
        return reach

    def travel_bounds(self) -> np.ndarray:
        """R_j (dof,): no point of any shape moves faster than Σ_j R_j |q̇_j| [m/s] (conservative)."""
        return self._reach.max(axis=1)

    def pair_speeds(self, velocity: np.ndarray) -> np.ndarray:
        """(P,): how fast each checked pair's distance can change [m/s] with joint speeds ``velocity`` (dof,).

        Only the joints between two links move them relative to each other; a link and the environment
        see every joint up to the link.
        """
        return self._pair_reach @ np.asarray(velocity, dtype=float)

    def _pair_reaches(self) -> np.ndarray:
        """(P, dof): pair p's distance changes no faster than Σ_j M[p, j] |q̇_j| (``pair_speeds``)."""
        index = {name: k for k, name in enumerate(self.body_names)}
        rates = np.zeros((len(self.pairs), self.spec.dof))
        arm_bodies = self.spec.dof + 2
        for p, (a, b) in enumerate(self.pairs):
            first = index[a]
            second = index.get(b, -1)
            if 0 <= second < arm_bodies:
                rates[p, first:second] = self._reach[first:second, second]
            else:
                rates[p, :first] = self._reach[:first, first]
        return rates
