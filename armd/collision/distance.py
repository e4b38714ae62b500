"""Exact signed distances between convex cores, batched over any leading shape (NumPy).

Every shape is a *core* swept by a ball: a capsule is a segment and a radius, a sphere a segment of
zero length and a radius, a box a box and radius 0. The signed distance of two swept cores is the
cores' signed distance minus both radii, exact on both sides of contact, so only the cores meet here:

- segment–segment: the points p1 + s d1 and p2 + t d2 closest on the unit square of (s, t)
  (``segment_parameters``: the free minimum of the convex quadratic, then clamped coordinate
  steps). Parallel and zero-length segments need no special case beyond a zero parameter.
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
the first increases the distance), from which the distance Jacobian follows. The collision model's
hot path needs the distance alone, for many pairs at once: ``segment_distances`` computes that on
arrays with the coordinates first (3, ...), so that every operation runs over the whole batch.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

PARALLEL = 1e-12  # relative size of the line–line determinant below which two segments are parallel
TINY_AXIS = 1e-12  # a separating axis shorter than this (a cross product of parallel edges) is skipped
TOUCHING = 1e-12  # [m] cores closer than this touch: their distance is flat (0), so is its gradient
STILL = 1e-15  # [m] a box coordinate that a segment changes by less than this is constant along it
SHORTEST = 1e-300  # a squared length below this is zero: a guard for the divisions (its parameter is 0)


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


def segment_parameters(a, b, c, e, f):
    """The parameters (s, t) ∈ [0, 1]² of the closest points p1 + s d1, p2 + t d2 of two segments.

    With r = p1 − p2 and a = d1·d1, b = d1·d2, c = d1·r, e = d2·d2, f = d2·r (arrays of any shape)
    the squared distance |r + s d1 − t d2|² is a convex quadratic on the unit square. Its free
    minimum has s = (b f − c e) / (a e − b²) (s = 0 for parallel segments: there every s of the
    overlap is as good); clamped into [0, 1], then t = (b s + f) / e, the best t for that s, clamped,
    then s = (b t − c) / a, the best s for that t, clamped, is the minimum on the square (Ericson's
    order of clamps, Real-Time Collision Detection §5.1.9). A zero-length segment keeps parameter 0.
    """
    return _clamped_parameters(*SegmentSet.of(a, e), b, c, f)


def _clamped_parameters(ae, parallel, e, inverse_a, inverse_e, b, c, f):
    """``segment_parameters`` with the terms of a and e alone given (``SegmentSet``)."""
    denominator = ae - b * b
    s = _unit_interval((b * f - c * e) * (denominator > parallel) / np.maximum(denominator, SHORTEST))
    t = _unit_interval((b * s + f) * inverse_e)
    return _unit_interval((b * t - c) * inverse_a), t


def _unit_interval(x: np.ndarray) -> np.ndarray:
    """x clamped into [0, 1] (two ufuncs: np.clip costs several times more on small arrays)."""
    return np.minimum(np.maximum(x, 0.0), 1.0)


class SegmentSet(NamedTuple):
    """The constant terms of segment pairs whose lengths are fixed (rigid links): see ``segment_distances``."""

    ae: np.ndarray
    parallel: np.ndarray
    e: np.ndarray
    inverse_a: np.ndarray
    inverse_e: np.ndarray

    @classmethod
    def of(cls, a: np.ndarray, e: np.ndarray) -> SegmentSet:
        """From the squared lengths a = d1·d1 and e = d2·d2 of the pairs' segments (1/0 taken as 0: parameter 0)."""
        inverse_a = np.divide(1.0, a, out=np.zeros_like(a, dtype=float), where=a > SHORTEST)
        inverse_e = np.divide(1.0, e, out=np.zeros_like(e, dtype=float), where=e > SHORTEST)
        return cls(a * e, PARALLEL * a * e, e, inverse_a, inverse_e)


