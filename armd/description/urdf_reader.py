"""URDF → ArmSpec: the serial chain between two links of a robot description, as an armd arm.

What is taken from the URDF, walking the joints from ``base`` down to ``tip``:

- revolute and prismatic joints become armd joints with their origin (xyz/rpy, URDF convention),
  unit axis, and limits (lower, upper, velocity). URDF has no acceleration limit, so armd's is
  ``velocity / ACCELERATION_TIME`` (full speed in half a second) and says so;
- a continuous joint becomes a revolute joint limited to one servo turn, [−π, π];
- fixed joints are folded into the next moving joint's origin, and those after the last moving
  joint into the tool frame, whose name is the tip link's (so ``tip`` may be any link below the
  last moving joint, a TCP frame for example);
- mimic joints (gripper fingers) and other moving joints branching off the chain are left out and
  reported in ``UrdfImport.notes``; a mimic, floating or planar joint *on* the chain is refused;
- each moving joint's ``inertial`` is the mass and centre of mass of its child link and the links
  fixed below it (``armd.description.urdf_inertial``), for the simulator's load model.
- the links' ``<collision>`` become shapes, a mesh a capsule standing in for it
  (``armd.description.urdf_collision``); pairs only the stand-ins keep in contact in every sampled
  pose are allowed, and those and a colliding rest pose reported (``armd.description.urdf_contacts``).

Every problem is reported as ``file:line:column: where: what is wrong``, all of them at once, in
one ``ConfigError``. The file is read with ``armd.description.safe_xml`` (expat with DTDs refused: no entity
expansion, no external entities; see there why not ElementTree or defusedxml).
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

import numpy as np

from armd.description.safe_xml import Element, XmlError, parse_file
from armd.description.urdf_collision import link_shapes
from armd.description.urdf_contacts import ContactReview, review_contacts
from armd.description.urdf_inertial import body_inertials
from armd.errors import ConfigError
from armd.kinematics.transforms import matrix_to_rpy, transform
from armd.spec import ArmSpec, CollisionSpec, JointSpec, Limits, Origin, ToolSpec

log = logging.getLogger(__name__)

CONTINUOUS_LIMIT = math.pi  # a continuous joint is limited to [−π, π]: one servo turn in position mode
ACCELERATION_TIME = 0.5  # s to reach the velocity limit: URDF has no acceleration limit, this makes one
MOVING_TYPES = ("revolute", "continuous", "prismatic")
REFUSED_TYPES = ("floating", "planar")
MAX_LINKS = 5000  # published robot descriptions have tens to a few hundred links
JOINT_TYPES = (*MOVING_TYPES, "fixed", *REFUSED_TYPES)
DEFAULT_AXIS = (1.0, 0.0, 0.0)  # the URDF specification's default joint axis
DEFAULT_APPROACH = (1.0, 0.0, 0.0)  # armd's default tool approach axis, used when the URDF gives no hint
AXIS_SNAP = 1e-6  # approach components below this are noise (a truncated π/2 in the file) and become 0
XACRO_MARKERS = ("${", "$(")  # unexpanded xacro substitutions in an attribute value
DID_YOU_MEAN_CUTOFF = 0.6  # difflib similarity above which a link name is offered as a correction


@dataclass(frozen=True)
class UrdfImport:
    """An imported chain: the spec, notes on the whole import, notes per joint name and on the tool, and
    what its collision model touches (pairs allowed for the mesh stand-ins, a colliding rest pose)."""

    spec: ArmSpec
    notes: tuple[str, ...] = ()
    joint_notes: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    tool_notes: tuple[str, ...] = ()
    contacts: ContactReview = field(default_factory=ContactReview)


@dataclass(frozen=True)
class _Joint:
    """A URDF joint as far as the tree needs it: its element, name, type and the two links it joins."""

    element: Element
    name: str
    type: str
    parent: str
    child: str

    @property
    def mimic(self) -> str | None:
        """The name of the joint this one mimics, or None."""
        mimic = self.element.find("mimic")
        return None if mimic is None else mimic.attrib.get("joint", "?")


class _Reader:
    """Reads attributes of one file's elements, collecting every problem with its line and column."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.problems: list[str] = []

    def problem(self, element: Element | None, where: str, what: str) -> None:
        """Record one problem; an element gives its place, None the file alone."""
        place = self.source if element is None else f"{self.source}:{element.line}:{element.column}"
        self.problems.append(f"{place}: {where}: {what}" if where else f"{place}: {what}")

    def text(self, element: Element, attribute: str, where: str) -> str | None:
        """A required, non-empty attribute, or None after recording that it is missing."""
        value = element.attrib.get(attribute, "").strip()
        if not value:
            self.problem(element, where, f'<{element.tag}> has no {attribute}="..." attribute')
            return None
        return value

    def number(self, element: Element, attribute: str, where: str) -> float | None:
        """A required finite number attribute, or None after recording why not."""
        value = self.text(element, attribute, where)
        if value is None:
            return None
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not math.isfinite(number):
            self.problem(element, where, f'<{element.tag} {attribute}="{value}">: not a finite number')
            return None
        return number

    def vector(
        self, element: Element | None, attribute: str, where: str, default: tuple[float, float, float]
    ) -> tuple[float, float, float] | None:
        """Three finite numbers from an optional attribute ("x y z"), the default when absent, None if malformed."""
        if element is None or attribute not in element.attrib:
            return default
        value = element.attrib[attribute]
        try:
            numbers = tuple(float(part) for part in value.split())
        except ValueError:
            numbers = ()
        if len(numbers) != 3 or not all(math.isfinite(n) for n in numbers):
            self.problem(element, where, f'<{element.tag} {attribute}="{value}">: expected three finite numbers')
            return None
        return numbers

    def origin(self, element: Element, where: str) -> Origin | None:
        """The <origin> child of a joint (identity when absent), None if malformed."""
        origin = element.find("origin")
        xyz = self.vector(origin, "xyz", where, (0.0, 0.0, 0.0))
        rpy = self.vector(origin, "rpy", where, (0.0, 0.0, 0.0))
        return None if xyz is None or rpy is None else Origin(xyz, rpy)


