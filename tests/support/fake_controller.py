"""A stand-in Controller for the protocol layer's tests: records calls; motions finish when the test says.

It follows the controller as the rpc layer sees it (``armd.rpc.api.ControllerAPI``), without a bus or a
loop thread: ``reach`` to a point with x > ``REACH_LIMIT`` is unreachable, a motion started with
``hold=True`` in the fake stays pending until ``finish_all`` or ``stop``.
"""

from __future__ import annotations

import contextlib
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armd.arm import Arm
from armd.control.faults import Fault
from armd.control.loop import Mode
from armd.control.obstacle_watch import ObstacleSet, obstacle_set
from armd.control.requests import PLAIN_REACH, ReachOptions
from armd.control.results import ArmState, GripperResult, JointResult, MotionResult, PlayResult, ReachResult
from armd.errors import FaultLatchedError, InvalidParam, MotionInterrupted, UnreachableError
from armd.ik.target import Target
from armd.motion.recording import Recording
from armd.rpc.api import Methods
from armd.rpc.server import ServerThread
from armd.spec import ArmSpec, ObstacleSpec

REACH_LIMIT = 0.5
GATE_TIMEOUT = 30.0  # how long a gated motion call waits for the test to open the gate [s]


class FakeMotion:
    """A Motion whose outcome is set by the fake controller."""

    def __init__(self, result: MotionResult) -> None:
        self._result = result
        self._error: Exception | None = None
        self._done = threading.Event()
        self._callbacks: list[Callable[[FakeMotion], None]] = []
        self._lock = threading.Lock()

    def finish(self, error: Exception | None = None) -> None:
        """Settle the motion (with error, as interrupted or failed) and call its callbacks."""
        with self._lock:
            if self._done.is_set():
                return
            self._error = error
            self._done.set()
            callbacks = list(self._callbacks)
        for callback in callbacks:
            callback(self)

    @property
    def done(self) -> bool:
        """Whether the motion is settled."""
        return self._done.is_set()

    def add_done_callback(self, callback: Callable[[FakeMotion], None]) -> None:
        """Call back when settled (at once if it already is)."""
        with self._lock:
            if not self._done.is_set():
                self._callbacks.append(callback)
                return
        callback(self)

    def wait(self, timeout: float | None = None) -> MotionResult:
        """The result, or the motion's error."""
        if not self._done.wait(timeout):
            raise TimeoutError("motion still running")
        if self._error is not None:
            raise self._error
        return self._result