def segment_distances(
    p1: np.ndarray, d1: np.ndarray, p2: np.ndarray, d2: np.ndarray, lengths: SegmentSet, scratch: bool = False
) -> np.ndarray:
    """Distances (...) between segments p1 + s d1 and p2 + t d2, coordinates first: each point (3, ...).

    ``lengths`` holds the terms of a = d1·d1 and e = d2·d2 (broadcasting to (...)): a rigid body's
    segment keeps its length. The distance is |r + s d1 − t d2| with (s, t) from
    ``segment_parameters``, the difference vector formed explicitly (not from the dot products,
    whose cancellation would cost precision near contact). ``scratch``: the four arrays are the
    caller's copies, overwritten here instead of allocating temporaries of their size.
    """
    r = np.subtract(p1, p2, out=p1 if scratch else None)
    b = np.einsum("i...,i...->...", d1, d2)
    s, t = _clamped_parameters(*lengths, b, np.einsum("i...,i...->...", d1, r), np.einsum("i...,i...->...", d2, r))
    gap = r if scratch else r.copy()
    gap += np.multiply(s, d1, out=d1 if scratch else None)
    gap -= np.multiply(t, d2, out=d2 if scratch else None)
    return np.sqrt(np.einsum("i...,i...->...", gap, gap))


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
    s, t = segment_parameters(_dot(d1, d1), _dot(d1, d2), _dot(d1, r), _dot(d2, d2), _dot(d2, r))
    return _separated(p1 + s[..., None] * d1, p2 + t[..., None] * d2)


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


def segment_box_distances(x0: np.ndarray, v: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Euclidean distances (...) of segments x0 + t v, t ∈ [0, 1], to boxes |x_m| ≤ h_m, in each box's frame.

    Coordinates first: x0 and v (3, ...), ``half`` (3, ...) broadcasting. Zero where a segment meets
    its box (the signed depth is then ``segment_box``'s). The squared distance to a box,
    f(t) = Σ_m (x_m − clamp(x_m, −h_m, h_m))², is convex and C¹ along the segment, and its half
    derivative g(t) = Σ_m (x_m − clamp(x_m)) v_m is piecewise linear and non-decreasing, with kinks
    where a coordinate crosses a face plane, t = (±h_m − x0_m) / v_m. So the minimiser is t = 0 if
    g(0) ≥ 0, t = 1 if g(1) < 0, else the zero of the linear piece between the two sorted kinks
    (or ends) where g changes sign: exact up to round-off, with no iteration.
    """
    inverse = np.divide(1.0, v, out=np.zeros_like(v), where=np.abs(v) > STILL)  # a still coordinate has no kink
    kinks = np.concatenate([(half - x0) * inverse, (-half - x0) * inverse, np.zeros_like(x0[:2])])
    kinks[-1] = 1.0
    times = np.sort(_unit_interval(kinks), axis=0)  # (8, ...): 0, the kinks inside, 1
    along = x0[:, None] + v[:, None] * times[None]
    excess = along - np.minimum(np.maximum(along, -half[:, None]), half[:, None])
    slope = np.einsum("mk...,m...->k...", excess, v)
    low, high = slope[:-1], slope[1:]
    crossing = (low < 0.0) & (high >= 0.0)
    step = (times[1:] - times[:-1]) * low / (high - low + ~crossing)
    t = ((times[:-1] - step) * crossing).sum(axis=0) + (slope[-1] < 0.0)
    closest = x0 + t * v
    gap = closest - np.minimum(np.maximum(closest, -half), half)
    return np.sqrt(np.einsum("m...,m...->...", gap, gap))


def segment_box_depths(x0: np.ndarray, v: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Separating-axis overlap depths (...) of segments x0 + t v with boxes |x_m| ≤ h_m, in each box's frame.

    Coordinates first, as ``segment_box_distances``; ≥ 0 where they overlap (the signed distance is
    then −depth), < 0 where an axis separates them. The axes of ``segment_box``: the three faces,
    and v × e_m, along which the segment has no extent and the box Σ_m h_m |a_m|.
    """
    centre = x0 + 0.5 * v
    depth = (half + 0.5 * np.abs(v) - np.abs(centre)).min(axis=0)
    for m in range(3):
        j, k = (m + 1) % 3, (m + 2) % 3
        a_j, a_k = v[k], -v[j]  # v × e_m has no component m
        length = np.sqrt(a_j * a_j + a_k * a_k)
        reach = half[j] * np.abs(a_j) + half[k] * np.abs(a_k) - np.abs(a_j * centre[j] + a_k * centre[k])
        usable = length > TINY_AXIS
        depth = np.minimum(depth, np.where(usable, reach / np.where(usable, length, 1.0), np.inf))
    return depth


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
