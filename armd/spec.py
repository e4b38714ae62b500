"""The validated arm description: frozen dataclasses in SI units (m, rad, s), made by ``config``.

Nothing here reads files or validates (but for the rule a pose name follows); ``armd.description``
builds these from YAML (and from URDF) and guarantees the invariants stated on each class.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

JOINT_TYPES = ("revolute", "prismatic")


def _number_text(value: float) -> str:
    """A number for a message, short but exact enough to recognise."""
    return f"{value:.6g}"


def joint_value_text(value: float, joint_type: str | None) -> str:
    """A joint value for a message: metres, or radians with degrees beside them, whichever the user wrote."""
    if joint_type == "prismatic":
        return f"{_number_text(value)} m"
    return f"{_number_text(value)} rad = {_number_text(math.degrees(value))}deg"


def joint_range_text(lower: float, upper: float, joint_type: str | None) -> str:
    """A joint's position range for a message, in the units of ``joint_value_text``."""
    if joint_type == "prismatic":
        return f"{_number_text(lower)}..{_number_text(upper)} m"
    degrees = f"{_number_text(math.degrees(lower))}..{_number_text(math.degrees(upper))}deg"
    return f"{_number_text(lower)}..{_number_text(upper)} rad = {degrees}"
EXIT_POLICIES = ("hold", "park")


@dataclass(frozen=True)
class Origin:
    """A rigid transform written as URDF writes it: translation [m], then fixed-axis roll/pitch/yaw [rad]."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Limits:
    """Joint limits: position [rad or m], speed [rad/s or m/s], acceleration [rad/s² or m/s²].

    Invariant: lower < upper, velocity > 0, acceleration > 0.
    """

    lower: float
    upper: float
    velocity: float
    acceleration: float


@dataclass(frozen=True)
class Comfort:
    """A joint's comfortable range [rad or m], inside its limits: where a person would keep it.

    The solver prefers solutions with every joint inside it; one that needs a joint outside is
    still a solution, reported uncomfortable (the service then moves only when asked to).
    Invariant: limits.lower <= lower < upper <= limits.upper.
    """

    lower: float
    upper: float


@dataclass(frozen=True)
class ServoSpec:
    """One servo on the bus and its calibration.

    joint angle = direction * (servo angle - offset), where servo angle 0 is the centre tick.
    A shadow servo (``follows`` set) obeys its primary's id through the Secondary ID register and
    is mounted reversed when ``direction`` differs from the primary's.
    """

    id: int
    model: str
    offset: float = 0.0
    direction: int = 1
    follows: int | None = None


@dataclass(frozen=True)
class Inertial:
    """The mass [kg] of the link a joint moves and its centre of mass [m] in the joint's frame (URDF ``<inertial>``).

    Invariant: mass > 0.
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class JointSpec:
    """A moving joint: its frame relative to the previous one, its axis, limits and servos.

    ``servos[0]`` is the primary servo; any others are shadows following it. ``inertial`` is the
    mass of the link the joint moves, where the description gives it (the simulator's load model).
    ``comfort`` (None: the whole range of the limits) is the range the IK prefers (see ``Comfort``).
    """

    name: str
    type: str
    origin: Origin
    axis: tuple[float, float, float]
    limits: Limits
    servos: tuple[ServoSpec, ...] = ()
    inertial: Inertial | None = None
    comfort: Comfort | None = None


@dataclass(frozen=True)
class ToolSpec:
    """The end-effector frame, fixed to the last joint's frame; ``approach`` is a unit vector in it."""

    name: str = "tool"
    origin: Origin = field(default_factory=Origin)
    approach: tuple[float, float, float] = (1.0, 0.0, 0.0)


@dataclass(frozen=True)
class GripperSpec:
    """A gripper servo outside the IK chain; widths [m] map linearly to servo angles [rad]."""

    servo: ServoSpec
    open_angle: float
    closed_angle: float
    open_width: float
    closed_width: float
    current_limit: float | None = None


PREFER_CHOICES = ("seed", "known")


@dataclass(frozen=True)
class PlaneSpec:
    """A plane the IK keeps joint origins in (see ``armd.ik.plane``).

    ``normal`` None is ``plane: arm``: the vertical plane through the base axis and the target.
    Otherwise a unit ``normal`` and a ``point`` [m] in the base frame. ``links``: the joints whose
    origins must lie in it, by name; empty: the arm's elbow-to-wrist joints.
    """

    normal: tuple[float, float, float] | None = None
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    links: tuple[str, ...] = ()


@dataclass(frozen=True)
class IKSettings:
    """Solver settings: tolerances [m], [rad]; weights of the residual's rows; regularisation λ."""

    position_tolerance: float = 1e-4
    rotation_tolerance: float = 1e-3
    position_weight: float = 1.0
    rotation_weight: float = 0.2
    regularization: float = 1e-4
    limit_margin: float = 0.0
    max_iterations: int = 100
    restarts: int = 50
    time_limit: float = 1.0
    plane: PlaneSpec | None = None
    """A plane the elbow and wrist (or chosen joints) must lie in; None: no plane constraint."""
    prefer: str = "seed"
    """The pose preferred among solutions: ``seed`` (the start pose) or ``known`` (the known good pose
    nearest the target)."""


@dataclass(frozen=True)
class BusSpec:
    """Where the servos are: serial device, baud rate [bit/s], protocol version."""

    port: str = "/dev/ttyUSB0"
    baudrate: int = 1_000_000
    protocol: float = 2.0


