"""Shape-pair distances of ONE configuration on plain floats, with a broad phase (the streamed check's hot path).

At one configuration NumPy's per-call overhead (about a microsecond per operation) costs many
times the arithmetic of some thirty tiny shape pairs, so this walks them on floats instead, and
skips the exact distance of every pair that cannot matter:

- each shape has a bounding sphere (a capsule's: its core's midpoint, half its length plus its
  radius; a box's: its centre and half diagonal), so |c_a − c_b| − ρ_a − ρ_b is a lower bound of a
  pair's signed distance (it is one of two convex sets inside those balls), and n·c − ρ − offset
  one of a shape's height above a half-space n·x ≥ offset;
- for the clearance (least distance) the columns are visited by increasing bound, and only
  a column whose bound is not above the least exact distance so far gets its exact distance
  (capsule–capsule: ``segment_parameters``' clamps; capsule–box: a face bound, then the root of
  the piecewise linear derivative, as ``segment_box_distances``; half-spaces: the lowest point):
  a column left with its bound cannot be the least, nor tie with it, so the value and the column
  are those of the exhaustive evaluation. The box columns, whose exact distance costs most, wait
  until the others' visit is over: every one whose bound is not above the least so far is then
  visited in turn, and by then that least is low enough for the face gap to spare most of them;
- for ``distances`` up to a cutoff, a column whose bound is above the cutoff keeps that bound.

A capsule core that meets a box has an overlap depth from the separating-axis theorem, and two
boxes closer than the threshold need the batched polytope kernel: those rare cases go back to the
batched kernels (``ShapeLayout``). Farther boxes keep the gap along a face normal, a lower bound.
The frames must be a finite configuration's (the model sends one with NaN or ±inf to the batch).

Every step is written for the interpreter: the midpoints and the bounds come from one straight-line
function written for the layout (``broad_phase``), the bounds are one list of floats in column
order (sorted by a key, not as tuples), a world direction is turned (by a function written out for
its segment, ``turner``) or a box's axes are turned only for a column whose exact distance is
taken, and a segment's squared length is its constant local one.
"""

from __future__ import annotations

import math

from armd.collision.broad_phase import Frames, PairBound, PlaneBound, Point, broad_phase, turner
from armd.collision.distance import PARALLEL, SHORTEST, STILL, TOUCHING
from armd.collision.layout import BOX_BOX, BOX_PLANE, CAPSULES, SEGMENT_BOX, SEGMENT_PLANE, ShapeLayout

Turned = list  # per configuration: each virtual segment's world direction, then each box's unit axes (None: not yet;
# a turned one is a non-empty tuple or list, so ``turned[k] or ...`` turns it only once)


class NeedsBatch(Exception):
    """A column needs the batched kernels' exact overlap depth (a core inside a box, a box pair)."""


def _clamp(x: float) -> float:
    """x clamped into [0, 1]."""
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def segment_distance(middle_a: Point, d1: Point, a: float, middle_b: Point, d2: Point, e: float) -> float:
    """Distance of two segments given by their midpoints, directions and squared lengths a = d1·d1, e = d2·d2:
    ``segment_parameters``' clamps on floats.

    The segments are m1 + (s − ½) d1 and m2 + (t − ½) d2 for s, t ∈ [0, 1].
    """
    ax, ay, az = d1
    bx, by, bz = d2
    rx = middle_a[0] - middle_b[0] - 0.5 * (ax - bx)  # r = p1 − p2, the starts' difference
    ry = middle_a[1] - middle_b[1] - 0.5 * (ay - by)
    rz = middle_a[2] - middle_b[2] - 0.5 * (az - bz)
    b = ax * bx + ay * by + az * bz
    c = ax * rx + ay * ry + az * rz
    f = bx * rx + by * ry + bz * rz
    ae = a * e
    denominator = ae - b * b
    # The clamps into [0, 1] written out: this runs for most columns that get an exact distance.
    s = (b * f - c * e) / denominator if denominator > PARALLEL * ae and denominator > SHORTEST else 0.0
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    t = (b * s + f) / e if e > SHORTEST else 0.0
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    s = (b * t - c) / a if a > SHORTEST else 0.0
    s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    gx, gy, gz = rx + s * ax - t * bx, ry + s * ay - t * by, rz + s * az - t * bz
    return math.sqrt(gx * gx + gy * gy + gz * gz)


def _outside(x: float, half: float) -> float:
    """How far a box coordinate x lies outside |x| ≤ half (signed, 0 inside)."""
    return x - half if x > half else (x + half if x < -half else 0.0)


