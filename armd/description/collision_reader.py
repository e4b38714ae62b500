"""The collision part of a YAML arm description: shapes per body, allowed pairs, margin, workspace.

Shapes are listed under ``collision:`` of a joint (its link, in the joint's frame), of ``base:``
(the base frame) and of ``tool:`` or ``gripper:`` (both in the tool frame)::

    collision:
      - {type: capsule, from: [0, 0, 0], to: [0.05, 0, 0.25], radius: 0.035}
      - {type: sphere, center: [0, 0, 0.02], radius: 0.03}
      - {type: box, center: [0, 0, 0.03], size: [0.1, 0.1, 0.06], rpy: [0, 0, 45deg]}

At the top level, ``collision: {margin: 0.005, allow: [[link_a, link_b], ...]}`` and
``workspace: {z_min: 0.0, bounds: {min: [x, y, z], max: [x, y, z]}, keep_out: [shapes, each with
an optional name]}``. The sections' own structure (unknown keys, mappings) is checked by the main
reader; this module reads the values and records every problem with its place, like the rest.
"""

from __future__ import annotations

import yaml

from armd.description.yaml_nodes import NodeReader, child, suggestion
from armd.spec import (
    DEFAULT_COLLISION_MARGIN,
    SHAPE_KINDS,
    BoxSpec,
    CapsuleSpec,
    CollisionSpec,
    ObstacleSpec,
    Origin,
    Shape,
    SphereSpec,
    WorkspaceSpec,
)

SHAPE_KEYS = {
    "capsule": (("type", "from", "to", "radius"), ("from", "to", "radius")),
    "sphere": (("type", "center", "radius"), ("center", "radius")),
    "box": (("type", "center", "size", "rpy"), ("size",)),
}  # kind → (allowed keys, required keys)
ENVIRONMENT_NAMES = ("floor", "bounds")  # what ``allow`` may pair a link with besides bodies and obstacles
DEFAULT_NAMES = {"base": "base_link", "tool": "tool"}


def _value(node: yaml.Node | None, key: str) -> yaml.Node | None:
    """The value node of ``key`` in a mapping node (None when absent or not a mapping)."""
    if not isinstance(node, yaml.MappingNode):
        return None
    for key_node, value in node.value:
        if isinstance(key_node, yaml.ScalarNode) and key_node.value == key:
            return value
    return None


def _name(node: yaml.Node | None, default: str) -> str:
    """The ``name`` written in a section (the main reader validates it), else the default."""
    value = _value(node, "name")
    return value.value if isinstance(value, yaml.ScalarNode) and value.value.strip() else default


def read_geometry(r: NodeReader, top: dict[str, yaml.Node]) -> tuple[CollisionSpec, WorkspaceSpec]:
    """The collision shapes, allowed pairs, margin and workspace of a description's top-level sections."""
    shapes: dict[str, tuple[Shape, ...]] = {}
    base = _name(top.get("base"), DEFAULT_NAMES["base"])
    tool = _name(top.get("tool"), DEFAULT_NAMES["tool"])
    sections: list[tuple[str, yaml.Node | None, str]] = [(base, top.get("base"), "base")]
    joints = top.get("joints")
    joint_names = []
    if isinstance(joints, yaml.SequenceNode):
        for index, joint in enumerate(joints.value):
            name = _name(joint, "")
            if name:
                joint_names.append(name)
                sections.append((name, joint, child("joints", index)))
    sections += [(tool, top.get("tool"), "tool"), (tool, top.get("gripper"), "gripper")]
    for body, node, path in sections:
        listed = _value(node, "collision")
        if listed is not None:
            shapes[body] = shapes.get(body, ()) + _shape_list(r, listed, child(path, "collision"))
    workspace = _workspace(r, top.get("workspace"))
    bodies = {base, *joint_names, tool, *(o.name for o in workspace.keep_out), *ENVIRONMENT_NAMES}
    return _collision(r, top.get("collision"), shapes, bodies), workspace


def _shape_list(r: NodeReader, node: yaml.Node, path: str) -> tuple[Shape, ...]:
    """A list of shapes; the bad ones are reported and left out."""
    items = r.sequence(node, path) or []
    found = (_shape(r, item, child(path, index)) for index, item in enumerate(items))
    return tuple(shape for shape in found if shape is not None)


def _shape(r: NodeReader, node: yaml.Node, path: str, extra: tuple[str, ...] = ()) -> Shape | None:
    """One capsule, sphere or box; ``extra`` keys are allowed besides the kind's own (and ignored here)."""
    kind_node = _value(node, "type")
    if kind_node is None:
        r.mapping(node, path, ("type", *extra), required=("type",))
        return None
    kind = r.choice(kind_node, child(path, "type"), SHAPE_KINDS)
    if kind is None:
        return None
    allowed, required = SHAPE_KEYS[kind]
    values = r.mapping(node, path, (*allowed, *extra), required=required)
    if values is None or any(key not in values for key in required):
        return None
    if kind == "box":
        size = _positive_vector(r, values["size"], child(path, "size"))
        center = r.vector(values["center"], child(path, "center")) if "center" in values else (0.0, 0.0, 0.0)
        rpy = r.vector(values["rpy"], child(path, "rpy"), angle=True) if "rpy" in values else (0.0, 0.0, 0.0)
        if size is None or center is None or rpy is None:
            return None
        return BoxSpec(size=size, origin=Origin(xyz=center, rpy=rpy))
    radius = _positive(r, values["radius"], child(path, "radius"))
    if kind == "sphere":
        center = r.vector(values["center"], child(path, "center"))
        return None if center is None or radius is None else SphereSpec(center=center, radius=radius)
    start = r.vector(values["from"], child(path, "from"))
    end = r.vector(values["to"], child(path, "to"))
    if start is None or end is None or radius is None:
        return None
    return CapsuleSpec(start=start, end=end, radius=radius)


