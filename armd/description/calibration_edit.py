"""A calibration written into a config file's text: servo offsets and directions, joint limits, every other byte kept.

``armd calibrate`` changes, for each joint, the ``offset`` and ``direction`` of its ``servo`` and of
each of its ``shadows``, and the ``lower`` and ``upper`` of its ``limits``: each value replaced where
it is written, or added to its mapping (flow or block) where it is not. Like ``armd.description
.pose_edit`` it works from the YAML node marks, so comments and layout stay as the user wrote them.
Angles are written in degrees to 0.01 deg, finer than a servo's tick (0.088 deg).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import yaml

from armd.description.pose_edit import DEGREE_DECIMALS, decimal_text, line_end, splice
from armd.errors import ConfigError
from armd.spec import ArmSpec, ServoSpec

Path = Sequence[str | int]
"""Where a mapping sits in the document: keys and list indexes from the top."""


def with_calibration(text: str, source: str, spec: ArmSpec) -> str:
    """``text`` with every joint's servo calibration and position limits set to ``spec``'s."""
    for index, joint in enumerate(spec.joints):
        primary, *shadows = joint.servos
        text = with_values(text, source, ("joints", index, "servo"), _servo_values(primary))
        for number, shadow in enumerate(shadows):
            text = with_values(text, source, ("joints", index, "shadows", number), _servo_values(shadow))
        limits = {"lower": _degrees(joint.limits.lower), "upper": _degrees(joint.limits.upper)}
        text = with_values(text, source, ("joints", index, "limits"), limits)
    return text


def with_values(text: str, source: str, path: Path, values: Mapping[str, str]) -> str:
    """``text`` with each key of the mapping at ``path`` set to its value text (replaced, or added last)."""
    for key, value in values.items():
        text = _with_value(text, _mapping_at(text, source, path), key, value)
    return text


def _servo_values(servo: ServoSpec) -> dict[str, str]:
    """A servo's calibration as value texts."""
    return {"offset": _degrees(servo.offset), "direction": str(servo.direction)}


def _degrees(value: float) -> str:
    """An angle [rad] as ``12.34deg``."""
    return f"{decimal_text(math.degrees(value), DEGREE_DECIMALS)}deg"


def _mapping_at(text: str, source: str, path: Path) -> yaml.MappingNode:
    """The mapping node at ``path``; ConfigError naming the path where the document has none."""
    try:
        node: yaml.Node | None = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as error:
        raise ConfigError([f"{source}: YAML syntax error: {error}"]) from None
    where = ""
    for step in path:
        where = f"{where}[{step}]" if isinstance(step, int) else f"{where}.{step}".lstrip(".")
        if isinstance(step, int) and isinstance(node, yaml.SequenceNode) and step < len(node.value):
            node = node.value[step]
        elif isinstance(step, str) and isinstance(node, yaml.MappingNode):
            node = next((value for key, value in node.value if key.value == step), None)
        else:
            node = None
        if node is None:
            break
    if not isinstance(node, yaml.MappingNode):
        raise ConfigError([f"{source}: {where}: expected a mapping to write the calibration into"])
    return node


def _with_value(text: str, mapping: yaml.MappingNode, key: str, value: str) -> str:
    """``text`` with ``key: value`` in ``mapping``: its value replaced, or the entry added after the last one."""
    for key_node, value_node in mapping.value:
        if key_node.value == key:
            return splice(text, value_node, value)
    if mapping.flow_style:
        close = text.rindex("}", 0, mapping.end_mark.index)
        separator = ", " if mapping.value else ""
        return f"{text[:close]}{separator}{key}: {value}{text[close:]}"
    last_key, last_value = mapping.value[-1]
    end = line_end(text, last_value.end_mark.index)
    return f"{text[:end]}\n{' ' * last_key.start_mark.column}{key}: {value}{text[end:]}"