class FakeController:
    """Records every call in ``calls``; ``hold`` keeps new motions pending; ``fault`` latches a fault."""

    def __init__(self, spec: ArmSpec) -> None:
        self._arm = Arm(spec)
        self.calls: list[tuple[str, dict[str, Any]]] = []
        self.hold = False
        self.fault: list[dict[str, Any]] | None = None
        self.pending: list[FakeMotion] = []
        self.state_reads = 0
        self.stops = 0
        self.limp: tuple[str, ...] = ()
        self.state_reads_at_stop: int | None = None  # how many state reads had run when the last stop came
        self.plan_gate: threading.Event | None = None  # when set by a test, motion calls wait for it (slow planning)
        self.planning = threading.Event()  # set when a motion call starts (before the gate)
        self._lock = threading.Lock()
        self._obstacles = obstacle_set(self._arm, (), 0)

    @property
    def arm(self) -> Arm:
        """The arm, as Controller.arm."""
        return self._arm

    @property
    def stop_count(self) -> int:
        """How many stops so far."""
        return self.stops

    def _start(self, name: str, kwargs: dict[str, Any], result: MotionResult, epoch: int | None) -> FakeMotion:
        """Record a motion call and start its motion (refused while a fault is set; cancelled by a later stop)."""
        self.planning.set()
        if self.plan_gate is not None:
            self.plan_gate.wait(GATE_TIMEOUT)
        with self._lock:
            self.calls.append((name, kwargs))
            if epoch is not None and epoch != self.stops:
                raise MotionInterrupted(f"{name}: interrupted (stop) while it was being planned", {"reason": "stop"})
            if self.fault is not None:
                raise FaultLatchedError("a fault is latched: clear_faults first", {"faults": self.fault})
            motion = FakeMotion(result)
            if self.hold:
                self.pending.append(motion)
        if not self.hold:
            motion.finish()
        return motion

    def reach(self, target: Target, options: ReachOptions = PLAIN_REACH, *, epoch: int | None = None) -> FakeMotion:
        """Unreachable beyond REACH_LIMIT in x unless allow_closest, which then reports reached False."""
        position = [float(x) for x in target.position]
        rotation = None if target.rotation is None else target.rotation.tolist()
        axis = None if target.axis is None else target.axis.tolist()
        kwargs = dict(
            position=position, rotation=rotation, axis=axis, speed=options.speed, linear=options.linear,
            allow_closest=options.allow_closest,
        )  # fmt: skip
        if options.allow_uncomfortable or options.ik_options:
            kwargs.update(allow_uncomfortable=options.allow_uncomfortable, ik_options=dict(options.ik_options))
        if position[0] > REACH_LIMIT and not options.allow_closest:
            self.calls.append(("reach", kwargs))
            raise UnreachableError(
                "target out of reach: closest pose is 0.1 m away; nothing moved",
                {"closest_distance": 0.1, "q": [0.0] * self._arm.dof},
            )
        reached = position[0] <= REACH_LIMIT
        q = np.full(self._arm.dof, 0.1)
        result = ReachResult(q, reached, 1e-5 if reached else 0.1, 0.0, np.array(position), 2e-4)
        return self._start("reach", kwargs, result, epoch)

    def reach_relative(
        self, frame: str, offset: Target, options: ReachOptions = PLAIN_REACH, *, epoch: int | None = None
    ) -> FakeMotion:
        """Records the frame, then reaches the offset as if from the origin."""
        self.calls.append(("reach_relative", {"frame": frame}))
        return self.reach(offset, options, epoch=epoch)

    def move_joints(self, q: np.ndarray, *, speed: float | None = None, epoch: int | None = None) -> FakeMotion:
        """Refuses angles outside the limits naming q, like the controller."""
        for name, angle, low, high in zip(self._arm.joint_names, q, self._arm.lower, self._arm.upper, strict=True):
            if not low <= angle <= high:
                raise InvalidParam("q", f"joint {name} {angle} rad is outside [{low}, {high}]")
        return self._start("move_joints", {"q": q, "speed": speed}, JointResult(q, q, None), epoch)

    def home(self, pose: str | None = None, *, speed: float | None = None, epoch: int | None = None) -> FakeMotion:
        """The rest pose, or a pose of the spec."""
        if pose is not None and pose not in self._arm.spec.poses:
            raise InvalidParam("pose", f"no pose named {pose!r}")
        rest = np.array(self._arm.spec.rest, dtype=float)
        return self._start("home", {"pose": pose, "speed": speed}, JointResult(rest, rest, None), epoch)

    def park(self, *, speed: float | None = None, epoch: int | None = None) -> FakeMotion:
        """The rest pose (the fake's park pose)."""
        rest = np.array(self._arm.spec.rest, dtype=float)
        return self._start("park", {"speed": speed}, JointResult(rest, rest, None), epoch)

    def gripper(
        self, *, action: str | None = None, width: float | None = None, epoch: int | None = None
    ) -> FakeMotion:
        """Records the call."""
        width = width or 0.0
        result = GripperResult(0.0, width, 0.0, width, False)
        return self._start("gripper", {"action": action, "width": width}, result, epoch)

    def stop(self, *, estop: bool = False) -> None:
        """Interrupts every pending motion with reason stop."""
        with self._lock:
            self.stops += 1
            self.calls.append(("stop", {"estop": estop}))
            self.state_reads_at_stop = self.state_reads
            pending, self.pending = self.pending, []
        for motion in pending:
            motion.finish(MotionInterrupted("motion interrupted by stop", {"reason": "stop"}))

    def finish_all(self) -> None:
        """Completes every pending motion."""
        with self._lock:
            pending, self.pending = self.pending, []
        for motion in pending:
            motion.finish()

    def torque(self, enable: bool) -> None:
        """Records the call."""
        self.calls.append(("torque", {"enable": enable}))

    def clear_faults(self) -> None:
        """Records the call and clears the fault."""
        self.calls.append(("clear_faults", {}))
        self.fault = None

    def play(self, recording: Recording, *, speed: float = 1.0, loops: int = 1, epoch: int | None = None) -> FakeMotion:
        """Records the call; ends at the last sample."""
        last = recording.q[-1]
        result = PlayResult(last, last, None, float(recording.t[-1] - recording.t[0]) / speed, 1.0, loops)
        return self._start("play", {"samples": len(recording.t), "speed": speed, "loops": loops}, result, epoch)

    def servo(
        self,
        q: np.ndarray | None = None,
        target: Target | None = None,
        *,
        epoch: int | None = None,
        clamp: bool = False,
        allow_uncomfortable: bool = False,
    ) -> np.ndarray:
        """Records the call; the goal is q (or zeros for a Cartesian setpoint)."""
        call: dict[str, Any] = {"q": q, "target": target, "clamp": clamp}
        if allow_uncomfortable:
            call["allow_uncomfortable"] = True
        self.calls.append(("servo", call))
        return np.zeros(self._arm.dof) if q is None else q

    def poses(self) -> dict[str, np.ndarray]:
        """The spec's poses."""
        return {name: np.array(q) for name, q in self._arm.spec.poses.items()}

    def set_pose(self, name: str, q: np.ndarray | None = None) -> np.ndarray:
        """Records the call."""
        self.calls.append(("set_pose", {"name": name, "q": q}))
        return np.zeros(self._arm.dof) if q is None else q

    def delete_pose(self, name: str) -> None:
        """Records the call."""
        self.calls.append(("delete_pose", {"name": name}))

    def obstacles(self) -> ObstacleSet:
        """The run-time obstacles last set (none at first)."""
        return self._obstacles

    def set_obstacles(self, obstacles: tuple[ObstacleSpec, ...]) -> ObstacleSet:
        """Records the call and keeps the set."""
        self.calls.append(("set_obstacles", {"obstacles": obstacles}))
        self._obstacles = obstacle_set(self._arm, obstacles, self._obstacles.version + 1)
        return self._obstacles

    def teach(self, joints: Sequence[str] | None = None) -> tuple[str, ...]:
        """Records the call; the named joints (default all but the first) are "limp"."""
        self.calls.append(("teach", {"joints": joints}))
        self.limp = tuple(joints) if joints is not None else self._arm.joint_names[1:]
        return self.limp

    def end_teach(self) -> tuple[str, ...]:
        """Records the call; the joints that were "limp"."""
        self.calls.append(("end_teach", {}))
        held, self.limp = self.limp, ()
        return held

    def state(self) -> ArmState:
        """A state: moving while motions are pending; the faults set by the test."""
        self.state_reads += 1
        zeros = np.zeros(self._arm.dof)
        faults = tuple(Fault(**record) for record in self.fault or [])
        mode = Mode.MOVING if self.pending else Mode.HOLDING
        return ArmState(mode, zeros, zeros, np.array([0.5, 0.0, 0.0]), True, faults, (), 100.0, 0.1, None)

    def add_tick_listener(self, callback: Callable[[], None]) -> None:
        """Records the call (the fake has no loop)."""
        self.calls.append(("add_tick_listener", {}))

    def remove_tick_listener(self, callback: Callable[[], None]) -> None:
        """Records the call."""
        self.calls.append(("remove_tick_listener", {}))

@contextlib.contextmanager
def serving(fake: FakeController) -> Iterator[Path]:
    """The socket API over ``fake`` on a fresh socket in a private directory: yields the socket's path."""
    with tempfile.TemporaryDirectory(prefix="armd-", dir="/tmp") as directory:
        path = Path(directory) / "armd.sock"
        methods = Methods(fake)
        with ServerThread(methods, path):
            yield path
        methods.close()
