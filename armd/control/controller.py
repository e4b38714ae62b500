"""The motion controller's thread-safe front: commands, planning in the caller's thread, waiting, state.

The ``ControlLoop`` (armd.control.loop) owns the bus and runs in one thread at a fixed rate; this class
validates requests, solves IK and plans Cartesian lines in the caller's thread, seeded by the
latest measured state, and queues the result, so the loop never waits on a caller. ``step()`` is
one cycle: the loop thread calls it each period, and tests call it directly with an injected
clock, so no test depends on machine speed.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from armd.arm import Arm
from armd.control.collision_guard import check_request
from armd.control.faults import latched_error, only_estop
from armd.control.loop import GRIPPER_TOLERANCE, ControlLoop, Published
from armd.control.requests import CallRequest, GripperRequest, Motion, MoveRequest, PathRequest, StopRequest
from armd.errors import TorqueOffError, UnreachableError
from armd.hal.interface import ServoBus
from armd.kinematics.transforms import is_rotation
from armd.motion.line import plan_line
from armd.motion.profile import scaled_limits
from armd.spec import EXIT_POLICIES, FAULT_POLICIES, ControllerSpec

JITTER_PERCENTILE = 99.0  # loop_jitter_ms is this percentile of |period − nominal|
CALL_TIMEOUT = 5.0  # how long a caller waits for the loop to run a bus call [s]
HOLD_WAIT = 10.0  # how long a linear move waits for a preempted motion to brake [s]


def _finite_list(values: Any) -> list[float | None] | None:
    """A JSON-ready list with NaN as None (None stays None)."""
    if values is None:
        return None
    return [float(v) if math.isfinite(v) else None for v in values]


def _optional(value: float | None) -> float | None:
    """A JSON-ready number: NaN and None become None."""
    return None if value is None or not math.isfinite(value) else float(value)


def _vector(name: str, value: Any, size: int) -> np.ndarray:
    """``value`` as ``size`` finite floats, or ValueError naming ``name``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {size} numbers, got {value!r}") from None
    if array.shape != (size,):
        raise ValueError(f"{name}: expected {size} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains NaN or infinity")
    return array


