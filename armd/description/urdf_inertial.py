"""Link masses from URDF ``<inertial>``: each moving joint's body as one mass at its centre of mass.

A moving joint carries its child link and every link fixed below it on the chain, down to the
next moving joint (or to the tool). Their ``<mass value>`` and ``<origin xyz>`` (the centre of
mass in the link's frame) are combined into one ``Inertial`` in the joint's frame; the inertia
tensor is not used (the simulator's load model has point masses only). A body whose links give
no mass, or only zero masses (placeholder links), gets none, and the load model's defaults apply.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np

from armd.description.safe_xml import Element
from armd.kinematics.transforms import transform
from armd.spec import Inertial, Origin

ChainStep = tuple[str, str, Origin, str]
"""A joint on the chain: (name, URDF type, origin, child link)."""


class Reader(Protocol):
    """What this module needs of the URDF reader: numbers and vectors, with problems recorded."""

    def problem(self, element: Element | None, where: str, what: str) -> None:
        """Record one problem at ``element``."""

    def number(self, element: Element, attribute: str, where: str) -> float | None:
        """A required finite number attribute, or None after recording why not."""

    def vector(self, element: Element | None, attribute: str, where: str,
               default: tuple[float, float, float]) -> tuple[float, float, float] | None:
        """Three finite numbers from an optional attribute, the default when absent, None if malformed."""


def body_inertials(links: Mapping[str, Element], chain: Sequence[ChainStep], reader: Reader) -> dict[str, Inertial]:
    """Moving joint name → the Inertial of its body (joints whose body has no mass are left out)."""
    bodies: dict[str, list[tuple[float, np.ndarray]]] = {}
    current: str | None = None
    placement = np.eye(4)  # the link's frame in the current joint's frame
    for name, kind, origin, child in chain:
        if kind == "fixed":
            placement = placement @ transform(origin.xyz, origin.rpy)
        else:
            current, placement = name, np.eye(4)
            bodies[current] = []
        if current is None or child not in links:
            continue
        mass = _link_mass(links[child], reader)
        if mass is not None and mass[0] > 0.0:
            bodies[current].append((mass[0], placement[:3, :3] @ mass[1] + placement[:3, 3]))
    inertials = {}
    for name, masses in bodies.items():
        total = sum(m for m, _ in masses)
        if total > 0.0:
            com = np.sum([m * c for m, c in masses], axis=0) / total
            inertials[name] = Inertial(total, (float(com[0]), float(com[1]), float(com[2])))
    return inertials


def _link_mass(link: Element, reader: Reader) -> tuple[float, np.ndarray] | None:
    """A link's (mass [kg], centre of mass in its frame), or None when it has no usable ``<inertial>``."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    where = f"link '{link.attrib.get('name', '')}'"
    mass_element = inertial.find("mass")
    if mass_element is None:
        reader.problem(inertial, where, '<inertial> has no <mass value="..."/>')
        return None
    mass = reader.number(mass_element, "value", where)
    com = reader.vector(inertial.find("origin"), "xyz", where, (0.0, 0.0, 0.0))
    if mass is None or com is None:
        return None
    if mass < 0.0:
        reader.problem(mass_element, where, f'<mass value="{mass:g}">: a mass cannot be negative')
        return None
    return mass, np.asarray(com, dtype=float)
