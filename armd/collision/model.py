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

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from armd.collision.distance import (
    Box,
    Contact,
    box_box,
    box_halfspace,
    segment_box,
    segment_halfspace,
    segment_segment,
)
from armd.kinematics.chain import Chain
from armd.kinematics.transforms import rpy_to_matrix
from armd.spec import ArmSpec, BoxSpec, CapsuleSpec, ObstacleSpec, Shape, SphereSpec

FLOOR = "floor"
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


class _Shapes:
    """Shapes of all bodies as arrays: segment cores (capsules, spheres) and boxes, each with its body."""

    def __init__(self) -> None:
        self.segments: list[tuple[np.ndarray, np.ndarray, float, int]] = []
        self.boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []

    def add(self, shape: Shape, body: int) -> tuple[str, int]:
        """Add one shape of ``body``; returns its kind (``segment`` or ``box``) and index among that kind."""
        if isinstance(shape, BoxSpec):
            self.boxes.append((
                np.asarray(shape.origin.xyz, float), rpy_to_matrix(*shape.origin.rpy),
                0.5 * np.asarray(shape.size, float), body,
            ))
            return "box", len(self.boxes) - 1
        if isinstance(shape, SphereSpec):
            center = np.asarray(shape.center, float)
            self.segments.append((center, center, shape.radius, body))
        else:
            self.segments.append((np.asarray(shape.start, float), np.asarray(shape.end, float), shape.radius, body))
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
        shapes = _Shapes()
        placed: dict[int, list[tuple[str, int]]] = {}
        for body, name in enumerate(arm_bodies):
            placed[body] = [shapes.add(s, body) for s in spec.collision.shapes.get(name, ())]
        for offset, obstacle in enumerate(self.obstacles):
            placed[len(arm_bodies) + offset] = [shapes.add(obstacle.shape, len(arm_bodies) + offset)]
        self._segment_arrays = {
            "start": np.array([s[0] for s in shapes.segments]).reshape(-1, 3),
            "end": np.array([s[1] for s in shapes.segments]).reshape(-1, 3),
            "radius": np.array([s[2] for s in shapes.segments], dtype=float),
            "body": np.array([s[3] for s in shapes.segments], dtype=int),
        }
        self._box_arrays = {
            "center": np.array([b[0] for b in shapes.boxes]).reshape(-1, 3),
            "rotation": np.array([b[1] for b in shapes.boxes]).reshape(-1, 3, 3),
            "half": np.array([b[2] for b in shapes.boxes]).reshape(-1, 3),
            "body": np.array([b[3] for b in shapes.boxes], dtype=int),
        }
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
        self._groups = self._shape_pairs(placed, body_pairs, plane_pairs)
        self._gather_order()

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
        groups: dict[str, list[tuple[int, int, int]]] = {"ss": [], "sb": [], "bb": [], "sp": [], "bp": []}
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

    def _gather_order(self) -> None:
        """Order the shape pairs by checked pair so per-pair minima are one ``reduceat``."""
        owner = np.concatenate([self._groups[key][:, 2] for key in ("ss", "sb", "bb", "sp", "bp")])  # _contacts' order
        self._order = np.argsort(owner, kind="stable")
        self._owner = owner
        sorted_owner = owner[self._order]
        self._starts = np.searchsorted(sorted_owner, np.arange(len(self.pairs)))

    # -- geometry of a batch ---------------------------------------------------------------------

    def _body_frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotation (N,B,3,3) and origin (N,B,3) of every body; static ones are the base frame."""
        frames = self.chain.joint_frames(q)
        n, bodies = q.shape[0], len(self.body_names)
        rotation = np.broadcast_to(np.eye(3), (n, bodies, 3, 3)).copy()
        origin = np.zeros((n, bodies, 3))
        moving = self._frame >= 0
        chosen = frames[:, self._frame[moving]]
        rotation[:, moving] = chosen[..., :3, :3]
        origin[:, moving] = chosen[..., :3, 3]
        return rotation, origin

    def _world_shapes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, Box]:
        """Segment starts and ends (N,S,3) and boxes (N,B,...) of every shape, in the base frame."""
        rotation, origin = self._body_frames(q)
        seg, box = self._segment_arrays, self._box_arrays
        turn = rotation[:, seg["body"]]
        start = np.einsum("nsij,sj->nsi", turn, seg["start"]) + origin[:, seg["body"]]
        end = np.einsum("nsij,sj->nsi", turn, seg["end"]) + origin[:, seg["body"]]
        turn = rotation[:, box["body"]]
        center = np.einsum("nbij,bj->nbi", turn, box["center"]) + origin[:, box["body"]]
        boxes = Box(center, turn @ box["rotation"], np.broadcast_to(box["half"], center.shape))
        return start, end, boxes

    def _contacts(self, q: np.ndarray, cutoff: float | None = None) -> tuple[Contact, np.ndarray, np.ndarray]:
        """Every shape pair's contact (N, SP), with the bodies of its a and b sides (−1: a plane).

        Broad phase: a pair whose bounding spheres are farther apart than ``cutoff`` (None: than an
        upper bound of the configuration's closest pair) keeps that lower bound as its distance and
        no witness; every other pair, and every plane, is computed exactly. So the least distance of
        each configuration, and every distance up to ``cutoff``, is exact.
        """
        start, end, boxes = self._world_shapes(q)
        radii, seg_body = self._segment_arrays["radius"], self._segment_arrays["body"]
        box_body = self._box_arrays["body"]
        g = self._groups
        normals = np.array([p[1] for p in self._planes]).reshape(-1, 3)
        offsets = np.array([p[2] for p in self._planes])
        i, k = g["sp"][:, 0], g["sp"][:, 1]
        planes = [(_inflate(segment_halfspace(start[:, i], end[:, i], normals[k], offsets[k]), radii[i]),
                   seg_body[i], np.full(len(i), -1))]
        i, k = g["bp"][:, 0], g["bp"][:, 1]
        planes.append((box_halfspace(_take(boxes, i), normals[k], offsets[k]), box_body[i], np.full(len(i), -1)))
        middle = 0.5 * (start + end)
        segment_reach = 0.5 * np.linalg.norm(end - start, axis=-1) + radii
        box_reach = np.linalg.norm(boxes.half, axis=-1)
        spheres = {  # per group: centres and reaches of side a and b, and the radius of each core
            "ss": (middle, segment_reach, radii, middle, segment_reach, radii),
            "sb": (middle, segment_reach, radii, boxes.center, box_reach, np.zeros(len(box_body))),
            "bb": (boxes.center, box_reach, np.zeros(len(box_body)), boxes.center, box_reach, np.zeros(len(box_body))),
        }
        bounds = {}
        upper = np.full(q.shape[0], np.inf)
        for key, (center_a, reach_a, core_a, center_b, reach_b, core_b) in spheres.items():
            i, j = g[key][:, 0], g[key][:, 1]
            apart = np.linalg.norm(center_a[:, i] - center_b[:, j], axis=-1)
            bounds[key] = apart - reach_a[:, i] - reach_b[:, j]
            if len(i):
                upper = np.minimum(upper, (apart - core_a[i] - core_b[j]).min(axis=1))
        for part in planes:
            if part[0].distance.shape[1]:
                upper = np.minimum(upper, part[0].distance.min(axis=1))
        threshold = upper if cutoff is None else np.full(q.shape[0], cutoff)
        exact = {
            "ss": lambda n, i, j: _inflate(
                segment_segment(start[n, i], end[n, i], start[n, j], end[n, j]), radii[i] + radii[j]
            ),
            "sb": lambda n, i, j: _inflate(segment_box(start[n, i], end[n, i], _pick_boxes(boxes, n, j)), radii[i]),
            "bb": lambda n, i, j: box_box(_pick_boxes(boxes, n, i), _pick_boxes(boxes, n, j)),
        }
        sides = {"ss": (seg_body, seg_body), "sb": (seg_body, box_body), "bb": (box_body, box_body)}
        parts = []
        for key, lower in bounds.items():
            rows, columns = np.nonzero(lower <= threshold[:, None])
            i, j = g[key][columns, 0], g[key][columns, 1]
            found = exact[key](rows, i, j)
            distance = lower.copy()
            distance[rows, columns] = found.distance
            witness = [np.zeros((*lower.shape, 3)) for _ in range(3)]
            for array, value in zip(witness, found[1:], strict=True):
                array[rows, columns] = value
            body_a, body_b = sides[key]
            parts.append((Contact(distance, *witness), body_a[g[key][:, 0]], body_b[g[key][:, 1]]))
        parts += planes
        contact = Contact(*(np.concatenate([part[0][field] for part in parts], axis=1) for field in range(4)))
        return contact, np.concatenate([part[1] for part in parts]), np.concatenate([part[2] for part in parts])

    # -- public queries ---------------------------------------------------------------------------

    def distances(self, q: np.ndarray, cutoff: float = np.inf) -> np.ndarray:
        """Signed distance [m] of every checked pair (N, P) at a batch of configurations q (N, dof).

        Exact up to ``cutoff`` [m]; a pair farther apart may get a lower bound above the cutoff instead.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if not self.pairs:
            return np.zeros((q.shape[0], 0))
        contact, _, _ = self._contacts(q, cutoff)
        return np.minimum.reduceat(contact.distance[:, self._order], self._starts, axis=1)

    def clearance(self, q: np.ndarray) -> Clearance:
        """d(q) = least signed distance − margin (N,) and the closest pair's index, for q (N, dof)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if not self.pairs:
            return Clearance(np.full(q.shape[0], np.inf), np.full(q.shape[0], -1))
        contact, _, _ = self._contacts(q)
        closest = np.argmin(contact.distance, axis=1)
        value = contact.distance[np.arange(q.shape[0]), closest] - self.margin
        return Clearance(value, self._owner[closest])

    def clearance_gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d(q) (N,), its gradient ∂d/∂q (N, dof) and the closest pair (N,), for q (N, dof) or (dof,)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        if not self.pairs:
            return np.full(n, np.inf), np.zeros((n, self.spec.dof)), np.full(n, -1)
        contact, body_a, body_b = self._contacts(q)
        closest = np.argmin(contact.distance, axis=1)
        rows = np.arange(n)
        value = contact.distance[rows, closest] - self.margin
        normal = contact.normal[rows, closest]
        velocity_a = self._point_jacobian(q, contact.point_a[rows, closest], body_a[closest])
        velocity_b = self._point_jacobian(q, contact.point_b[rows, closest], body_b[closest])
        gradient = np.einsum("ni,nij->nj", normal, velocity_a - velocity_b)
        return value, gradient, self._owner[closest]

    def _point_jacobian(self, q: np.ndarray, point: np.ndarray, body: np.ndarray) -> np.ndarray:
        """∂point/∂q (N, 3, dof) of a point (N,3) fixed to ``body`` (N,) (−1 or static: zero)."""
        frames = self.chain.joint_frames(q)
        axes_local = np.array([j.axis for j in self.spec.joints], dtype=float)
        axes = np.einsum("njab,jb->nja", frames[:, 1:-1, :3, :3], axes_local)
        origins = frames[:, 1:-1, :3, 3]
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
        return self.reach().max(axis=1)

    def pair_speeds(self, velocity: np.ndarray) -> np.ndarray:
        """(P,): how fast each checked pair's distance can change [m/s] with joint speeds ``velocity`` (dof,).

        Only the joints between two links move them relative to each other; a link and the environment
        see every joint up to the link.
        """
        reach = self.reach() * np.asarray(velocity, dtype=float)[:, None]
        index = {name: k for k, name in enumerate(self.body_names)}
        speeds = np.zeros(len(self.pairs))
        arm_bodies = self.spec.dof + 2
        for p, (a, b) in enumerate(self.pairs):
            first = index[a]
            second = index.get(b, -1)
            if 0 <= second < arm_bodies:
                speeds[p] = reach[first:second, second].sum()
            else:
                speeds[p] = reach[:first, first].sum()
        return speeds


def _inflate(contact: Contact, radius: np.ndarray) -> Contact:
    """The contact of the swept shapes: the cores' distance minus the radii."""
    return contact._replace(distance=contact.distance - radius)


def _pick_boxes(boxes: Box, rows: np.ndarray, index: np.ndarray) -> Box:
    """The boxes at (row, shape) index pairs of a batch (N, B, ...): a flat batch (M, ...)."""
    return Box(boxes.center[rows, index], boxes.rotation[rows, index], boxes.half[rows, index])


def _take(boxes: Box, index: np.ndarray) -> Box:
    """The boxes at ``index`` along the shape axis of a batch (N, B, ...)."""
    return Box(boxes.center[:, index], boxes.rotation[:, index], boxes.half[:, index])