def load_urdf(path: str | Path, *, base: str, tip: str) -> ArmSpec:
    """The armd arm of the chain from link ``base`` to link ``tip`` of a URDF file (notes go to the log,
    what the user must look at in the collision model as warnings)."""
    imported = read_urdf(path, base=base, tip=tip)
    for note in imported.notes:
        log.info("%s: %s", path, note)
    for warning in imported.contacts.warnings():
        log.warning("%s: %s", path, warning)
    return imported.spec


def read_urdf(path: str | Path, *, base: str, tip: str) -> UrdfImport:
    """Import the chain from ``base`` to ``tip``, with notes on what was changed or left out.

    Raises ConfigError listing every problem found, each with its file, line and column.
    """
    source = str(path)
    try:
        root = parse_file(path)
    except OSError as error:
        raise ConfigError([f"{source}: cannot read the file: {error.strerror or error}"]) from None
    except XmlError as error:
        raise ConfigError([f"{source}:{error.line}:{error.column}: not a readable URDF: {error.message}"]) from None
    return _Importer(source, root).run(base, tip)


class _Importer:
    """One import: the parsed document, its links and joints, and the problems found on the way."""

    def __init__(self, source: str, root: Element) -> None:
        self.source = source
        self.root = root
        self.reader = _Reader(source)

    def run(self, base: str, tip: str) -> UrdfImport:
        """Check the document, find the path from base to tip, and build the spec from it."""
        self._refuse_xacro()
        if self.root.tag != "robot":
            self._fail(self.root, "", f"the root element is <{self.root.tag}>, not <robot>: this is not a URDF")
        links = self._links()
        joints = self._joints(links)
        self._raise_problems()
        path = self._path(links, joints, base, tip)
        return self._build(path, joints, base, tip)

    def _fail(self, element: Element | None, where: str, what: str) -> NoReturn:
        """Raise at once, with this problem and any recorded before it."""
        self.reader.problem(element, where, what)
        raise ConfigError(self.reader.problems)

    def _raise_problems(self) -> None:
        """Raise ConfigError with every problem recorded so far, if any."""
        if self.reader.problems:
            raise ConfigError(self.reader.problems)

    def _refuse_xacro(self) -> None:
        """A xacro source (macros, includes, ${...} or $(...)) must be expanded before import."""
        for element in self.root.iter():
            unexpanded = [v for v in element.attrib.values() if any(m in v for m in XACRO_MARKERS)]
            if element.tag.startswith("xacro:") or unexpanded:
                shown = f"<{element.tag}>" if element.tag.startswith("xacro:") else repr(unexpanded[0])
                name = Path(self.source).name
                expanded = (
                    name.removesuffix(".xacro") if name.endswith(".xacro") else f"{Path(name).stem}.expanded.urdf"
                )
                self._fail(
                    element,
                    "",
                    f"this is a xacro file ({shown}), not plain URDF: expand it first, "
                    f"e.g. `xacro {name} > {expanded}` (xacro comes with ROS, or `pip install xacro`)",
                )

    def _links(self) -> list[str]:
        """The names of the robot's links in document order; duplicates and nameless links are problems."""
        elements = self.root.findall("link")
        if len(elements) > MAX_LINKS:
            self._fail(elements[MAX_LINKS], "", f"more than {MAX_LINKS} links: this is not an arm's description")
        names: list[str] = []
        seen: set[str] = set()
        for element in elements:
            name = self.reader.text(element, "name", "link")
            if name is None:
                continue
            if name in seen:
                self.reader.problem(element, f"link '{name}'", "a second link with this name")
            seen.add(name)
            names.append(name)
        return names

    def _joints(self, links: list[str]) -> dict[str, _Joint]:
        """Every joint by child link name; a joint that is malformed in its structure is a problem."""
        by_child: dict[str, _Joint] = {}
        seen: set[str] = set()
        known = set(links)
        for element in self.root.findall("joint"):
            name = self.reader.text(element, "name", "joint")
            where = f"joint '{name}'" if name else "joint"
            kind = self.reader.text(element, "type", where)
            ends = {}
            for end in ("parent", "child"):
                end_element = element.find(end)
                if end_element is None:
                    self.reader.problem(element, where, f'has no <{end} link="..."/>')
                    continue
                link = self.reader.text(end_element, "link", where)
                if link is not None and link not in known:
                    self.reader.problem(end_element, where, f'<{end} link="{link}">: no such link in the file')
                ends[end] = link
            if kind is not None and kind not in JOINT_TYPES:
                self.reader.problem(
                    element, where, f'type "{kind}" is not a URDF joint type ({", ".join(JOINT_TYPES)})'
                )
                kind = None
            if name in seen:
                self.reader.problem(element, where, "a second joint with this name")
            if name is None or kind is None or ends.get("parent") is None or ends.get("child") is None:
                continue
            seen.add(name)
            joint = _Joint(element, name, kind, str(ends["parent"]), str(ends["child"]))
            if joint.child in by_child:
                first = by_child[joint.child].name
                self.reader.problem(element, where, f"link '{joint.child}' already has parent joint '{first}'")
            by_child[joint.child] = joint
        self._refuse_cycles(by_child)
        return by_child

    def _refuse_cycles(self, joints: dict[str, _Joint]) -> None:
        """Record a problem for each cycle of joints, naming the joint that closes it (the last one written).

        Each link has at most one parent joint, so following parents from every link finds each cycle
        once; links already walked are not walked again (linear in the number of joints).
        """
        order = {joint.name: index for index, joint in enumerate(joints.values())}
        walked: dict[str, int] = {}
        for walk, start in enumerate(joints):
            upward: list[str] = []
            link = start
            while link in joints and link not in walked:
                walked[link] = walk
                upward.append(link)
                link = joints[link].parent
            if walked.get(link) != walk:
                continue
            cycle = upward[upward.index(link):]
            closing = max((joints[child] for child in cycle), key=lambda joint: order[joint.name])
            cut = cycle.index(closing.parent)
            from_parent_up = cycle[cut:] + cycle[:cut]
            links = " → ".join([*reversed(from_parent_up), closing.child])
            self.reader.problem(closing.element, f"joint '{closing.name}'", f"closes a cycle of joints: {links}")

    def _path(self, links: list[str], joints: dict[str, _Joint], base: str, tip: str) -> list[_Joint]:
        """The joints from base down to tip, in that order."""
        for role, name in (("base", base), ("tip", tip)):
            if name not in links:
                self.reader.problem(None, "", f"{role} link '{name}' not found; {_did_you_mean(name, links)}")
        self._raise_problems()
        ancestors = self._ancestors(tip, joints, stop=base)
        path = [joints[link] for link in ancestors[:-1]]
        if ancestors[-1] != base:
            hint = f"; '{base}' is below '{tip}': swap base and tip" if tip in self._ancestors(base, joints) else ""
            self._fail(
                None,
                "",
                f"no chain from base '{base}' down to tip '{tip}': above '{tip}' are {' → '.join(ancestors)}{hint}",
            )
        return path[::-1]

    @staticmethod
    def _ancestors(link: str, joints: dict[str, _Joint], stop: str | None = None) -> list[str]:
        """The link and the links above it, nearest first, up to the root or ``stop`` (cycles are refused before)."""
        ancestors = [link]
        while ancestors[-1] != stop and ancestors[-1] in joints:
            ancestors.append(joints[ancestors[-1]].parent)
        return ancestors

    def _build(self, path: list[_Joint], joints: dict[str, _Joint], base: str, tip: str) -> UrdfImport:
        """The spec of the path: moving joints with fixed ones folded in, and the tool frame."""
        specs: list[JointSpec] = []
        joint_notes: dict[str, tuple[str, ...]] = {}
        pending: list[Origin] = []
        folded: list[str] = []
        for joint in path:
            where = f"joint '{joint.name}'"
            origin = self.reader.origin(joint.element, where)
            if joint.type == "fixed":
                pending.append(origin or Origin())
                folded.append(joint.name)
                continue
            spec = self._moving(joint, where, compose([*pending, origin or Origin()]))
            if spec is None or origin is None:
                continue
            notes = []
            if folded:
                notes.append(f"origin includes the fixed joint(s) {', '.join(folded)} before it")
            if joint.type == "continuous":
                notes.append("continuous in the URDF: limited here to one servo turn, [-pi, pi]")
            if notes:
                joint_notes[joint.name] = tuple(notes)
            specs.append(spec)
            pending, folded = [], []
        self._raise_problems()
        if not specs:
            self._fail(None, "", f"no moving joint between base '{base}' and tip '{tip}': nothing for armd to drive")
        tool_origin = compose(pending)
        tool_notes = (f"tool frame '{tip}' folds the fixed joint(s) {', '.join(folded)}",) if folded else ()
        rest = tuple(min(max(0.0, j.limits.lower), j.limits.upper) for j in specs)
        links = {element.attrib.get("name", ""): element for element in self.root.findall("link")}
        chain = [
            (j.name, j.type, self.reader.origin(j.element, f"joint '{j.name}'") or Origin(), j.child) for j in path
        ]
        shapes = link_shapes(links, chain, base, self.reader.origin, compose)
        inertials = body_inertials(links, chain, self.reader)
        self._raise_problems()
        arm = ArmSpec(
            name=self.root.attrib.get("name") or Path(self.source).stem,
            joints=tuple(dataclasses.replace(j, inertial=inertials.get(j.name)) for j in specs),
            base=base,
            tool=ToolSpec(name=tip, origin=tool_origin, approach=approach_of(tool_origin)),
            rest=rest,
            source=self.source,
            collision=CollisionSpec(shapes=shapes.shapes),
        )
        arm, contacts = review_contacts(arm, shapes.real)
        return UrdfImport(arm, (*self._left_out(path, joints), *shapes.notes), joint_notes, tool_notes, contacts)

    def _moving(self, joint: _Joint, where: str, origin: Origin) -> JointSpec | None:
        """The armd joint of a URDF joint on the chain that is not fixed, or None after recording why not."""
        element = joint.element
        if joint.type in REFUSED_TYPES:
            self.reader.problem(
                element,
                where,
                f"a {joint.type} joint is on the chain: armd drives serial chains of revolute and "
                "prismatic joints; choose a base link below it",
            )
            return None
        if joint.mimic is not None:
            self.reader.problem(
                element,
                where,
                f"mimics joint '{joint.mimic}': a coupled joint cannot be on the chain; "
                "choose a tip above it (a gripper is not part of the arm)",
            )
            return None
        axis = self.reader.vector(element.find("axis"), "xyz", where, DEFAULT_AXIS)
        if axis is not None and math.hypot(*axis) == 0.0:
            self.reader.problem(element.find("axis"), where, '<axis xyz="0 0 0">: the axis has no direction')
            axis = None
        limits = self._limits(joint, where)
        if axis is None or limits is None:
            return None
        norm = math.hypot(*axis)
        unit = (axis[0] / norm, axis[1] / norm, axis[2] / norm)
        kind = "prismatic" if joint.type == "prismatic" else "revolute"
        return JointSpec(joint.name, kind, origin, unit, limits)

    def _limits(self, joint: _Joint, where: str) -> Limits | None:
        """The <limit> of a moving joint: position range, velocity, and the derived acceleration."""
        limit = joint.element.find("limit")
        if limit is None:
            self.reader.problem(
                joint.element,
                where,
                f'a {joint.type} joint needs <limit lower="..." upper="..." velocity="..."/>'
                if joint.type != "continuous"
                else 'a continuous joint needs <limit velocity="..."/>: armd needs a speed limit',
            )
            return None
        lower: float | None
        upper: float | None
        if joint.type == "continuous":
            lower, upper = -CONTINUOUS_LIMIT, CONTINUOUS_LIMIT
        else:
            lower, upper = self.reader.number(limit, "lower", where), self.reader.number(limit, "upper", where)
        velocity = self.reader.number(limit, "velocity", where)
        if lower is None or upper is None or velocity is None:
            return None
        if not lower < upper:
            self.reader.problem(limit, where, f'<limit lower="{lower!r}" upper="{upper!r}">: lower must be below upper')
            return None
        if velocity <= 0.0:
            self.reader.problem(limit, where, f'<limit velocity="{velocity!r}">: must be above 0')
            return None
        return Limits(lower, upper, velocity, velocity / ACCELERATION_TIME)

    def _left_out(self, path: list[_Joint], joints: dict[str, _Joint]) -> tuple[str, ...]:
        """Notes on mimic joints and on moving joints that branch off the chain: neither is part of the arm."""
        on_path = {j.name for j in path}
        chain_links = {j.parent for j in path} | {j.child for j in path}
        notes = []
        for joint in joints.values():
            if joint.name in on_path:
                continue
            if joint.mimic is not None:
                notes.append(f"mimic joint '{joint.name}' (follows '{joint.mimic}') is left out of the chain")
            elif joint.type != "fixed" and joint.parent in chain_links:
                notes.append(
                    f"{joint.type} joint '{joint.name}' branches off the chain at '{joint.parent}' and is left out"
                )
        return tuple(notes)


