"""The socket methods' params, validated once at the wire: types, lengths, finite numbers, ranges.

Each ``*_params`` function reads one method's params into a typed value the controller takes as
is. Every failure raises ``ParamError`` (code -32602, message ``"<param>: <what is wrong>"``,
``data = {"param": "<param>"}``) before anything reaches the controller. What only the arm can
judge (a joint outside its limits, a pose name, a gripper width) the controller refuses with
``armd.errors.InvalidParam``, which names the param the same way.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from armd.control.requests import ReachOptions
from armd.description.runtime_obstacles import ObstacleProblem, read_obstacles
from armd.errors import ConfigError, suggestion
from armd.ik.target import AXIS, POSE, POSITION, IKInputError, Target, make_plane
from armd.kinematics.transforms import is_rotation, rpy_to_matrix
from armd.motion.playback import SPEED_RANGE as PLAY_SPEED_RANGE
from armd.motion.profile import SPEED_RANGE
from armd.motion.recording import Recording, parse_recording
from armd.rpc import to_json
from armd.rpc.jsonrpc import INVALID_PARAMS, RPCError
from armd.spec import PREFER_CHOICES, ObstacleSpec

MAX_SUBSCRIBE_HZ = 100.0
MIN_SUBSCRIBE_HZ = 0.1  # slower than one notification in 10 s is no subscription (and 1e-310 Hz is an infinite period)
MIN_SPEED = SPEED_RANGE[0]  # a slower speed plans motions of hours (or underflows the profile's arithmetic)
MAX_STRING_CHARS = 256  # a pose name or a gripper action is short; longer is a mistake (or an attack)
SHOWN_CHARS = 80  # how much of a refused value an error message (and so the log) quotes
MAX_COORDINATE_M = 100.0  # no arm reaches farther; larger coordinates only break the solver
GRIPPER_ACTIONS = ("open", "close")
MAX_PLAY_LOOPS = 1000
RELATIVE_FRAMES = ("base", "tool")
MAX_OBSTACLES = 64  # run-time obstacles at once: a desk's objects, not a point cloud
MAX_OBSTACLE_NAME_CHARS = 64
OBSTACLE_POINTS = ("center", "from", "to")  # a run-time shape's coordinates [m], each within ±MAX_COORDINATE_M
OBSTACLE_LENGTHS = ("size", "radius")  # and its lengths [m], at most MAX_COORDINATE_M


def clip(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was: no message or log line grows with the input."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def shown(value: Any) -> str:
    """A refused value as an error message quotes it: its repr, clipped."""
    return clip(repr(value), SHOWN_CHARS)


class ParamError(RPCError):
    """-32602 for one param: ``param`` names it, and so does the error's data."""

    def __init__(self, param: str, message: str) -> None:
        self.param = param
        super().__init__(INVALID_PARAMS, f"{param}: {message}", {"param": param})


def invalid(param: str, message: str) -> ParamError:
    """The -32602 error for one param."""
    return ParamError(param, message)


@dataclass(frozen=True)
class ReachParams:
    """``reach``: a validated target (rpy already a rotation) and how to move there."""

    target: Target
    options: ReachOptions
    wait: bool
    relative: str | None = None  # "base" | "tool": position is an offset from the tool, in that frame


@dataclass(frozen=True)
class MoveJointsParams:
    """``move_joints``: one finite angle per joint [rad] (the controller checks them against the limits)."""

    q: np.ndarray
    speed: float | None
    wait: bool


@dataclass(frozen=True)
class HomeParams:
    """``home``: a pose name (None: the rest pose)."""

    pose: str | None
    speed: float | None
    wait: bool


@dataclass(frozen=True)
class GripperParams:
    """``gripper``: exactly one of ``action`` (open | close) and ``width`` [m]."""

    action: str | None
    width: float | None
    wait: bool


