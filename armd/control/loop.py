"""The control loop's state machine: what runs in the loop thread, one ``step()`` per cycle.

Modes (``Mode``): disabled (torque off) → holding → moving → holding; teaching (some joints limp,
moved by hand: ``armd.control.teach``); fault (latched until ``clear_faults``, which leaves a
holding arm holding, or teaching; an emergency stop is a fault that enabling torque again also releases).
``TRANSITIONS`` lists every change of mode the loop may make, and ``refusal`` every precondition of
a command: the controller asks it before planning, the loop again before starting.
Every cycle reads the servos, runs the fault checks, takes queued requests, advances the active
trajectory, writes the setpoints and publishes a snapshot for other threads (a cycle that starts
with a stop asked writes before it reads). Only this object
touches the bus; ``armd.control.controller.Controller`` is its thread-safe front.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from armd.arm import Arm
from armd.control import teach
from armd.control.faults import Fault, FaultMonitor, estop_fault, latched_error, only_estop
from armd.control.obstacle_watch import Hit, ObstacleWatch
from armd.control.recovery import Limp, Recovery, recover
from armd.control.requests import (
    UNCHECKED,
    CallRequest,
    GripperRequest,
    HoldRequest,
    Motion,
    MoveRequest,
    PathRequest,
    StopRequest,
    interrupted,
)
from armd.errors import BusCommandError, BusError, CollisionError, MotionError, TorqueOffError
from armd.hal.interface import BusState, ServoBus
from armd.motion.profile import (
    MotionTooLong,
    Trajectory,
    check_duration,
    full_acceleration,
    plan_joint_move,
    plan_stop,
    scaled_limits,
)
from armd.spec import ControllerSpec, joint_range_text, joint_value_text

log = logging.getLogger(__name__)

LATE_CYCLE_STEPS = 2  # a late cycle advances the trajectory by at most this many periods: a stall slows, never jumps
TIMING_WINDOW = 200  # cycles over which loop_hz and loop_jitter_ms are measured
GRIPPER_TOLERANCE = 0.005  # the gripper has arrived within this of its goal (about 3 ticks) [rad]
GRIPPER_STALL_TIME = 0.3  # a gripper that has not moved for this long is holding something [s]
GRIPPER_STALL_MOTION = 0.005  # ... where "not moved" means less than this [rad]
GRIPPER_TIMEOUT = 5.0  # a gripper move ends after this at the latest [s]
GRIPPER_RESEND_STEP = 0.003  # a playback's gripper goal is sent again once it has changed by this (2 ticks) [rad]
LOOP_CAUSE = "the control loop"  # the cause logged for what the loop does by itself


class Mode(str, Enum):
    """The loop's modes; the value is the socket API's ``state``."""

    DISABLED = "disabled"  # torque off: the arm is limp
    HOLDING = "holding"  # torque on, no trajectory: holding the setpoint
    MOVING = "moving"  # following a trajectory: a motion, a brake or parking
    TEACHING = "teaching"  # some joints limp, moved by hand; the others hold
    FAULT = "fault"  # a fault is latched: no motion until it is cleared


# The one table of mode changes: from each mode, the modes the loop may enter (staying is always allowed).
TRANSITIONS: dict[Mode, frozenset[Mode]] = {
    Mode.DISABLED: frozenset({Mode.HOLDING, Mode.FAULT}),  # torque on; a fault
    Mode.HOLDING: frozenset({Mode.MOVING, Mode.TEACHING, Mode.DISABLED, Mode.FAULT}),  # a motion, parking; teach; ...
    Mode.MOVING: frozenset({Mode.HOLDING, Mode.DISABLED, Mode.FAULT}),  # settled; torque off; a fault
    Mode.TEACHING: frozenset({Mode.HOLDING, Mode.DISABLED, Mode.FAULT}),  # teach ended; torque off; a fault
    Mode.FAULT: frozenset({Mode.DISABLED, Mode.HOLDING, Mode.TEACHING}),  # cleared: holding on (or limp, or
    # teaching still); torque off; an e-stop released
}


class Command(Enum):
    """What a caller may ask of the loop that has a precondition."""

    MOVE = "move"  # any motion: joints, reach (linear too), home, gripper
    TEACH = "teach"  # some joints limp for teaching by hand
    TORQUE_ON = "torque on"


@dataclass(frozen=True)
class Published:
    """What the loop publishes after each cycle for other threads to read (one atomic reference)."""

    mode: Mode
    torque: bool
    version: int
    setpoint: np.ndarray | None
    q_goal: np.ndarray | None
    faults: tuple[Fault, ...]
    bus_state: BusState | None
    limp: tuple[Limp, ...] = ()  # servos that could not come back after clearing, while the arm holds
    teaching: tuple[int, ...] = ()  # the joints limp for teaching (indices)


def refusal(
    command: Command, now: Published, arm: Arm, settings: ControllerSpec
) -> MotionError | None:
    """Why ``command`` may not run in state ``now``, or None when it may: the preconditions, in one place.

    A latched fault refuses everything but enabling torque after an e-stop alone. A motion is
    refused while teaching (limp joints cannot follow it) and while a servo is limp in a holding arm
    (torque on tries to hold it again). On a disabled arm, a motion or teach is refused when the
    config wants torque enabled explicitly, and every command when a limp joint stands outside its
    range (it would never be jumped back to it).
    """
    if now.faults and not (command is Command.TORQUE_ON and only_estop(now.faults)):
        return latched_error(now.faults)
    if now.limp and command is Command.MOVE:
        where = "; ".join(f"{s.joint} (servo {s.servo_id}): {s.reason}" for s in now.limp)
        return TorqueOffError(
            f"a servo is limp, so nothing may move: {where}; `armd torque on` tries to hold it again",
            {"limp": [s.as_dict() for s in now.limp]},
        )
    if now.teaching and command is Command.MOVE:
        return teach.limp_error(arm, now.teaching)
    if now.torque:
        return None
    if command is not Command.TORQUE_ON and settings.torque_explicit:
        return TorqueOffError("torque is off and the config says it must be enabled explicitly (torque on)")
    return _outside_range(arm, now.bus_state)


def _outside_range(arm: Arm, bus_state: BusState | None) -> TorqueOffError | None:
    """Refuse torque-on while a limp joint stands outside its range, naming the joint, its angle and its range."""
    if bus_state is None:
        return None
    for joint, value, low, high in zip(arm.spec.joints, bus_state.positions, arm.lower, arm.upper, strict=True):
        if not low <= value <= high and math.isfinite(value):
            return TorqueOffError(
                f"torque on refused: joint {joint.name} is at {joint_value_text(value, joint.type)}, outside its "
                f"range {joint_range_text(low, high, joint.type)}; move it back into range by hand first",
                {"joint": joint.name, "q": float(value), "lower": float(low), "upper": float(high)},
            )
    return None


def park_pose(arm: Arm) -> np.ndarray | None:
    """Where the arm parks before torque goes off: its ``sleep`` pose, else its rest pose, else None."""
    if "sleep" in arm.spec.poses:
        return np.array(arm.spec.poses["sleep"], dtype=float)
    return np.array(arm.rest, dtype=float) if arm.spec.rest else None


def _closed() -> None:
    """What a bus call queued after the last cycle runs: an error saying so."""
    raise RuntimeError("the controller is closed")


class ControlLoop:
    """The loop-thread half of the controller: the bus's one user, the state machine and the fault latch."""

    def __init__(self, arm: Arm, bus: ServoBus, settings: ControllerSpec, clock: Callable[[], float]) -> None:
        self._arm = arm
        self._bus = bus
        self.settings = settings
        self._clock = clock
        self._period = 1.0 / settings.rate_hz
        self._monitor = FaultMonitor(arm.spec, settings)
        self.requests: queue.SimpleQueue = queue.SimpleQueue()
        self._stop_asked = threading.Event()  # a stop is queued: the next cycle brakes before it reads
        self.listeners: list[Callable[[], None]] = []
        self.changed = threading.Condition()
        self.cycle_starts: deque[float] = deque(maxlen=TIMING_WINDOW)
        self.published: Published | None = None
        self._full_acceleration = full_acceleration(arm)
        self._lower, self._upper = arm.lower, arm.upper
        self._mode = Mode.DISABLED
        self._torque = False
        self._version = 0
        self._setpoint: np.ndarray | None = None
        self._velocity = np.zeros(arm.dof)
        self._q_goal: np.ndarray | None = None
        self._trajectory: Trajectory | None = None
        self._trajectory_elapsed = 0.0  # how far along the active trajectory the setpoint is [s]
        self._checked_against: int | None = None  # the obstacles version the trajectory was checked at (None: a brake)
        self.obstacle_watch: ObstacleWatch | None = None  # the run-time obstacles, handed over by the controller
        self._setpoint_time = 0.0  # when the current setpoint was sampled [s, loop clock]
        self._motion: Motion | None = None
        self._waiting: HoldRequest | None = None  # a linear reach waiting for the brake to end
        self._settle_start: float | None = None
        self._parking = False
        self._gripper_motion: Motion | None = None
        self._gripper_goal: float | None = None
        self._gripper_watch: tuple[float, float] = (0.0, math.nan)  # (since, angle) for stall detection
        self._gripper_start = 0.0
        self._faults: list[Fault] = []
        self._limp: dict[int, Limp] = {}  # servos without torque while the arm holds, and why
        self._bus_state: BusState | None = None
        self._last_command = 0.0
        self._teaching: tuple[int, ...] = ()  # joints limp for teaching
        self._stream_deadline: float | None = None  # a streamed setpoint's hold time: brake if none follows by then
        self._cause = "start-up"  # what the change of mode being made is for, for the log
        self._write_failing = False  # the last setpoint write failed (logged once per outage)

    def begin(self) -> None:
        """Read the bus once: every servo holding → hold where they are, else disabled. Never moves."""
        state = self._bus.read_state()
        self._bus_state = state
        holding = state.all_ok and all(r.torque for r in state.servos) and bool(np.all(np.isfinite(state.positions)))
        if holding:
            self._torque = True
            self._enter(Mode.HOLDING)
            self._setpoint = state.positions.copy()
        now = self._clock()
        self._last_command = now
        self._setpoint_time = now
        self.publish()

    def shutdown(self) -> None:
        """After the last cycle: end every motion still active or queued, so no caller waits forever."""
        self._interrupt_motion("stop")
        if self._gripper_motion is not None:
            self._gripper_motion.interrupt("stop")
            self._gripper_motion = None
        while True:
            try:
                request = self.requests.get_nowait()
            except queue.Empty:
                return
            if isinstance(request, CallRequest):
                request.function = _closed
                request.run()
            elif isinstance(request, HoldRequest):
                request.fail(interrupted(request.kind, "stop"))
            elif not isinstance(request, StopRequest):
                request.motion.interrupt("stop")

    def internal_error(self, error: Exception) -> None:
        """A cycle raised (a bug in the motion path): stop and latch it, never die silently."""
        log.error("control loop cycle failed", exc_info=error)
        self._latch([Fault("comm", f"control loop error: {error!r}")])

    def ask_stop(self, request: StopRequest) -> None:
        """Queue a stop (any thread); the next cycle writes its brake before it reads the bus."""
        self.requests.put(request)
        self._stop_asked.set()

    def step(self) -> None:
        """One control cycle: read, check faults, take requests, advance the trajectory, write, publish.

        A cycle that starts with a stop asked writes first and reads after: the read is the cycle's
        longest part (a round trip on the bus), and the brake is planned from the setpoint, not from
        the measured pose, so the servos are told to brake one read sooner.
        """
        now = self._clock()
        self.cycle_starts.append(now)
        self._cause = LOOP_CAUSE
        if self._stop_asked.is_set():
            self._stop_asked.clear()
            self._command(now)
            self._sense(now)
        else:
            self._sense(now)
            self._command(now)
        self.publish()
        for listener in self.listeners:
            try:
                listener()
            except Exception:  # a listener's failure is its own; the arm keeps its loop
                log.exception("tick listener %r failed", listener)

    def _sense(self, now: float) -> None:
        """Read the servos and run the fault checks on what they report."""
        try:
            state = self._bus.read_state()
        except BusError as error:
            self._latch(self._monitor.bus_failed(error))
            return
        self._bus_state = state
        self._follow_limp(state)
        watched = self._setpoint if self._torque and self._mode is not Mode.FAULT else None
        self._latch(self._monitor.check(state, watched, now))

    def _command(self, now: float) -> None:
        """Take the queued requests, advance the trajectory and write the setpoints."""
        self._take_requests(now)
        self._advance(now)
        if self._waiting is not None and self._trajectory is None:  # the brake is over: the line may start
            waiting, self._waiting = self._waiting, None
            self._hand_over(waiting)
        self._write()

    def _take_requests(self, now: float) -> None:
        """Handle every queued request, in order."""
        while True:
            try:
                request = self.requests.get_nowait()
            except queue.Empty:
                self._cause = LOOP_CAUSE
                return
            if isinstance(request, StopRequest):
                self._cause = f"{'estop' if request.estop else request.reason} asked by {request.by}"
                self._stop(request)
            elif isinstance(request, CallRequest):
                self._cause = f"{getattr(request.function, '__name__', 'a call')} asked by {request.by}"
                request.run(before_reply=self.publish)
            else:
                kind = request.kind if isinstance(request, HoldRequest) else request.motion.kind
                self._cause = f"{kind} asked by {request.by}"
                self._last_command = now
                self._parking = False
                self._stream_deadline = None
                if isinstance(request, MoveRequest) and request.hold_after is not None:
                    self._stream_deadline = now + request.hold_after
                if isinstance(request, HoldRequest):
                    self._come_to_hold(request)
                else:
                    self._accept(request, now)

    def _come_to_hold(self, request: HoldRequest) -> None:
        """A path's first step (a linear reach, a playback): brake a running motion (preempted), hand over the hold."""
        try:
            self._check(Command.MOVE)
        except MotionError as error:
            request.fail(error)
            return
        self._interrupt_motion("preempted")
        if self._trajectory is not None and self._setpoint is not None:
            brake = plan_stop(self._setpoint, self._velocity, self._full_acceleration)
            self._set_trajectory(brake)
            self._q_goal = brake.goal.copy()
            self._waiting = request
            return
        self._hand_over(request)

    def _hand_over(self, request: HoldRequest) -> None:
        """Enable torque if needed (goal = present), then hand the hold point to the waiting caller."""
        try:
            if not self._torque:
                self._enable()
        except Exception as error:  # the caller raises it
            request.fail(error)
            return
        assert self._setpoint is not None  # holding with torque on
        request.hand_over(self._setpoint.copy(), self._version)

    def _accept(self, request: MoveRequest | PathRequest | GripperRequest, now: float) -> None:
        """Start a motion request, or fail its motion with the reason it cannot start."""
        motion = request.motion
        try:
            self._check(Command.MOVE)
            if isinstance(request, PathRequest) and request.version != self._version:
                motion.interrupt("preempted")  # something moved the arm since it was planned
                return
            if not self._torque:
                self._enable()
        except BusError as error:
            motion.fail(BusCommandError(f"{motion.kind}: enabling torque failed: {error}", {"bus": str(error)}))
            return
        except Exception as error:
            motion.fail(error)
            return
        if isinstance(request, GripperRequest):
            self._start_gripper(request, now)
            return
        trajectory: Trajectory
        if isinstance(request, MoveRequest):
            trajectory = plan_joint_move(
                self._setpoint,
                request.goal,
                request.velocity,
                request.acceleration,
                self._velocity,
                brake_limit=self._full_acceleration,
                lower=self._lower,
                upper=self._upper,
            )
            try:  # blended from the motion it preempts: its duration is checked again
                check_duration(trajectory, motion.kind)
            except MotionTooLong as error:
                motion.fail(error)
                return
        else:
            trajectory = request.trajectory
        self._interrupt_motion("preempted")
        self._set_trajectory(trajectory, request.obstacles)
        self._motion = motion
        self._q_goal = trajectory.goal.copy()
        self._parking = isinstance(request, MoveRequest) and request.park

    def _check(self, command: Command) -> None:
        """Raise the state machine's refusal of ``command`` in the loop's current state, if any."""
        error = refusal(command, self._snapshot(), self._arm, self.settings)
        if error is not None:
            raise error

    def _enter(self, mode: Mode) -> None:
        """Change mode along ``TRANSITIONS``; any other change is a bug, latched by the cycle's error handler."""
        if mode is self._mode:
            return
        if mode not in TRANSITIONS[self._mode]:
            raise RuntimeError(f"the control loop may not go from {self._mode.value} to {mode.value}")
        log.info("mode %s -> %s (%s)", self._mode.value, mode.value, self._cause)
        self._mode = mode

    def _enable(self) -> None:
        """Torque on with goal = present, then hold at the freshly measured positions (never a jump).

        In a holding arm with limp servos, only those come on (the HAL leaves holding servos alone),
        and only their joints' setpoints move to the measured positions.
        """
        self._bus.torque(True)
        state = self._bus.read_state()
        self._bus_state = state
        if not np.all(np.isfinite(state.positions)):
            silent = [r.joint for r in state.servos if not r.ok]
            raise BusError(f"torque on: no position from {', '.join(silent)}")
        held = state.positions
        if self._torque and self._setpoint is not None:
            held = np.where(self._limp_joints(), state.positions, self._setpoint)
        if self._limp:
            log.info("limp servos hold again (%s): %s", self._cause, ", ".join(str(i) for i in sorted(self._limp)))
        self._limp.clear()
        self._torque = True
        self._hold(held)
        self._setpoint_time = self._clock()
        self._enter(Mode.HOLDING)

    def _limp_joints(self) -> np.ndarray:
        """Which joints have a limp primary servo (their setpoint follows the measured position)."""
        return np.array([joint.servos[0].id in self._limp for joint in self._arm.spec.joints], dtype=bool)

    def _follow_limp(self, state: BusState) -> None:
        """Keep every limp joint's setpoint at its measured position (left limp by recovery, or taught by hand):
        no following error, and no jump when torque comes back."""
        limp = self._teaching
        if self._limp:
            limp = (*limp, *(int(i) for i in np.flatnonzero(self._limp_joints())))
        if limp and self._setpoint is not None:
            self._setpoint = teach.follow_hand(self._setpoint, state.positions, limp)

    def _hold(self, q: np.ndarray) -> None:
        """Hold at q with no trajectory."""
        self._setpoint = np.array(q, dtype=float)
        self._velocity = np.zeros(self._arm.dof)
        self._trajectory = None
        self._settle_start = None
        self._version += 1

    def _set_trajectory(self, trajectory: Trajectory, checked: int | None = None) -> None:
        """Follow ``trajectory``, which starts at the current setpoint (so it joins in without a jump).

        ``checked``: the version of the run-time obstacles it was checked against (``_watch_obstacles``);
        None for a brake, which is what meeting an obstacle would do anyway.
        """
        self._checked_against = checked
        self._trajectory = trajectory
        self._trajectory_elapsed = 0.0
        self._settle_start = None
        self._enter(Mode.MOVING)
        self._version += 1

    def _interrupt_motion(self, reason: str) -> None:
        """Fail the active arm motion (if any) as interrupted, and a linear reach waiting to start."""
        if self._motion is not None:
            self._motion.interrupt(reason)
            self._motion = None
        if self._waiting is not None:
            self._waiting.fail(interrupted(self._waiting.kind, reason))
            self._waiting = None

    def _stop(self, request: StopRequest) -> None:
        """Decelerate within the full acceleration limits; the gripper holds.

        An estop instead latches a fault at once: the joints hold where they are measured (or
        torque goes off, per ``fault_policy``), and no motion is accepted until torque is enabled
        again or the faults are cleared (an e-stop is latched, and resetting it does
        not restart motion).
        """
        self._parking = False
        self._stream_deadline = None
        self._interrupt_motion(request.reason)
        if self._gripper_motion is not None:
            self._gripper_motion.interrupt(request.reason)
            self._gripper_motion = None
            if self._bus_state is not None and self._bus_state.gripper is not None and self._torque:
                self._bus.write_gripper(self._bus_state.gripper)
        if request.estop:
            self._latch([estop_fault()])
            return
        if self._trajectory is None or self._setpoint is None:
            return
        brake = plan_stop(self._setpoint, self._velocity, self._full_acceleration)
        self._set_trajectory(brake)
        self._q_goal = brake.goal.copy()  # the goal is now where the brake ends, not the cancelled target

    def _advance(self, now: float) -> None:
        """Park when idle, advance the trajectory, settle and complete motions, watch the gripper."""
        idle = self.settings.idle_timeout
        if idle is not None and self._mode is Mode.HOLDING and now - self._last_command >= idle:
            self._park(now)
        if self._stream_deadline is not None and now >= self._stream_deadline:
            self._stop(StopRequest(reason="stop"))  # the stream of setpoints stopped: brake and hold
        if self._trajectory is not None:
            self._trajectory_elapsed += min(now - self._setpoint_time, self._period * LATE_CYCLE_STEPS)
            self._setpoint, self._velocity = self._trajectory.sample(self._trajectory_elapsed)
            self._send_trajectory_gripper()
            self._watch_obstacles()
            if self._trajectory_elapsed >= self._trajectory.duration:
                self._settle(now)
        self._setpoint_time = now
        if self._gripper_motion is not None:
            self._watch_gripper(now)

    def _watch_obstacles(self) -> None:
        """Brake before a run-time obstacle set since the trajectory was checked (``armd.control.obstacle_watch``)."""
        watch, checked = self.obstacle_watch, self._checked_against
        if watch is None or checked is None or checked == watch.version or self._trajectory is None:
            return
        assert self._setpoint is not None  # a trajectory is followed from a setpoint
        ahead = self._trajectory_elapsed + self._period * LATE_CYCLE_STEPS  # the farthest the next cycle may advance
        hit = watch.hit(self._setpoint, self._trajectory, ahead, self._full_acceleration)
        if hit is not None:
            self._obstacle_stop(hit)

    def _obstacle_stop(self, hit: Hit) -> None:
        """Stop as ``stop`` does; the motion's waiter gets -32004 with the pair, the time along it and the poses."""
        kind = self._motion.kind if self._motion is not None else "parking" if self._parking else "motion"
        depth = -hit.clearance * 1000.0
        message = (
            f"{kind}: stopped: a run-time obstacle is in the way: {hit.pair[0]} with {hit.pair[1]} "
            f"({depth:.1f} mm inside the margin) ahead at t = {self._trajectory_elapsed:.2f} s"
        )
        data = {
            "pair": list(hit.pair), "time": self._trajectory_elapsed, "q": [float(x) for x in hit.q],
            "clearance": hit.clearance, "stopped_at": [float(x) for x in np.asarray(self._setpoint)],
        }  # fmt: skip
        log.warning("%s; braking", message)
        if self._motion is not None:
            motion, self._motion = self._motion, None
            motion.fail(CollisionError(message, data))
        self._cause = f"run-time obstacle {hit.pair[1]}"
        self._stop(StopRequest(reason="stop"))

    def _settle(self, now: float) -> None:
        """At the end of a trajectory: complete its motion once the servos are close or the settle time is up."""
        if self._settle_start is None:  # the goal is written this cycle: judge the servos from the next one on
            self._settle_start = now
            return
        setpoint = self._setpoint if self._setpoint is not None else np.full(self._arm.dof, np.nan)
        measured = self._bus_state.positions if self._bus_state is not None else setpoint
        close = bool(np.all(np.abs(measured - setpoint) <= self.settings.settle_tolerance))
        if self._motion is not None and not close and now - self._settle_start < self.settings.settle_timeout:
            return
        self._trajectory = None
        self._velocity = np.zeros(self._arm.dof)
        self._cause = "parked" if self._parking else "arrived"
        self._enter(Mode.HOLDING)
        self._version += 1
        self._last_command = now
        motion, self._motion = self._motion, None
        if self._parking:  # before the motion completes, so its caller finds the arm at rest and limp
            self._parking = False
            self.torque_off()
        if motion is not None:
            motion.complete(np.array(measured, dtype=float))

    def _park(self, now: float) -> None:
        """Idle timeout: move to the park pose, then torque off (against overheating held servos)."""
        self._last_command = now
        self._cause = "idle timeout"
        pose = park_pose(self._arm)
        if pose is None:
            self.torque_off()
            return
        velocity, acceleration = scaled_limits(self._arm, self.settings.speed)
        trajectory = plan_joint_move(self._setpoint, pose, velocity, acceleration)
        self._set_trajectory(trajectory, UNCHECKED)
        self._q_goal = trajectory.goal.copy()
        self._parking = True

    def torque_off(self) -> None:
        """Torque off every servo: the arm goes limp (disabled, or still fault when one is latched)."""
        self._interrupt_motion("stop")
        self._bus.torque(False)
        self._torque = False
        self._limp.clear()
        self._teaching = ()
        self._trajectory = None
        self._setpoint = None
        self._velocity = np.zeros(self._arm.dof)
        self._enter(Mode.FAULT if self._faults else Mode.DISABLED)
        self._version += 1

    def _write(self) -> None:
        """Send the setpoints while torque is on (also in hold: it keeps the servos' bus watchdog fed)."""
        if not self._torque or self._setpoint is None:
            return
        try:
            self._bus.write_positions(self._setpoint)
        except BusError as error:  # the next read meets the same port; its failures are what count
            if not self._write_failing:
                log.warning("writing setpoints failed: %s (not logged again until a write succeeds)", error)
            self._write_failing = True
        else:
            self._write_failing = False

    def _latch(self, faults: list[Fault]) -> None:
        """Latch new faults: stop motion, then hold the healthy joints where they are, or torque off, per config."""
        known = {(f.servo_id, f.reason) for f in self._faults}
        new = [f for f in faults if (f.servo_id, f.reason) not in known]
        if not new:
            return
        for fault in new:
            where = "the whole arm" if fault.servo_id is None else f"joint {fault.joint}, servo {fault.servo_id}"
            log.warning("fault latched: %s (%s): %s [threshold %s; %s]",
                        fault.reason, where, fault.message, self._monitor.threshold(fault), self._cause)  # fmt: skip
        first = not self._faults
        self._faults.extend(new)
        if not first:
            return
        if self._cause == LOOP_CAUSE:  # not asked for (an estop is): the fault is the cause
            self._cause = f"{new[0].reason} fault"
        self._interrupt_motion("fault")
        if self._gripper_motion is not None:
            self._gripper_motion.interrupt("fault")
            self._gripper_motion = None
        self._parking = False
        self._enter(Mode.FAULT)
        if self._torque and self.settings.fault_policy == "torque_off":
            log.warning("fault policy torque_off: turning torque off on every servo")
            try:
                self.torque_off()
            except BusError:  # the servos that still answer were told; the others cannot be
                self._torque, self._setpoint, self._trajectory, self._teaching = False, None, None, ()
                self._limp.clear()
            return
        if self._setpoint is not None:
            measured = self._bus_state.positions if self._bus_state is not None else self._setpoint
            self._hold(np.where(np.isfinite(measured), measured, self._setpoint))
            self._q_goal = self._setpoint.copy()  # held here: the interrupted motion's target is no goal any more

    def clear_faults(self) -> Recovery | None:
        """Clear the latched faults without dropping the arm (``armd.control.recovery``). Loop thread only.

        Only the servos the faults name are rebooted (a hardware error) and configured again; while
        the arm holds, their joints come back holding where they are measured and the healthy joints
        hold throughout. A servo that cannot come back stays limp (``limp`` in the state says why),
        and the faults of servos that still do not answer stay latched. An emergency stop alone is
        only released. BusError (the port is gone) leaves everything as it was.
        """
        if only_estop(self._faults):
            self._release_estop()
            return None
        if not self._faults:
            return None
        log.info("clearing %d fault(s) (%s)", len(self._faults), self._cause)
        recovery = recover(self._bus, self._faults, holding=self._torque)
        self._bus_state = recovery.state
        self._faults = list(recovery.kept)
        self._limp = {s.servo_id: s for s in recovery.limp} if self._torque else {}
        if self._teaching and self._torque:
            self._bus.relax(list(self._teaching))  # a teaching servo brought back goes limp again
        self._monitor.reset()
        if self._torque and self._setpoint is not None:
            measured = recovery.state.positions
            back = np.array([j.servos[0].id in recovery.restored for j in self._arm.spec.joints], dtype=bool)
            back[list(self._teaching)] = True
            moved = (back | self._limp_joints()) & np.isfinite(measured)
            self._hold(np.where(moved, measured, self._setpoint))  # goal = present for the servos brought back
            self._q_goal = self._setpoint.copy()
        self._version += 1
        if not self._torque:
            self._teaching = ()
        self._enter(self._cleared_mode())
        for servo in recovery.limp:
            log.warning("servo %d (%s) stays limp: %s", servo.servo_id, servo.joint, servo.reason)
        kept = "; ".join(f.message for f in self._faults) or "none"
        log.info("faults cleared: rebooted %s; holding again %s; still latched: %s",
                 list(recovery.rebooted) or "none", list(recovery.restored) or "none", kept)  # fmt: skip
        return recovery

    def _release_estop(self) -> None:
        """Unlatch an emergency stop (the only fault latched): hold, or stay disabled; nothing moves."""
        log.info("emergency stop released (%s)", self._cause)
        self._faults.clear()
        self._enter(self._cleared_mode())
        self._version += 1

    def _cleared_mode(self) -> Mode:
        """The mode once faults are cleared: fault while one stays latched, else teaching, holding or disabled."""
        if self._faults:
            return Mode.FAULT
        return Mode.TEACHING if self._teaching else Mode.HOLDING if self._torque else Mode.DISABLED

    def _start_gripper(self, request: GripperRequest, now: float) -> None:
        """Command the gripper servo and start watching it arrive (or stall on an object)."""
        if self._gripper_motion is not None:
            self._gripper_motion.interrupt("preempted")
        self._gripper_goal = self._bus.write_gripper(request.angle)
        self._gripper_motion = request.motion
        self._gripper_start = now
        self._gripper_watch = (now, math.nan)

    def _send_trajectory_gripper(self) -> None:
        """Send the gripper the angle the trajectory asks at this point (a playback's gripper column), once it
        has changed by ``GRIPPER_RESEND_STEP``; a gripper motion asked meanwhile takes precedence."""
        goal = getattr(self._trajectory, "gripper_goal", None)
        if goal is None or self._gripper_motion is not None or not self._torque:
            return
        angle = goal(self._trajectory_elapsed)
        if angle is not None and (self._gripper_goal is None or abs(angle - self._gripper_goal) >= GRIPPER_RESEND_STEP):
            self._gripper_goal = self._bus.write_gripper(angle)

    def _watch_gripper(self, now: float) -> None:
        """Complete the gripper motion when it arrives, stalls (holding an object) or times out."""
        angle = self._bus_state.gripper if self._bus_state is not None else None
        if angle is None or self._gripper_goal is None:
            return
        since, reference = self._gripper_watch
        if not abs(angle - reference) <= GRIPPER_STALL_MOTION:
            self._gripper_watch = (now, angle)
            since = now
        arrived = abs(angle - self._gripper_goal) <= GRIPPER_TOLERANCE
        stalled = now - since >= GRIPPER_STALL_TIME
        if self._gripper_motion is not None and (arrived or stalled or now - self._gripper_start >= GRIPPER_TIMEOUT):
            self._gripper_motion.complete(np.array([angle]))
            self._gripper_motion = None

    def _snapshot(self) -> Published:
        """The loop's state as it is now, in the form other threads read."""
        return Published(
            mode=self._mode,
            torque=self._torque,
            version=self._version,
            setpoint=None if self._setpoint is None else self._setpoint.copy(),
            q_goal=self._q_goal,
            faults=tuple(self._faults),
            bus_state=self._bus_state,
            limp=tuple(self._limp.values()),
            teaching=self._teaching,
        )

    def publish(self) -> None:
        """Publish this cycle's state for other threads and wake anyone waiting on a change."""
        self.published = self._snapshot()
        with self.changed:
            self.changed.notify_all()

    def torque_on(self) -> None:
        """Torque on (goal = present) unless a fault is latched; releases an emergency stop. Loop thread only."""
        if only_estop(self._faults):
            self._release_estop()
        self._check(Command.TORQUE_ON)
        self._last_command = self._clock()
        if self._teaching:
            self.end_teach()
        if not self._torque or self._limp:
            self._enable()

    def begin_teach(self, joints: tuple[int, ...]) -> None:
        """Teach: torque on where needed (goal = present), then let ``joints`` go limp. Loop thread only.

        The controller brakes a running motion first. Each cycle then sets the limp joints'
        setpoints to where the hand put them (``_follow_limp``), so ``end_teach`` finds
        goal = measured and nothing jumps.
        """
        self._check(Command.TEACH)
        if self._mode is Mode.MOVING:
            raise RuntimeError("teach: the arm is still moving (the controller stops it first)")
        if self._teaching:
            self.end_teach()
        if not self._torque:
            self._enable()
        self._bus.relax(list(joints))
        self._teaching = tuple(joints)
        self._last_command = self._clock()
        self._enter(Mode.TEACHING)
        self._version += 1

    def end_teach(self) -> tuple[int, ...]:
        """Leave teach: torque back on the limp joints at their measured positions; the joints that were limp.

        Refused (the arm stays in teach) while a fault other than an e-stop is latched, or while a
        limp joint stands outside its range: it would never be jumped back to it.
        """
        limp = self._teaching
        if not limp:
            return ()
        if self._faults and not only_estop(self._faults):
            raise latched_error(self._faults)
        outside = _outside_range(self._arm, self._bus_state)
        if outside is not None:
            raise outside
        self._bus.torque(True)  # the HAL writes goal = present on the limp servos, then torque on
        state = self._bus.read_state()
        self._bus_state = state
        held = self._setpoint if self._setpoint is not None else state.positions
        self._teaching = ()
        self._hold(teach.follow_hand(held, state.positions, limp))
        self._q_goal = self._setpoint.copy() if self._setpoint is not None else None
        self._setpoint_time = self._last_command = self._clock()
        self._enter(Mode.FAULT if self._faults else Mode.HOLDING)
        return limp
