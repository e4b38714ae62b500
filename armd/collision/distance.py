"""Exact signed distances between convex cores, batched over any leading shape (NumPy).

Every shape is a *core* swept by a ball: a capsule is a segment and a radius, a sphere a segment of
zero length and a radius, a box a box and radius 0. The signed distance of two swept cores is the
cores' signed distance minus both radii, exact on both sides of contact, so only the cores meet here:

- segment–segment: the smallest of the four endpoint-to-segment distances and, when both
  parameters of the two lines' common perpendicular lie inside the segments, that perpendicular.
  Parallel and zero-length segments need no special case: the minimum is then at an endpoint.
  Crossing cores have distance 0 (an arbitrarily small shift separates two segments).
- segment–box and box–box, separated: the closest points of two convex polytopes lie on a vertex
  of one facing the other or on two edges, so the distance is the least of the vertex-to-box
  distances and the edge-to-edge (segment–segment) distances.
- segment–box and box–box, overlapping: the penetration depth from the separating-axis theorem,
  exact for polytopes (the least overlap over the faces of their Minkowski difference: the face
  normals and the cross products of edge directions; 6 axes for a segment, 15 for two boxes).
- a core against a half-space n·x ≥ c: its support point along −n.

Each function returns a ``Contact``: the signed distance of the cores, a witness point on each
core and the unit normal pointing from the second core to the first (the direction in which moving
the first increases the distance), from which the distance Jacobian follows.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

PARALLEL = 1e-12  # relative size of the line–line determinant below which two segments are parallel
TINY_AXIS = 1e-12  # a separating axis shorter than this (a cross product of parallel edges) is skipped
TOUCHING = 1e-12  # [m] cores closer than this touch: their distance is flat (0), so is its gradient


class Contact(NamedTuple):
    """Signed distance (...,) of two cores, witness points on each (...,3), unit normal from b to a (...,3)."""

    distance: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise dot product over the last axis."""
    return np.einsum("...i,...i->...", u, v)


def _unit(v: np.ndarray, shortest: float = 0.0) -> np.ndarray:
    """v normalised over its last axis; a vector no longer than ``shortest`` becomes zero."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > shortest)


def _separated(point_a: np.ndarray, point_b: np.ndarray) -> Contact:
    """The contact of two separated witness points: their distance and the direction between them."""
    gap = point_a - point_b
    return Contact(np.linalg.norm(gap, axis=-1), point_a, point_b, _unit(gap, TOUCHING))


def closest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The point of segment a–b closest to p (a zero-length segment is its point)."""
    d = b - a
    length2 = _dot(d, d)
    t = np.divide(_dot(p - a, d), length2, out=np.zeros_like(length2), where=length2 > 0.0)
    return a + np.clip(t, 0.0, 1.0)[..., None] * d


def _pick(candidates_a: np.ndarray, candidates_b: np.ndarray) -> Contact:
    """The closest of several witness pairs (...,K,3): the one with the least distance."""
    distance = np.linalg.norm(candidates_a - candidates_b, axis=-1)
    best = np.argmin(distance, axis=-1)[..., None, None]
    point_a = np.take_along_axis(candidates_a, best, axis=-2)[..., 0, :]
    point_b = np.take_along_axis(candidates_b, best, axis=-2)[..., 0, :]
    return _separated(point_a, point_b)


def segment_segment(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> Contact:
    """Distance between segments p1–q1 and p2–q2 (either may have zero length)."""
    p1, q1, p2, q2 = np.broadcast_arrays(p1, q1, p2, q2)
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, b = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2)
    c, f = _dot(d1, r), _dot(d2, r)
    denominator = a * e - b * b
    crossing = denominator > PARALLEL * a * e
    safe = np.where(crossing, denominator, 1.0)
    s = (b * f - c * e) / safe
    t = (a * f - b * c) / safe
    interior = crossing & (s >= 0.0) & (s <= 1.0) & (t >= 0.0) & (t <= 1.0)
    on_1 = p1 + s[..., None] * d1
    on_2 = np.where(interior[..., None], p2 + t[..., None] * d2, on_1 + 1e100)  # absent: far beyond any other candidate
    candidates_a = np.stack([p1, q1, closest_on_segment(p2, p1, q1), closest_on_segment(q2, p1, q1), on_1], axis=-2)
    candidates_b = np.stack([closest_on_segment(p1, p2, q2), closest_on_segment(q1, p2, q2), p2, q2, on_2], axis=-2)
    return _pick(candidates_a, candidates_b)


