"""Recordings of measured joint positions: the file format ``armd record`` writes and ``armd play`` reads.

Format 1 is CSV, so a spreadsheet, pandas (``comment="#"``) or the standard library's ``csv``
reads it, and a person can see what it holds: a first line ``# armd recording 1``, then a
header row naming each column with its unit, then one row per sample::

    # armd recording 1
    t [s],waist [rad],shoulder [rad],elbow [rad],gripper [rad]
    0.0,0.0,-0.349066,0.523599,0.5
    0.02,0.0001,-0.3489,0.5236,0.5

Time starts anywhere and strictly increases; every value is a finite number. The gripper column
is present only for arms with a gripper. Versioning: a change that a format-1 reader would misread
(a column renamed, reordered or given another unit) bumps the number; the gripper column is part
of format 1 from the start (optional, last), so recordings with and without it are both format 1,
and an older recording without it still plays, its gripper left where it is. CSV rather than JSON
lines: the data is a table of numbers, and tables are what the tools people plot with read first.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from armd.errors import ConfigError

FORMAT_LINE = "# armd recording 1"
TIME_COLUMN = "t [s]"
GRIPPER = "gripper"
MAX_SAMPLES = 1_000_000  # 5.5 h at 50 Hz; a larger file is refused rather than read into memory


@dataclass(frozen=True)
class Recording:
    """Samples of a recording: times ``t`` (N,) [s], joint positions ``q`` (N, dof) [rad or m], gripper (N,) or None."""

    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    gripper: np.ndarray | None


def header(joint_names: Sequence[str], revolute: Sequence[bool], gripper: bool) -> list[str]:
    """The header row: time, each joint with its unit, then the gripper if there is one."""
    columns = [TIME_COLUMN]
    columns += [f"{name} [{'rad' if rot else 'm'}]" for name, rot in zip(joint_names, revolute, strict=True)]
    return [*columns, f"{GRIPPER} [rad]"] if gripper else columns


class RecordingWriter:
    """Writes samples to an open text file in format 1, a row each, flushed so a Ctrl-C loses nothing."""

    def __init__(self, stream: TextIO, joint_names: Sequence[str], revolute: Sequence[bool], gripper: bool) -> None:
        self._stream = stream
        self._gripper = gripper
        self._csv = csv.writer(stream, lineterminator="\n")
        stream.write(FORMAT_LINE + "\n")
        self._csv.writerow(header(joint_names, revolute, gripper))
        self.samples = 0

    def write(self, t: float, q: Sequence[float], gripper: float | None = None) -> None:
        """One sample: time [s], joint positions, and the gripper angle when the arm has one."""
        if self._gripper and gripper is None:
            raise ValueError("gripper: this recording has a gripper column; give its angle")
        row = [t, *q, *([gripper] if gripper is not None and self._gripper else [])]
        self._csv.writerow([repr(float(value)) for value in row])
        self._stream.flush()
        self.samples += 1


def read_recording(path: str | Path, joint_names: Sequence[str], revolute: Sequence[bool]) -> Recording:
    """A recording of this arm's joints from ``path``; ConfigError naming the file, line and column if it is not one."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError([f"{source}: cannot read the recording: {error}"]) from None
    return parse_recording(text, source, joint_names, revolute)


def parse_recording(text: str, source: str, joint_names: Sequence[str], revolute: Sequence[bool]) -> Recording:
    """``read_recording`` on text already read."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != FORMAT_LINE:
        raise ConfigError([f"{source}:1: not an armd recording (the first line must be '{FORMAT_LINE}')"])
    rows = list(csv.reader(io.StringIO("\n".join(lines[1:]))))
    if not rows:
        raise ConfigError([f"{source}:2: the header row is missing"])
    with_gripper = header(joint_names, revolute, True)
    if rows[0] not in (with_gripper[:-1], with_gripper):
        raise ConfigError([
            f"{source}:2: the columns are {', '.join(rows[0])}; this arm's recordings have "
            f"{', '.join(with_gripper[:-1])} (and optionally {with_gripper[-1]})"
        ])
    width = len(rows[0])
    samples = rows[1:]
    if not samples:
        raise ConfigError([f"{source}:3: the recording has no samples"])
    if len(samples) > MAX_SAMPLES:
        raise ConfigError([f"{source}: more than {MAX_SAMPLES} samples; split the recording"])
    values = np.empty((len(samples), width))
    for index, row in enumerate(samples):
        line = index + 3
        if len(row) != width:
            raise ConfigError([f"{source}:{line}: {len(row)} values for {width} columns"])
        for column, cell in enumerate(row):
            values[index, column] = _finite(cell, f"{source}:{line}:{column + 1}: {rows[0][column]}")
    steps = np.diff(values[:, 0])
    if np.any(steps <= 0.0):
        line = int(np.argmax(steps <= 0.0)) + 4
        raise ConfigError([f"{source}:{line}: {TIME_COLUMN} must increase from row to row"])
    gripper = values[:, -1].copy() if width == len(with_gripper) else None
    return Recording(tuple(joint_names), values[:, 0].copy(), values[:, 1 : 1 + len(joint_names)].copy(), gripper)


def _finite(cell: str, where: str) -> float:
    """A cell as a finite float, or ConfigError naming it."""
    try:
        value = float(cell)
    except ValueError:
        raise ConfigError([f"{where}: {cell[:40]!r} is not a number"]) from None
    if not math.isfinite(value):
        raise ConfigError([f"{where}: {cell!r} is not finite"])
    return value
