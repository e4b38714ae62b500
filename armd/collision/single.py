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
  are those of the exhaustive evaluation;
- for ``distances`` up to a cutoff, a column whose bound is above the cutoff keeps that bound.

A capsule core that meets a box has an overlap depth from the separating-axis theorem, and two
boxes closer than the threshold need the batched polytope kernel: those rare cases go back to the
batched kernels (``ShapeLayout``). Farther boxes keep the gap along a face normal, a lower bound.
"""

from __future__ import annotations

import math

from armd.collision.distance import PARALLEL, SHORTEST, STILL, TOUCHING
from armd.collision.layout import BOX_BOX, BOX_PLANE, CAPSULES, SEGMENT_BOX, SEGMENT_PLANE, ShapeLayout

Frames = list[tuple[float, ...]]  # per chain frame its [R | p], 12 floats row by row (``UnrolledChain.frame_entries``)
Point = tuple[float, float, float]


class NeedsBatch(Exception):
    """A column needs the batched kernels' exact overlap depth (a core inside a box, a box pair)."""


def _clamp(x: float) -> float:
    """x clamped into [0, 1]."""
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def segment_distance(middle_a: Point, d1: Point, middle_b: Point, d2: Point) -> float:
    """Distance of two segments given by their midpoints and directions: ``segment_parameters``' clamps on floats.

    The segments are m1 + (s − ½) d1 and m2 + (t − ½) d2 for s, t ∈ [0, 1].
    """
    ax, ay, az = d1
    bx, by, bz = d2
    rx = middle_a[0] - middle_b[0] - 0.5 * (ax - bx)  # r = p1 − p2, the starts' difference
    ry = middle_a[1] - middle_b[1] - 0.5 * (ay - by)
    rz = middle_a[2] - middle_b[2] - 0.5 * (az - bz)
    a = ax * ax + ay * ay + az * az
    e = bx * bx + by * by + bz * bz
    b = ax * bx + ay * by + az * bz
    c = ax * rx + ay * ry + az * rz
    f = bx * rx + by * ry + bz * rz
    ae = a * e
    denominator = ae - b * b
    s = _clamp((b * f - c * e) / denominator) if denominator > PARALLEL * ae and denominator > SHORTEST else 0.0
    t = _clamp((b * s + f) / e) if e > SHORTEST else 0.0
    s = _clamp((b * t - c) / a) if a > SHORTEST else 0.0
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