def compose(origins: list[Origin]) -> Origin:
    """One origin equal to the product of several; identity ones are skipped so a single one stays exact."""
    moving = [o for o in origins if o != Origin()]
    if len(moving) <= 1:
        return moving[0] if moving else Origin()
    product = np.eye(4)
    for origin in moving:
        product = product @ transform(origin.xyz, origin.rpy)
    xyz = (float(product[0, 3]), float(product[1, 3]), float(product[2, 3]))
    return Origin(xyz, tuple(float(a) for a in matrix_to_rpy(product[:3, :3])))  # type: ignore[arg-type]


def approach_of(tool: Origin) -> tuple[float, float, float]:
    """A guess at the tool's approach axis: the direction from the last joint to the tool, in the tool frame.

    A TCP frame sits out along the approach direction (UR's tool0, Panda's hand TCP, OpenMANIPULATOR's
    end effector all do); a tool at the last joint's origin gives no hint, and armd's default is used.
    """
    offset = np.asarray(tool.xyz, dtype=float)
    length = float(np.linalg.norm(offset))
    if length == 0.0:
        return DEFAULT_APPROACH
    direction = transform(tool.xyz, tool.rpy)[:3, :3].T @ (offset / length)
    direction[np.abs(direction) < AXIS_SNAP] = 0.0
    direction = direction / np.linalg.norm(direction)
    return (float(direction[0]), float(direction[1]), float(direction[2]))


def _did_you_mean(name: str, links: list[str]) -> str:
    """'did you mean X? ' when a link name is close, then the list of links that exist."""
    close = difflib.get_close_matches(name, links, n=1, cutoff=DID_YOU_MEAN_CUTOFF)
    suggestion = f"did you mean {close[0]!r}? " if close else ""
    return f"{suggestion}links in the file: {', '.join(links) if links else '(none)'}"
