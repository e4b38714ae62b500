"""Strict reading of a YAML node tree that keeps each value's line and column.

PyYAML's ``safe_load`` forgets where values came from, silently keeps the last of two duplicate
keys and, following YAML 1.1, loads ``1e-4`` as a string. Here the file is only *composed* into
nodes (which carry their marks) and every value is read from the text the person wrote. Problems
are collected, not raised one by one, so that a user sees all of them at once, each as
``file:line:column: path.to.field: what is wrong``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import cast

import yaml

from armd.errors import ConfigError, suggestion

_NUMBER = re.compile(r"[+-]?(?:\d(?:_?\d)*(?:\.(?:\d(?:_?\d)*)?)?|\.\d(?:_?\d)*)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d(?:_?\d)*")
_DEGREE_SUFFIX = "deg"
_NON_FINITE = {".inf", ".nan", "inf", "nan", "infinity"}
_BOOL_TAG = "tag:yaml.org,2002:bool"
_NULL_TAG = "tag:yaml.org,2002:null"
_MERGE_TAG = "tag:yaml.org,2002:merge"
MAX_CONFIG_BYTES = 1_000_000  # an arm description is a few kB; a larger file is refused unread
MAX_NESTING = 64  # mappings and lists nested deeper than this are refused (the composer recurses)
MAX_NUMBER_CHARS = 64  # a number's text longer than this is refused before it is parsed


def child(path: str, key: str | int) -> str:
    """The field path of a key (``a.b``) or of a list index (``a[2]``) below ``path``."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


class Problems:
    """Every problem found in one file, kept with its position and reported in file order."""

    def __init__(self, source: str) -> None:
        self.source = source
        self._found: list[tuple[int, int, str]] = []

    def add(self, node: yaml.Node | None, path: str, message: str) -> None:
        """Record that the value at ``path`` (written at ``node``) is wrong, and how."""
        self.add_at(None if node is None else node.start_mark, path, message)

    def add_at(self, mark: yaml.Mark | None, path: str, message: str) -> None:
        """Record a problem at a mark of the file (None: the file as a whole)."""
        where = f"{path}: " if path else ""
        if mark is None:
            self._found.append((-1, 0, f"{self.source}: {where}{message}"))
            return
        place = f"{mark.line + 1}:{mark.column + 1}"
        self._found.append((mark.line, mark.column, f"{self.source}:{place}: {where}{message}"))

    def __bool__(self) -> bool:
        return bool(self._found)

    def messages(self) -> list[str]:
        """The problems as ``file:line:column: path: message`` lines, in file order."""
        return [text for _, _, text in sorted(self._found, key=lambda item: item[:2])]

    def raise_if_any(self) -> None:
        """Raise one ConfigError carrying every problem, if there is any."""
        if self._found:
            raise ConfigError(self.messages())


def compose_file(path: Path, problems: Problems) -> yaml.Node | None:
    """The node tree of a one-document YAML file, or None (with the problem recorded)."""
    try:
        if path.stat().st_size > MAX_CONFIG_BYTES:
            problems.add(None, "", f"the file is larger than {MAX_CONFIG_BYTES} bytes; is it an arm description?")
            return None
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        problems.add(None, "", f"cannot read the file: {error.strerror or error}")
        return None
    except UnicodeDecodeError as error:
        problems.add(None, "", f"not UTF-8 text: {error.reason} at byte {error.start}")
        return None
    return compose_text(text, problems)


def compose_text(text: str, problems: Problems) -> yaml.Node | None:
    """The node tree of a one-document YAML text (a file's, or one sent over the socket), or None."""
    if len(text.encode("utf-8")) > MAX_CONFIG_BYTES:
        problems.add(None, "", f"the text is larger than {MAX_CONFIG_BYTES} bytes; is it an arm description?")
        return None
    try:
        too_deep = _first_mark_deeper_than(text, MAX_NESTING)
        if too_deep is not None:
            problems.add_at(too_deep, "", f"mappings and lists nested too deeply (more than {MAX_NESTING} levels)")
            return None
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as error:
        what = error.problem or error.context or "invalid YAML"
        problems.add_at(error.problem_mark or error.context_mark, "", f"YAML syntax error: {what}")
        return None
    except yaml.YAMLError as error:
        problems.add(None, "", f"YAML error: {error}")
        return None
    if root is None:
        problems.add(None, "", "the file is empty")
    return root


