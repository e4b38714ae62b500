"""One configuration's broad phase written out: the shapes' midpoints and every column's bound, as one
straight-line function of the chain's frames (``SingleLayout``'s first step), and a segment's
direction in the world, as one for each segment (for the columns that get an exact distance).

Per configuration ``SingleLayout`` needs each virtual segment's midpoint in the world, R m + p of its
frame [R | p], and every column's lower bound from the bounding spheres: |c_a − c_b| − ρ_a − ρ_b
for a shape pair, n·c − (offset + ρ) for a half-space. Looping over tables of those costs the
interpreter a loop step, a 12-float unpacking and all nine products per point; the same arithmetic
written out once for a layout, its constants in the source, takes about a third of the time (the
wx250s's 27 columns, CPU time). A term whose constant factor is zero
(a local coordinate, a normal's component) is left out and a unit factor is not multiplied: every
kept product is the one the loop would take, summed in the same order, so the values are the same
(a ±0 term changes no sum but a zero's sign). A NaN frame entry that only a zero factor would have
carried is not spread, though: a configuration with NaN goes to the batch instead (the model's rule).
"""

from __future__ import annotations

import math
from collections.abc import Callable

Frames = list[tuple[float, ...]]  # per chain frame its [R | p], 12 floats row by row (``UnrolledChain.frame_entries``)
Point = tuple[float, float, float]
BroadPhase = Callable[[Frames], tuple[list[Point], list[float]]]  # frames -> (midpoints, bounds in column order)
PairBound = tuple[int, int, float]  # a shape-pair column's segments a and b and ρ_a + ρ_b
PlaneBound = tuple[int, Point, float]  # a half-space column's segment, normal n and offset + ρ


def _sum(terms: list[tuple[float, str]], last: str | None = None) -> str:
    """Source of Σ factor · term (+ last), left to right, without the zero factors' terms and the unit factors."""
    kept = [term if factor == 1.0 else f"{term} * {factor!r}" for factor, term in terms if factor != 0.0]
    kept += [] if last is None else [last]
    return " + ".join(kept) or "0.0"


def _placed(frame: int, point: Point) -> str:
    """Source of a point fixed in frame ``frame`` placed in the world: R p + o, row by row (frame ``f<frame>``)."""
    rows = [_sum([(x, f"f{frame}[{4 * row + k}]") for k, x in enumerate(point)], f"f{frame}[{4 * row + 3}]")
            for row in range(3)]  # fmt: skip
    return f"({', '.join(rows)})"


def _height(segment: int, normal: Point, floor: float) -> str:
    """Source of n·c − floor for segment ``segment``'s midpoint."""
    return f"{_sum([(n, f'm{segment}[{k}]') for k, n in enumerate(normal)])} - {floor!r}"


def broad_phase(
    middles: list[tuple[int | None, Point]],
    pairs: list[PairBound],
    planes: list[PlaneBound],
) -> BroadPhase:
    """The broad phase of one layout as a function of the frames.

    Args:
        middles: per virtual segment, its frame and its midpoint in that frame (frame None: a constant
            midpoint, in the world already).
        pairs: per shape-pair column (the first columns), its two segments and ρ_a + ρ_b.
        planes: per half-space column (the rest), its segment, the normal n and offset + ρ.
    """
    frames = sorted({frame for frame, _ in middles if frame is not None})
    lines = ["def broad_phase(frames):"]
    lines += [f"    f{frame} = frames[{frame}]" for frame in frames]
    lines += [
        f"    m{k} = {point!r}" if frame is None else f"    m{k} = {_placed(frame, point)}"
        for k, (frame, point) in enumerate(middles)
    ]
    bounds = [f"dist(m{a}, m{b}) - {reach!r}" for a, b, reach in pairs]
    bounds += [_height(k, normal, floor) for k, normal, floor in planes]
    lines.append(f"    return [{', '.join(f'm{k}' for k in range(len(middles)))}], [{', '.join(bounds)}]")
    return _compiled("\n".join(lines), "broad_phase")


def turner(frame: int, direction: Point) -> Callable[[Frames], Point]:
    """A direction fixed in frame ``frame`` turned into the world, R d, written out as the midpoints are."""
    rows = [_sum([(x, f"f{frame}[{4 * row + k}]") for k, x in enumerate(direction)]) for row in range(3)]
    return _compiled(f"def turn(frames):\n    f{frame} = frames[{frame}]\n    return ({', '.join(rows)})", "turn")


def _compiled(source: str, name: str) -> Callable:
    """The function ``name`` that ``source`` defines (built in this module from floats)."""
    namespace: dict = {"dist": math.dist, "inf": math.inf, "nan": math.nan}  # (what repr writes for those floats)
    exec(compile(source, f"<{name}>", "exec"), namespace)
    return namespace[name]
