"""A stand-in Controller for the protocol layer's tests: records calls; motions finish when the test says.

It follows the Controller API (CONTROLLER_API.md) closely enough for the server, without a bus or a
loop thread: ``reach`` to a point with x > ``REACH_LIMIT`` is unreachable, a motion started with
``hold=True`` in the fake stays pending until ``finish_all`` or ``stop``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from armd.arm import Arm
from armd.errors import FaultLatchedError, MotionInterrupted, UnreachableError
from armd.spec import ArmSpec

REACH_LIMIT = 0.5


class FakeMotion:
    """A Motion whose outcome is set by the fake controller."""

    def __init__(self, result: dict[str, Any]) -> None:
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

    def wait(self, timeout: float | None = None) -> dict[str, Any]:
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
        self._lock = threading.Lock()

    @property
    def arm(self) -> Arm:
        """The arm, as Controller.arm."""
        return self._arm

    def _start(self, name: str, kwargs: dict[str, Any], result: dict[str, Any]) -> FakeMotion:
        """Record a motion call and start its motion (refused while a fault is set)."""
        with self._lock:
            self.calls.append((name, kwargs))
            if self.fault is not None:
                raise FaultLatchedError("a fault is latched: clear_faults first", {"faults": self.fault})
            motion = FakeMotion(result)
            if self.hold:
                self.pending.append(motion)
        if not self.hold:
            motion.finish()
        return motion

    def reach(self, position, *, rotation=None, axis=None, speed=None, linear=False, allow_closest=False) -> FakeMotion:
        """Unreachable beyond REACH_LIMIT in x unless allow_closest, which then reports reached False."""
        kwargs = dict(
            position=position, rotation=rotation, axis=axis, speed=speed, linear=linear, allow_closest=allow_closest
        )
        if position[0] > REACH_LIMIT and not allow_closest:
            self.calls.append(("reach", kwargs))
            raise UnreachableError(
                "target out of reach: closest pose is 0.1 m away; nothing moved",
                {"closest_distance": 0.1, "q": [0.0] * self._arm.dof},
            )
        reached = position[0] <= REACH_LIMIT
        result = {
            "q": [0.1] * self._arm.dof,
            "reached": reached,
            "position_error": 1e-5 if reached else 0.1,
            "rotation_error": 0.0,
            "measured_position": list(position),
            "measured_error": 2e-4,
        }
        return self._start("reach", kwargs, result)

    def move_joints(self, q, *, speed=None) -> FakeMotion:
        """Refuses angles outside the limits with a message naming q, like the controller."""
        for name, angle, low, high in zip(self._arm.joint_names, q, self._arm.lower, self._arm.upper, strict=True):
            if not low <= angle <= high:
                raise ValueError(f"q: joint {name} {angle} rad is outside [{low}, {high}]")
        return self._start("move_joints", {"q": q, "speed": speed}, {"q": list(q)})

    def home(self, pose=None, *, speed=None) -> FakeMotion:
        """The rest pose, or a pose of the spec."""
        if pose is not None and pose not in self._arm.spec.poses:
            raise ValueError(f"pose: no pose named {pose!r}")
        return self._start("home", {"pose": pose, "speed": speed}, {"q": list(self._arm.spec.rest)})

    def gripper(self, *, action=None, width=None) -> FakeMotion:
        """Records the call."""
        return self._start("gripper", {"action": action, "width": width}, {"width": width or 0.0})

    def stop(self, *, estop: bool = False) -> None:
        """Interrupts every pending motion with reason stop."""
        with self._lock:
            self.calls.append(("stop", {"estop": estop}))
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

    def state(self) -> dict[str, Any]:
        """A contract-shaped state: moving while motions are pending."""
        self.state_reads += 1
        return {
            "state": "moving" if self.pending else "holding",
            "q": [0.0] * self._arm.dof,
            "q_goal": [0.0] * self._arm.dof,
            "tool_position": [0.5, 0.0, 0.0],
            "moving": bool(self.pending),
            "torque": True,
            "faults": self.fault or [],
            "servos": [],
            "loop_hz": 100.0,
            "loop_jitter_ms": 0.1,
        }

    def add_tick_listener(self, callback: Callable[[], None]) -> None:
        """Records the call (the fake has no loop)."""
        self.calls.append(("add_tick_listener", {}))
