"""The collision model's shapes as flat arrays, and the signed distances of all shape pairs of a batch at once.

Built once per model: every point a distance needs, in homogeneous body-frame coordinates
(segment starts and box centres with weight 1, segment directions and box half-axes with weight
0), with the frame that carries it. At a batch of configurations one product puts all of them in
the world, x = R p + w o for the frame [R | o], and each kind of shape pair is then one vectorised
kernel over (pairs × configurations), never a Python loop per pair:

- a broad phase first: each virtual segment (a capsule's core; a box's bounding capsule, along its
  longest axis, the radius the half diagonal of the other two) has a bounding sphere, so the gap of
  two spheres bounds a pair's distance from below, and the gap of two capsules' midpoints minus
  their radii bounds the least distance from above (as does every half-space column, exact at
  once). Only the (pair, configuration) entries whose lower bound is not above that (or a given
  cutoff) go on, gathered into one flat batch: no entry left with its bound can be the least;
- capsule–capsule (a sphere is a capsule of zero length): ``segment_distances`` minus both radii;
- a box against another shape: the capsule distance to its bounding capsule is a lower bound, then,
  still at or under the threshold, the separating-axis bound along the box's faces, and only then
  the exact ``segment_box_distances`` (the depth of ``segment_box_depths`` where a core meets its
  box) or ``box_box``: every distance the caller can see below the threshold is exact;
- a shape against a half-space n·x ≥ c: a capsule's lower end, n·p + min(n·d, 0) − c − r, and a
  box's lowest corner, n·x − Σ_i |n·u_i| − c (u_i its half-axes in the world).

Arrays run with the coordinates first and the batch last, (3, shapes, N), so that every operation
is a pass over contiguous rows; the model feeds a big batch in chunks of a few MB, and the large
arrays of a chunk live in ``Buffers`` that the next chunk (and the thread's next batch) writes over.
The gathered entries go by flat index, column · N + configuration.
"""

from __future__ import annotations

import math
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
    segment_box_depths,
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