class Params:
    """Reads named params one by one, checking each; ``finish()`` refuses any left unread."""

    def __init__(self, method: str, params: Any) -> None:
        if params is None or params == []:
            params = {}
        if not isinstance(params, dict):
            raise invalid("params", f"{method} takes named params (an object)")
        self._params = params
        self._read: set[str] = set()

    def has(self, name: str) -> bool:
        """Whether the param was given (null counts as not given)."""
        return self._params.get(name) is not None

    def _take(self, name: str) -> Any:
        """The raw value of a param, marking it as read."""
        self._read.add(name)
        return self._params.get(name)

    def raw(self, name: str) -> Any:
        """A param as given (None when absent), for a value its own reader checks."""
        return self._take(name)

    def number(self, name: str, *, required: bool = False) -> float | None:
        """A finite number (not a boolean)."""
        value = self._take(name)
        if value is None:
            if required:
                raise invalid(name, "is required")
            return None
        return finite(name, value)

    def vector(self, name: str, length: int, *, required: bool = False) -> list[float] | None:
        """An array of exactly ``length`` finite numbers."""
        value = self._take(name)
        if value is None:
            if required:
                raise invalid(name, f"is required (an array of {length} numbers)")
            return None
        return numbers(name, value, length)

    def matrix(self, name: str, rows: int, cols: int) -> list[list[float]] | None:
        """A rows × cols array of arrays of finite numbers."""
        value = self._take(name)
        if value is None:
            return None
        if not isinstance(value, list) or len(value) != rows:
            raise invalid(name, f"must be a {rows}x{cols} array of arrays of numbers")
        return [numbers(f"{name}[{i}]", row, cols) for i, row in enumerate(value)]

    def boolean(self, name: str, default: bool | None = None, *, required: bool = False) -> bool | None:
        """true or false."""
        value = self._take(name)
        if value is None:
            if required:
                raise invalid(name, "is required (true or false)")
            return default
        if not isinstance(value, bool):
            raise invalid(name, f"must be true or false, got {shown(value)}")
        return value

    def string(
        self, name: str, choices: tuple[str, ...] | None = None, *, limit: int | None = MAX_STRING_CHARS
    ) -> str | None:
        """A string, one of ``choices`` when given; at most ``limit`` characters (None: a document, which
        the request's size bounds)."""
        value = self._take(name)
        if value is None:
            return None
        if not isinstance(value, str):
            raise invalid(name, f"must be a string, got {shown(value)}")
        if limit is not None and len(value) > limit:
            raise invalid(name, f"must be at most {limit} characters, got {len(value)}")
        if choices is not None and value not in choices:
            raise invalid(name, f"must be one of {', '.join(choices)}; got {shown(value)}")
        return value

    def names(self, name: str) -> tuple[str, ...] | None:
        """A non-empty array of strings (joint names)."""
        value = self._take(name)
        if value is None:
            return None
        if not isinstance(value, list) or not value or not all(isinstance(item, str) for item in value):
            raise invalid(name, f"must be a non-empty array of joint names, got {shown(value)}")
        return tuple(value)

    def speed(self) -> float | None:
        """``speed``: a fraction of the configured limits, in [MIN_SPEED, 1]."""
        value = self.number("speed")
        if value is not None and not MIN_SPEED <= value <= 1.0:
            raise invalid("speed", f"must be in [{MIN_SPEED:g}, 1] (a fraction of the configured limits), got {value}")
        return value

    def finish(self) -> None:
        """Refuse params this method does not take."""
        unknown = sorted(set(self._params) - self._read)
        if unknown:
            raise invalid(clip(unknown[0], SHOWN_CHARS), f"unknown param{suggestion(unknown[0], self._read)}")