FAULT_POLICIES = ("hold", "torque_off")


@dataclass(frozen=True)
class ControllerSpec:
    """Control-loop settings: rate [Hz], fault thresholds, fault policy and motion defaults.

    ``voltage_min``/``voltage_max`` [V] of None take each servo model's rated input range;
    ``idle_timeout`` [s] of None never parks; ``torque_explicit`` makes a motion command on a
    disabled arm fail instead of enabling torque; ``speed`` is the default fraction of the limits.
    Invariant: rate_hz > 0, missing_cycles ≥ 1, thresholds > 0, 0 < speed ≤ 1, policy in FAULT_POLICIES.
    """

    rate_hz: float = 100.0
    missing_cycles: int = 5
    missing_time: float = 0.5
    """A servo is missing after ``missing_cycles`` silent cycles in a row lasting at least this long [s]:
    long enough for a busy host's late replies (silences of 276 ms were measured at a load of 8 on
    two cores), short enough that a person sees an unplug reported at once."""
    temperature_limit: float = 65.0
    voltage_min: float | None = None
    voltage_max: float | None = None
    following_error: float = 0.3
    following_time: float = 0.5
    fault_policy: str = "hold"
    torque_explicit: bool = False
    idle_timeout: float | None = None
    speed: float = 0.5
    settle_tolerance: float = 0.005
    settle_timeout: float = 1.0


@dataclass(frozen=True)
class ServiceSpec:
    """How ``armd serve`` runs: its socket (None: resolved from the environment), what it does on exit
    (``hold``: leave torque on; ``park``: move to the sleep pose, else rest, then torque off) and within
    how long [s]; ``http`` is the web page's ``[HOST:]PORT`` (None: no web page).
    """

    socket: str | None = None
    exit_policy: str = "hold"
    stop_timeout: float = 8.0
    http: str | None = None


SHAPE_KINDS = ("capsule", "sphere", "box")
DEFAULT_COLLISION_MARGIN = 0.005  # [m]: clearance below this counts as contact


@dataclass(frozen=True)
class CapsuleSpec:
    """A capsule in its body's frame: the segment ``start``–``end`` [m] swept by a ball of ``radius`` [m]."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float
    kind: str = "capsule"


@dataclass(frozen=True)
class SphereSpec:
    """A sphere in its body's frame: ``center`` [m] and ``radius`` [m]."""

    center: tuple[float, float, float]
    radius: float
    kind: str = "sphere"


@dataclass(frozen=True)
class BoxSpec:
    """A box in its body's frame: full edge lengths ``size`` [m], centred on ``origin`` and turned by its rpy."""

    size: tuple[float, float, float]
    origin: Origin = field(default_factory=Origin)
    kind: str = "box"


Shape = CapsuleSpec | SphereSpec | BoxSpec


@dataclass(frozen=True)
class ObstacleSpec:
    """A named keep-out shape in the base frame (from the config's workspace, or set at run time)."""

    name: str
    shape: Shape


@dataclass(frozen=True)
class CollisionSpec:
    """Collision shapes per body (a link, the base or the tool, by name), the allowed pairs and the margin [m].

    Invariants: every name in ``shapes`` and ``allow`` is a body of the arm (or ``floor``); margin ≥ 0.
    """

    shapes: dict[str, tuple[Shape, ...]] = field(default_factory=dict)
    allow: tuple[tuple[str, str], ...] = ()
    margin: float = DEFAULT_COLLISION_MARGIN


@dataclass(frozen=True)
class WorkspaceSpec:
    """The environment in the base frame: the floor z = ``z_min`` (None: the base's bottom), an optional
    box ``bounds`` (min corner, max corner) the arm stays inside, and keep-out shapes.
    """

    z_min: float | None = None
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    keep_out: tuple[ObstacleSpec, ...] = ()


POSE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]{0,63}")
RESERVED_POSE_NAMES = ("rest",)  # the rest pose has a section of its own


def check_pose_name(name: str) -> str:
    """``name`` if it can name a pose, else ValueError saying what a name may be."""
    if name in RESERVED_POSE_NAMES:
        raise ValueError(f"pose name {name!r} is reserved (the rest pose is the config's 'rest:')")
    if not POSE_NAME.fullmatch(name):
        raise ValueError(f"pose name {name!r}: use letters, digits, '_' and '-', starting with a letter or '_'")
    return name


@dataclass(frozen=True)
class ArmSpec:
    """A whole installation: the kinematic chain, its servos, poses, IK settings and the bus.

    Invariants: joint names and servo ids are unique; ``rest`` and every named pose lie within
    the limits and have one value per joint, in joint order.
    """

    name: str
    joints: tuple[JointSpec, ...]
    base: str = "base_link"
    base_origin: Origin = field(default_factory=Origin)
    tool: ToolSpec = field(default_factory=ToolSpec)
    rest: tuple[float, ...] = ()
    poses: dict[str, tuple[float, ...]] = field(default_factory=dict)
    ik: IKSettings = field(default_factory=IKSettings)
    gripper: GripperSpec | None = None
    bus: BusSpec = field(default_factory=BusSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    source: str = "<memory>"
    service: ServiceSpec = field(default_factory=ServiceSpec)
    collision: CollisionSpec = field(default_factory=CollisionSpec)
    workspace: WorkspaceSpec = field(default_factory=WorkspaceSpec)

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def lower(self) -> np.ndarray:
        return np.array([j.limits.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        return np.array([j.limits.upper for j in self.joints])