def _positive(r: NodeReader, node: yaml.Node, path: str) -> float | None:
    """A length that must be greater than zero [m]."""
    value = r.number(node, path)
    if value is not None and value <= 0.0:
        r.error(node, path, f"must be positive (got {value:g})")
        return None
    return value


def _positive_vector(r: NodeReader, node: yaml.Node, path: str) -> tuple[float, float, float] | None:
    """Three lengths, each greater than zero [m]."""
    vector = r.vector(node, path)
    if vector is not None and min(vector) <= 0.0:
        r.error(node, path, f"every edge length must be positive (got {list(vector)})")
        return None
    return vector


def _collision(
    r: NodeReader, node: yaml.Node | None, shapes: dict[str, tuple[Shape, ...]], bodies: set[str]
) -> CollisionSpec:
    """The top-level ``collision`` section: margin [m] and the allowed pairs, named bodies only."""
    values = r.mapping(node, "collision", ("margin", "allow")) if node is not None else None
    values = values or {}
    margin = DEFAULT_COLLISION_MARGIN
    if "margin" in values:
        read = r.number(values["margin"], "collision.margin")
        if read is not None and read < 0.0:
            r.error(values["margin"], "collision.margin", f"must not be negative (got {read:g})")
        elif read is not None:
            margin = read
    allow = []
    if "allow" in values:
        for index, item in enumerate(r.sequence(values["allow"], "collision.allow") or []):
            pair = _pair(r, item, child("collision.allow", index), bodies)
            if pair is not None:
                allow.append(pair)
    return CollisionSpec(shapes=shapes, allow=tuple(allow), margin=margin)


def _pair(r: NodeReader, node: yaml.Node, path: str, bodies: set[str]) -> tuple[str, str] | None:
    """Two different body names ``[a, b]``."""
    items = r.sized_sequence(node, path, 2, "must name 2 bodies")
    if items is None:
        return None
    names = [r.text(item, child(path, i)) for i, item in enumerate(items)]
    ok = True
    for i, (item, name) in enumerate(zip(items, names, strict=True)):
        if name is not None and name not in bodies:
            r.error(item, child(path, i), f"unknown body {name!r}{suggestion(name, bodies)}")
            ok = False
    if names[0] is None or names[1] is None or not ok:
        return None
    if names[0] == names[1]:
        r.error(node, path, f"a body is never checked against itself (got {names[0]!r} twice)")
        return None
    return names[0], names[1]


def _workspace(r: NodeReader, node: yaml.Node | None) -> WorkspaceSpec:
    """The ``workspace`` section: floor height, bounds and keep-out obstacles."""
    if node is None:
        return WorkspaceSpec()
    values = r.mapping(node, "workspace", ("z_min", "bounds", "keep_out")) or {}
    z_min = r.number(values["z_min"], "workspace.z_min") if "z_min" in values else None
    bounds = _bounds(r, values["bounds"]) if "bounds" in values else None
    obstacles = read_keep_out(r, values["keep_out"], "workspace.keep_out", "keep_out") if "keep_out" in values else ()
    return WorkspaceSpec(z_min=z_min, bounds=bounds, keep_out=obstacles)


def read_keep_out(r: NodeReader, node: yaml.Node, path: str, unnamed: str) -> tuple[ObstacleSpec, ...]:
    """A list of keep-out shapes in the base frame, each with an optional unique ``name`` (default
    ``<unnamed>[index]``): the config's ``workspace.keep_out`` and the run-time obstacles alike."""
    obstacles: list[ObstacleSpec] = []
    seen: set[str] = set()
    for index, item in enumerate(r.sequence(node, path) or []):
        where = child(path, index)
        shape = _shape(r, item, where, extra=("name",))
        name_node = _value(item, "name")
        name = r.text(name_node, child(where, "name")) if name_node is not None else f"{unnamed}[{index}]"
        if name is not None and name in seen:
            r.error(name_node, child(where, "name"), f"duplicate obstacle name {name!r}")
            name = None
        if shape is not None and name is not None:
            seen.add(name)
            obstacles.append(ObstacleSpec(name=name, shape=shape))
    return tuple(obstacles)


def _bounds(r: NodeReader, node: yaml.Node) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
    """``{min: [x, y, z], max: [x, y, z]}`` with min < max on every axis [m]."""
    values = r.mapping(node, "workspace.bounds", ("min", "max"), required=("min", "max"))
    if values is None or "min" not in values or "max" not in values:
        return None
    low = r.vector(values["min"], "workspace.bounds.min")
    high = r.vector(values["max"], "workspace.bounds.max")
    if low is None or high is None:
        return None
    if any(a >= b for a, b in zip(low, high, strict=True)):
        r.error(values["max"], "workspace.bounds.max", f"must exceed min on every axis (got {list(low)}..{list(high)})")
        return None
    return low, high
