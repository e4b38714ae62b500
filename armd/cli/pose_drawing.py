"""A pose drawn in characters and told in words, for a person to put the arm into it by hand.

The drawing is the arm seen from its right side (base x forward to the right, z up): the base as
``#`` on the floor line, each joint as its number, the tool as ``T``, the links between as lines.
The words give each link's direction and each joint's angle. Directions follow REP 103: x forward,
y left, z up.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from armd.kinematics.chain import Chain
from armd.spec import ArmSpec

WIDTH, HEIGHT = 48, 16
SIDES = (("forward", "back"), ("left", "right"), ("up", "down"))
SEEN_FROM = {"forward": "the front", "back": "behind", "left": "its left", "right": "its right",
             "up": "above", "down": "below"}
DOMINANT = 0.38
"""A component counts in a direction's words when it is at least this fraction of the vector (about 22 deg)."""
TINY = 1e-6


def direction_words(vector: Sequence[float] | np.ndarray) -> str:
    """``forward and down``: the base-frame directions a vector mostly points in."""
    v = np.asarray(vector, dtype=float)
    norm = float(np.linalg.norm(v))
    if norm < TINY:
        return "nowhere"
    words = [SIDES[axis][0 if v[axis] > 0 else 1] for axis in np.argsort(-np.abs(v)) if abs(v[axis]) >= DOMINANT * norm]
    return " and ".join(words)


def _frames(spec: ArmSpec, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (base, joints, tool) (dof + 2, 3), joint axes (dof, 3) and joint origins (dof, 3) at ``q``."""
    chain = Chain(spec)
    batch = np.asarray([q], dtype=float)
    points = chain.joint_frames(batch)[0, :, :3, 3]
    pose = chain.pose(batch)
    return points, pose.joint_axes[0], pose.joint_origins[0]


def side_view(spec: ArmSpec, q: Sequence[float]) -> list[str]:
    """The arm at ``q`` seen from its right side, as lines of characters."""
    points, _axes, _origins = _frames(spec, q)
    flat = points[:, [0, 2]]
    low = np.minimum(flat.min(axis=0), 0.0)
    span = max(float(np.max(flat.max(axis=0) - low)), TINY)
    scale = min((WIDTH - 1) / span, 2.0 * (HEIGHT - 2) / span)  # a character is about twice as tall as wide
    grid = [[" "] * WIDTH for _ in range(HEIGHT)]

    def cell(point: np.ndarray) -> tuple[int, int]:
        """The (row, column) of a point; row 0 at the top, the floor on the last row."""
        x, z = (point - low) * scale
        return HEIGHT - 2 - round(z / 2.0), round(x)

    for start, end in itertools.pairwise(flat):
        (r0, c0), (r1, c1) = cell(start), cell(end)
        mark = _line_mark(r1 - r0, c1 - c0)
        steps = max(abs(r1 - r0), abs(c1 - c0), 1)
        for k in range(steps + 1):
            row, column = round(r0 + (r1 - r0) * k / steps), round(c0 + (c1 - c0) * k / steps)
            if 0 <= row < HEIGHT and 0 <= column < WIDTH:
                grid[row][column] = mark
    for index, point in enumerate(flat):
        row, column = cell(point)
        label = "#" if index == 0 else "T" if index == len(flat) - 1 else str(index % 10)
        if 0 <= row < HEIGHT and 0 <= column < WIDTH:
            grid[row][column] = label
    grid[HEIGHT - 1] = ["="] * WIDTH
    return ["".join(row).rstrip() for row in grid]


def _line_mark(rows: int, columns: int) -> str:
    """The character for a line going ``rows`` down and ``columns`` right."""
    if abs(columns) > 2 * abs(rows):
        return "-"
    if abs(rows) > 2 * abs(columns):
        return "|"
    return "\\" if (rows > 0) == (columns > 0) else "/"


def described(spec: ArmSpec, q: Sequence[float]) -> list[str]:
    """The pose in words: each joint's angle and where the link after it points."""
    points, _axes, _origins = _frames(spec, q)
    lines = []
    for index, (joint, value) in enumerate(zip(spec.joints, q, strict=True)):
        link = points[index + 2] - points[index + 1]
        where = direction_words(link)
        after = f"; the link after it points {where}" if where != "nowhere" else ""
        amount = f"{math.degrees(value):+.1f} deg" if joint.type == "revolute" else f"{value * 1000:+.1f} mm"
        lines.append(f"{index + 1} {joint.name}: {amount}{after}")
    return lines


def positive_words(spec: ArmSpec, q: Sequence[float], index: int) -> str:
    """How joint ``index`` moves in its positive direction at ``q``, in words (right-hand rule about its axis)."""
    points, axes, origins = _frames(spec, q)
    axis = axes[index]
    if spec.joints[index].type == "prismatic":
        return f"slide it {direction_words(axis)}"
    side = SEEN_FROM[direction_words(np.where(np.abs(axis) == np.abs(axis).max(), axis, 0.0)).split(" and ")[0]]
    words = f"turn it counter-clockwise as seen from {side}"
    motion = np.cross(axis, points[-1] - origins[index])
    if np.linalg.norm(motion) > 1e-3:
        words += f" (the tool moves {direction_words(motion)})"
    return words