def segment_box_distance(x0: Point, v: Point, half: Point) -> float:
    """Euclidean distance of the segment x0 + t v, t ∈ [0, 1], to the box |x_m| ≤ h_m (in its frame); 0 if they meet.

    The squared distance is convex and C¹ along the segment, its half derivative piecewise linear and
    non-decreasing with kinks where a coordinate crosses a face plane: the minimiser is t = 0, t = 1
    or the zero of the one piece where that derivative changes sign (``segment_box_distances``' steps).
    """
    x, y, z = x0
    vx, vy, vz = v
    hx, hy, hz = half
    times = [0.0, 1.0]
    for start, speed, h in ((x, vx, hx), (y, vy, hy), (z, vz, hz)):
        if abs(speed) > STILL:
            times.append(_clamp((h - start) / speed))
            times.append(_clamp((-h - start) / speed))
    times.sort()
    t, previous_time, previous_slope = 1.0, 0.0, 0.0
    for k, time in enumerate(times):
        ex, ey, ez = _outside(x + vx * time, hx), _outside(y + vy * time, hy), _outside(z + vz * time, hz)
        slope = ex * vx + ey * vy + ez * vz
        if slope >= 0.0:
            step = 0.0 if k == 0 else (time - previous_time) * previous_slope / (slope - previous_slope)
            t = previous_time - step  # t = 0 when the distance grows from the start
            break
        previous_time, previous_slope = time, slope
    gx, gy, gz = _outside(x + t * vx, hx), _outside(y + t * vy, hy), _outside(z + t * vz, hz)
    return math.sqrt(gx * gx + gy * gy + gz * gz)


def box_faces_bound(
    centre_a: Point, axes_a: list[Point], half_a: Point, centre_b: Point, axes_b: list[Point], half_b: Point
) -> float:
    """A lower bound of two boxes' signed distance: the widest gap between them along one box's face normal.

    ``axes_*`` are the half-axes h_m u_m in the world. Along a unit axis u the boxes' shadows are
    intervals of half widths Σ_m |u·U_m|; the gap between the shadows bounds any distance from below.
    """
    gap = (centre_a[0] - centre_b[0], centre_a[1] - centre_b[1], centre_a[2] - centre_b[2])
    widest = -math.inf
    for axes, half, other in ((axes_a, half_a, axes_b), (axes_b, half_b, axes_a)):
        for (x, y, z), h in zip(axes, half, strict=True):
            ux, uy, uz = x / h, y / h, z / h
            shadow = sum(abs(ux * w[0] + uy * w[1] + uz * w[2]) for w in other)
            widest = max(widest, abs(ux * gap[0] + uy * gap[1] + uz * gap[2]) - h - shadow)
    return widest


def _place(frame: tuple[float, ...], local: Point) -> Point:
    """A point given in a frame placed in the world (the frame as 12 floats [R | p], row by row)."""
    r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz = frame
    x, y, z = local
    return r00 * x + r01 * y + r02 * z + px, r10 * x + r11 * y + r12 * z + py, r20 * x + r21 * y + r22 * z + pz


def _turn(frame: tuple[float, ...], local: Point) -> Point:
    """A direction given in a frame turned into the world by the frame's rotation (12 floats [R | p])."""
    r00, r01, r02, _, r10, r11, r12, _, r20, r21, r22, _ = frame
    x, y, z = local
    return r00 * x + r01 * y + r02 * z, r10 * x + r11 * y + r12 * z, r20 * x + r21 * y + r22 * z


