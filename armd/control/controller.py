"""The motion controller's thread-safe front: commands, planning in the caller's thread, waiting, state.

The ``ControlLoop`` (armd.control.loop) owns the bus and runs in one thread at a fixed rate; this class
validates requests, solves IK and plans Cartesian lines in the caller's thread, seeded by the
latest measured state, and queues the result, so the loop never waits on a caller. ``step()`` is
one cycle: the loop thread calls it each period, and tests call it directly with an injected
clock, so no test depends on machine speed.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from armd.arm import Arm
from armd.control.bearing import prefer_bearing
from armd.control.collision_guard import check_request
from armd.control.comfort import uncomfortable_error
from armd.control.loop import GRIPPER_TOLERANCE, Command, ControlLoop, Mode, Published, park_pose, refusal
from armd.control.obstacle_watch import ObstacleSet, obstacle_set
from armd.control.recovery import Recovery
from armd.control.requests import (
    PLAIN_REACH,
    REQUESTER,
    CallRequest,
    GripperRequest,
    HoldRequest,
    Motion,
    MoveRequest,
    PathRequest,
    ReachOptions,
    StopRequest,
)
from armd.control.results import ArmState, GripperResult, JointResult, MotionResult, PlayResult, ReachResult
from armd.control.teach import teach_joints
from armd.errors import BusCommandError, BusError, InvalidParam, MotionError, MotionInterrupted, UnreachableError
from armd.hal.interface import ServoBus
from armd.ik.clearance import Clearance
from armd.ik.result import IKResult
from armd.ik.target import IKInputError, Target
from armd.kinematics.transforms import matrix_to_rpy
from armd.motion.line import plan_line
from armd.motion.playback import plan_playback
from armd.motion.profile import (
    MAX_MOTION_S,
    MotionTooLong,
    Trajectory,
    check_duration,
    check_speed,
    plan_joint_move,
    scaled_limits,
)
from armd.motion.recording import Recording
from armd.motion.sequence import TrajectorySequence
from armd.spec import (
    EXIT_POLICIES,
    FAULT_POLICIES,
    ControllerSpec,
    ObstacleSpec,
    check_pose_name,
    joint_range_text,
    joint_value_text,
)

log = logging.getLogger(__name__)

JITTER_PERCENTILE = 99.0  # loop_jitter_ms is this percentile of |period − nominal|
CALL_TIMEOUT = 5.0  # how long a caller waits for the loop to run a bus call [s]
HOLD_WAIT = 10.0  # how long a linear move waits for a preempted motion to brake (and torque to come on) [s]
REST_POSE = "rest"  # the name `home` takes for the config's rest pose, beside the named poses
SERVO_HOLD_AFTER = 0.1  # a streamed setpoint not followed by another within this: the arm brakes and holds [s]
SERVO_STEP_TIME = 0.1  # a streamed setpoint lies at most this long at full speed from the current goal [s]
CLAMP_INSIDE = 1.0 - 1e-9  # a clamped step stops this fraction of the maximum: rounding never puts it over


def unreachable(verb: str, result: IKResult, outcome: str) -> UnreachableError:
    """The error for a target the IK did not meet: how close it came, and the pair when a collision is why."""
    data: dict[str, Any] = {"closest_distance": float(result.position_error), "q": [float(x) for x in result.q]}
    closest = f"closest {result.position_error * 1000:.1f} mm"
    if result.reason is not None:
        data["reason"] = result.reason
        data["pair"] = list(result.pair) if result.pair is not None else None
        blocked = f"{result.pair[0]} with {result.pair[1]}" if result.pair is not None else "a constraint"
        return UnreachableError(
            f"{verb}: every pose that reaches the target collides ({blocked}; {closest} while clear); {outcome}", data
        )
    return UnreachableError(f"{verb}: the target is out of reach ({closest}); {outcome}", data)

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
        self._stop_lock = threading.Lock()
        self._stops = 0  # stops asked for; each cancels the motions requested before it, planned or not
        self._poses_lock = threading.Lock()
        self._poses = {name: np.array(q, dtype=float) for name, q in arm.spec.poses.items()}  # replaced, never mutated
        self._state_cache: tuple[Published, ArmState] | None = None  # a flood of state calls costs one FK a cycle
        self._obstacles_lock = threading.Lock()
        self._obstacles = obstacle_set(arm, (), 0)  # the run-time obstacles; replaced whole by set_obstacles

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
                self._wait_until(lambda p: p.mode is not Mode.MOVING, timeout)
            published = self._loop.published
            if exit_policy == "park" and published is not None and published.torque and not published.faults:
                if park_pose(self._arm) is None or published.limp:
                    self.torque(False)
                else:
                    self._park_on_exit(max(deadline - time.monotonic(), 0.0))
        finally:
            self._halt.set()
            self._wake.set()
            if self._thread is not None:
                self._thread.join(max(deadline - time.monotonic(), self._period * 10))
            self._loop.shutdown()
            self._bus.close()

    def _park_on_exit(self, timeout: float) -> None:
        """The exit policy ``park``; cut short (a fault, a stop, the time up), the arm holds where it got to."""
        try:
            self.park().wait(timeout)
        except (MotionError, TimeoutError) as error:
            log.warning("parking on exit did not finish (%s); the arm holds where it is", error)

    def add_tick_listener(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` from the loop thread after every cycle (watchdog pings); it must be quick."""
        self._loop.listeners.append(callback)

    def remove_tick_listener(self, callback: Callable[[], None]) -> None:
        """No longer call ``callback`` after each cycle (it was added by ``add_tick_listener``)."""
        self._loop.listeners.remove(callback)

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
        """Run ``function`` in the loop thread and return its value (manual stepping: one cycle inline).

        A bus failure comes back as BusCommandError naming what was asked: the service keeps serving.
        """
        self._current()
        request = CallRequest(function)
        self._loop.requests.put(request)
        if self._thread is None:
            self.step()
        try:
            return request.result(timeout)
        except BusError as error:
            what = getattr(function, "__name__", "the command").replace("_", " ")
            raise BusCommandError(f"{what}: {error}", {"bus": str(error)}) from error

    @property
    def stop_count(self) -> int:
        """How many stops have been asked for so far: a motion requested at this count is cancelled by the next one."""
        return self._stops

    def _epoch(self, epoch: int | None) -> int:
        """The stop count a request was made at: the caller's (taken when it arrived), else now."""
        return self._stops if epoch is None else epoch

    def _check_not_stopped(self, epoch: int, kind: str) -> None:
        """MotionInterrupted (reason stop) if a stop came after the request: it cancels motions still planning."""
        if self._stops != epoch:
            raise MotionInterrupted(f"{kind}: interrupted (stop) while it was being planned", {"reason": "stop"})

    def _queue(self, request: MoveRequest | PathRequest | GripperRequest | HoldRequest, epoch: int) -> None:
        """Queue a motion request unless a stop came after it; the loop picks it up next cycle.

        The check and the queueing hold the stop lock, so a stop either comes before (and cancels the
        request here) or after (and the loop meets the request before the stop in its queue).
        """
        kind = request.kind if isinstance(request, HoldRequest) else request.motion.kind
        with self._stop_lock:
            self._check_not_stopped(epoch, kind)
            self._loop.requests.put(request)

    def _submit(self, request: MoveRequest | PathRequest | GripperRequest, epoch: int) -> Motion:
        """Check the motion for collisions (run-time obstacles too), queue it (see ``_queue``), return its motion."""
        obstacles = self._obstacles
        check_request(self._arm, request, self._loop.published, obstacles.full)
        if not isinstance(request, GripperRequest):
            request.obstacles = obstacles.version  # a later set_obstacles: the loop watches this motion
        self._queue(request, epoch)
        return request.motion

    def _speed(self, speed: float | None) -> float:
        """The speed scale: the config's default, or the caller's, which must lie in [0.01, 1] (InvalidParam)."""
        return self.settings.speed if speed is None else check_speed(speed)

    def _check_goal(self, q: np.ndarray) -> np.ndarray:
        """q when every angle lies within its joint's limits, else InvalidParam naming the joint and its range."""
        q = np.asarray(q, dtype=float)
        for joint, value, low, high in zip(self._arm.spec.joints, q, self._lower, self._upper, strict=True):
            if not low <= value <= high:
                raise InvalidParam(
                    "q",
                    f"joint {joint.name} {joint_value_text(value, joint.type)} is outside its limits "
                    f"{joint_range_text(low, high, joint.type)}",
                )
        return q

    def _check(self, command: Command) -> Published:
        """Refuse ``command`` at once when the state machine would (see ``armd.control.loop.refusal``)."""
        published = self._current()
        error = refusal(command, published, self._arm, self.settings)
        if error is not None:
            raise error
        return published

    def _measured_q(self, published: Published) -> np.ndarray:
        """The best current joint estimate: measured where known, else the setpoint, else the rest pose."""
        fallback = published.setpoint if published.setpoint is not None else np.clip(0.0, self._lower, self._upper)
        if published.bus_state is None:
            return fallback
        measured = published.bus_state.positions
        return np.where(np.isfinite(measured), measured, fallback)

    def move_joints(self, q: np.ndarray, *, speed: float | None = None, epoch: int | None = None) -> Motion:
        """Move to joint angles q [rad] at a speed scale; the result carries the goal and the measured pose.

        ``epoch``, for every motion command: the ``stop_count`` when the request arrived (default: now);
        a stop after it cancels the motion with MotionInterrupted, even while it is still being planned.
        """
        epoch = self._epoch(epoch)
        goal = self._check_goal(q)
        scale = self._speed(speed)
        self._check(Command.MOVE)
        return self._move(goal, scale, "move_joints", partial(self._joint_result, goal), epoch)

    def _move(
        self, goal: np.ndarray, scale: float, kind: str, finish: Callable[[np.ndarray], MotionResult], epoch: int
    ) -> Motion:
        """Queue a joint-space move; the loop plans it from its setpoint and velocity (blending from motion)."""
        return self._submit(self._joint_move(Motion(kind, finish), goal, scale), epoch)

    def _joint_move(self, motion: Motion, goal: np.ndarray, scale: float, *, park: bool = False) -> MoveRequest:
        """The request of a joint-space move, refused (MotionTooLong) when its plan from where the arm is
        would take longer than a motion may."""
        velocity, acceleration = scaled_limits(self._arm, scale)
        check_duration(plan_joint_move(self._measured_q(self._current()), goal, velocity, acceleration), motion.kind)
        return MoveRequest(motion, goal, velocity, acceleration, park=park)

    def _joint_result(self, goal: np.ndarray, measured: np.ndarray) -> JointResult:
        """The result of a joint-space motion."""
        return JointResult(goal, measured, self._tool_position(measured))

    def _tool_position(self, q: np.ndarray) -> np.ndarray | None:
        """FK of q (tool position), or None when a joint is unknown."""
        return self._tool_pose(q)[0]

    def _tool_pose(self, q: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray | None]:
        """FK of q: the tool's position and roll, pitch, yaw; (None, None) when a joint is unknown."""
        if q is None or not np.all(np.isfinite(q)):
            return None, None
        pose = self._arm.fk(q)
        return np.asarray(pose[:3, 3], dtype=float), np.array(matrix_to_rpy(pose[:3, :3]))

    def home(self, pose: str | None = None, *, speed: float | None = None, epoch: int | None = None) -> Motion:
        """Move to a named pose, or the rest pose when ``pose`` is None or ``"rest"``."""
        poses = self._poses
        if pose is None or (pose == REST_POSE and pose not in poses):
            if not self._arm.spec.rest:
                raise InvalidParam("pose", "this arm has no rest pose configured")
            return self.move_joints(self._arm.rest, speed=speed, epoch=epoch)
        if pose not in poses:
            known = ", ".join([REST_POSE, *sorted(poses)])
            raise InvalidParam("pose", f"unknown pose {pose!r} (configured: {known})")
        return self.move_joints(poses[pose], speed=speed, epoch=epoch)

    def poses(self) -> dict[str, np.ndarray]:
        """The named poses the service knows [rad]: the config's, and those set since."""
        return dict(self._poses)

    def set_pose(self, name: str, q: np.ndarray | None = None) -> np.ndarray:
        """Name joint angles q (None: the measured pose) for ``home(name)``; the angles named. Not written to a file.

        InvalidParam("name") for a name a config could not hold, InvalidParam("q") outside the limits.
        """
        try:
            check_pose_name(name)
        except ValueError as error:
            raise InvalidParam("name", str(error)) from None
        if q is None:
            bus_state = self._current().bus_state
            q = None if bus_state is None else bus_state.positions
            if q is None or not np.all(np.isfinite(q)):
                raise InvalidParam("q", "no measured position of every joint to name; give q")
        goal = self._check_goal(q)
        with self._poses_lock:
            self._poses = {**self._poses, name: goal.copy()}
        return goal

    def delete_pose(self, name: str) -> None:
        """Forget a named pose; InvalidParam("name") listing the poses when there is none of that name."""
        with self._poses_lock:
            if name not in self._poses:
                known = ", ".join(sorted(self._poses)) or "none"
                raise InvalidParam("name", f"unknown pose {name!r} (poses: {known})")
            self._poses = {key: value for key, value in self._poses.items() if key != name}

    def _ik_constraints(self) -> tuple[Clearance, ...] | None:
        """What a reach's IK keeps clear of: the run-time obstacles too when there are any (None: the arm's default)."""
        obstacles = self._obstacles
        return (Clearance(obstacles.full),) if obstacles.obstacles and obstacles.full.pairs else None

    def obstacles(self) -> ObstacleSet:
        """The run-time obstacles (and their version); the config's own are in ``arm.spec.workspace.keep_out``."""
        return self._obstacles

    def set_obstacles(self, obstacles: tuple[ObstacleSpec, ...]) -> ObstacleSet:
        """Replace the run-time obstacles (validated: ``armd.rpc.params.set_obstacles_params``); logged with who asked.

        Every motion queued from now on is checked against them; the loop watches the motions
        checked before, each period, and brakes one that would come too close (``armd.control.obstacle_watch``).
        """
        with self._obstacles_lock:
            changed = obstacle_set(self._arm, tuple(obstacles), self._obstacles.version + 1)
            self._loop.obstacle_watch = changed.watch
            self._obstacles = changed
        names = ", ".join(f"{o.name} ({o.shape.kind})" for o in changed.obstacles) or "none"
        log.info("run-time obstacles set by %s (version %d): %s", REQUESTER.get(), changed.version, names)
        return changed

    def reach(self, target: Target, options: ReachOptions = PLAIN_REACH, *, epoch: int | None = None) -> Motion:
        """Put the tool at a validated ``target`` (``armd.ik.target.make_target``); IK seeded by measured q.

        Unreachable targets raise UnreachableError (nothing moves) unless ``options.allow_closest``; so does a
        solution with a joint outside its comfortable range unless ``options.allow_uncomfortable``.
        ``options.linear`` follows the straight segment from the current tool position. ``options.ik_options``: per-call
        IK choices (``prefer``, ``plane``), see ``armd.ik.solve``; the known good poses are the service's named poses.
        A position-only, joint-space reach points the tool along the target's bearing when that is no farther
        (``armd.control.bearing``).
        """
        return self._reach(target, options, epoch, bearing_yaw=True)

    def _reach(self, target: Target, options: ReachOptions, epoch: int | None, *, bearing_yaw: bool) -> Motion:
        """``reach``; ``bearing_yaw=False`` leaves a position-only answer's heading free (relative moves)."""
        epoch = self._epoch(epoch)
        scale = self._speed(options.speed)
        linear, allow_closest = options.linear, options.allow_closest
        published = self._check(Command.MOVE)
        position, rotation, axis = target.position, target.rotation, target.axis
        known = [self._arm.model.rest, *self._poses.values()]
        ik_options = dict(options.ik_options)
        seed = self._measured_q(published)
        constraints = self._ik_constraints()
        try:
            result = self._arm.ik(position, rotation, axis=axis, seed=seed, constraints=constraints, known=known,
                                  **ik_options)
            if not result.success and result.reason is not None and not allow_closest:
                # Only colliding poses meet it: move to the kinematic answer, which the motion check refuses
                # (-32004, with the pair, the time and the pose) unless it happens to be free after all.
                plain = self._arm.ik(
                    position, rotation, axis=axis, seed=seed, constraints=(), known=known, **ik_options
                )
                result = plain if plain.success else result
        except IKInputError as error:  # an option the arm cannot take (a plane's link it does not have)
            raise InvalidParam(error.argument, error.reason) from error
        if rotation is None and axis is None and not linear and bearing_yaw:
            result = prefer_bearing(self._arm, position, result, seed, constraints, known=known, **ik_options)
        if not result.success and not allow_closest:
            raise unreachable("reach", result, "nothing moved")
        if not result.comfortable and not options.allow_uncomfortable:
            raise uncomfortable_error(self._arm, result)
        if linear:
            return self._reach_linear(position, rotation, axis, result, scale, epoch)
        goal = np.asarray(result.q, dtype=float)
        return self._move(goal, scale, "reach", partial(self._reach_result, position, goal, result), epoch)

    def reach_relative(
        self, frame: str, offset: Target, options: ReachOptions = PLAIN_REACH, *, epoch: int | None = None
    ) -> Motion:
        """Reach the measured tool position moved by ``offset.position`` [m] in ``frame``: base, or tool (its axes).

        The offset's orientation, if any, is absolute (in the base frame), as for ``reach``.
        """
        epoch = self._epoch(epoch)
        if frame not in ("base", "tool"):
            raise InvalidParam("relative", f"must be base or tool, got {frame!r}")
        q = self._measured_q(self._current())
        if not np.all(np.isfinite(q)):
            raise InvalidParam("relative", "no measured position of every joint to move from")
        pose = self._arm.fk(q)
        step = offset.position if frame == "base" else pose[:3, :3] @ offset.position
        target = replace(offset, position=pose[:3, 3] + step)
        return self._reach(target, options, epoch, bearing_yaw=False)

    def _reach_result(self, target: np.ndarray, goal: np.ndarray, ik: IKResult, measured: np.ndarray) -> ReachResult:
        """The contract's reach result: the solver's figures, then the pose measured from the servos."""
        position = self._tool_position(measured)
        error = None if position is None else float(np.linalg.norm(position - target))
        return ReachResult(
            goal, bool(ik.success), float(ik.position_error), float(ik.rotation_error), position, error,
            ik.comfortable, list(ik.uncomfortable), float(ik.plane_error),
        )  # fmt: skip

    def _reach_linear(
        self,
        target: np.ndarray,
        rotation: np.ndarray | None,
        axis: np.ndarray | None,
        closest: IKResult,
        scale: float,
        epoch: int,
    ) -> Motion:
        """A straight tool line from the hold point: brake a running motion first, enable torque if needed."""
        if not closest.success:  # allow_closest: the line goes to the closest pose found
            pose = self._arm.fk(closest.q)
            target = pose[:3, 3]
            rotation = pose[:3, :3] if rotation is not None else None
        setpoint, version = self._hold_point(epoch, "reach")
        velocity, acceleration = scaled_limits(self._arm, scale)
        trajectory, last = plan_line(self._arm, setpoint, target, velocity, acceleration, rotation=rotation, axis=axis)
        check_duration(trajectory, "reach")
        goal = trajectory.goal.copy()
        motion = Motion("reach", partial(self._reach_result, target, goal, last))
        return self._submit(PathRequest(motion, trajectory, version), epoch)

    def servo(
        self,
        q: np.ndarray | None = None,
        target: Target | None = None,
        *,
        epoch: int | None = None,
        clamp: bool = False,
        allow_uncomfortable: bool = False,
    ) -> np.ndarray:
        """A streamed setpoint: joint angles ``q`` or a Cartesian ``target`` (IK seeded by the current goal).

        Each is checked against the limits and a maximum step from the current goal (each joint's
        velocity limit times SERVO_STEP_TIME), then joined at full speed from wherever the arm is;
        with no setpoint for SERVO_HOLD_AFTER the arm brakes and holds. ``clamp`` brings a setpoint
        outside the limits or the step to the nearest one inside instead of refusing it (a leader arm
        that goes further than this one). Returns the joint goal [rad].
        """
        epoch = self._epoch(epoch)
        published = self._check(Command.MOVE)
        reference = published.q_goal if published.mode is Mode.MOVING and published.q_goal is not None else None
        if reference is None:
            reference = published.setpoint if published.setpoint is not None else self._measured_q(published)
        if target is not None:
            result = self._arm.ik(target.position, target.rotation, axis=target.axis, seed=reference)
            if not result.success:
                raise unreachable("servo", result, "ignored")
            if not result.comfortable and not allow_uncomfortable:
                raise uncomfortable_error(self._arm, result, "servo")
            q = np.asarray(result.q, dtype=float)
        if q is None:
            raise InvalidParam("q", "give joint angles q or a Cartesian position")
        velocity, acceleration = scaled_limits(self._arm, 1.0)
        if clamp:
            q = np.clip(q, self._lower, self._upper)
            most = velocity * SERVO_STEP_TIME * CLAMP_INSIDE
            q = reference + np.clip(q - reference, -most, most)
        goal = self._check_goal(q)
        steps = np.abs(goal - reference)
        too_far = np.flatnonzero(steps > velocity * SERVO_STEP_TIME)
        if too_far.size:
            i = int(too_far[0])
            raise InvalidParam(
                "q", f"joint {self._arm.joint_names[i]} would step {steps[i]:.3f} rad from its goal, over the maximum "
                f"{velocity[i] * SERVO_STEP_TIME:.3f} rad: stream smaller steps",
            )  # fmt: skip
        motion = Motion("servo", partial(self._joint_result, goal))
        self._submit(MoveRequest(motion, goal, velocity, acceleration, hold_after=SERVO_HOLD_AFTER), epoch)
        return goal

    def _hold_point(self, epoch: int, kind: str) -> tuple[np.ndarray, int]:
        """The setpoint and loop version a path is planned from: the loop brakes a running motion and
        enables torque if needed (a HoldRequest, queued like a motion: a stop before it cancels it)."""
        hold = HoldRequest(kind)
        self._queue(hold, epoch)
        if self._thread is None:
            self.step()
        return hold.hold_point(HOLD_WAIT if self._thread is not None else 0.0)

    def play(self, recording: Recording, *, speed: float = 1.0, loops: int = 1, epoch: int | None = None) -> Motion:
        """Play a recording ``loops`` times at ``speed`` (1 = as recorded), time-stretched to the joint limits.

        A synchronised joint move at the config's speed brings the arm to the first sample (never a
        jump); between loops another brings it from the last sample back to the first. The whole is
        one trajectory, queued like any path: ``stop`` brakes it at once. InvalidParam("recording")
        when a sample lies outside the limits or the joints differ from the arm's.
        """
        epoch = self._epoch(epoch)
        if loops < 1:
            raise InvalidParam("loop", f"must be at least 1, got {loops}")
        recording = self._check_recording(recording)
        self._check(Command.MOVE)
        velocity, acceleration = scaled_limits(self._arm, 1.0)
        playback = plan_playback(recording, velocity, acceleration, speed)
        total = loops * playback.duration
        if total > MAX_MOTION_S:  # refused before a running motion is braked for it
            raise MotionTooLong("recording", f"playback ({loops} x {playback.duration:.4g} s)", total)
        setpoint, version = self._hold_point(epoch, "play")
        approach_limits = scaled_limits(self._arm, self.settings.speed)
        first, last = recording.q[0], recording.q[-1]
        parts: list[Trajectory] = [plan_joint_move(setpoint, first, *approach_limits), playback]
        for _ in range(loops - 1):
            parts += [plan_joint_move(last, first, *approach_limits), playback]
        trajectory = check_duration(TrajectorySequence(parts), "playback with its approach", "recording")
        finish = partial(self._play_result, last.copy(), trajectory.duration, playback.slowed, loops)
        return self._submit(PathRequest(Motion("play", finish), trajectory, version), epoch)

    def _check_recording(self, recording: Recording) -> Recording:
        """The recording to play: InvalidParam("recording") unless its joints are the arm's and every sample lies
        within the limits (the gripper's within its open..closed span); a gripper column is dropped on an arm
        without a gripper."""
        if tuple(recording.joint_names) != tuple(self._arm.joint_names):
            raise InvalidParam("recording", f"its joints are {', '.join(recording.joint_names)}, not this arm's")
        low = np.any(recording.q < self._lower, axis=1)
        high = np.any(recording.q > self._upper, axis=1)
        outside = np.flatnonzero(low | high)
        if outside.size:
            sample = int(outside[0])
            joint = int(np.flatnonzero((recording.q[sample] < self._lower) | (recording.q[sample] > self._upper))[0])
            raise InvalidParam(
                "recording",
                f"sample {sample + 1} (t {recording.t[sample]:g} s): joint {self._arm.joint_names[joint]} "
                f"{recording.q[sample, joint]:g} is outside [{self._lower[joint]:g}, {self._upper[joint]:g}]",
            )
        gripper = self._arm.spec.gripper
        if recording.gripper is None or gripper is None:
            return replace(recording, gripper=None)
        low, high = sorted((gripper.open_angle, gripper.closed_angle))
        angles = recording.gripper
        outside = np.flatnonzero((angles < low - GRIPPER_TOLERANCE) | (angles > high + GRIPPER_TOLERANCE))
        if outside.size:
            sample = int(outside[0])
            raise InvalidParam(
                "recording",
                f"sample {sample + 1} (t {recording.t[sample]:g} s): gripper {angles[sample]:g} is "
                f"outside its open..closed span [{low:g}, {high:g}]",
            )
        return recording

    def _play_result(
        self, goal: np.ndarray, duration: float, slowed: float, loops: int, measured: np.ndarray
    ) -> PlayResult:
        """The result of a finished playback."""
        return PlayResult(goal, measured, self._tool_position(measured), duration, slowed, loops)

    def gripper(self, *, action: str | None = None, width: float | None = None, epoch: int | None = None) -> Motion:
        """Open or close (``action``), else go to ``width`` [m]; closing on an object stops there and holds it."""
        epoch = self._epoch(epoch)
        spec = self._arm.spec.gripper
        if spec is None:
            raise InvalidParam("gripper", "this arm has no gripper configured")
        if action is not None:
            angle = spec.open_angle if action == "open" else spec.closed_angle
        else:
            narrow, wide = sorted((spec.closed_width, spec.open_width))
            if width is None or not narrow <= width <= wide:
                raise InvalidParam("width", f"must be a number in [{narrow:g}, {wide:g}] m, got {width!r}")
            fraction = (width - spec.closed_width) / (spec.open_width - spec.closed_width)
            angle = spec.closed_angle + fraction * (spec.open_angle - spec.closed_angle)
        self._check(Command.MOVE)
        motion = Motion("gripper", lambda measured: self._gripper_result(angle, measured))
        return self._submit(GripperRequest(motion, float(angle)), epoch)

    def _gripper_width(self, angle: float) -> float:
        """The gripper width [m] at a servo angle [rad] (the config's linear map)."""
        spec = self._arm.spec.gripper
        assert spec is not None, "only an arm with a gripper has a gripper width"
        fraction = (angle - spec.closed_angle) / (spec.open_angle - spec.closed_angle)
        return spec.closed_width + fraction * (spec.open_width - spec.closed_width)

    def _gripper_result(self, angle: float, measured: np.ndarray) -> GripperResult:
        """The gripper result: goal and measured angle and width; ``holding`` when it stopped short."""
        reading = float(measured[0])
        holding = abs(reading - angle) > GRIPPER_TOLERANCE
        return GripperResult(angle, self._gripper_width(angle), reading, self._gripper_width(reading), holding)

    def stop(self, *, estop: bool = False) -> None:
        """Stop: decelerate within the acceleration limits and hold. Returns at once.

        ``estop``: hold at once where the joints are (or torque off, per fault_policy) and latch
        an "estop" fault, released by ``torque(True)`` or ``clear_faults``.
        """
        with self._stop_lock:
            self._stops += 1
            self._loop.ask_stop(StopRequest(estop=bool(estop)))
        self._wake.set()

    def torque(self, enable: bool) -> None:
        """Torque on (goal = present: no jump; releases an e-stop, refused while another fault is latched)
        or off (the arm goes limp)."""
        if enable:
            self._check(Command.TORQUE_ON)
            self._call(self._loop.torque_on)
        else:
            self._call(self._loop.torque_off)

    def teach(self, joints: Sequence[str] | None = None) -> tuple[str, ...]:
        """Let ``joints`` go limp to be moved by hand (None: all but the base); the names of those now limp.

        A running motion is braked first (it ends as preempted); the other joints hold. The arm
        leaves teach by ``end_teach``, ``torque(True)`` or ``torque(False)``.
        """
        indices = teach_joints(self._arm, joints)
        published = self._check(Command.TEACH)
        if published.mode is Mode.MOVING:
            self._loop.requests.put(StopRequest(reason="preempted"))
            self._wait_until(lambda p: p.mode is not Mode.MOVING, HOLD_WAIT)
        self._call(partial(self._loop.begin_teach, indices))
        return tuple(self._arm.joint_names[i] for i in indices)

    def end_teach(self) -> tuple[str, ...]:
        """Leave teach: each limp joint's goal is set to its measured position, then torque comes back (no jump).

        Returns the joints that were limp (none when not teaching).
        """
        limp = self._call(self._loop.end_teach)
        return tuple(self._arm.joint_names[i] for i in limp)

    def park(self, *, speed: float | None = None, epoch: int | None = None) -> Motion:
        """Move to the park pose (``sleep``, else rest), then torque off; a stop on the way keeps it holding."""
        epoch = self._epoch(epoch)
        pose = park_pose(self._arm)
        if pose is None:
            raise InvalidParam("pose", "this arm has no sleep or rest pose to park in (`armd torque off` drops it)")
        goal = self._check_goal(pose)
        scale = self._speed(speed)
        self._check(Command.MOVE)
        motion = Motion("park", partial(self._joint_result, goal))
        return self._submit(self._joint_move(motion, goal, scale, park=True), epoch)

    def clear_faults(self) -> Recovery | None:
        """Clear the faults without dropping the arm: reboot and reconfigure only the servos that need it;
        the healthy joints keep holding, each servo brought back holds where it is measured, one that
        cannot stays limp (see ``armd.control.recovery``). None: nothing to reboot (no fault, or an
        e-stop alone, which is only released). BusCommandError when the bus is gone: nothing changed.
        """
        return self._call(self._loop.clear_faults, timeout=CALL_TIMEOUT * 2)

    def state(self) -> ArmState:
        """The latest published state, with the tool position and the loop's timing (computed once per cycle)."""
        published = self._current()
        cached = self._state_cache
        if cached is not None and cached[0] is published:
            return cached[1]
        state = self._snapshot(published)
        self._state_cache = (published, state)
        return state

    def _snapshot(self, published: Published) -> ArmState:
        """The ArmState of one published cycle."""
        bus_state = published.bus_state
        q = None if bus_state is None else bus_state.positions
        gripper = None if bus_state is None or self._arm.spec.gripper is None else bus_state.gripper
        loop_hz, jitter = self._loop_timing()
        tool_position, tool_rpy = self._tool_pose(q)
        return ArmState(
            mode=published.mode,
            q=q,
            q_goal=published.q_goal,
            tool_position=tool_position,
            torque=published.torque,
            faults=published.faults,
            servos=() if bus_state is None else bus_state.servos,
            loop_hz=loop_hz,
            loop_jitter_ms=jitter,
            gripper_width=None if gripper is None else self._gripper_width(gripper),
            teaching=tuple(self._arm.joint_names[i] for i in published.teaching),
            time=None if bus_state is None else bus_state.timestamp,
            limp=published.limp,
            gripper_angle=gripper,
            tool_rpy=tool_rpy,
            obstacles_version=self._obstacles.version,
        )

    def _loop_timing(self) -> tuple[float | None, float | None]:
        """Achieved loop rate [Hz] and the p99 deviation of the period from nominal [ms] over the recent cycles."""
        starts = np.array(self._loop.cycle_starts.copy())  # deque.copy() is atomic; iterating it is not
        if len(starts) < 2:
            return None, None
        periods = np.diff(starts)
        rate = float((len(starts) - 1) / (starts[-1] - starts[0])) if starts[-1] > starts[0] else None
        jitter = float(np.percentile(np.abs(periods - self._period), JITTER_PERCENTILE)) * 1000.0
        return rate, jitter