def _first_mark_deeper_than(text: str, limit: int) -> yaml.Mark | None:
    """Where the nesting of ``text`` first exceeds ``limit`` levels, from the (iterative) parser's events."""
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > limit:
                return cast(yaml.Mark, event.start_mark)  # the pure-Python parser's Mark (SafeLoader)
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
    return None


def _describe(node: yaml.Node) -> str:
    """How a wrong value looks, for the ``(got ...)`` part of a message."""
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    if node.tag == _NULL_TAG:
        return "nothing"
    if node.tag == _BOOL_TAG:
        return f"boolean {node.value!r}"
    return repr(node.value)


class NodeReader:
    """Reads typed values out of nodes; a wrong value is recorded in ``problems`` and gives None."""

    def __init__(self, problems: Problems) -> None:
        self.problems = problems

    def error(self, node: yaml.Node | None, path: str, message: str) -> None:
        """Record a problem (shorthand for ``problems.add``)."""
        self.problems.add(node, path, message)

    def pairs(self, node: yaml.Node, path: str) -> list[tuple[yaml.Node, yaml.Node]] | None:
        """The (key, value) node pairs of a mapping, refusing duplicate and non-text keys."""
        if isinstance(node, yaml.ScalarNode) and node.tag == _NULL_TAG:
            return []
        if not isinstance(node, yaml.MappingNode):
            self.error(node, path, f"must be a mapping (got {_describe(node)})")
            return None
        seen: dict[str, yaml.Node] = {}
        pairs: list[tuple[yaml.Node, yaml.Node]] = []
        for key, value in node.value:
            if key.tag == _MERGE_TAG:
                self.error(key, path, "merge keys ('<<') are not supported; write the keys out")
                continue
            if not isinstance(key, yaml.ScalarNode):
                self.error(key, path, f"keys must be names (got {_describe(key)})")
                continue
            if key.value in seen:
                first = seen[key.value].start_mark
                where = f"line {first.line + 1}, column {first.column + 1}"
                self.error(key, child(path, key.value), f"duplicate key (first given at {where})")
                continue
            seen[key.value] = key
            pairs.append((key, value))
        return pairs

    def mapping(
        self,
        node: yaml.Node,
        path: str,
        allowed: Iterable[str],
        required: Iterable[str] = (),
    ) -> dict[str, yaml.Node] | None:
        """The values of a mapping with a fixed set of keys; unknown and missing keys are errors."""
        pairs = self.pairs(node, path)
        if pairs is None:
            return None
        allowed = set(allowed)
        values: dict[str, yaml.Node] = {}
        for key, value in pairs:
            if key.value not in allowed:
                hint = (
                    suggestion(key.value, allowed) if allowed else " (this section has no keys yet)"
                )
                self.error(key, child(path, key.value), f"unknown key{hint}")
                continue
            values[key.value] = value
        for name in required:
            if name not in values:
                self.error(node, child(path, name), "missing (this key is required)")
        return values

    def sequence(self, node: yaml.Node, path: str) -> list[yaml.Node] | None:
        """The item nodes of a list."""
        if not isinstance(node, yaml.SequenceNode):
            self.error(node, path, f"must be a list (got {_describe(node)})")
            return None
        return list(node.value)

    def sized_sequence(self, node: yaml.Node, path: str, size: int, requirement: str) -> list[yaml.Node] | None:
        """The item nodes of a list of ``size`` items; another count reports ``requirement`` and the count."""
        items = self.sequence(node, path)
        if items is not None and len(items) != size:
            self.error(node, path, f"{requirement} (got {len(items)})")
            return None
        return items

    def text(self, node: yaml.Node, path: str) -> str | None:
        """A non-empty string (any plain or quoted scalar that is not null or a boolean)."""
        if not isinstance(node, yaml.ScalarNode) or node.tag in (_NULL_TAG, _BOOL_TAG):
            self.error(node, path, f"must be a text (got {_describe(node)})")
            return None
        if not node.value.strip():
            self.error(node, path, "must not be empty")
            return None
        return node.value

    def choice(self, node: yaml.Node, path: str, options: Iterable[str]) -> str | None:
        """One of a fixed set of names."""
        value = self.text(node, path)
        options = list(options)
        if value is None:
            return None
        if value not in options:
            self.error(node, path, f"unknown value {value!r}{suggestion(value, options)}")
            return None
        return value

    def number(self, node: yaml.Node, path: str, *, angle: bool = False) -> float | None:
        """A finite number as written (``1e-4``, ``.5``, ``+3``); with ``angle`` also ``-90deg``."""
        kind = "an angle (radians, or a text like '-90deg')" if angle else "a number"
        if not isinstance(node, yaml.ScalarNode) or node.tag in (_NULL_TAG, _BOOL_TAG):
            self.error(node, path, f"must be {kind} (got {_describe(node)})")
            return None
        written = node.value.strip()
        if len(written) > MAX_NUMBER_CHARS:
            self.error(node, path, f"must be {kind}: the text is too long ({len(written)} characters)")
            return None
        factor = 1.0
        if written.endswith(_DEGREE_SUFFIX):
            if not angle:
                self.error(
                    node,
                    path,
                    f"must be a number; a 'deg' suffix is only for angles (got {written!r})",
                )
                return None
            written, factor = written.removesuffix(_DEGREE_SUFFIX).strip(), math.pi / 180.0
        if written.lower().lstrip("+-") in _NON_FINITE:
            self.error(node, path, f"must be finite (got {node.value!r})")
            return None
        if not _NUMBER.fullmatch(written):
            self.error(node, path, f"must be {kind} (got {node.value!r})")
            return None
        value = float(written.replace("_", "")) * factor
        if not math.isfinite(value):
            self.error(node, path, f"must be finite (got {node.value!r})")
            return None
        return value

    def boolean(self, node: yaml.Node, path: str) -> bool | None:
        """A YAML boolean (``true``/``false``; YAML 1.1 also ``yes``/``no``/``on``/``off``)."""
        if not isinstance(node, yaml.ScalarNode) or node.tag != _BOOL_TAG:
            self.error(node, path, f"must be true or false (got {_describe(node)})")
            return None
        return node.value.strip().lower() in ("true", "yes", "on")

    def integer(self, node: yaml.Node, path: str) -> int | None:
        """A whole number written as digits (``1.0`` and ``1e3`` are refused)."""
        if isinstance(node, yaml.ScalarNode) and len(node.value.strip()) > MAX_NUMBER_CHARS:
            self.error(node, path, f"must be an integer: the text is too long ({len(node.value.strip())} characters)")
            return None
        if (
            not isinstance(node, yaml.ScalarNode)
            or node.tag in (_NULL_TAG, _BOOL_TAG)
            or not _INTEGER.fullmatch(node.value.strip())
        ):
            self.error(node, path, f"must be an integer (got {_describe(node)})")
            return None
        return int(node.value.strip().replace("_", ""))

    def vector(
        self, node: yaml.Node, path: str, *, angle: bool = False
    ) -> tuple[float, float, float] | None:
        """Three numbers ``[x, y, z]`` (angles when ``angle``); every bad element is reported."""
        items = self.sized_sequence(node, path, 3, "must have 3 elements")
        if items is None:
            return None
        values = [self.number(item, child(path, i), angle=angle) for i, item in enumerate(items)]
        if any(value is None for value in values):
            return None
        return (values[0], values[1], values[2])  # type: ignore[return-value]
