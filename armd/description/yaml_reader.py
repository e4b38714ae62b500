"""YAML arm description → a validated ``ArmSpec``; every problem is reported at once, in place.

The format (SI units; angles also as ``'-90deg'``) is documented with a complete commented example
in README.md. ``load_spec`` reads one file; ``resolve_config`` finds which file to read (an explicit
path or bundled name, ``$ARMD_CONFIG``, ``/etc/armd/arm.yaml``, the bundled default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

from armd.description.collision_reader import read_geometry
from armd.description.locate import (
    BUNDLED_DEFAULT,
    SYSTEM_CONFIG,
    bundled_configs,
    bundled_dir,
    resolve_config,
)
from armd.description.yaml_nodes import NodeReader, Problems, child, compose_file, compose_text, suggestion
from armd.dynamixel.models import MODEL_NUMBERS
from armd.spec import (
    EXIT_POLICIES,
    FAULT_POLICIES,
    JOINT_TYPES,
    ArmSpec,
    BusSpec,
    ControllerSpec,
    GripperSpec,
    IKSettings,
    Inertial,
    JointSpec,
    Limits,
    Origin,
    ServiceSpec,
    ServoSpec,
    ToolSpec,
    joint_range_text,
    joint_value_text,
)

__all__ = [
    "BAUD_RATES",
    "BUNDLED_DEFAULT",
    "SYSTEM_CONFIG",
    "bundled_configs",
    "bundled_dir",
    "load_spec",
    "resolve_config",
]

TOP_KEYS = (
    "name", "base", "joints", "tool", "rest", "poses", "ik", "gripper", "bus", "controller", "service",
    "collision", "workspace",
)
JOINT_KEYS = ("name", "type", "origin", "axis", "limits", "servo", "shadows", "collision", "inertial")
INERTIAL_KEYS = ("mass", "com")
LIMIT_KEYS = ("lower", "upper", "velocity", "acceleration")
SERVO_KEYS = ("id", "model", "offset", "direction")
GRIPPER_KEYS = ("servo", "open", "closed", "current_limit", "collision")
GRIPPER_END_KEYS = ("angle", "width")
SERVICE_KEYS = ("socket", "exit_policy", "stop_timeout", "http")
BAUD_RATES = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)
PROTOCOL_VERSION = 2.0
SERVO_ID_MAX = 252  # 253 is reserved, 254 is broadcast (Dynamixel Protocol 2.0)
DIRECTIONS = {"1": 1, "+1": 1, "-1": -1}
MIN_VECTOR_NORM = 1e-9  # an axis shorter than this has no direction

_NONNEGATIVE_IK = ("regularization", "limit_margin")
_ANGLE_CONTROLLER = ("following_error", "settle_tolerance")  # positive numbers that are angles
_INTEGER_CONTROLLER = {"missing_cycles": 1}  # name → smallest allowed value
_INTEGER_IK = {"max_iterations": 1, "restarts": 0}  # name → smallest allowed value


def load_spec(path: str | Path) -> ArmSpec:
    """Read and validate one YAML arm description; ConfigError lists every problem found."""
    problems = Problems(str(path))
    return _validated(compose_file(Path(path), problems), problems, str(path))


def load_spec_text(text: str, source: str) -> ArmSpec:
    """Read and validate the text of a YAML arm description (``source`` names it in the problems listed)."""
    problems = Problems(source)
    return _validated(compose_text(text, problems), problems, source)


def _validated(root: yaml.Node | None, problems: Problems, source: str) -> ArmSpec:
    """The ArmSpec of a composed document; ConfigError listing every problem (the composer's too)."""
    spec = None if root is None else _ArmReader(NodeReader(problems), source).read(root)
    problems.raise_if_any()
    assert spec is not None  # no problems means every section was read
    return spec


@dataclass
class _Joint:
    """What is known of one joint so far; any field may be missing when the joint has errors."""

    name: str | None = None
    name_node: yaml.Node | None = None
    type: str | None = None
    limits: Limits | None = None
    spec: JointSpec | None = None


_T = TypeVar("_T")


def _read(value: _T | None) -> _T:
    """A value the reader's bookkeeping says is there (no problem recorded, or set along with another)."""
    assert value is not None, "a value is missing although no problem was recorded"
    return value


def _fmt(value: float) -> str:
    """A number for a message, short but exact enough to recognise."""
    return f"{value:.6g}"


class _ArmReader:
    """Reads the sections of one file into an ArmSpec, recording problems instead of stopping."""

    def __init__(self, reader: NodeReader, source: str) -> None:
        self.r = reader
        self.source = source
        self._servo_ids: dict[int, tuple[str, int]] = {}  # id → (path, line) where first used

    def read(self, root: yaml.Node) -> ArmSpec | None:
        """The ArmSpec of the whole document, or None when anything is wrong."""
        top = self.r.mapping(root, "", TOP_KEYS, required=("name", "joints", "rest"))
        if top is None:
            return None
        name = self.r.text(top["name"], "name") if "name" in top else None
        base_name, base_origin = self._base(top.get("base"))
        joints = self._joints(top["joints"]) if "joints" in top else []
        tool = self._tool(top.get("tool"))
        rest = self._pose(top["rest"], "rest", joints) if "rest" in top else None
        poses = self._poses(top.get("poses"), joints)
        ik = self._ik(top.get("ik"))
        gripper = self._gripper(top.get("gripper"))
        bus = self._bus(top.get("bus"))
        service = self._service(top.get("service"))
        controller = self._controller(top.get("controller"))
        collision, workspace = read_geometry(self.r, top)
        if self.r.problems:
            return None
        return ArmSpec(
            name=_read(name),
            joints=tuple(_read(j.spec) for j in joints),
            base=base_name,
            base_origin=base_origin,
            tool=tool,
            rest=_read(rest),
            poses=poses,
            ik=ik,
            gripper=gripper,
            bus=bus,
            controller=controller,
            source=self.source,
            service=service,
            collision=collision,
            workspace=workspace,
        )

    def _must_be_positive(self, node: yaml.Node, path: str, value: float) -> None:
        """Record a zero or negative value where only a positive one makes sense."""
        self.r.error(node, path, f"must be positive (got {_fmt(value)})")

    def _must_not_be_negative(self, node: yaml.Node, path: str, value: float) -> None:
        """Record a negative value where zero is the least that makes sense."""
        self.r.error(node, path, f"must not be negative (got {_fmt(value)})")

    # -- frames ---------------------------------------------------------------------------

    def _origin(self, node: yaml.Node | None, path: str) -> Origin | None:
        """An ``{xyz, rpy}`` transform; rpy defaults to zero and takes angles."""
        if node is None:
            return Origin()
        values = self.r.mapping(node, path, ("xyz", "rpy"), required=("xyz",))
        if values is None:
            return None
        xyz = self.r.vector(values["xyz"], child(path, "xyz")) if "xyz" in values else None
        rpy: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
        if "rpy" in values:
            rpy = self.r.vector(values["rpy"], child(path, "rpy"), angle=True)
        if xyz is None or rpy is None:
            return None
        return Origin(xyz=xyz, rpy=rpy)

    def _direction_vector(self, node: yaml.Node, path: str) -> tuple[float, float, float] | None:
        """A non-zero 3-vector, normalised to unit length."""
        vector = self.r.vector(node, path)
        if vector is None:
            return None
        norm = math.sqrt(sum(v * v for v in vector))
        if norm < MIN_VECTOR_NORM:
            self.r.error(node, path, "must not be zero (it gives a direction)")
            return None
        return (vector[0] / norm, vector[1] / norm, vector[2] / norm)

    def _base(self, node: yaml.Node | None) -> tuple[str, Origin]:
        """The base frame's name and where the arm is mounted in it."""
        default = str(ArmSpec.__dataclass_fields__["base"].default)
        if node is None:
            return default, Origin()
        values = self.r.mapping(node, "base", ("name", "origin", "collision")) or {}
        name = self.r.text(values["name"], "base.name") if "name" in values else default
        origin = self._origin(values.get("origin"), "base.origin")
        return name or default, origin or Origin()

    def _tool(self, node: yaml.Node | None) -> ToolSpec:
        """The end-effector frame and its approach axis."""
        if node is None:
            return ToolSpec()
        values = self.r.mapping(node, "tool", ("name", "origin", "approach", "collision")) or {}
        defaults = ToolSpec()
        name = self.r.text(values["name"], "tool.name") if "name" in values else defaults.name
        origin = self._origin(values.get("origin"), "tool.origin")
        approach: tuple[float, float, float] | None = defaults.approach
        if "approach" in values:
            approach = self._direction_vector(values["approach"], "tool.approach")
        return ToolSpec(
            name=name or defaults.name,
            origin=origin or defaults.origin,
            approach=approach or defaults.approach,
        )

    # -- joints and servos --------------------------------------------------------------------

    def _joints(self, node: yaml.Node) -> list[_Joint]:
        """Every joint, in chain order; names must be unique."""
        items = self.r.sequence(node, "joints")
        if items is None:
            return []
        if not items:
            self.r.error(node, "joints", "must list at least one joint")
        joints = []
        first_line: dict[str, int] = {}
        for index, item in enumerate(items):
            joint = self._joint(item, child("joints", index))
            if joint.name is not None:
                if joint.name in first_line:
                    self.r.error(
                        joint.name_node,
                        child(child("joints", index), "name"),
                        f"duplicate joint name {joint.name!r} "
                        f"(first on line {first_line[joint.name]})",
                    )
                    joint.name = None
                else:
                    first_line[joint.name] = _read(joint.name_node).start_mark.line + 1
            joints.append(joint)
        return joints

    def _joint(self, node: yaml.Node, path: str) -> _Joint:
        """One joint: its frame, axis, limits and servos."""
        values = self.r.mapping(
            node, path, JOINT_KEYS, required=("name", "type", "origin", "axis", "limits")
        )
        joint = _Joint()
        if values is None:
            return joint
        if "name" in values:
            joint.name = self.r.text(values["name"], child(path, "name"))
            joint.name_node = values["name"]
        if "type" in values:
            joint.type = self.r.choice(values["type"], child(path, "type"), JOINT_TYPES)
        origin = None
        if "origin" in values:
            origin = self._origin(values["origin"], child(path, "origin"))
        axis = None
        if "axis" in values:
            axis = self._direction_vector(values["axis"], child(path, "axis"))
        if "limits" in values:
            joint.limits = self._limits(values["limits"], child(path, "limits"), joint.type)
        servos = self._servos(values.get("servo"), values.get("shadows"), path)
        inertial = self._inertial(values["inertial"], child(path, "inertial")) if "inertial" in values else None
        if (
            joint.name is not None
            and joint.type is not None
            and origin is not None
            and axis is not None
            and joint.limits is not None
            and servos is not None
        ):
            joint.spec = JointSpec(
                name=joint.name,
                type=joint.type,
                origin=origin,
                axis=axis,
                limits=joint.limits,
                servos=servos,
                inertial=inertial,
            )
        return joint

    def _inertial(self, node: yaml.Node, path: str) -> Inertial | None:
        """``{mass, com}``: the mass [kg] of the link the joint moves, its centre of mass [m] in the joint's frame."""
        values = self.r.mapping(node, path, INERTIAL_KEYS, required=("mass",))
        if values is None or "mass" not in values:
            return None
        mass = self.r.number(values["mass"], child(path, "mass"))
        com = self.r.vector(values["com"], child(path, "com")) if "com" in values else (0.0, 0.0, 0.0)
        if mass is not None and mass <= 0:
            self._must_be_positive(values["mass"], child(path, "mass"), mass)
            return None
        return None if mass is None or com is None else Inertial(mass, com)

    def _limits(self, node: yaml.Node, path: str, joint_type: str | None) -> Limits | None:
        """Position (angles for revolute joints), speed and acceleration limits."""
        values = self.r.mapping(node, path, LIMIT_KEYS, required=LIMIT_KEYS)
        if values is None:
            return None
        positions_are_angles = joint_type != "prismatic"
        read: dict[str, float | None] = {}
        for key in LIMIT_KEYS:
            if key not in values:
                continue
            is_angle = positions_are_angles and key in ("lower", "upper")
            read[key] = self.r.number(values[key], child(path, key), angle=is_angle)
        for key in ("velocity", "acceleration"):
            value = read.get(key)
            if value is not None and value <= 0:
                self._must_be_positive(values[key], child(path, key), value)
                read[key] = None
        lower, upper = read.get("lower"), read.get("upper")
        if lower is not None and upper is not None and upper <= lower:
            self.r.error(
                values["upper"],
                child(path, "upper"),
                f"must be greater than lower (got {joint_value_text(upper, joint_type)} <= "
                f"{joint_value_text(lower, joint_type)})",
            )
            return None
        complete = {key: value for key, value in read.items() if value is not None}
        if len(complete) < len(LIMIT_KEYS):
            return None
        return Limits(**complete)

    def _servos(
        self, servo: yaml.Node | None, shadows: yaml.Node | None, joint_path: str
    ) -> tuple[ServoSpec, ...] | None:
        """The primary servo, then the shadows that follow it through its Secondary ID.

        A joint without a servo is a kinematic description only (fk, ik, URDF export work; the
        HAL refuses to drive it), which is what urdf2yaml writes until the user maps the servos.
        """
        if servo is None:
            if shadows is not None:
                self.r.error(shadows, child(joint_path, "shadows"), "a shadow needs a primary servo: add servo")
                return None
            return ()
        primary = self._servo(servo, child(joint_path, "servo"), primary=None)
        if shadows is None:
            return None if primary is None else (primary,)
        shadow_path = child(joint_path, "shadows")
        items = self.r.sequence(shadows, shadow_path)
        followers = []
        for index, item in enumerate(items or []):
            item_path = child(shadow_path, index)
            followers.append(self._servo(item, item_path, primary=primary, shadow=True))
        read = [follower for follower in followers if follower is not None]
        if primary is None or items is None or len(read) < len(followers):
            return None
        return (primary, *read)

    def _servo(
        self, node: yaml.Node, path: str, *, primary: ServoSpec | None, shadow: bool = False
    ) -> ServoSpec | None:
        """One servo; a shadow takes model, direction and (mirrored) offset from its primary unless given."""
        required = ("id",) if shadow else ("id", "model")
        values = self.r.mapping(node, path, SERVO_KEYS, required=required)
        if values is None:
            return None
        servo_id = self._servo_id(values["id"], child(path, "id")) if "id" in values else None
        model = primary.model if primary else None
        if "model" in values:
            model = self.r.choice(values["model"], child(path, "model"), MODEL_NUMBERS)
        direction: int | None = primary.direction if primary else 1
        if "direction" in values:
            direction = self._direction(values["direction"], child(path, "direction"))
        # A shadow's offset is in its own frame: a mirrored mount (opposite direction) sees the
        # primary's offset mirrored too, so the default is direction_s · direction_p · offset_p.
        offset: float | None = primary.offset * primary.direction * (direction or 1) if primary else 0.0
        if "offset" in values:
            offset = self.r.number(values["offset"], child(path, "offset"), angle=True)
        if servo_id is None or model is None or offset is None or direction is None or (shadow and primary is None):
            return None
        follows = primary.id if shadow and primary else None
        return ServoSpec(
            id=servo_id, model=model, offset=offset, direction=direction, follows=follows
        )

    def _integer_at_least(self, node: yaml.Node, path: str, smallest: int) -> int | None:
        """A whole number no smaller than ``smallest``; None (with the problem recorded) otherwise."""
        value = self.r.integer(node, path)
        if value is not None and value < smallest:
            self.r.error(node, path, f"must be at least {smallest} (got {value})")
            return None
        return value

    def _servo_id(self, node: yaml.Node, path: str) -> int | None:
        """A bus id in 0..252 that no other servo of the file uses."""
        servo_id = self.r.integer(node, path)
        if servo_id is None:
            return None
        if not 0 <= servo_id <= SERVO_ID_MAX:
            self.r.error(node, path, f"must be a servo id in 0..{SERVO_ID_MAX} (got {servo_id})")
            return None
        if servo_id in self._servo_ids:
            other, line = self._servo_ids[servo_id]
            self.r.error(
                node, path, f"servo id {servo_id} is already used by {other} (line {line})"
            )
            return None
        self._servo_ids[servo_id] = (path.removesuffix(".id"), node.start_mark.line + 1)
        return servo_id

    def _direction(self, node: yaml.Node, path: str) -> int | None:
        """+1 or -1: whether the servo turns with the joint or against it."""
        if isinstance(node, yaml.ScalarNode) and node.value.strip() in DIRECTIONS:
            return DIRECTIONS[node.value.strip()]
        got = f" (got {node.value!r})" if isinstance(node, yaml.ScalarNode) else ""
        self.r.error(node, path, f"must be 1 or -1{got}")
        return None

    # -- poses ------------------------------------------------------------------------------

    def _pose(self, node: yaml.Node, path: str, joints: list[_Joint]) -> tuple[float, ...] | None:
        """A value for every joint, by name, within the limits; returned in joint order."""
        pairs = self.r.pairs(node, path)
        if pairs is None:
            return None
        by_name = {j.name: j for j in joints if j.name is not None}
        values: dict[str, float] = {}
        ok = True
        for key, value_node in pairs:
            joint = by_name.get(key.value)
            field = child(path, key.value)
            if joint is None:
                self.r.error(key, field, f"unknown joint{suggestion(key.value, by_name)}")
                ok = False
                continue
            value = self.r.number(value_node, field, angle=joint.type != "prismatic")
            if value is None:
                ok = False
                continue
            limits = joint.limits
            if limits is not None and not limits.lower <= value <= limits.upper:
                self.r.error(
                    value_node,
                    field,
                    f"outside the joint limits (got {joint_value_text(value, joint.type)}, "
                    f"limits {joint_range_text(limits.lower, limits.upper, joint.type)})",
                )
                ok = False
            values[key.value] = value
        given = {key.value for key, _ in pairs}
        missing = [name for name in by_name if name not in given]
        if missing:
            self.r.error(node, path, f"missing joints {', '.join(missing)} (give every joint)")
            ok = False
        if not ok or len(by_name) != len(joints):
            return None
        return tuple(values[_read(j.name)] for j in joints)

    def _poses(self, node: yaml.Node | None, joints: list[_Joint]) -> dict[str, tuple[float, ...]]:
        """Named known-good poses, each a full pose."""
        if node is None:
            return {}
        poses = {}
        for key, value in self.r.pairs(node, "poses") or []:
            pose = self._pose(value, child("poses", key.value), joints)
            if pose is not None:
                poses[key.value] = pose
        return poses

    # -- settings --------------------------------------------------------------------------

    def _ik(self, node: yaml.Node | None) -> IKSettings:
        """Solver settings; every key optional, each with its own range."""
        if node is None:
            return IKSettings()
        names = [f.name for f in fields(IKSettings)]
        values = self.r.mapping(node, "ik", names) or {}
        settings: dict[str, Any] = {}  # int or float per field, checked above
        for key, value_node in values.items():
            path = child("ik", key)
            value: float | None
            if key in _INTEGER_IK:
                value = self._integer_at_least(value_node, path, _INTEGER_IK[key])
            else:
                value = self.r.number(value_node, path, angle=key == "limit_margin")
                if value is not None and key in _NONNEGATIVE_IK and value < 0:
                    self._must_not_be_negative(value_node, path, value)
                    value = None
                elif value is not None and key not in _NONNEGATIVE_IK and value <= 0:
                    self._must_be_positive(value_node, path, value)
                    value = None
            if value is not None:
                settings[key] = value
        return IKSettings(**settings)

    def _gripper(self, node: yaml.Node | None) -> GripperSpec | None:
        """The gripper servo and its open/closed angles and widths."""
        if node is None:
            return None
        values = self.r.mapping(node, "gripper", GRIPPER_KEYS, required=("servo", "open", "closed"))
        if values is None:
            return None
        servo = None
        if "servo" in values:
            servo = self._servo(values["servo"], "gripper.servo", primary=None)
        ends = {
            end: self._gripper_end(values[end], child("gripper", end))
            for end in ("open", "closed")
            if end in values
        }
        current_limit = None
        if "current_limit" in values:
            current_limit = self.r.number(values["current_limit"], "gripper.current_limit")
            if current_limit is not None and current_limit <= 0:
                self._must_be_positive(
                    values["current_limit"], "gripper.current_limit", current_limit
                )
                current_limit = None
        opened, closed = ends.get("open"), ends.get("closed")
        if opened is None or closed is None:
            return None
        consistent = True
        if opened[1] <= closed[1]:
            self.r.error(
                values["open"],
                "gripper.open.width",
                f"must be greater than closed.width (got {_fmt(opened[1])} <= {_fmt(closed[1])})",
            )
            consistent = False
        if opened[0] == closed[0]:
            self.r.error(values["open"], "gripper.open.angle", "must differ from closed.angle")
            consistent = False
        if servo is None or not consistent:
            return None
        return GripperSpec(
            servo=servo,
            open_angle=opened[0],
            closed_angle=closed[0],
            open_width=opened[1],
            closed_width=closed[1],
            current_limit=current_limit,
        )

    def _gripper_end(self, node: yaml.Node, path: str) -> tuple[float, float] | None:
        """One end of the gripper's travel: the servo angle and the finger gap [m] there."""
        values = self.r.mapping(node, path, GRIPPER_END_KEYS, required=GRIPPER_END_KEYS)
        if values is None:
            return None
        angle = width = None
        if "angle" in values:
            angle = self.r.number(values["angle"], child(path, "angle"), angle=True)
        if "width" in values:
            width = self.r.number(values["width"], child(path, "width"))
        if width is not None and width < 0:
            self._must_not_be_negative(values["width"], child(path, "width"), width)
            width = None
        if angle is None or width is None:
            return None
        return angle, width

    def _bus(self, node: yaml.Node | None) -> BusSpec:
        """The serial port, baud rate and protocol of the servo bus."""
        defaults = BusSpec()
        if node is None:
            return defaults
        values = self.r.mapping(node, "bus", ("port", "baudrate", "protocol")) or {}
        port = self.r.text(values["port"], "bus.port") if "port" in values else defaults.port
        baudrate: int | None = defaults.baudrate
        if "baudrate" in values:
            baudrate = self.r.integer(values["baudrate"], "bus.baudrate")
            if baudrate is not None and baudrate not in BAUD_RATES:
                rates = ", ".join(map(str, BAUD_RATES))
                self.r.error(
                    values["baudrate"],
                    "bus.baudrate",
                    f"must be a Dynamixel baud rate, one of {rates} (got {baudrate})",
                )
                baudrate = None
        protocol: float | None = defaults.protocol
        if "protocol" in values:
            protocol = self.r.number(values["protocol"], "bus.protocol")
            if protocol is not None and protocol != PROTOCOL_VERSION:
                written = values["protocol"].value
                self.r.error(
                    values["protocol"],
                    "bus.protocol",
                    f"only protocol {PROTOCOL_VERSION} is supported (got {written})",
                )
        return BusSpec(
            port=port or defaults.port,
            baudrate=baudrate or defaults.baudrate,
            protocol=protocol or defaults.protocol,
        )

    def _controller(self, node: yaml.Node | None) -> ControllerSpec:
        """Control-loop settings; every key optional, each with its own range."""
        if node is None:
            return ControllerSpec()
        names = [f.name for f in fields(ControllerSpec)]
        values = self.r.mapping(node, "controller", names) or {}
        settings: dict = {}
        for key, value_node in values.items():
            path = child("controller", key)
            value: str | bool | float | None
            if key == "fault_policy":
                value = self.r.choice(value_node, path, FAULT_POLICIES)
            elif key == "torque_explicit":
                value = self.r.boolean(value_node, path)
            elif key in _INTEGER_CONTROLLER:
                value = self._integer_at_least(value_node, path, _INTEGER_CONTROLLER[key])
            else:
                number = self.r.number(value_node, path, angle=key in _ANGLE_CONTROLLER)
                if number is not None and number <= 0:
                    self._must_be_positive(value_node, path, number)
                    number = None
                elif number is not None and key == "speed" and number > 1:
                    self.r.error(value_node, path, f"must be at most 1, a fraction of the limits (got {_fmt(number)})")
                    number = None
                value = number
            if value is not None:
                settings[key] = value
        low, high = settings.get("voltage_min"), settings.get("voltage_max")
        if low is not None and high is not None and low >= high:
            self.r.error(values["voltage_max"], "controller.voltage_max", f"must exceed voltage_min ({_fmt(low)})")
        return ControllerSpec(**settings)

    def _service(self, node: yaml.Node | None) -> ServiceSpec:
        """The service's socket path, exit policy, stop timeout [s] and web address."""
        defaults = ServiceSpec()
        if node is None:
            return defaults
        values = self.r.mapping(node, "service", SERVICE_KEYS) or {}
        socket = self.r.text(values["socket"], "service.socket") if "socket" in values else None
        http = self.r.text(values["http"], "service.http") if "http" in values else None
        exit_policy: str | None = defaults.exit_policy
        if "exit_policy" in values:
            exit_policy = self.r.choice(values["exit_policy"], "service.exit_policy", EXIT_POLICIES)
        stop_timeout: float | None = defaults.stop_timeout
        if "stop_timeout" in values:
            stop_timeout = self.r.number(values["stop_timeout"], "service.stop_timeout")
            if stop_timeout is not None and stop_timeout <= 0:
                self._must_be_positive(values["stop_timeout"], "service.stop_timeout", stop_timeout)
        return ServiceSpec(
            socket=socket,
            exit_policy=exit_policy or defaults.exit_policy,
            stop_timeout=stop_timeout or defaults.stop_timeout,
            http=http,
        )