class Buffers:
    """Arrays a batch reuses chunk after chunk, each C-contiguous over the first entries of a named flat buffer.

    Allocated afresh for every chunk, megabyte arrays made the allocator hand their pages back to the
    system and fault them in again: 1,500 to 2,800 page faults a batch of 10,000 configurations, which
    took 20-45 % less CPU time without them. The large temporaries of a chunk go here too.
    """

    def __init__(self) -> None:
        self._flat: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """An uninitialised array of ``shape`` in buffer ``name`` (grown if too small), valid until its next ``get``."""
        size = math.prod(shape)
        flat = self._flat.get(name)
        if flat is None or flat.size < size:
            flat = self._flat[name] = np.empty(size)
        return flat[:size].reshape(shape)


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
        self._starts = slice(0, len(capsules))  # added first, then the directions: the batch takes slices of them
        self._directions = slice(len(capsules), 2 * len(capsules))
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
        carried = [(frame, np.flatnonzero(self.carrier == frame)) for frame in sorted(set(carriers))]
        self._carried = [(frame, points, self.local[points]) for frame, points in carried if frame]  # moving frames
        static = np.flatnonzero(self.carrier == 0)  # the base frame's points: the same at every configuration
        self._static = static, np.einsum("ijn,kj->ikn", np.repeat(base[:, :, None], 2, axis=2), self.local[static])
        first_box = len(segments)
        ss, bb, sb, sp, bp = (groups[key] for key in GROUPS)
        # Capsule columns: (virtual segment a, virtual segment b) for the capsules, then the box pairs' bounds
        # (bounding capsule against bounding capsule, or capsule against the box's bounding capsule).
        self.pair_a = np.concatenate([ss[:, 0], first_box + bb[:, 0], sb[:, 0]]).astype(int)
        self.pair_b = np.concatenate([ss[:, 1], first_box + bb[:, 1], first_box + sb[:, 1]]).astype(int)
        self.radii = (self.radius[self.pair_a] + self.radius[self.pair_b])[:, None]
        lengths2 = np.einsum("ij,ij->i", self.local[:, :3], self.local[:, :3])  # a direction's |d|² is its local one
        self.lengths = SegmentSet.of(
            lengths2[self.direction[self.pair_a]][:, None], lengths2[self.direction[self.pair_b]][:, None]
        )
        # Per capsule column, its segments' length terms and the radii, one row each: one take for the gathered entries.
        self._column_terms = np.vstack([*(term[:, 0] for term in self.lengths), self.radii[:, 0]])
        self._column_index = np.arange(len(self.pair_a))
        self.bounded = slice(len(ss), len(ss) + len(bb))  # the columns that hold a box pair's bound
        self.meets = slice(self.bounded.stop, self.bounded.stop + len(sb))  # the segment–box columns
        # Per segment–box column: the world points it takes (segment start, direction, box centre, half-axes), and
        # the box's half edges and the core's radius.
        self._sb_points = np.vstack([self.start[sb[:, 0]], self.direction[sb[:, 0]], self.center[sb[:, 1]],
                                     self.axes[sb[:, 1]].T]).reshape(6, -1)  # fmt: skip
        self._sb_terms = np.vstack([self.half[sb[:, 1]].T, self.radius[sb[:, 0]]]).reshape(4, -1)
        normals = np.array([n for n, _ in planes], dtype=float).reshape(-1, 3)
        offsets = np.array([c for _, c in planes], dtype=float)
        self.normals, self.offsets = normals, offsets
        self.plane_box = bp[:, 0]
        self.segment_normal, self.box_normal = normals[sp[:, 1]], normals[bp[:, 1]]
        self.segment_floor = (offsets[sp[:, 1]] + self.radius[sp[:, 0]])[:, None]  # c + r: the core's least height
        self.box_floor = offsets[bp[:, 1]][:, None]
        self.plane_segment = sp[:, 0]
        # Bounding spheres of the virtual segments: the core's midpoint, half its length plus the radius; a box's
        # own (its centre, the midpoint of its bounding capsule, and half its diagonal) is the tighter one.
        self.sphere = 0.5 * np.sqrt(lengths2[self.direction]) + self.radius  # per virtual segment
        self.sphere[first_box:] = np.linalg.norm(self.half, axis=1)
        self.spheres = (self.sphere[self.pair_a] + self.sphere[self.pair_b])[:, None]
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

    def world(self, frames: np.ndarray, buffers: Buffers | None = None) -> np.ndarray:
        """Every shape point (3, K, N) in the world, from the chain's frames (F, 3, 4, N): one product per frame
        (no copy of a frame per point); in ``buffers`` if given."""
        shape = (3, len(self.carrier), frames.shape[-1])
        out = np.empty(shape) if buffers is None else buffers.get("world", shape)
        static, place = self._static
        out[:, static] = place[:, :, :1]
        for frame, points, local in self._carried:
            carried = (3, len(points), frames.shape[-1])
            place = None if buffers is None else buffers.get("carried", carried)
            out[:, points] = np.einsum("ijn,kj->ikn", frames[frame], local, out=place)
        return out

    def distances(self, world: np.ndarray, cutoff: float | None = None, buffers: Buffers | None = None) -> np.ndarray:
        """Signed distance (columns, N) of every shape pair, exact at least up to the least one or ``cutoff``
        (in ``buffers`` if given: valid until their next use).

        A pair whose bound stays above the threshold (``cutoff``, or None: an upper bound of the least
        distance of its configuration) may keep that bound, which is above it too. The bounds, from
        the bounding spheres, take the capsule kernel to the few (column, configuration) entries that
        could be the least, gathered into one flat batch.
        """
        count = world.shape[-1]
        buffers = Buffers() if buffers is None else buffers
        starts, directions = world[:, self._starts], world[:, self._directions]
        middles = np.multiply(directions, 0.5, out=buffers.get("middles", directions.shape))
        middles += starts
        pairs = (len(self.pair_a), count)
        centres, gap, other = (buffers.get(name, pairs) for name in ("centres", "gap", "other"))
        for axis, coordinate in enumerate(middles):  # |m_a − m_b|, a coordinate at a time (rows gathered)
            np.take(coordinate, self.pair_a, axis=0, out=gap, mode="clip")  # "clip": straight into out
            gap -= np.take(coordinate, self.pair_b, axis=0, out=other, mode="clip")
            if axis:
                gap *= gap
                centres += gap
            else:
                np.multiply(gap, gap, out=centres)
        np.sqrt(centres, out=centres)
        distance = buffers.get("distance", (self.columns, count))
        capsules = distance[: self.meets.stop]
        np.subtract(centres, self.spheres, out=capsules)  # every capsule column's lower bound
        planes = distance[self.meets.stop :]
        self._half_spaces(world, starts, directions, planes, buffers)
        if cutoff is None:  # the least distance is at most a plane's, or the gap of two capsules' midpoints
            midpoints = np.subtract(centres[: self.bounded.start], self.radii[: self.bounded.start],
                                    out=gap[: self.bounded.start])  # fmt: skip
            threshold = np.minimum(planes.min(axis=0, initial=np.inf), midpoints.min(axis=0, initial=np.inf))
            entries = np.flatnonzero(capsules <= threshold)
        else:
            entries = np.flatnonzero(capsules <= cutoff)
        if entries.size:  # entry k = column · N + configuration; its segments' points at pair · N + configuration
            columns = entries // count
            a = entries + ((self.pair_a - self._column_index) * count)[columns]
            b = entries + ((self.pair_b - self._column_index) * count)[columns]
            starts, directions = starts.reshape(3, -1), directions.reshape(3, -1)
            *terms, radii = np.take(self._column_terms, columns, axis=1)
            size = (3, entries.size)
            p1, d1 = _take(starts, a, buffers.get("p1", size)), _take(directions, a, buffers.get("d1", size))
            p2, d2 = _take(starts, b, buffers.get("p2", size)), _take(directions, b, buffers.get("d2", size))
            core = segment_distances(p1, d1, p2, d2, SegmentSet(*terms), scratch=True)
            core -= radii
            capsules.reshape(-1)[entries] = core
        self._refine(world, distance, cutoff)
        return distance

    def _half_spaces(self, world: np.ndarray, starts: np.ndarray, directions: np.ndarray, out: np.ndarray,
                     buffers: Buffers) -> None:  # fmt: skip
        """The half-space columns' signed distances (their lowest points' heights) into ``out`` (columns, N)."""
        segments = len(self.plane_segment)
        shape = (3, segments, world.shape[-1])
        low = np.take(starts, self.plane_segment, axis=1, out=buffers.get("low", shape), mode="clip")
        rise = np.take(directions, self.plane_segment, axis=1, out=buffers.get("rise", shape), mode="clip")
        height = out[:segments]
        np.einsum("icn,ci->cn", low, self.segment_normal, out=height)
        lift = np.einsum("icn,ci->cn", rise, self.segment_normal, out=buffers.get("lift", shape[1:]))
        height += np.minimum(lift, 0.0, out=lift)
        height -= self.segment_floor
        if len(self.plane_box):
            box = world[:, self.center[self.plane_box]]
            spread = np.abs(np.einsum("icmn,ci->cmn", world[:, self.axes[self.plane_box]], self.box_normal)).sum(1)
            out[segments:] = np.einsum("icn,ci->cn", box, self.box_normal) - spread - self.box_floor

    def _threshold(self, distance: np.ndarray, cutoff: float | None) -> np.ndarray:
        """Per configuration (N,): ``cutoff``, or the least distance of the columns that are exact so far."""
        if cutoff is not None:
            return np.full(distance.shape[1], cutoff)
        capsules = distance[: self.bounded.start].min(axis=0, initial=np.inf)
        return np.minimum(capsules, distance[self.meets.stop :].min(axis=0, initial=np.inf))

    def _refine(self, world: np.ndarray, distance: np.ndarray, cutoff: float | None) -> None:
        """Make exact (in place) the box columns whose bound is at or under the threshold: the segment–box
        ones first (their exact values lower the threshold for the box pairs), then the box pairs."""
        if self.meets.start < self.meets.stop:
            threshold = self._threshold(distance, cutoff)
            meets = distance[self.meets]
            entries = np.flatnonzero(meets <= threshold)  # column · N + configuration, columns from the first
            if entries.size:
                columns = entries // meets.shape[1]
                rows = entries - columns * meets.shape[1]
                meets.reshape(-1)[entries] = self._segment_box(world, columns, rows, threshold[rows])
        if self.bounded.start < self.bounded.stop:
            threshold = self._threshold(distance, cutoff)
            if cutoff is None and self.meets.start < self.meets.stop:
                threshold = np.minimum(threshold, distance[self.meets].min(axis=0))
            columns, rows = np.nonzero(distance[self.bounded] <= threshold)
            if columns.size:
                columns = columns + self.bounded.start
                distance[columns, rows] = self.exact(world, columns, rows).distance

    def _segment_box(self, world: np.ndarray, columns: np.ndarray, rows: np.ndarray, threshold: np.ndarray
                     ) -> np.ndarray:  # fmt: skip
        """Signed distances (M,) of segment–box columns (counted from the first) at configurations ``rows``:
        exact, or a lower bound above ``threshold`` (M,).

        In the box's frame a point's coordinate along axis m is x_m = U_m·(p − c) / h_m, U_m = h_m u_m
        the world half-axis. First the separating-axis bound along the box's faces,
        max_m (|x0_m + v_m / 2| − |v_m| / 2 − h_m) − r (a projection on a unit axis shortens every
        distance); under the threshold ``segment_box_distances`` where the core stays out of its box,
        the separating-axis depth where it meets it (or comes within round-off).
        """
        count = world.shape[-1]
        points = np.take(self._sb_points, columns, axis=1)
        points *= count
        points += rows  # (6, M) flat indices: the segment's start and direction, the box's centre and half-axes
        gathered = _take(world.reshape(3, -1), points)
        start, direction, centre, half_axes = gathered[:, 0], gathered[:, 1], gathered[:, 2], gathered[:, 3:]
        terms = np.take(self._sb_terms, columns, axis=1)
        half, radius = terms[:3], terms[3]
        x0 = np.einsum("imc,ic->mc", half_axes, start - centre) / half  # half_axes: (coordinate, axis, M)
        v = np.einsum("imc,ic->mc", half_axes, direction) / half
        value = (np.abs(x0 + 0.5 * v) - 0.5 * np.abs(v) - half).max(axis=0) - radius
        near = np.flatnonzero(value <= threshold)
        apart = segment_box_distances(x0[:, near], v[:, near], half[:, near])
        value[near] = apart - radius[near]
        touching = apart <= TOUCHING
        if touching.any():
            meets = near[touching]
            depth = segment_box_depths(x0[:, meets], v[:, meets], half[:, meets])
            value[meets] = np.where(depth >= 0.0, -depth, apart[touching]) - radius[meets]
        return value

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


def _take(flat: np.ndarray, index: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Entries (3, ...) of a (3, K·N) array at flat indices k·N + n: one take, faster than a 2-D fancy index
    (into ``out`` if given: the indices are in range, and "clip" writes there without a buffer)."""
    return np.take(flat, index, axis=1, out=out, mode="clip")
