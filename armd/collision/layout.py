"""The collision model's shapes as flat arrays, and the signed distances of all shape pairs of a batch at once.

Built once per model: every point a distance needs, in homogeneous body-frame coordinates
(segment starts and box centres with weight 1, segment directions and box half-axes with weight
0), with the frame that carries it. At a batch of configurations one product puts all of them in
the world, x = R p + w o for the frame [R | o], and each kind of shape pair is then one vectorised
kernel over (pairs × configurations), never a Python loop per pair:

- capsule–capsule (a sphere is a capsule of zero length): ``segment_distances`` minus both radii;
- a box against another shape first meets through its bounding capsule (along its longest axis,
  the radius the half diagonal of the other two, so the box lies inside): that distance is a lower
  bound of the exact one. Only the pairs whose bound is not above the configuration's least exact
  distance (or a given cutoff) get the exact ``segment_box`` / ``box_box``: every distance the
  caller can see below that is exact;
- a shape against a half-space n·x ≥ c: a capsule's lower end, n·p + min(n·d, 0) − c − r, and a
  box's lowest corner, n·x − Σ_i |n·u_i| − c (u_i its half-axes in the world).

Arrays run with the coordinates first and the batch last, (3, shapes, N), so that every operation
is a pass over contiguous rows; the model feeds a big batch in chunks that stay in the cache.
"""

from __future__ import annotations

from itertools import pairwise
from typing import NamedTuple

import numpy as np

from armd.collision.distance import (
    TOUCHING,
    Box,
    Contact,
    SegmentSet,
    box_box,
    box_halfspace,
    segment_box,
    segment_box_distances,
    segment_distances,
    segment_halfspace,
    segment_segment,
)

CAPSULES, BOX_BOX, SEGMENT_BOX, SEGMENT_PLANE, BOX_PLANE = range(5)  # column kinds, in column order
GROUPS = ("ss", "bb", "sb", "sp", "bp")  # the model's shape-pair groups, one per column kind


class Segment(NamedTuple):
    """A capsule's core (a sphere's: start = end) in its body's frame, its radius and its body."""

    start: np.ndarray
    end: np.ndarray
    radius: float
    body: int


class BoxShape(NamedTuple):
    """A box in its body's frame: centre, rotation (columns: its axes), half edge lengths, and its body."""

    center: np.ndarray
    rotation: np.ndarray
    half: np.ndarray
    body: int


def bounding_capsule(box: BoxShape) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule holding the box: its core along the longest axis from face to face, radius the rest's half diagonal."""
    longest = int(np.argmax(box.half))
    along = box.rotation[:, longest] * box.half[longest]
    radius = float(np.sqrt(np.sum(box.half**2) - box.half[longest] ** 2))
    return box.center - along, 2.0 * along, radius


