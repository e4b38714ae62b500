"""A small valid config, and writing config text to a file, for the tests of configs and of the service."""

from __future__ import annotations

from pathlib import Path

VALID = """\
name: test_arm
joints:
  - name: j1
    type: revolute
    origin: {xyz: [0, 0, 0.1]}
    axis: [0, 0, 2]
    limits: {lower: -90deg, upper: 90deg, velocity: 2.0, acceleration: 5.0}
    servo: {id: 1, model: XM430-W350, offset: 10deg}
  - name: j2
    type: revolute
    origin: {xyz: [0, 0, 0.2], rpy: [0, 0, 0]}
    axis: [0, 1, 0]
    limits: {lower: -1.5, upper: 1.5, velocity: 2.0, acceleration: 5.0}
    servo: {id: 2, model: XM430-W350}
    shadows: [{id: 3, direction: -1}]
tool: {origin: {xyz: [0.1, 0, 0]}, approach: [1, 0, 0]}
rest: {j1: 0, j2: 30deg}
"""


def write(tmp_path: Path, text: str, name: str = "arm.yaml") -> Path:
    """Write a config file and return its path."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path
