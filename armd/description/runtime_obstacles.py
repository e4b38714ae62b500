"""Run-time obstacles (the socket's ``set_obstacles``) read by the config's own keep-out reader.

The params arrive as JSON values; here they become YAML nodes (without marks) so that
``read_keep_out``, the one reader of ``workspace.keep_out``, checks them: the same schema, the same
messages. A problem comes back as ``ObstacleProblem`` naming its place (``obstacles[3].radius``)
instead of a file line. As in a config, a number may be written as text (``"45deg"`` for an angle).
"""

from __future__ import annotations

import math
from typing import Any

import yaml

from armd.description.collision_reader import read_keep_out
from armd.description.yaml_nodes import NodeReader, Problems
from armd.spec import ObstacleSpec

UNNAMED = "obstacle"  # an obstacle given without a name is called obstacle[index]


class ObstacleProblem(ValueError):
    """The first problem of a run-time obstacle list: ``path`` (``obstacles[2].size``) and what is wrong."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}")


class _Collected(Problems):
    """Problems kept as (path, message), in the order found: params have no lines to sort by."""

    def __init__(self) -> None:
        super().__init__("params")
        self.found: list[tuple[str, str]] = []

    def add_at(self, mark: yaml.Mark | None, path: str, message: str) -> None:
        self.found.append((path, message))


def _node(value: Any) -> yaml.Node:
    """A JSON value as the YAML node a config would hold for it (numbers keep their written text)."""
    if isinstance(value, dict):
        return yaml.MappingNode("tag:yaml.org,2002:map", [(_node(str(k)), _node(v)) for k, v in value.items()])
    if isinstance(value, list):
        return yaml.SequenceNode("tag:yaml.org,2002:seq", [_node(item) for item in value])
    if value is None:
        return yaml.ScalarNode("tag:yaml.org,2002:null", "null")
    if isinstance(value, bool):
        return yaml.ScalarNode("tag:yaml.org,2002:bool", "true" if value else "false")
    if isinstance(value, (int, float)):
        text = repr(float(value)) if isinstance(value, float) and not math.isfinite(value) else repr(value)
        return yaml.ScalarNode("tag:yaml.org,2002:float", text)
    return yaml.ScalarNode("tag:yaml.org,2002:str", str(value))


def read_obstacles(value: Any, path: str = "obstacles") -> tuple[ObstacleSpec, ...]:
    """Keep-out shapes from a JSON list (the ``workspace.keep_out`` schema); ObstacleProblem for the first bad one."""
    problems = _Collected()
    obstacles = read_keep_out(NodeReader(problems), _node(value), path, UNNAMED)
    if problems.found:
        raise ObstacleProblem(*problems.found[0])
    return obstacles