class Box(NamedTuple):
    """Boxes: centre (...,3), rotation (...,3,3) whose columns are the box axes, half edge lengths (...,3)."""

    center: np.ndarray
    rotation: np.ndarray
    half: np.ndarray

    def to_local(self, p: np.ndarray) -> np.ndarray:
        """World points (...,3) (or (...,K,3)) in the box frame."""
        return np.einsum("...ji,...j->...i", self.rotation, p - self.center)

    def to_world(self, p: np.ndarray) -> np.ndarray:
        """Box-frame points (...,3) in the world frame."""
        return np.einsum("...ij,...j->...i", self.rotation, p) + self.center

    def vertices(self) -> np.ndarray:
        """The eight corners (...,8,3) in the world frame."""
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        local = signs * self.half[..., None, :]
        return np.einsum("...ij,...kj->...ki", self.rotation, local) + self.center[..., None, :]

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """The twelve edges' endpoints (...,12,3) each, in the world frame."""
        corners = self.vertices()
        index = [(i, i | bit) for bit in (1, 2, 4) for i in range(8) if not i & bit]
        start = corners[..., [i for i, _ in index], :]
        end = corners[..., [j for _, j in index], :]
        return start, end

    def support(self, direction: np.ndarray) -> np.ndarray:
        """The corner farthest along ``direction`` (...,3), in the world frame."""
        local = np.einsum("...ji,...j->...i", self.rotation, direction)
        return self.to_world(np.where(local >= 0.0, 1.0, -1.0) * self.half)


def point_box(p: np.ndarray, box: Box) -> Contact:
    """Signed distance of points to boxes: Euclidean outside, minus the depth to the nearest face inside."""
    local = box.to_local(p)
    clamped = np.clip(local, -box.half, box.half)
    outside = np.linalg.norm(local - clamped, axis=-1)
    depth = np.abs(local) - box.half
    inside = np.max(depth, axis=-1)
    face = np.argmax(depth, axis=-1)
    sign = np.where(np.take_along_axis(local, face[..., None], axis=-1) >= 0.0, 1.0, -1.0)
    face_normal = sign * (np.arange(3) == face[..., None])
    face_point = np.where(np.arange(3) == face[..., None], sign * box.half, local)
    is_inside = inside < 0.0
    witness = np.where(is_inside[..., None], face_point, clamped)
    normal = np.where(is_inside[..., None], face_normal, _unit(local - clamped))
    world_normal = np.einsum("...ij,...j->...i", box.rotation, normal)
    return Contact(np.where(is_inside, inside, outside), p, box.to_world(witness), world_normal)


def _penetration(axes: np.ndarray, offset: np.ndarray, extent_a: np.ndarray, extent_b: np.ndarray) -> tuple:
    """Overlap of two convex sets along each axis (...,K): the SAT's depths, and the least one's direction.

    ``offset`` is centre a − centre b; ``extent_*`` are the sets' half widths along each axis (...,K).
    Axes too short to have a direction get an infinite overlap (they separate nothing).
    """
    length = np.linalg.norm(axes, axis=-1)
    usable = length > TINY_AXIS
    safe = np.where(usable, length, 1.0)
    along = np.einsum("...ki,...i->...k", axes, offset)
    overlap = np.where(usable, (extent_a + extent_b - np.abs(along)) / safe, np.inf)
    best = np.argmin(overlap, axis=-1)
    depth = np.take_along_axis(overlap, best[..., None], axis=-1)[..., 0]
    axis = np.take_along_axis(axes, best[..., None, None], axis=-2)[..., 0, :]
    sign = np.where(np.take_along_axis(along, best[..., None], axis=-1)[..., 0] >= 0.0, 1.0, -1.0)
    return depth, _unit(axis) * sign[..., None]


def _box_extent(box: Box, axes: np.ndarray) -> np.ndarray:
    """Half width of each box along each axis (...,K,3) → (...,K) (unnormalised axes: scaled alike)."""
    return np.einsum("...ki,...i->...k", np.abs(np.einsum("...ki,...ij->...kj", axes, box.rotation)), box.half)