class Controller:
    """The one owner of the bus: a fixed-rate loop thread; all other methods are thread-safe."""

    def __init__(
        self,
        arm: Arm,
        bus: ServoBus,
        settings: ControllerSpec | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._arm = arm
        self._bus = bus
        self.settings = settings or arm.spec.controller
        if self.settings.fault_policy not in FAULT_POLICIES:
            raise ValueError(f"fault_policy: must be one of {', '.join(FAULT_POLICIES)}")
        self._period = 1.0 / self.settings.rate_hz
        self._loop = ControlLoop(arm, bus, self.settings, clock)
        self._halt = threading.Event()
        self._wake = threading.Event()  # set by stop() and close(): the loop runs its next cycle at once
        self._thread: threading.Thread | None = None
        self._lower, self._upper = arm.lower, arm.upper
        self._stops = 0  # stops so far: one during a motion's collision check cancels that motion
        self._stop_lock = threading.Lock()  # orders a stop's request against a checked motion's

    @property
    def arm(self) -> Arm:
        return self._arm

    def start(self, *, thread: bool = True) -> None:
        """Read the bus once: all servos holding → hold where they are, else disabled; then start the loop.

        Never moves. With ``thread=False`` nothing runs by itself: the caller steps the loop with
        ``step()`` (tests), and blocking calls run one cycle inline.
        """
        self._loop.begin()
        if thread:
            self._thread = threading.Thread(target=self._run, name="armd-control-loop", daemon=True)
            self._thread.start()

    def close(self, exit_policy: str = "hold", timeout: float = 10.0) -> None:
        """Stop motion, apply the exit policy (hold; or park at rest then torque off), stop the loop, close the bus."""
        if exit_policy not in EXIT_POLICIES:
            raise ValueError(f"exit_policy: must be one of {', '.join(EXIT_POLICIES)}")
        deadline = time.monotonic() + timeout
        try:
            self.stop()
            with contextlib.suppress(TimeoutError):  # hold or park from wherever the brake got to
                self._wait_until(lambda p: p.mode != "moving", timeout)
            published = self._loop.published
            if exit_policy == "park" and published is not None and published.torque and not published.faults:
                if self._arm.spec.rest:
                    self.home().wait(max(deadline - time.monotonic(), 0.0))
                self.torque(False)
        finally:
            self._halt.set()
            self._wake.set()
            if self._thread is not None:
                self._thread.join(max(deadline - time.monotonic(), self._period * 10))
            self._loop.shutdown()
            self._bus.close()

    def add_tick_listener(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` from the loop thread after every cycle (watchdog pings); it must be quick."""
        self._loop.listeners.append(callback)

    def _run(self) -> None:
        """The loop thread: one ``step()`` per period on an absolute schedule, resynchronised after overruns.

        A stop wakes it early, so the stop is obeyed as soon as the cycle in progress (if any) ends.
        """
        next_start = time.monotonic()
        while not self._halt.is_set():
            try:
                self.step()
            except Exception as error:  # a bug in the motion path: latched, the loop goes on
                self._loop.internal_error(error)
            next_start += self._period
            delay = next_start - time.monotonic()
            if delay < -self._period:
                next_start = time.monotonic()
            elif delay > 0 and self._wake.wait(delay):
                self._wake.clear()  # a stop: run the next cycle now and keep the period from here
                next_start = time.monotonic()

    def step(self) -> None:
        """One control cycle (what the loop thread runs each period; tests call it directly)."""
        self._loop.step()

    def _wait_until(self, predicate: Callable[[Published], bool], timeout: float) -> Published:
        """Wait for a published state satisfying ``predicate`` (manual stepping: one cycle, then check)."""
        if self._thread is None:
            self.step()
            published = self._current()
            if not predicate(published):
                raise TimeoutError("stepping manually: the loop has not reached the state awaited")
            return published
        deadline = time.monotonic() + timeout
        with self._loop.changed:
            while not predicate(self._current()):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"the control loop did not get there within {timeout} s")
                self._loop.changed.wait(remaining)
        return self._current()

    def _current(self) -> Published:
        """The latest published state; raises if the controller was never started."""
        published = self._loop.published
        if published is None:
            raise RuntimeError("the controller is not started (call start())")
        return published

    def _call(self, function: Callable[[], Any], timeout: float = CALL_TIMEOUT) -> Any:
        """Run ``function`` in the loop thread and return its value (manual stepping: one cycle inline)."""
        self._current()
        request = CallRequest(function)
        self._loop.requests.put(request)
        if self._thread is None:
            self.step()
        return request.result(timeout)

    def _submit(self, request: MoveRequest | PathRequest | GripperRequest) -> Motion:
        """Queue a motion request once it is checked; a stop that comes during the check cancels it."""
        stops = self._stops
        check_request(self._arm, request, self._loop.published)
        with self._stop_lock:
            if self._stops != stops:
                request.motion.interrupt("stop")
                return request.motion
            self._loop.requests.put(request)
        return request.motion

    def _speed(self, speed: float | None) -> float:
        """The speed scale: the config's default, or a number in (0, 1]."""
        if speed is None:
            return self.settings.speed
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0.0 < speed <= 1.0:
            raise ValueError(f"speed: must be in (0, 1], got {speed!r}")
        return float(speed)

    def _check_goal(self, q: Any) -> np.ndarray:
        """q as dof finite angles within the joint limits, or ValueError naming the joint and its range."""
        q = _vector("q", q, self._arm.dof)
        for name, value, low, high in zip(self._arm.joint_names, q, self._lower, self._upper, strict=True):
            if not low <= value <= high:
                raise ValueError(f"q: joint {name} {value:g} rad is outside [{low:g}, {high:g}]")
        return q

    def _check_ready(self) -> Published:
        """Refuse a motion command at once: fault latched, or torque off and it must be enabled explicitly."""
        published = self._current()
        if published.faults:
            raise latched_error(published.faults)
        if not published.torque:
            if self.settings.torque_explicit:
                raise TorqueOffError("torque is off and the config says it must be enabled explicitly (torque on)")
            self._check_holdable(published)
        return published

    def _check_holdable(self, published: Published) -> None:
        """Refuse torque-on while a limp joint stands outside its range: it would never be jumped back to it."""
        if published.bus_state is None:
            return
        for name, value, low, high in zip(
            self._arm.joint_names, published.bus_state.positions, self._lower, self._upper, strict=True
        ):
            if not low <= value <= high and math.isfinite(value):
                raise TorqueOffError(
                    f"torque on refused: joint {name} is at {value:.3f} rad, outside its range [{low:g}, {high:g}]; "
                    "move it back into range by hand first",
                    {"joint": name, "q": float(value), "lower": float(low), "upper": float(high)},
                )

    def _measured_q(self, published: Published) -> np.ndarray:
        """The best current joint estimate: measured where known, else the setpoint, else the rest pose."""
        fallback = published.setpoint if published.setpoint is not None else np.clip(0.0, self._lower, self._upper)
        if published.bus_state is None:
            return fallback
        measured = published.bus_state.positions
        return np.where(np.isfinite(measured), measured, fallback)

    def move_joints(self, q: Any, *, speed: float | None = None) -> Motion:
        """Move to joint angles q [rad] at a speed scale; the result carries the goal and the measured pose."""
        goal = self._check_goal(q)
        scale = self._speed(speed)
        self._check_ready()
        return self._move(goal, scale, "move_joints", lambda measured: self._joint_result(goal, measured))

    def _move(self, goal: np.ndarray, scale: float, kind: str, finish: Callable[[np.ndarray], dict]) -> Motion:
        """Queue a joint-space move; the loop plans it from its setpoint and velocity (blending from motion)."""
        velocity, acceleration = scaled_limits(self._arm, scale)
        return self._submit(MoveRequest(Motion(kind, finish), goal, velocity, acceleration))

    def _joint_result(self, goal: np.ndarray, measured: np.ndarray) -> dict:
        """The result of a joint-space motion."""
        return {
            "q": _finite_list(goal),
            "measured_q": _finite_list(measured),
            "measured_position": self._tool_position(measured),
        }

    def _tool_position(self, q: np.ndarray) -> list[float] | None:
        """FK of q (tool position) as a list, or None when a joint is unknown."""
        if q is None or not np.all(np.isfinite(q)):
            return None
        return [float(x) for x in self._arm.fk(q)[:3, 3]]

    def home(self, pose: str | None = None, *, speed: float | None = None) -> Motion:
        """Move to a named pose, or the rest pose when ``pose`` is None."""
        if pose is None:
            if not self._arm.spec.rest:
                raise ValueError("pose: this arm has no rest pose configured")
            return self.move_joints(self._arm.rest, speed=speed)
        poses = self._arm.spec.poses
        if pose not in poses:
            known = ", ".join(sorted(poses)) or "none"
            raise ValueError(f"pose: unknown pose {pose!r} (configured: {known})")
        return self.move_joints(poses[pose], speed=speed)

    def reach(
        self,
        position: Any,
        *,
        rotation: Any = None,
        axis: Any = None,
        speed: float | None = None,
        linear: bool = False,
        allow_closest: bool = False,
    ) -> Motion:
        """Put the tool at ``position`` [m], with a 3×3 ``rotation`` or an approach ``axis``; IK seeded by measured q.

        Unreachable targets raise UnreachableError (nothing moves) unless ``allow_closest``.
        ``linear`` follows the straight segment from the current tool position.
        """
        target = _vector("position", position, 3)
        if rotation is not None and axis is not None:
            raise ValueError("rotation, axis: give at most one of them")
        if rotation is not None:
            rotation = np.asarray(rotation, dtype=float)
            if rotation.shape != (3, 3) or not is_rotation(rotation):
                raise ValueError("rotation: expected a 3×3 rotation matrix")
        if axis is not None:
            axis = _vector("axis", axis, 3)
            if np.linalg.norm(axis) == 0.0:
                raise ValueError("axis: must not be the zero vector")
        scale = self._speed(speed)
        published = self._check_ready()
        result = self._arm.ik(target, rotation, axis=axis, seed=self._measured_q(published))
        if not result.success and not allow_closest:
            raise UnreachableError(
                f"reach: the target is out of reach (closest {result.position_error * 1000:.1f} mm); nothing moved",
                {"closest_distance": float(result.position_error), "q": [float(x) for x in result.q]},
            )
        if linear:
            return self._reach_linear(target, rotation, axis, result, scale)
        goal = np.asarray(result.q, dtype=float)
        return self._move(goal, scale, "reach", lambda measured: self._reach_result(target, goal, result, measured))

    def _reach_result(self, target: np.ndarray, goal: np.ndarray, ik: Any, measured: np.ndarray) -> dict:
        """The contract's reach result: the solver's figures, then the pose measured from the servos."""
        position = self._tool_position(measured)
        return {
            "q": _finite_list(goal),
            "reached": bool(ik.success),
            "position_error": float(ik.position_error),
            "rotation_error": float(ik.rotation_error),
            "measured_position": position,
            "measured_error": None if position is None else float(np.linalg.norm(np.asarray(position) - target)),
        }

    def _reach_linear(self, target: np.ndarray, rotation: Any, axis: Any, closest: Any, scale: float) -> Motion:
        """A straight tool line from the hold point: brake a running motion first, enable torque if needed."""
        if not closest.success:  # allow_closest: the line goes to the closest pose found
            pose = self._arm.fk(closest.q)
            target = pose[:3, 3]
            rotation = pose[:3, :3] if rotation is not None else None
        published = self._current()
        if published.mode == "moving":
            self._loop.requests.put(StopRequest(reason="preempted"))
            published = self._wait_until(lambda p: p.mode != "moving", HOLD_WAIT)
        if not published.torque:
            self.torque(True)
            published = self._wait_until(lambda p: p.torque, CALL_TIMEOUT)
        self._check_ready()
        velocity, acceleration = scaled_limits(self._arm, scale)
        trajectory, last = plan_line(
            self._arm, published.setpoint, target, velocity, acceleration, rotation=rotation, axis=axis
        )
        goal = trajectory.goal.copy()
        motion = Motion("reach", lambda measured: self._reach_result(target, goal, last, measured))
        return self._submit(PathRequest(motion, trajectory, published.version))

    def gripper(self, *, action: str | None = None, width: float | None = None) -> Motion:
        """Open, close, or go to a width [m]; closing on an object stops there and holds it (current-limited)."""
        spec = self._arm.spec.gripper
        if spec is None:
            raise ValueError("gripper: this arm has no gripper configured")
        if (action is None) == (width is None):
            raise ValueError("action, width: give exactly one of them")
        if action is not None:
            if action not in ("open", "close"):
                raise ValueError(f"action: must be open or close, got {action!r}")
            angle = spec.open_angle if action == "open" else spec.closed_angle
        else:
            narrow, wide = sorted((spec.closed_width, spec.open_width))
            if isinstance(width, bool) or not isinstance(width, (int, float)) or not narrow <= width <= wide:
                raise ValueError(f"width: must be a number in [{narrow:g}, {wide:g}] m, got {width!r}")
            fraction = (width - spec.closed_width) / (spec.open_width - spec.closed_width)
            angle = spec.closed_angle + fraction * (spec.open_angle - spec.closed_angle)
        self._check_ready()
        motion = Motion("gripper", lambda measured: self._gripper_result(angle, measured))
        return self._submit(GripperRequest(motion, float(angle)))

    def _gripper_width(self, angle: float) -> float:
        """The gripper width [m] at a servo angle [rad] (the config's linear map)."""
        spec = self._arm.spec.gripper
        fraction = (angle - spec.closed_angle) / (spec.open_angle - spec.closed_angle)
        return spec.closed_width + fraction * (spec.open_width - spec.closed_width)

    def _gripper_result(self, angle: float, measured: np.ndarray) -> dict:
        """The gripper result: goal and measured angle and width; ``holding`` when it stopped short."""
        reading = float(measured[0])
        return {
            "angle": angle,
            "width": self._gripper_width(angle),
            "measured_angle": reading,
            "measured_width": self._gripper_width(reading),
            "holding": abs(reading - angle) > GRIPPER_TOLERANCE,
        }

    def stop(self, *, estop: bool = False) -> None:
        """Stop: decelerate within the acceleration limits and hold. Returns at once.

        ``estop``: hold at once where the joints are (or torque off, per fault_policy) and latch
        an "estop" fault, released by ``torque(True)`` or ``clear_faults``.
        """
        with self._stop_lock:
            self._stops += 1
            self._loop.requests.put(StopRequest(estop=bool(estop)))
        self._wake.set()

    def torque(self, enable: bool) -> None:
        """Torque on (goal = present: no jump; releases an e-stop, refused while another fault is latched)
        or off (the arm goes limp)."""
        if enable:
            published = self._current()
            if published.faults and not only_estop(published.faults):
                raise latched_error(published.faults)
            if not published.torque:
                self._check_holdable(published)
            self._call(self._loop.torque_on)
        else:
            self._call(self._loop.torque_off)

    def clear_faults(self) -> None:
        """Reboot the faulted servos, re-apply their configuration, re-read them; the arm is left disabled.

        An emergency stop alone is only released, and the arm keeps holding.
        """
        self._call(self._loop.clear_faults, timeout=CALL_TIMEOUT * 2)

    def state(self) -> dict:
        """The contract's ``state`` result, JSON-ready."""
        published = self._current()
        bus_state = published.bus_state
        q = bus_state.positions if bus_state is not None else None
        servos = [] if bus_state is None else [
            {
                "id": r.id,
                "joint": r.joint,
                "ok": r.ok,
                "temperature": _optional(r.temperature),
                "voltage": _optional(r.voltage),
                "current": _optional(r.current),
                "load": _optional(r.load),
                "hardware_error": r.hardware_error,
            }
            for r in bus_state.servos
        ]
        result = {
            "state": published.mode,
            "q": _finite_list(q),
            "q_goal": _finite_list(published.q_goal),
            "tool_position": None if q is None else self._tool_position(q),
            "moving": published.mode == "moving",
            "torque": published.torque,
            "faults": [f.as_dict() for f in published.faults],
            "servos": servos,
        }
        result.update(self._loop_timing())
        if self._arm.spec.gripper is not None:
            angle = None if bus_state is None else bus_state.gripper
            result["gripper_width"] = None if angle is None else self._gripper_width(angle)
        return result

    def _loop_timing(self) -> dict:
        """Achieved loop rate [Hz] and the p99 deviation of the period from nominal [ms] over the recent cycles."""
        starts = np.array(self._loop.cycle_starts.copy())  # deque.copy() is atomic; iterating it is not
        if len(starts) < 2:
            return {"loop_hz": None, "loop_jitter_ms": None}
        periods = np.diff(starts)
        rate = (len(starts) - 1) / (starts[-1] - starts[0]) if starts[-1] > starts[0] else None
        jitter = float(np.percentile(np.abs(periods - self._period), JITTER_PERCENTILE)) * 1000.0
        return {"loop_hz": None if rate is None else float(rate), "loop_jitter_ms": jitter}