class SingleLayout:
    """``ShapeLayout``'s shapes and columns for one configuration on floats (see the module doc).

    Every virtual segment (a capsule's core; a box's bounding capsule, whose midpoint is the box's
    centre) is held by its midpoint and its direction in its frame: the midpoint is the centre of
    its bounding sphere, and the direction is taken to the world only for a column that needs it.
    """

    def __init__(self, layout: ShapeLayout, base: tuple[float, ...]) -> None:
        local, carrier = layout.local, layout.carrier.tolist()
        self._carrier = [carrier[k] for k in layout.start.tolist()]  # each virtual segment's frame (0: static)
        self._direction: list[Point] = [tuple(d) for d in local[layout.direction, :3].tolist()]
        self._length2 = [x * x + y * y + z * z for x, y, z in self._direction]  # |d|², kept by a rotation
        self._axes = [[(carrier[k], tuple(local[k, :3].tolist())) for k in axes] for axes in layout.axes.tolist()]
        self._radius = layout.radius.tolist()
        self._half = [tuple(h) for h in layout.half.tolist()]
        first_box = len(self._radius) - len(self._half)  # the boxes' bounding capsules close the virtual segments
        self._box_segment = [first_box + box for box in range(len(self._half))]
        self._planes = [(tuple(n), c) for n, c in zip(layout.normals.tolist(), layout.offsets.tolist(), strict=True)]
        kinds = layout.kind.tolist()
        self._columns: list[tuple[int, int, int]] = [
            (kind, a, b) for kind, (a, b, _) in zip(kinds, layout.rows.tolist(), strict=True)
        ]
        self._order = range(len(self._columns))
        self._boxed = [kind in (BOX_BOX, SEGMENT_BOX) for kind in kinds]  # an exact that a face gap can spare
        # Each midpoint in its frame, or for a static one (on the chain's constant base frame ``base``, frame 0)
        # in the world already; a static direction, or a static box's axes, is turned once here too.
        middle = (local[layout.start, :3] + 0.5 * local[layout.direction, :3]).tolist()
        middles = [
            (None, _place(base, tuple(m))) if frame == 0 else (frame, tuple(m))
            for frame, m in zip(self._carrier, middle, strict=True)
        ]
        self._broad_phase = broad_phase(middles, *self._column_bounds(layout))
        self._turners = [turner(frame, d) for frame, d in zip(self._carrier, self._direction, strict=True)]
        self._turned: Turned = [
            _turn(base, d) if frame == 0 else None for frame, d in zip(self._carrier, self._direction, strict=True)
        ]
        self._turned += [
            self._turn_axes([base], box) if all(frame == 0 for frame, _ in axes) else None
            for box, axes in enumerate(self._axes)
        ]

    def _column_bounds(self, layout: ShapeLayout) -> tuple[list[PairBound], list[PlaneBound]]:
        """The bounds' terms per column: the shape pairs' (segment a, segment b, ρ_a + ρ_b), then the half-spaces'
        (segment, n, offset + ρ), as n·c − ρ − offset bounds the lowest point from below. The shape pairs' kinds
        come first in column order: ``broad_phase`` keeps that order."""
        kinds, sphere = layout.kind.tolist(), layout.sphere.tolist()
        pairs = sum(kind not in (SEGMENT_PLANE, BOX_PLANE) for kind in kinds)
        if any(kind in (SEGMENT_PLANE, BOX_PLANE) for kind in kinds[:pairs]):
            raise ValueError("the layout's half-space columns must follow its shape-pair columns")
        pair_bounds: list[PairBound] = []
        plane_bounds: list[PlaneBound] = []
        for kind, a, b in self._columns:
            if kind in (SEGMENT_PLANE, BOX_PLANE):
                segment = a if kind == SEGMENT_PLANE else self._box_segment[a]
                normal, offset = self._planes[b]
                plane_bounds.append((segment, normal, offset + sphere[segment]))
                continue
            if kind == BOX_BOX:
                a, b = self._box_segment[a], self._box_segment[b]
            elif kind == SEGMENT_BOX:
                b = self._box_segment[b]
            pair_bounds.append((a, b, sphere[a] + sphere[b]))
        return pair_bounds, plane_bounds

    # -- per configuration ------------------------------------------------------------------------

    def _turn_direction(self, frames: Frames, turned: Turned, segment: int) -> Point:
        """Virtual segment ``segment``'s direction in the world, kept in ``turned`` for the configuration's other
        columns (callers look there first: ``turned[segment] or self._turn_direction(...)``)."""
        found = turned[segment] = self._turners[segment](frames)
        return found

    def _unit_axes(self, frames: Frames, turned: Turned, box: int) -> list[Point]:
        """Box ``box``'s unit axes in the world, turned once per configuration (kept in ``turned``)."""
        key = len(self._direction) + box
        found = turned[key]
        if found is None:
            found = turned[key] = self._turn_axes(frames, box)
        return found

    def _turn_axes(self, frames: Frames, box: int) -> list[Point]:
        """Box ``box``'s unit axes in the world."""
        return [
            (x / h, y / h, z / h) for (x, y, z), h in zip(self._box_axes(frames, box), self._half[box], strict=True)
        ]

    def _box_axes(self, frames: Frames, box: int) -> list[Point]:
        """Box ``box``'s half-axes in the world."""
        return [_turn(frames[frame], axis) for frame, axis in self._axes[box]]

    def _exact(self, column: int, frames: Frames, middles: list[Point], turned: Turned, threshold: float) -> float:
        """A column's exact signed distance, or a lower bound of it above ``threshold``.

        NeedsBatch where the exact one takes an overlap depth (a core inside a box, a box pair).
        """
        kind, a, b = self._columns[column]
        if kind == CAPSULES:
            d1 = turned[a] or self._turn_direction(frames, turned, a)
            d2 = turned[b] or self._turn_direction(frames, turned, b)
            core = segment_distance(middles[a], d1, self._length2[a], middles[b], d2, self._length2[b])
            return core - self._radius[a] - self._radius[b]
        if kind == SEGMENT_PLANE:
            (dx, dy, dz), (x, y, z) = turned[a] or self._turn_direction(frames, turned, a), middles[a]
            (nx, ny, nz), offset = self._planes[b]
            lowest = nx * x + ny * y + nz * z - 0.5 * abs(nx * dx + ny * dy + nz * dz)
            return lowest - offset - self._radius[a]
        if kind == BOX_PLANE:
            (x, y, z), ((nx, ny, nz), offset) = middles[self._box_segment[a]], self._planes[b]
            spread = sum(abs(nx * ux + ny * uy + nz * uz) for ux, uy, uz in self._box_axes(frames, a))
            return nx * x + ny * y + nz * z - spread - offset
        if kind == SEGMENT_BOX:
            return self._segment_box(a, b, frames, middles, turned, threshold)
        # box–box: a face axis's gap bounds the distance from below (``box_faces_bound``); near, the batched kernel
        first, second = self._box_segment[a], self._box_segment[b]
        bound = box_faces_bound(
            middles[first], self._box_axes(frames, a), self._half[a],
            middles[second], self._box_axes(frames, b), self._half[b],
        )  # fmt: skip
        if bound > threshold:
            return bound
        raise NeedsBatch

    def _segment_box(
        self, segment: int, box: int, frames: Frames, middles: list[Point], turned: Turned, threshold: float
    ) -> float:
        """A capsule's exact distance to a box, or the widest gap along a face normal where that is above
        ``threshold`` (a projection shortens every distance). NeedsBatch where the core meets the box."""
        dx, dy, dz = turned[segment] or self._turn_direction(frames, turned, segment)
        (mx, my, mz), (cx, cy, cz) = middles[segment], middles[self._box_segment[box]]
        rx, ry, rz = mx - cx, my - cy, mz - cz  # the midpoint from the centre
        (ux, uy, uz), (wx, wy, wz), (nx, ny, nz) = self._unit_axes(frames, turned, box)
        vx, vy, vz = ux * dx + uy * dy + uz * dz, wx * dx + wy * dy + wz * dz, nx * dx + ny * dy + nz * dz
        x, y, z = ux * rx + uy * ry + uz * rz, wx * rx + wy * ry + wz * rz, nx * rx + ny * ry + nz * rz
        hx, hy, hz = self._half[box]
        radius = self._radius[segment]
        bound = max(abs(x) - 0.5 * abs(vx) - hx, abs(y) - 0.5 * abs(vy) - hy, abs(z) - 0.5 * abs(vz) - hz) - radius
        if bound > threshold:
            return bound
        apart = segment_box_distance((x - 0.5 * vx, y - 0.5 * vy, z - 0.5 * vz), (vx, vy, vz), (hx, hy, hz))
        if apart <= TOUCHING:
            raise NeedsBatch  # the core meets (or touches) the box: its depth is the separating-axis theorem's
        return apart - radius

    # -- queries --------------------------------------------------------------------------------

    def clearance(self, frames: Frames) -> tuple[float, int] | None:
        """The least signed distance over the columns and its column (the lowest one of a tie); None: use the batch."""
        middles, bounds = self._broad_phase(frames)
        turned = self._turned.copy()
        best, where = math.inf, -1
        boxed, exact = self._boxed, self._exact
        deferred: list[int] = []
        try:
            # By increasing bound; a box column waits for the others' least, which its face gap then often beats.
            for visits, defer in ((sorted(self._order, key=bounds.__getitem__), True), (deferred, False)):
                for column in visits:
                    if bounds[column] > best:
                        break
                    if defer and boxed[column]:
                        deferred.append(column)
                        continue
                    value = exact(column, frames, middles, turned, best)
                    if value < best or (value == best and column < where):
                        best, where = value, column
        except NeedsBatch:
            return None
        return best, where

    def distances(self, frames: Frames, cutoff: float) -> list[float] | None:
        """Every column's signed distance, exact up to ``cutoff`` (farther: a lower bound above it).

        None: a column needs the batched kernels."""
        middles, bounds = self._broad_phase(frames)
        turned = self._turned.copy()
        try:
            return [
                bound if bound > cutoff else self._exact(column, frames, middles, turned, cutoff)
                for column, bound in enumerate(bounds)
            ]
        except NeedsBatch:
            return None