def segment_box(a: np.ndarray, b: np.ndarray, box: Box) -> Contact:
    """Signed distance of segments a–b to boxes (a zero-length segment is a point)."""
    d = b - a
    box_axes = np.swapaxes(box.rotation, -1, -2)  # rows: the box's axes in the world frame
    axes = np.concatenate([box_axes, np.cross(d[..., None, :], box_axes)], axis=-2)
    segment_extent = 0.5 * np.abs(np.einsum("...ki,...i->...k", axes, d))
    center = 0.5 * (a + b)
    depth, normal = _penetration(axes, center - box.center, segment_extent, _box_extent(box, axes))
    start, end = box.edges()
    shape = np.broadcast_shapes(a.shape[:-1], box.center.shape[:-1])
    a12 = np.broadcast_to(a[..., None, :], (*shape, 12, 3))
    b12 = np.broadcast_to(b[..., None, :], (*shape, 12, 3))
    edge = segment_segment(a12, b12, start, end)
    ends = point_box(np.stack([a, b], axis=-2), Box(box.center[..., None, :], box.rotation[..., None, :, :],
                                                     box.half[..., None, :]))
    separated = _pick(
        np.concatenate([edge.point_a, ends.point_a], axis=-2), np.concatenate([edge.point_b, ends.point_b], axis=-2)
    )
    deepest = np.where((_dot(a, normal) <= _dot(b, normal))[..., None], a, b)
    overlapping = Contact(-depth, deepest, box.support(normal), normal)
    return _choose(depth >= 0.0, overlapping, separated)


def box_box(first: Box, second: Box) -> Contact:
    """Signed distance of two boxes."""
    axes_a = np.swapaxes(first.rotation, -1, -2)
    axes_b = np.swapaxes(second.rotation, -1, -2)
    crosses = np.cross(axes_a[..., :, None, :], axes_b[..., None, :, :])
    axes = np.concatenate([axes_a, axes_b, crosses.reshape(*crosses.shape[:-3], 9, 3)], axis=-2)
    depth, normal = _penetration(
        axes, first.center - second.center, _box_extent(first, axes), _box_extent(second, axes)
    )
    start_a, end_a = first.edges()
    start_b, end_b = second.edges()
    edges = segment_segment(
        start_a[..., :, None, :], end_a[..., :, None, :], start_b[..., None, :, :], end_b[..., None, :, :]
    )
    shape = edges.point_a.shape[:-3]
    corners_a = point_box(first.vertices(), _expand(second, 8))
    corners_b = point_box(second.vertices(), _expand(first, 8))
    candidates_a = np.concatenate([edges.point_a.reshape(*shape, 144, 3), corners_a.point_a, corners_b.point_b], -2)
    candidates_b = np.concatenate([edges.point_b.reshape(*shape, 144, 3), corners_a.point_b, corners_b.point_a], -2)
    separated = _pick(candidates_a, candidates_b)
    overlapping = Contact(-depth, first.support(-normal), second.support(normal), normal)
    return _choose(depth >= 0.0, overlapping, separated)


def _expand(box: Box, count: int) -> Box:
    """The same boxes with a new axis of ``count`` before the coordinates (to meet (...,count,3) points)."""
    shape = box.center.shape[:-1]
    return Box(
        np.broadcast_to(box.center[..., None, :], (*shape, count, 3)),
        np.broadcast_to(box.rotation[..., None, :, :], (*shape, count, 3, 3)),
        np.broadcast_to(box.half[..., None, :], (*shape, count, 3)),
    )


def _choose(condition: np.ndarray, when_true: Contact, when_false: Contact) -> Contact:
    """Element-wise choice between two contacts."""
    return Contact(
        np.where(condition, when_true.distance, when_false.distance),
        *(np.where(condition[..., None], t, f) for t, f in zip(when_true[1:], when_false[1:], strict=True)),
    )


def segment_halfspace(a: np.ndarray, b: np.ndarray, normal: np.ndarray, offset: np.ndarray) -> Contact:
    """Signed distance of segments to the half-spaces n·x ≥ offset (n unit): inside is positive."""
    lower = np.where((_dot(a, normal) <= _dot(b, normal))[..., None], a, b)
    return _above_plane(lower, normal, offset)


def box_halfspace(box: Box, normal: np.ndarray, offset: np.ndarray) -> Contact:
    """Signed distance of boxes to the half-spaces n·x ≥ offset (n unit)."""
    return _above_plane(box.support(-normal), normal, offset)


def _above_plane(lowest: np.ndarray, normal: np.ndarray, offset: np.ndarray) -> Contact:
    """The contact of a core's lowest point with the plane n·x = offset."""
    height = _dot(lowest, normal) - offset
    normal = np.broadcast_to(normal, lowest.shape)
    return Contact(height, lowest, lowest - height[..., None] * normal, normal)
