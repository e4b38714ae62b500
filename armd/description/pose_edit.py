"""Named poses written into, or deleted from, a config file's text, every other byte kept as it was.

``armd pose save`` and ``armd pose delete`` edit the user's own file: comments, layout and the
order of entries stay, and only the one entry changes. The text is located from the YAML node
marks (PyYAML keeps the character index of every node), so no YAML is ever re-serialised. A pose
is written as a flow mapping in degrees (revolute) or metres (prismatic), as people write them.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence

import yaml

from armd.errors import ConfigError

DEGREE_DECIMALS = 2  # 0.01 deg, finer than a 4096-tick servo's 0.088 deg
METRE_DECIMALS = 5  # 0.01 mm


def pose_flow(joint_names: Sequence[str], q: Sequence[float], revolute: Sequence[bool]) -> str:
    """A pose as YAML flow text: ``{waist: 12.5deg, shoulder: -20deg, slide: 0.012}``."""
    items = []
    for name, value, is_revolute in zip(joint_names, q, revolute, strict=True):
        if not math.isfinite(value):
            raise ValueError(f"joint {name}: no measured position to save")
        text = (decimal_text(math.degrees(value), DEGREE_DECIMALS) if is_revolute
                else decimal_text(value, METRE_DECIMALS))
        items.append(f"{name}: {text}deg" if is_revolute else f"{name}: {text}")
    return "{" + ", ".join(items) + "}"


def with_pose(text: str, source: str, name: str, flow: str) -> str:
    """``text`` with pose ``name`` set to ``flow`` (replaced where it exists, else added after the last pose)."""
    poses = _poses_node(text, source)
    if poses is None:
        separator = "" if text.endswith("\n") or not text else "\n"
        return f"{text}{separator}\nposes:\n  {name}: {flow}\n"
    if not isinstance(poses, yaml.MappingNode):
        return splice(text, poses, "{" + f"{name}: {flow}" + "}", leading_space=_after_colon(text, poses))
    entries = poses.value
    for key, value in entries:
        if key.value == name:
            return splice(text, value, flow)
    if poses.flow_style or not entries:
        items = [_entry_text(text, key, value) for key, value in entries] + [f"{name}: {flow}"]
        return splice(text, poses, "{" + ", ".join(items) + "}")
    last_key, last_value = entries[-1]
    end = line_end(text, last_value.end_mark.index)
    indent = " " * last_key.start_mark.column
    return f"{text[:end]}\n{indent}{name}: {flow}{text[end:]}"


def without_pose(text: str, source: str, name: str) -> str:
    """``text`` with pose ``name`` removed; ValueError listing the poses if there is none of that name."""
    poses = _poses_node(text, source)
    entries = poses.value if isinstance(poses, yaml.MappingNode) else []
    names = [key.value for key, _value in entries]
    if not isinstance(poses, yaml.MappingNode) or name not in names:
        raise ValueError(f"no pose {name!r} in {source} (poses: {', '.join(names) or 'none'})")
    kept = [(key, value) for key, value in entries if key.value != name]
    if poses.flow_style or not kept:
        return splice(text, poses, "{" + ", ".join(_entry_text(text, k, v) for k, v in kept) + "}")
    key, value = entries[names.index(name)]
    start = text.rfind("\n", 0, key.start_mark.index) + 1
    end = line_end(text, value.end_mark.index)
    return text[:start] + text[end + 1 :]


def unified_diff(old: str, new: str, source: str) -> str:
    """What an edit changes, as a unified diff of the file."""
    lines = difflib.unified_diff(
        old.splitlines(keepends=True), new.splitlines(keepends=True), fromfile=source, tofile=f"{source} (new)"
    )
    return "".join(lines)


def decimal_text(value: float, decimals: int) -> str:
    """``value`` rounded to ``decimals`` places, without trailing zeros, an exponent or ``-0``."""
    text = f"{round(value, decimals) + 0.0:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _poses_node(text: str, source: str) -> yaml.Node | None:
    """The value node of the document's ``poses`` key (None when there is none)."""
    try:
        top = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as error:
        raise ConfigError([f"{source}: YAML syntax error: {error}"]) from None
    if not isinstance(top, yaml.MappingNode):
        raise ConfigError([f"{source}: the top level must be a mapping"])
    for key, value in top.value:
        if key.value == "poses":
            return value
    return None


def splice(text: str, node: yaml.Node, replacement: str, *, leading_space: bool = False) -> str:
    """``text`` with ``node``'s own characters replaced."""
    start, end = node.start_mark.index, node.end_mark.index
    return text[:start] + (" " if leading_space else "") + replacement + text[end:]


def _after_colon(text: str, node: yaml.Node) -> bool:
    """Whether an empty value sits right after its key's colon (``poses:``), so a space must be added."""
    return node.start_mark.index > 0 and text[node.start_mark.index - 1] == ":"


def _entry_text(text: str, key: yaml.Node, value: yaml.Node) -> str:
    """An entry as it is written: ``name: {...}``."""
    return text[key.start_mark.index : value.end_mark.index]


def line_end(text: str, index: int) -> int:
    """The index of the newline ending the line that holds ``index`` (the text's length on the last line)."""
    end = text.find("\n", index)
    return len(text) if end < 0 else end