def finite(name: str, value: Any) -> float:
    """value as a float if it is a finite JSON number; overflowing literals (1e400) are refused."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise invalid(name, f"must be a number, got {shown(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise invalid(name, "must be a finite number (this one overflows a float)")
    return number


def numbers(name: str, value: Any, length: int) -> list[float]:
    """An array of exactly ``length`` finite numbers, each checked by ``finite``."""
    if not isinstance(value, list):
        raise invalid(name, f"must be an array of {length} numbers, got {shown(value)}")
    if len(value) != length:
        raise invalid(name, f"must have {length} numbers, got {len(value)}")
    return [finite(f"{name}[{i}]", item) for i, item in enumerate(value)]


def reach_params(params: Any) -> ReachParams:
    """``reach``: position, at most one of rpy, rotation (a proper rotation) and axis (non-zero), speed, flags."""
    p = Params("reach", params)
    position = np.array(p.vector("position", 3, required=True))
    for i, coordinate in enumerate(position):
        if abs(coordinate) > MAX_COORDINATE_M:
            raise invalid(f"position[{i}]", f"must be within ±{MAX_COORDINATE_M:g} m, got {coordinate:g}")
    given = [name for name in ("rpy", "rotation", "axis") if p.has(name)]
    if len(given) > 1:
        raise invalid(given[1], f"give only one of rpy, rotation and axis (got {' and '.join(given)})")
    rpy = p.vector("rpy", 3)
    rotation = p.matrix("rotation", 3, 3)
    axis = p.vector("axis", 3)
    if rpy is not None:
        target = Target(POSE, position, rotation=rpy_to_matrix(*rpy))
    elif rotation is not None:
        if not is_rotation(np.array(rotation)):
            raise invalid("rotation", "must be a rotation matrix (orthonormal rows, determinant +1)")
        target = Target(POSE, position, rotation=np.array(rotation))
    elif axis is not None:
        norm = math.hypot(*axis)
        if norm == 0.0:
            raise invalid("axis", "must not be the zero vector")
        target = Target(AXIS, position, axis=np.array(axis) / norm)
    else:
        target = Target(POSITION, position)
    options = ReachOptions(
        speed=p.speed(),
        linear=bool(p.boolean("linear", False)),
        allow_closest=bool(p.boolean("allow_closest", False)),
        allow_uncomfortable=bool(p.boolean("allow_uncomfortable", False)),
        ik_options=ik_choice_params(p),
    )
    wait = bool(p.boolean("wait", True))
    relative = p.string("relative", RELATIVE_FRAMES)
    p.finish()
    return ReachParams(target, options, wait, relative)


def ik_choice_params(p: Params) -> dict[str, Any]:
    """The IK choices a method with a target takes, as options for ``Arm.ik``: ``prefer`` (seed | known)
    and ``plane`` ("arm", "none", or {normal, point[, links]} in the base frame)."""
    options: dict[str, Any] = {}
    prefer = p.string("prefer", PREFER_CHOICES)
    if prefer is not None:
        options["prefer"] = prefer
    plane = p.raw("plane")
    if plane is not None:
        if isinstance(plane, list):  # six numbers are the CLI's spelling; the socket names the parts
            raise invalid("plane", 'must be "arm", "none" or an object {normal, point[, links]}')
        try:
            options["plane"] = make_plane(plane)
        except IKInputError as error:
            raise invalid("plane", str(error)) from error
    return options


def move_joints_params(params: Any, dof: int) -> MoveJointsParams:
    """``move_joints``: q must have ``dof`` finite angles."""
    p = Params("move_joints", params)
    q = np.array(p.vector("q", dof, required=True))
    speed = p.speed()
    wait = bool(p.boolean("wait", True))
    p.finish()
    return MoveJointsParams(q, speed, wait)


def home_params(params: Any) -> HomeParams:
    """``home``: ``pose`` None is the rest pose."""
    p = Params("home", params)
    pose = p.string("pose")
    speed = p.speed()
    wait = bool(p.boolean("wait", True))
    p.finish()
    return HomeParams(pose, speed, wait)


def gripper_params(params: Any) -> GripperParams:
    """``gripper``: exactly one of ``action`` (open | close) or ``width`` [m] ≥ 0; and wait."""
    p = Params("gripper", params)
    action = p.string("action", GRIPPER_ACTIONS)
    width = p.number("width")
    if (action is None) == (width is None):
        raise invalid("action", "give exactly one of action (open | close) and width [m]")
    if width is not None and width < 0.0:
        raise invalid("width", f"must be >= 0 m, got {width}")
    wait = bool(p.boolean("wait", True))
    p.finish()
    return GripperParams(action, width, wait)


def stop_params(params: Any) -> bool:
    """``stop``: whether it is an emergency stop."""
    p = Params("stop", params)
    estop = p.boolean("estop", False)
    p.finish()
    return bool(estop)


def torque_params(params: Any) -> bool:
    """``torque``: enable (required boolean)."""
    p = Params("torque", params)
    enable = p.boolean("enable", required=True)
    p.finish()
    return bool(enable)


def subscribe_params(params: Any) -> float:
    """``subscribe``: rate_hz in [MIN_SUBSCRIBE_HZ, MAX_SUBSCRIBE_HZ]."""
    p = Params("subscribe", params)
    rate = p.number("rate_hz", required=True)
    p.finish()
    assert rate is not None
    if not MIN_SUBSCRIBE_HZ <= rate <= MAX_SUBSCRIBE_HZ:
        raise invalid("rate_hz", f"must be in [{MIN_SUBSCRIBE_HZ:g}, {MAX_SUBSCRIBE_HZ:g}] Hz, got {rate}")
    return rate


def teach_params(params: Any) -> tuple[str, ...] | None:
    """``teach``: the joints to make limp (None: all but the base)."""
    p = Params("teach", params)
    joints = p.names("joints")
    p.finish()
    return joints


@dataclass(frozen=True)
class SetPoseParams:
    """``set_pose``: a name, and joint angles [rad] (None: the measured pose)."""

    name: str
    q: np.ndarray | None


def set_pose_params(params: Any, dof: int) -> SetPoseParams:
    """``set_pose``: ``name`` (required) and optional ``q`` of ``dof`` finite angles."""
    p = Params("set_pose", params)
    name = p.string("name")
    if name is None:
        raise invalid("name", "is required (a pose name)")
    q = p.vector("q", dof)
    p.finish()
    return SetPoseParams(name, None if q is None else np.array(q))


def pose_name_params(method: str, params: Any) -> str:
    """``delete_pose``: ``name`` (required)."""
    p = Params(method, params)
    name = p.string("name")
    if name is None:
        raise invalid("name", "is required (a pose name)")
    p.finish()
    return name


@dataclass(frozen=True)
class PlayParams:
    """``play``: a recording (parsed and checked), its speed factor, how many times, and wait."""

    recording: Recording
    speed: float
    loops: int
    wait: bool


def play_params(params: Any, joint_names: Sequence[str], revolute: Sequence[bool]) -> PlayParams:
    """``play``: ``recording`` (the text of a format-1 recording of this arm), ``speed``, ``loop`` (≥ 1), ``wait``."""
    p = Params("play", params)
    text = p.string("recording", limit=None)
    if text is None:
        raise invalid("recording", "is required (the text of an armd recording)")
    try:
        recording = parse_recording(text, "recording", joint_names, revolute)
    except ConfigError as error:
        raise invalid("recording", "; ".join(error.problems)) from None
    speed = p.number("speed")
    low, high = PLAY_SPEED_RANGE
    if speed is not None and not low <= speed <= high:
        raise invalid("speed", f"must be within {low:g}..{high:g} (1 = as recorded), got {speed}")
    loops = p.number("loop")
    if loops is not None and (loops != int(loops) or not 1 <= loops <= MAX_PLAY_LOOPS):
        raise invalid("loop", f"must be a whole number in 1..{MAX_PLAY_LOOPS}, got {loops}")
    wait = bool(p.boolean("wait", True))
    p.finish()
    return PlayParams(recording, 1.0 if speed is None else speed, 1 if loops is None else int(loops), wait)


FOLLOW_ACTIONS = ("start", "stop", "status")


@dataclass(frozen=True)
class FollowParams:
    """``follow``: start (a leader's port and config text, named for messages), stop, or status."""

    action: str
    leader_port: str | None = None
    leader_config: str | None = None
    leader_name: str = "leader_config"


def follow_params(params: Any) -> FollowParams:
    """``follow``: ``action`` (start | stop | status, default start); start takes ``leader_port``,
    ``leader_config`` (the text of the leader arm's YAML description) and an optional ``leader_name``."""
    p = Params("follow", params)
    action = p.string("action", FOLLOW_ACTIONS) or "start"
    port = p.string("leader_port", limit=4096)
    text = p.string("leader_config", limit=None)
    name = p.string("leader_name")
    p.finish()
    if action != "start":
        if port is not None or text is not None or name is not None:
            raise invalid("action", f"follow {action} takes no leader_port, leader_config or leader_name")
        return FollowParams(action)
    if not port:
        raise invalid("leader_port", "is required: the leader arm's serial port (e.g. /dev/ttyACM1)")
    if text is None:
        raise invalid("leader_config", "is required: the text of the leader arm's YAML description")
    return FollowParams(action, port, text, name or "leader_config")


@dataclass(frozen=True)
class ServoParams:
    """``servo``: exactly one of joint angles ``q`` [rad] and a Cartesian ``target``."""

    q: np.ndarray | None
    target: Target | None
    allow_uncomfortable: bool = False  # a target's solution may leave the comfortable ranges


def servo_params(params: Any, dof: int) -> ServoParams:
    """``servo``: ``q`` (dof angles), or ``position`` [x, y, z] with an optional ``rpy`` and ``allow_uncomfortable``."""
    p = Params("servo", params)
    if p.has("q") == p.has("position"):
        raise invalid("q", "give exactly one of q (joint angles) and position (a tool point)")
    q = p.vector("q", dof)
    position = p.vector("position", 3)
    rpy = p.vector("rpy", 3)
    if rpy is not None and position is None:
        raise invalid("rpy", "goes with position, not with q")
    allow_uncomfortable = bool(p.boolean("allow_uncomfortable", False))
    p.finish()
    if position is None:
        return ServoParams(np.array(q), None)
    if rpy is None:
        return ServoParams(None, Target(POSITION, np.array(position)), allow_uncomfortable)
    return ServoParams(None, Target(POSE, np.array(position), rotation=rpy_to_matrix(*rpy)), allow_uncomfortable)


def no_params(method: str, params: Any) -> None:
    """Methods that take none: absent, {} or [] only."""
    Params(method, params).finish()


@dataclass(frozen=True)
class ParkParams:
    """``park``: the speed of the move to the park pose, and whether to wait for the arm to rest limp."""

    speed: float | None
    wait: bool


def park_params(params: Any) -> ParkParams:
    """``park``: optional speed and wait."""
    p = Params("park", params)
    speed = p.speed()
    wait = bool(p.boolean("wait", True))
    p.finish()
    return ParkParams(speed, wait)


def set_obstacles_params(params: Any, reserved: frozenset[str]) -> tuple[ObstacleSpec, ...]:
    """``set_obstacles``: ``obstacles``, a list of at most MAX_OBSTACLES shapes in the config's ``workspace.keep_out``
    schema (read by the config's own reader), coordinates and lengths within MAX_COORDINATE_M, names unique
    and none of ``reserved`` (the arm's bodies, the config's obstacles, floor, bounds)."""
    p = Params("set_obstacles", params)
    value = p.raw("obstacles")
    p.finish()
    if value is None:
        raise invalid("obstacles", "is required (a list of shapes; [] clears the run-time obstacles)")
    if not isinstance(value, list):
        raise invalid("obstacles", f"must be a list of shapes, got {shown(value)}")
    if len(value) > MAX_OBSTACLES:
        raise invalid("obstacles", f"at most {MAX_OBSTACLES} shapes, got {len(value)}")
    try:
        obstacles = read_obstacles(value, "obstacles")
    except ObstacleProblem as problem:
        raise _obstacle_error(problem.path, problem.message) from None
    for index, obstacle in enumerate(obstacles):
        where = f"obstacles[{index}]"
        if len(obstacle.name) > MAX_OBSTACLE_NAME_CHARS:
            raise _obstacle_error(f"{where}.name", f"must be at most {MAX_OBSTACLE_NAME_CHARS} characters")
        if obstacle.name in reserved:
            raise _obstacle_error(
                f"{where}.name", f"{clip(obstacle.name, SHOWN_CHARS)!r} already names a body of the arm or an obstacle "
                "of its config; choose another",
            )  # fmt: skip
        fields = to_json.obstacle(obstacle)
        for key in (*OBSTACLE_POINTS, *OBSTACLE_LENGTHS):
            for axis, number in enumerate(np.atleast_1d(fields.get(key, []))):
                if abs(number) > MAX_COORDINATE_M:
                    field = f"{where}.{key}" + (f"[{axis}]" if isinstance(fields[key], list) else "")
                    raise _obstacle_error(field, f"must be within ±{MAX_COORDINATE_M:g} m, got {number:g}")
    return obstacles


def _obstacle_error(path: str, message: str) -> ParamError:
    """-32602 naming a run-time obstacle's field (``obstacles[3].radius``); ``data.index`` is the entry's index."""
    error = invalid(path, message)
    entry = re.match(r"obstacles\[(\d+)\]", path)
    if entry is not None:
        error.data["index"] = int(entry.group(1))
    return error
