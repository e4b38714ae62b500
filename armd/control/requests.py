"""Motion handles and the requests callers queue to the control loop.

A ``Motion`` is what a motion command returns at once: the loop completes it (or fails it) later,
from its own thread; callers wait on it or register callbacks. Its result is built lazily in the
waiting thread, so completing one costs the loop almost nothing.

Each request records who asked for it (``by``, taken from ``REQUESTER`` in the caller's context:
the socket layer sets it to the peer), so the loop can log who caused each change of mode.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from armd.errors import MotionInterrupted

if TYPE_CHECKING:
    from armd.control.results import MotionResult
    from armd.motion.profile import Trajectory


UNCHECKED = -1  # the obstacles version of a motion no run-time obstacle set was checked against

REQUESTER: ContextVar[str] = ContextVar("armd_requester", default="the service")
"""Who the requests made in this context come from, for the log ("uid 1000 pid 4242")."""


@dataclass(frozen=True)
class ReachOptions:
    """How to reach a target: what the socket's ``reach`` params, ``armd reach``'s flags and Python callers choose."""

    speed: float | None = None  # fraction of the joints' velocity and acceleration limits (None: the config's)
    linear: bool = False  # a straight tool line from the current position, not a joint move
    allow_closest: bool = False  # an unreachable target: move to the closest pose instead of refusing
    allow_uncomfortable: bool = False  # move even when the solution leaves a joint's comfortable range
    ik_options: Mapping[str, Any] = field(default_factory=dict)  # per-call IK choices (prefer, plane); never changed


PLAIN_REACH = ReachOptions()
"""The options of a reach that chooses none: the config's speed, a joint move, refused when unreachable."""


def _requester() -> str:
    """The requester of the current context."""
    return REQUESTER.get()


def interrupted(kind: str, reason: str) -> MotionInterrupted:
    """The error of a motion interrupted for ``reason``: stop | preempted | fault."""
    return MotionInterrupted(f"{kind}: interrupted ({reason})", {"reason": reason})


class Motion:
    """Handle of a motion that was accepted and queued to the loop."""

    def __init__(self, kind: str, finish: Callable[[np.ndarray], MotionResult]) -> None:
        self.kind = kind
        self._finish = finish
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._callbacks: list[Callable[[Motion], None]] = []
        self._measured: np.ndarray | None = None
        self._result: MotionResult | None = None
        self._error: BaseException | None = None

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> MotionResult:
        """The result once done; raises the motion's error, or TimeoutError (the motion continues)."""
        if not self._done.wait(timeout):
            raise TimeoutError(f"{self.kind}: not done after {timeout} s (the motion continues)")
        if self._error is not None:
            raise self._error
        with self._lock:
            if self._result is None:
                assert self._measured is not None  # done without an error: complete() gave the measurement
                self._result = self._finish(self._measured)
            return self._result

    def add_done_callback(self, callback: Callable[[Motion], None]) -> None:
        """Call ``callback(motion)`` when done (at once if it already is); it runs in the loop thread, so be quick."""
        with self._lock:
            if not self._done.is_set():
                self._callbacks.append(callback)
                return
        callback(self)

    def complete(self, measured: np.ndarray) -> None:
        """Finish with the measured feedback (joint angles, or the gripper angle) the result is built from."""
        self._settle(measured, None)

    def fail(self, error: BaseException) -> None:
        """Finish with an error that ``wait`` raises."""
        self._settle(None, error)

    def interrupt(self, reason: str) -> None:
        """Finish as interrupted: stop | preempted | fault."""
        self.fail(interrupted(self.kind, reason))

    def _settle(self, measured: np.ndarray | None, error: BaseException | None) -> None:
        """Record the outcome, mark done and run the callbacks; a motion finishes once, later outcomes are ignored."""
        with self._lock:
            if self._done.is_set():
                return
            self._measured, self._error = measured, error
            self._done.set()
            callbacks, self._callbacks = self._callbacks, []
        for callback in callbacks:
            callback(self)


@dataclass
class MoveRequest:
    """Move the joints to ``goal`` with these (speed-scaled) limits; the loop plans it from its current setpoint."""

    motion: Motion
    goal: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    hold_after: float | None = None  # a streamed setpoint: brake and hold if no request follows within this [s]
    park: bool = False  # once arrived, torque off (the arm rests in this pose)
    obstacles: int = UNCHECKED  # the version of the run-time obstacles it was checked against
    by: str = field(default_factory=_requester)


@dataclass
class PathRequest:
    """Follow a trajectory planned by the caller from the hold point of loop ``version``."""

    motion: Motion
    trajectory: Trajectory
    version: int
    obstacles: int = UNCHECKED  # the version of the run-time obstacles it was checked against
    by: str = field(default_factory=_requester)


@dataclass
class HoldRequest:
    """Bring the arm to a hold and hand over the hold point: what a linear reach or a playback plans from.

    The loop brakes a running motion (preempting it) and enables torque if needed, then hands over
    its setpoint and version; or fails the request with the reason it cannot (a fault, a stop).
    """

    kind: str = "reach"
    by: str = field(default_factory=_requester)
    done: threading.Event = field(default_factory=threading.Event)
    setpoint: np.ndarray | None = None
    version: int = -1
    error: BaseException | None = None

    def hand_over(self, setpoint: np.ndarray, version: int) -> None:
        """The arm holds at ``setpoint`` (loop version ``version``): the caller may plan from there."""
        self.setpoint, self.version = setpoint, version
        self.done.set()

    def fail(self, error: BaseException) -> None:
        """The hold point will not come: ``hold_point`` raises ``error``."""
        self.error = error
        self.done.set()

    def hold_point(self, timeout: float) -> tuple[np.ndarray, int]:
        """The setpoint and version handed over, in the caller's thread; the loop's refusal is raised here."""
        if not self.done.wait(timeout):
            raise TimeoutError(f"the arm did not come to a hold within {timeout} s")
        if self.error is not None:
            raise self.error
        assert self.setpoint is not None  # hand_over set it
        return self.setpoint, self.version


@dataclass
class GripperRequest:
    """Drive the gripper servo to ``angle`` [rad]."""

    motion: Motion
    angle: float
    by: str = field(default_factory=_requester)


@dataclass
class StopRequest:
    """Stop: decelerate within the acceleration limits (or at once with ``estop``) and hold."""

    estop: bool = False
    reason: str = "stop"
    by: str = field(default_factory=_requester)


@dataclass
class CallRequest:
    """Run ``function`` in the loop thread (the bus's one owner) and hand back its value or error."""

    function: Callable[[], Any]
    by: str = field(default_factory=_requester)
    done: threading.Event = field(default_factory=threading.Event)
    value: Any = None
    error: BaseException | None = None

    def run(self, before_reply: Callable[[], None] | None = None) -> None:
        """Run the function, keeping its value or error, then ``before_reply`` (the loop publishes the state
        the call left, so the caller reads it at once), and wake the caller."""
        try:
            self.value = self.function()
        except Exception as error:  # handed to the caller, who raises it
            self.error = error
        if before_reply is not None:
            before_reply()
        self.done.set()

    def result(self, timeout: float | None) -> Any:
        """The function's value once run; its error is raised here, in the caller's thread."""
        if not self.done.wait(timeout):
            raise TimeoutError(f"the control loop did not answer within {timeout} s")
        if self.error is not None:
            raise self.error
        return self.value