class SingleLayout:
    """``ShapeLayout``'s shapes and columns for one configuration on floats (see the module doc).

    Every virtual segment (a capsule's core; a box's bounding capsule, whose midpoint is the box's
    centre) is held by its midpoint and its direction in its frame: the midpoint is the centre of
    its bounding sphere, and the direction is taken to the world only for a column that needs it.
    """

    def __init__(self, layout: ShapeLayout, base: tuple[float, ...]) -> None:
        local, carrier = layout.local, layout.carrier.tolist()
        middle = local[layout.start, :3] + 0.5 * local[layout.direction, :3]
        self._middle = [(carrier[k], *m) for k, m in zip(layout.start.tolist(), middle.tolist(), strict=True)]
        self._direction = [(carrier[k], *local[k, :3].tolist()) for k in layout.direction.tolist()]
        self._axes = [[(carrier[k], *local[k, :3].tolist()) for k in axes] for axes in layout.axes.tolist()]
        first_box = len(layout.radius) - len(layout.half)  # the boxes' bounding capsules close the virtual segments
        sphere = layout.sphere.tolist()
        self._radius = layout.radius.tolist()
        self._half = [tuple(h) for h in layout.half.tolist()]
        self._box_segment = [first_box + box for box in range(len(layout.half))]
        planes = [(tuple(n), float(c)) for n, c in zip(layout.normals.tolist(), layout.offsets.tolist(), strict=True)]
        self._planes = planes
        # The static bodies ride on the chain's constant base frame (``base``, 12 floats): their directions and
        # box axes are turned once here (keys as in ``_rotated`` and ``_unit_axes``).
        self._static: dict[int, Point | list[Point]] = {}
        constant = [base]
        for segment, (carrier, _, _, _) in enumerate(self._direction):
            if carrier == 0:
                _rotated(constant, self._direction, self._static, segment)
        for box, axes in enumerate(self._axes):
            if all(carrier == 0 for carrier, _, _, _ in axes):
                self._unit_axes(constant, box, self._static)
        self._columns: list[tuple[int, int, int]] = [
            (kind, a, b) for kind, (a, b, _) in zip(layout.kind.tolist(), layout.rows.tolist(), strict=True)
        ]
        # Bounds per column: (column, segment a, segment b, ρ_a + ρ_b) for shape pairs, (column, segment,
        # normal, offset + ρ) for a half-space (n·c − ρ − offset bounds the lowest point from below).
        self._pair_bounds: list[tuple[int, int, int, float]] = []
        self._plane_bounds: list[tuple[int, int, float, float, float, float]] = []
        for column, (kind, a, b) in enumerate(self._columns):
            if kind in (SEGMENT_PLANE, BOX_PLANE):
                segment = a if kind == SEGMENT_PLANE else first_box + a
                (nx, ny, nz), offset = planes[b]
                self._plane_bounds.append((column, segment, nx, ny, nz, offset + sphere[segment]))
                continue
            if kind == BOX_BOX:
                a, b = first_box + a, first_box + b
            elif kind == SEGMENT_BOX:
                b = first_box + b
            self._pair_bounds.append((column, a, b, sphere[a] + sphere[b]))

    # -- per column -----------------------------------------------------------------------------

    def _bounds(self, middles: list[Point]) -> list[tuple[float, int]]:
        """(lower bound, column) of every column, from the bounding spheres at their world ``middles``."""
        dist = math.dist
        bounds = [(dist(middles[a], middles[b]) - reach, column) for column, a, b, reach in self._pair_bounds]
        for column, segment, nx, ny, nz, floor in self._plane_bounds:
            c = middles[segment]
            bounds.append((nx * c[0] + ny * c[1] + nz * c[2] - floor, column))
        return bounds

    def _exact(self, column: int, frames: Frames, middles: list[Point], directions: dict, threshold: float) -> float:
        """A column's exact signed distance, or a lower bound of it above ``threshold``.

        NeedsBatch where the exact one takes an overlap depth (a core inside a box, a box pair).
        """
        kind, a, b = self._columns[column]
        if kind == CAPSULES:
            d1, d2 = _rotated(frames, self._direction, directions, a), _rotated(frames, self._direction, directions, b)
            core = segment_distance(middles[a], d1, middles[b], d2)
            return core - self._radius[a] - self._radius[b]
        if kind == SEGMENT_PLANE:
            d, c, ((nx, ny, nz), offset) = _rotated(frames, self._direction, directions, a), middles[a], self._planes[b]
            lowest = nx * c[0] + ny * c[1] + nz * c[2] - 0.5 * abs(nx * d[0] + ny * d[1] + nz * d[2])
            return lowest - offset - self._radius[a]
        if kind == BOX_PLANE:
            c, ((nx, ny, nz), offset) = middles[self._box_segment[a]], self._planes[b]
            spread = sum(abs(nx * u[0] + ny * u[1] + nz * u[2]) for u in self._box_axes(frames, a))
            return nx * c[0] + ny * c[1] + nz * c[2] - spread - offset
        if kind == SEGMENT_BOX:
            d, (hx, hy, hz) = _rotated(frames, self._direction, directions, a), self._half[b]
            m, c = middles[a], middles[self._box_segment[b]]
            r = (m[0] - 0.5 * d[0] - c[0], m[1] - 0.5 * d[1] - c[1], m[2] - 0.5 * d[2] - c[2])  # start − centre
            u, w, n = self._unit_axes(frames, b, directions)
            x, y, z = _dot(u, r), _dot(w, r), _dot(n, r)  # the start and the direction in the box's frame
            vx, vy, vz = _dot(u, d), _dot(w, d), _dot(n, d)
            bound = max(
                abs(x + 0.5 * vx) - 0.5 * abs(vx) - hx, abs(y + 0.5 * vy) - 0.5 * abs(vy) - hy,
                abs(z + 0.5 * vz) - 0.5 * abs(vz) - hz,
            ) - self._radius[a]  # fmt: skip
            if bound > threshold:
                return bound  # the widest gap along a face normal (a projection shortens every distance)
            apart = segment_box_distance((x, y, z), (vx, vy, vz), (hx, hy, hz))
            if apart <= TOUCHING:
                raise NeedsBatch  # the core meets (or touches) the box: its depth is the separating-axis theorem's
            return apart - self._radius[a]
        # box–box: a face axis's gap bounds the distance from below (``box_faces_bound``); near, the batched kernel
        first, second = self._box_segment[a], self._box_segment[b]
        bound = box_faces_bound(
            middles[first], self._box_axes(frames, a), self._half[a],
            middles[second], self._box_axes(frames, b), self._half[b],
        )  # fmt: skip
        if bound > threshold:
            return bound
        raise NeedsBatch

    def _unit_axes(self, frames: Frames, box: int, done: dict) -> list[Point]:
        """Box ``box``'s unit axes in the world, turned once per configuration (kept in ``done`` under −1 − box)."""
        found = done.get(-1 - box)
        if found is None:
            found = done[-1 - box] = [
                (x / h, y / h, z / h) for (x, y, z), h in zip(self._box_axes(frames, box), self._half[box], strict=True)
            ]
        return found

    def _box_axes(self, frames: Frames, box: int) -> list[Point]:
        """Box ``box``'s half-axes in the world."""
        return [_rotate(frames[carrier], x, y, z) for carrier, x, y, z in self._axes[box]]

    def _middles(self, frames: Frames) -> list[Point]:
        """Every virtual segment's midpoint in the world."""
        return [
            (f[0] * x + f[1] * y + f[2] * z + f[3], f[4] * x + f[5] * y + f[6] * z + f[7],
             f[8] * x + f[9] * y + f[10] * z + f[11])
            for f, x, y, z in ((frames[carrier], x, y, z) for carrier, x, y, z in self._middle)
        ]  # fmt: skip

    # -- queries --------------------------------------------------------------------------------

    def clearance(self, frames: Frames) -> tuple[float, int] | None:
        """The least signed distance over the columns and its column (the lowest one of a tie); None: use the batch."""
        middles = self._middles(frames)
        directions = self._static.copy()
        best, where = math.inf, -1
        bounds = self._bounds(middles)
        bounds.sort()
        try:
            for bound, column in bounds:
                if bound > best:
                    break
                value = self._exact(column, frames, middles, directions, best)
                if value < best or (value == best and column < where):
                    best, where = value, column
        except NeedsBatch:
            return None
        return (best, where) if where >= 0 else None  # none at all compared (NaN): the batch's NaN answers

    def distances(self, frames: Frames, cutoff: float) -> list[float] | None:
        """Every column's signed distance, exact up to ``cutoff`` (farther: a lower bound above it).

        None: a column needs the batched kernels."""
        middles = self._middles(frames)
        directions = self._static.copy()
        out = [0.0] * len(self._columns)
        try:
            for bound, column in self._bounds(middles):
                out[column] = bound if bound > cutoff else self._exact(column, frames, middles, directions, cutoff)
        except NeedsBatch:
            return None
        return out


def _rotate(f: tuple[float, ...], x: float, y: float, z: float) -> Point:
    """A direction (x, y, z) turned by the frame f's rotation."""
    return f[0] * x + f[1] * y + f[2] * z, f[4] * x + f[5] * y + f[6] * z, f[8] * x + f[9] * y + f[10] * z


def _rotated(frames: Frames, local: list, done: dict, segment: int) -> Point:
    """Virtual segment ``segment``'s direction in the world, turned once per configuration (kept in ``done``)."""
    found = done.get(segment)
    if found is None:
        carrier, x, y, z = local[segment]
        found = done[segment] = _rotate(frames[carrier], x, y, z)
    return found


def _dot(u: Point, v: Point) -> float:
    """u·v."""
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