class ShapeLayout:
    """Every shape point of a model in one array, and the shape pairs as index arrays by kind (see the module doc).

    Args:
        segments, boxes: the shapes; ``frame_of_body``: each body's index among the chain's frames
            (−1: a static body, in the base frame).
        groups: per kind (``GROUPS``) rows (shape a, shape b or plane, checked pair).
        planes: (normal, offset) of each half-space n·x ≥ offset.
        base: the chain's base frame [R | p] (3, 4), constant: it carries the static bodies, which
            are in the world (the base frame of the spec) themselves.
    """

    def __init__(
        self,
        segments: list[Segment],
        boxes: list[BoxShape],
        frame_of_body: np.ndarray,
        groups: dict[str, np.ndarray],
        planes: list[tuple[np.ndarray, float]],
        base: np.ndarray,
    ) -> None:
        points: list[np.ndarray] = []
        carriers: list[int] = []

        def add(body: int, point: np.ndarray, weight: float) -> int:
            frame = int(frame_of_body[body])
            local = np.append(point, weight)
            if frame < 0:  # static: carried by the chain's constant base frame, its coordinates taken back through it
                frame, local = 0, np.append(np.linalg.solve(base[:, :3], point - weight * base[:, 3]), weight)
            points.append(local)
            carriers.append(frame)
            return len(points) - 1

        # Virtual segments: the capsules, then each box's bounding capsule. Each has a start and a direction.
        capsules = [(s.start, s.end - s.start, s.radius, s.body) for s in segments]
        capsules += [(*bounding_capsule(b), b.body) for b in boxes]
        self.start = np.array([add(body, start, 1.0) for start, _, _, body in capsules], dtype=int)
        self.direction = np.array([add(body, d, 0.0) for _, d, _, body in capsules], dtype=int)
        self.radius = np.array([c[2] for c in capsules], dtype=float)
        self.body = np.array([c[3] for c in capsules], dtype=int)
        self.center = np.array([add(b.body, b.center, 1.0) for b in boxes], dtype=int)
        self.axes = np.array(
            [[add(b.body, b.rotation[:, m] * b.half[m], 0.0) for m in range(3)] for b in boxes], dtype=int
        ).reshape(-1, 3)
        self.half = np.array([b.half for b in boxes], dtype=float).reshape(-1, 3)
        self.box_body = np.array([b.body for b in boxes], dtype=int)
        self.local = np.array(points, dtype=float).reshape(-1, 4)
        self.carrier = np.array(carriers, dtype=int)
        first_box = len(segments)
        ss, bb, sb, sp, bp = (groups[key] for key in GROUPS)
        # Capsule columns: (virtual segment a, virtual segment b) for the capsules, then the box pairs' bounds.
        self.pair_a = np.concatenate([ss[:, 0], first_box + bb[:, 0]]).astype(int)
        self.pair_b = np.concatenate([ss[:, 1], first_box + bb[:, 1]]).astype(int)
        self.radii = (self.radius[self.pair_a] + self.radius[self.pair_b])[:, None]
        lengths2 = np.einsum("ij,ij->i", self.local[:, :3], self.local[:, :3])  # a direction's |d|² is its local one
        self.lengths = SegmentSet.of(
            lengths2[self.direction[self.pair_a]][:, None], lengths2[self.direction[self.pair_b]][:, None]
        )
        self.bounded = slice(len(ss), len(ss) + len(bb))  # the columns that hold a box pair's bound
        self.meets = slice(self.bounded.stop, self.bounded.stop + len(sb))  # the segment–box columns
        self.inverse_half = (1.0 / self.half[sb[:, 1]]).T[:, :, None]  # (3, columns, 1)
        self.half_sb = self.half[sb[:, 1]].T[:, :, None]
        self.radius_sb = self.radius[sb[:, 0]][:, None]
        normals = np.array([n for n, _ in planes], dtype=float).reshape(-1, 3)
        offsets = np.array([c for _, c in planes], dtype=float)
        self.normals, self.offsets = normals, offsets
        self.plane_box = bp[:, 0]
        self.segment_normal, self.box_normal = normals[sp[:, 1]], normals[bp[:, 1]]
        self.segment_floor = (offsets[sp[:, 1]] + self.radius[sp[:, 0]])[:, None]  # c + r: the core's least height
        self.box_floor = offsets[bp[:, 1]][:, None]
        # One gather takes every point the kernels read; ``_parts`` cuts it into the kernels' arguments.
        pieces = [
            self.start[self.pair_a], self.direction[self.pair_a], self.start[self.pair_b],
            self.direction[self.pair_b], self.start[sp[:, 0]], self.direction[sp[:, 0]],
            self.start[sb[:, 0]], self.direction[sb[:, 0]], self.center[sb[:, 1]], self.axes[sb[:, 1]].ravel(),
        ]  # fmt: skip
        self.gather = np.concatenate(pieces).astype(int)
        ends = np.cumsum([0, *(len(piece) for piece in pieces)])
        self._parts = [slice(begin, end) for begin, end in pairwise(ends)]
        self.kind = np.concatenate([np.full(len(rows), kind) for kind, rows in enumerate((ss, bb, sb, sp, bp))])
        self.rows = np.concatenate([ss, bb, sb, sp, bp]).reshape(-1, 3)  # per column: shape a, shape b or plane, pair
        self.owner = self.rows[:, 2]
        self.side_a = np.concatenate([
            self.body[ss[:, 0]], self.box_body[bb[:, 0]], self.body[sb[:, 0]], self.body[sp[:, 0]],
            self.box_body[bp[:, 0]],
        ]).astype(int)  # fmt: skip
        self.side_b = np.concatenate([
            self.body[ss[:, 1]], self.box_body[bb[:, 1]], self.box_body[sb[:, 1]], np.full(len(sp) + len(bp), -1),
        ]).astype(int)  # fmt: skip

    @property
    def columns(self) -> int:
        """How many shape pairs there are (the rows of ``distances``)."""
        return len(self.kind)

    def world(self, frames: np.ndarray) -> np.ndarray:
        """Every shape point (3, K, N) in the world, from the chain's frames (F, 3, 4, N)."""
        return np.einsum("kijn,kj->ikn", frames[self.carrier], self.local)

    def distances(self, world: np.ndarray, cutoff: float | None = None) -> np.ndarray:
        """Signed distance (columns, N) of every shape pair, exact at least up to the least one or ``cutoff``.

        A box pair whose bound stays above the threshold (``cutoff``, or None: the least exact
        distance of its configuration) may keep that bound, which is above it too.
        """
        points = world[:, self.gather]
        p1, d1, p2, d2, low, rise, start, direction, center, axes = (points[:, part] for part in self._parts)
        capsules = segment_distances(p1, d1, p2, d2, self.lengths)
        capsules -= self.radii
        height = np.einsum("icn,ci->cn", low, self.segment_normal)
        height += np.minimum(np.einsum("icn,ci->cn", rise, self.segment_normal), 0.0)
        height -= self.segment_floor
        parts = [capsules, height]
        if len(self.plane_box):
            box = world[:, self.center[self.plane_box]]
            spread = np.abs(np.einsum("icmn,ci->cmn", world[:, self.axes[self.plane_box]], self.box_normal)).sum(1)
            parts.append(np.einsum("icn,ci->cn", box, self.box_normal) - spread - self.box_floor)
        others = np.concatenate(parts)
        threshold = cutoff if cutoff is not None else others[: self.bounded.start].min(axis=0, initial=np.inf)
        threshold = np.minimum(threshold, others[self.bounded.stop :].min(axis=0, initial=np.inf))
        boxes = self._segment_boxes(start, direction, center, axes, threshold if cutoff is None else cutoff)
        distance = np.concatenate([others[: self.bounded.stop], boxes, others[self.bounded.stop :]])
        self._refine(world, distance, cutoff)
        return distance

    def _segment_boxes(self, start, direction, center, axes, threshold) -> np.ndarray:
        """Capsule–box distances (columns, N) where they are apart; −radius where a core meets its box.

        In the box's frame a point's coordinate along axis m is x_m = U_m·(p − c) / h_m, U_m = h_m u_m
        the world half-axis (``segment_box_distances``). First the separating-axis bound along the
        box's faces, max_m (|x0_m + v_m / 2| − |v_m| / 2 − h_m) − r (a projection on a unit axis
        shortens every distance): when no bound reaches ``threshold`` (N,) the bounds stand, above it.
        """
        if start.shape[1] == 0:
            return start[0]
        half_axes = axes.reshape(3, -1, 3, axes.shape[-1])  # (coordinate, column, axis, N)
        x0 = np.einsum("icmn,icn->mcn", half_axes, start - center) * self.inverse_half
        v = np.einsum("icmn,icn->mcn", half_axes, direction) * self.inverse_half
        middle, half_length = x0 + 0.5 * v, 0.5 * np.abs(v)
        bound = (np.abs(middle) - half_length - self.half_sb).max(axis=0) - self.radius_sb
        if np.all(bound > threshold):
            return bound
        return segment_box_distances(x0, v, self.half_sb) - self.radius_sb

    def _refine(self, world: np.ndarray, distance: np.ndarray, cutoff: float | None) -> None:
        """Make exact what the kernels left a bound (in place): box pairs' bounds at or under the threshold,
        and the depth of every core that meets its box."""
        meets = distance[self.meets] <= TOUCHING - self.radius_sb  # a rounded 1e-17 apart is a meeting too
        columns, rows = np.nonzero(meets)
        found = [(columns + self.meets.start, rows)]
        if self.bounded.start < self.bounded.stop:
            if cutoff is None:
                exact = np.concatenate([distance[: self.bounded.start], distance[self.bounded.stop :]])
                threshold = exact.min(axis=0) if len(exact) else np.full(distance.shape[1], np.inf)
            else:
                threshold = np.full(distance.shape[1], cutoff)
            columns, rows = np.nonzero(distance[self.bounded] <= threshold)
            found.append((columns + self.bounded.start, rows))
        columns = np.concatenate([c for c, _ in found])
        if columns.size:
            rows = np.concatenate([r for _, r in found])
            distance[columns, rows] = self.exact(world, columns, rows).distance

    def _segment(self, world: np.ndarray, index: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start and end (M, 3) of virtual segments ``index`` at configurations ``rows``."""
        start = world[:, self.start[index], rows].T
        return start, start + world[:, self.direction[index], rows].T

    def _box(self, world: np.ndarray, index: np.ndarray, rows: np.ndarray) -> Box:
        """Boxes ``index`` at configurations ``rows`` in the world (M, ...)."""
        axes = world[:, self.axes[index], rows[:, None]]  # (3, M, 3): coordinate, box, axis
        half = self.half[index]
        return Box(world[:, self.center[index], rows].T, axes.transpose(1, 0, 2) / half[:, None, :], half)

    def exact(self, world: np.ndarray, columns: np.ndarray, rows: np.ndarray) -> Contact:
        """The exact contact (M,) of shape-pair ``columns`` at configurations ``rows`` (radii taken off)."""
        count = len(columns)
        fields = [np.zeros(count), np.zeros((count, 3)), np.zeros((count, 3)), np.zeros((count, 3))]
        for kind in np.unique(self.kind[columns]):
            chosen = np.flatnonzero(self.kind[columns] == kind)
            found = self._exact_kind(int(kind), world, self.rows[columns[chosen]], rows[chosen])
            for field, value in zip(fields, found, strict=True):
                field[chosen] = value
        return Contact(*fields)

    def _exact_kind(self, kind: int, world: np.ndarray, pairs: np.ndarray, rows: np.ndarray) -> Contact:
        """Exact contacts of one kind of shape pair: ``pairs`` (M, 3) rows as in ``self.rows``."""
        a, b = pairs[:, 0], pairs[:, 1]
        if kind == CAPSULES:
            found = segment_segment(*self._segment(world, a, rows), *self._segment(world, b, rows))
            return found._replace(distance=found.distance - self.radius[a] - self.radius[b])
        if kind == SEGMENT_BOX:
            found = segment_box(*self._segment(world, a, rows), self._box(world, b, rows))
            return found._replace(distance=found.distance - self.radius[a])
        if kind == BOX_BOX:
            return box_box(self._box(world, a, rows), self._box(world, b, rows))
        normal, offset = self.normals[b], self.offsets[b]
        if kind == SEGMENT_PLANE:
            found = segment_halfspace(*self._segment(world, a, rows), normal, offset)
            return found._replace(distance=found.distance - self.radius[a])
        return box_halfspace(self._box(world, a, rows), normal, offset)
