"""The chain's frames for a batch, a frame's column at a time: the collision check's batched FK.

``UnrolledChain`` walks the chain one matrix entry at a time, an array (N,) each for a batch: some
400 NumPy operations on small rows for a 6-DOF arm, and every frame's entries held as separate
arrays until they are copied into one. Here each frame [R | p] is stored as its four columns,
(4, 3, N): R's three and p, each a contiguous (3, N) block, written in place into the output. A
joint about a coordinate axis turns two of R's columns (a' = c a + s b, b' = c b − s a), the
others are copied, and the position moves by R·offset: a handful of operations on (3, N) blocks
per joint. Every entry is the same sum of the same products in the same order as the entry-wise
walk (a zero term of a constant is left out, which changes no finite value), so both agree to the bit.
"""

from __future__ import annotations

import numpy as np

TURNED = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}  # R·R_axis(q) turns columns a, b: a' = c a + s b, b' = c b − s a
Step = tuple[str, tuple[float, ...] | None, tuple[float, ...], int, tuple[float, ...], float]  # UnrolledChain._steps


class FrameColumns:
    """The folded chain of ``UnrolledChain`` (its steps, base and tool), walked on (3, N) column blocks.

    Args:
        base_rotation: nine floats row by row; base_position: three floats.
        steps: per joint (kind, constant origin rotation or None, origin offset, the one axis it runs along
            or -1, unit axis, sign).
        tool_rotation: nine floats or None (identity); tool_position: three floats.
    """

    def __init__(self, base_rotation, base_position, steps: list[Step], tool_rotation, tool_position) -> None:
        self._base = np.vstack([np.reshape(base_rotation, (3, 3)).T, base_position])  # (4, 3): the base's columns
        self._steps = steps
        self._signs = np.array([sign for *_, sign in steps], dtype=float).reshape(-1, 1)
        self._tool_rotation = None if tool_rotation is None else np.reshape(tool_rotation, (3, 3))
        self._tool_position = tool_position

    def columns(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Frames of the base, each joint (after its motion) and the tool at q (N, dof): columns (dof + 2, 4, 3, N)."""
        count, dof = q.shape[0], len(self._steps)
        out = np.empty((dof + 2, 4, 3, count)) if out is None else out
        out[0] = self._base[:, :, None]
        angles = np.ascontiguousarray(q.T)
        sines = np.sin(angles)
        sines *= self._signs
        cosines = np.cos(angles)
        scratch, held = np.empty((3, count)), np.empty((3, count))
        for joint, (kind, constant, offset, _, axis, _) in enumerate(self._steps):
            before, after = out[joint], out[joint + 1]
            _translate(before, offset, after[3], scratch)
            if constant is None:
                after[:3] = before[:3]
            else:
                _rotate(before, np.reshape(constant, (3, 3)), after, scratch)
            if kind in TURNED:
                _turn(after, *TURNED[kind], sines[joint], cosines[joint], scratch, held)
            elif kind == "slide":
                _combine(after, axis, held, scratch)  # the axis in the world
                held *= angles[joint]
                after[3] += held
            else:
                _rodrigues(after, axis, sines[joint], cosines[joint], scratch, held)
        last, tool = out[dof], out[dof + 1]
        _translate(last, self._tool_position, tool[3], scratch)
        if self._tool_rotation is None:
            tool[:3] = last[:3]
        else:
            _rotate(last, self._tool_rotation, tool, scratch)
        return out


def _combine(frame: np.ndarray, weights, out: np.ndarray, scratch: np.ndarray) -> None:
    """out = Σ_k frame[k] · w_k over R's columns (R·w), term by term in order, zero weights left out (but one)."""
    terms = [(k, w) for k, w in enumerate(weights) if w != 0.0] or [(0, weights[0])]  # one kept: NaN stays NaN
    (first, weight), rest = terms[0], terms[1:]
    np.multiply(frame[first], weight, out=out)
    for k, w in rest:
        out += np.multiply(frame[k], w, out=scratch)


def _translate(frame: np.ndarray, offset, out: np.ndarray, scratch: np.ndarray) -> None:
    """out = p + R·offset: the position after a constant offset in the frame (p + r·x + r·y + r·z, in order)."""
    terms = [(k, o) for k, o in enumerate(offset) if o != 0.0] or [(0, offset[0])]
    np.add(frame[3], np.multiply(frame[terms[0][0]], terms[0][1], out=scratch), out=out)
    for k, o in terms[1:]:
        out += np.multiply(frame[k], o, out=scratch)


def _rotate(frame: np.ndarray, constant: np.ndarray, out: np.ndarray, scratch: np.ndarray) -> None:
    """R's columns of ``out`` = those of R·constant (column j = Σ_k R_k constant[k, j])."""
    for j in range(3):
        _combine(frame, constant[:, j], out[j], scratch)


def _turn(frame: np.ndarray, a: int, b: int, sine: np.ndarray, cosine: np.ndarray, scratch, held) -> None:
    """Turn columns a and b in place: a' = c a + s b, b' = c b − s a (a rotation about a coordinate axis)."""
    column_a, column_b = frame[a], frame[b]
    np.multiply(column_a, sine, out=held)
    column_a *= cosine
    column_a += np.multiply(column_b, sine, out=scratch)
    column_b *= cosine
    column_b -= held


def _rodrigues(frame: np.ndarray, axis, sine: np.ndarray, cosine: np.ndarray, scratch, held) -> None:
    """R's columns in place ← R·(I + sin K + (1 − cos) K²) for a unit axis (the motion matrix entry by entry)."""
    ax, ay, az = axis
    s, c = sine, cosine
    v = 1.0 - c
    motion = (
        (c + v * ax * ax, v * ax * ay - s * az, v * ax * az + s * ay),
        (v * ax * ay + s * az, c + v * ay * ay, v * ay * az - s * ax),
        (v * ax * az - s * ay, v * ay * az + s * ax, c + v * az * az),
    )
    turned = np.empty((3, 3, frame.shape[-1]))
    for j in range(3):
        np.multiply(frame[0], motion[0][j], out=turned[j])
        for k in (1, 2):
            turned[j] += np.multiply(frame[k], motion[k][j], out=scratch)
    frame[:3] = turned
