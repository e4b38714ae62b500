"""URDF <collision> elements of the links on an imported chain → armd collision shapes, per body.

A link after a moving joint belongs to that joint's body; links reached through fixed joints belong
to the body before them, placed by those joints' origins (links before the first moving joint: the
base). Cylinders become the capsules that contain them (the same segment and radius, so slightly
larger at the ends), spheres and boxes stay as they are. A mesh cannot be read here: it gets a
stand-in, a capsule from its link's frame to the next joint on the chain, of ``MESH_RADIUS``, and a
note that says to review it.

The stand-in runs the full length, joint origin to joint origin, its round ends over both joints:
a real link is widest at its joints (the motor housings), where a folded wrist meets the elbow, so
a capsule ending short of them would miss real contacts, and a smaller radius would thin the
placeholder everywhere. It does overlap the body two steps along the chain when the link between
is shorter than two radii and the margin (the Panda's joint1 and joint2 share an origin), and
ending short would not cure that: across a link of length zero the two ends meet at the shared
origin whatever the angle between the links. So the geometry stays, and the import allows the
pairs that only stand-ins keep in contact in every sampled pose (``armd.description.urdf_contacts``);
``LinkShapes.real`` keeps the URDF's own shapes apart, so a pair of those is never allowed that way.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from armd.description.safe_xml import Element
from armd.kinematics.transforms import transform
from armd.spec import BoxSpec, CapsuleSpec, Origin, Shape, SphereSpec

MESH_RADIUS = 0.04  # [m] the radius of the capsule standing in for a collision mesh (to review)

Compose = Callable[[list[Origin]], Origin]
ReadOrigin = Callable[[Element, str], "Origin | None"]


def _point(origin: Origin, local: Sequence[float]) -> tuple[float, float, float]:
    """A point given in a frame placed at ``origin``, in the outer frame."""
    x, y, z = (transform(origin.xyz, origin.rpy) @ np.array([*local, 1.0]))[:3]
    return float(x), float(y), float(z)


def _numbers(element: Element, attribute: str) -> list[float] | None:
    """The numbers of an attribute ("0.1 0.2 0.3"), None if absent or malformed."""
    try:
        return [float(part) for part in element.attrib[attribute].split()]
    except (KeyError, ValueError):
        return None


@dataclass(frozen=True)
class LinkShapes:
    """The imported shapes per body, the URDF's own among them (no stand-ins), and notes on the stand-ins."""

    shapes: dict[str, tuple[Shape, ...]]
    real: dict[str, tuple[Shape, ...]]
    notes: tuple[str, ...]


def link_shapes(
    links: dict[str, Element],
    chain: Sequence[tuple[str, str, Origin, str]],
    base: str,
    read_origin: ReadOrigin,
    compose: Compose,
) -> LinkShapes:
    """Shapes per body and notes, from ``chain``: (joint name, joint type, origin, child link) base → tip."""
    shapes: dict[str, list[Shape]] = {}
    real: dict[str, list[Shape]] = {}
    notes: list[str] = []
    body, placement = base, Origin()
    steps = [(None, "fixed", Origin(), base), *chain]
    for index, (name, kind, origin, link) in enumerate(steps):
        if kind == "fixed":
            placement = compose([placement, origin])
        else:
            body, placement = name or base, Origin()
        following = compose([placement, steps[index + 1][2]]) if index + 1 < len(steps) else None
        element = links.get(link)
        for collision in [] if element is None else element.findall("collision"):
            shape = _shape(collision, compose([placement, read_origin(collision, f"link '{link}'") or Origin()]))
            if shape is None:
                end = (0.0, 0.0, 0.0) if following is None else following.xyz
                shape = _stand_in(placement.xyz, end)
                notes.append(
                    f"link '{link}' collides with a mesh (or a geometry armd does not read): it became a "
                    f"{MESH_RADIUS * 1000:g} mm capsule from the link to the next joint; review it"
                )
            else:
                real.setdefault(body, []).append(shape)
            shapes.setdefault(body, []).append(shape)
    return LinkShapes(
        {key: tuple(value) for key, value in shapes.items()},
        {key: tuple(value) for key, value in real.items()},
        tuple(notes),
    )


def _stand_in(start: tuple[float, float, float], end: tuple[float, float, float]) -> Shape:
    """The capsule of ``MESH_RADIUS`` from ``start`` to ``end`` standing in for a mesh (a sphere if they meet)."""
    if end == start:
        return SphereSpec(center=start, radius=MESH_RADIUS)
    return CapsuleSpec(start=start, end=end, radius=MESH_RADIUS)


def _shape(collision: Element, placed: Origin) -> Shape | None:
    """The armd shape of one <collision> placed in its body's frame, None for a mesh or a bad geometry."""
    geometry = collision.find("geometry")
    if geometry is None:
        return None
    cylinder, sphere, box = geometry.find("cylinder"), geometry.find("sphere"), geometry.find("box")
    if cylinder is not None:
        radius, length = _numbers(cylinder, "radius"), _numbers(cylinder, "length")
        if radius and length and radius[0] > 0 and length[0] > 0:
            half = 0.5 * length[0]
            return CapsuleSpec(
                start=_point(placed, (0.0, 0.0, -half)), end=_point(placed, (0.0, 0.0, half)), radius=radius[0]
            )
    if sphere is not None:
        radius = _numbers(sphere, "radius")
        if radius and radius[0] > 0:
            return SphereSpec(center=placed.xyz, radius=radius[0])
    if box is not None:
        size = _numbers(box, "size")
        if size and len(size) == 3 and min(size) > 0:
            return BoxSpec(size=(size[0], size[1], size[2]), origin=placed)
    return None
