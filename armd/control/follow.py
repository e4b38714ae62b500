"""Leader/follower teleoperation: a leader arm on a second bus, read each control cycle, drives this arm.

The daemon follows (the ``follow`` socket method), rather than a client that reads the leader's bus
and streams ``servo`` setpoints, for three reasons:

- Stop. A client streaming setpoints would send its next one right after an ``armd stop``, and the
  arm would move on. Here every setpoint carries the stop count at the start of following, so the
  first stop refuses all later ones (under the lock that orders stops and motions) and ends following.
- Latency. The leader is read right after a control cycle and its setpoint is queued for the next
  one, with no socket, JSON or planner thread in between: a reading waits only for ``servo``'s
  checks and the next cycle (``bench/follow_bench.py`` measures it).
- The second port. The daemon opens the leader's bus for as long as it follows, only reads it (torque
  off), and closes it when following ends; the arm's own bus stays the control loop's alone.

Every setpoint goes through ``Controller.servo``: the same limits, collision check and maximum step as
a client's, and the same hold when setpoints stop for SERVO_HOLD_AFTER, with ``clamp`` so that a
leader beyond this arm's range drives it to the nearest pose inside, never outside. Following starts
with a synchronised joint move at the config's speed to the leader's pose (never a jump). Joints pair
by name; the leader's gripper (its angle as a fraction of its open..closed travel) drives this arm's.
A leader servo silent for LEADER_MISSING_CYCLES readings in a row, or its port gone, ends following:
the arm brakes and holds, and the status says why.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from armd.arm import Arm
from armd.errors import BusCommandError, BusError, CollisionError, InvalidParam, MotionError, MotionInterrupted
from armd.hal.interface import BusState, ServoBus
from armd.spec import ArmSpec, GripperSpec

log = logging.getLogger(__name__)

LEADER_MISSING_CYCLES = 5  # unusable leader readings in a row before the leader counts as lost
APPROACH_TIMEOUT = 30.0  # how long the move to the leader's pose may take [s]
TICK_TIMEOUT = 1.0  # a loop cycle not seen for this long: the leader is read anyway [s]
GRIPPER_DEADBAND = 0.001  # a follower gripper width change smaller than this is not sent [m]


class Waitable(Protocol):
    """A motion the controller accepted (``armd.control.requests.Motion``)."""

    def wait(self, timeout: float | None = None) -> object:
        """The result once done, or the motion's error; TimeoutError after ``timeout``."""


class Followed(Protocol):
    """What following needs of the controller (``armd.control.controller.Controller``)."""

    @property
    def arm(self) -> Arm: ...
    @property
    def stop_count(self) -> int: ...
    def servo(self, q: np.ndarray | None = None, target: None = None, *, epoch: int | None = None,
              clamp: bool = False) -> np.ndarray: ...
    def move_joints(self, q: np.ndarray, *, speed: float | None = None, epoch: int | None = None) -> Waitable: ...
    def gripper(
        self, *, action: str | None = None, width: float | None = None, epoch: int | None = None
    ) -> Waitable: ...
    def stop(self, *, estop: bool = False) -> None: ...
    def add_tick_listener(self, callback: Callable[[], None]) -> None: ...
    def remove_tick_listener(self, callback: Callable[[], None]) -> None: ...


@dataclass(frozen=True)
class FollowStatus:
    """Where following stands: the leader, the joints paired, counts, and why it ended (None: it goes on)."""

    following: bool
    leader_port: str | None = None
    joints: tuple[str, ...] = ()
    setpoints: int = 0
    clamped: int = 0
    """Setpoints brought inside this arm's limits or maximum step."""
    refused: str | None = None
    """The last setpoint the controller refused (a collision), if any."""
    ended: str | None = None
    stopped: bool = False
    """Whether it ended by a stop or ``follow stop`` (else the leader was lost, or a fault ended it)."""


def pair_joints(leader: ArmSpec, follower: ArmSpec) -> np.ndarray:
    """For each of the follower's joints, the index of the leader's joint of the same name.

    InvalidParam("leader_config") naming the joints the leader lacks.
    """
    index = {name: i for i, name in enumerate(leader.joint_names)}
    missing = [name for name in follower.joint_names if name not in index]
    if missing:
        raise InvalidParam(
            "leader_config",
            f"the leader {leader.name!r} has no joint {', '.join(missing)} (joints pair by name; "
            f"it has {', '.join(leader.joint_names)})",
        )
    return np.array([index[name] for name in follower.joint_names])


def gripper_width(leader: GripperSpec, follower: GripperSpec, angle: float) -> float:
    """The follower's gripper width [m] for the leader's gripper at ``angle`` [rad]: the same fraction of travel."""
    fraction = float(np.clip((angle - leader.closed_angle) / (leader.open_angle - leader.closed_angle), 0.0, 1.0))
    return follower.closed_width + fraction * (follower.open_width - follower.closed_width)


class Follower:
    """Follows a leader arm's bus (opened, owned and closed here) until stopped or the leader is lost."""

    def __init__(
        self, controller: Followed, leader: ServoBus, leader_spec: ArmSpec, port: str,
        *, epoch: int | None = None, on_setpoint: Callable[[BusState], None] | None = None,
    ) -> None:  # fmt: skip
        self._controller = controller
        self._leader = leader
        self._spec = leader_spec
        self._pairs = pair_joints(leader_spec, controller.arm.spec)
        own_gripper = controller.arm.spec.gripper
        self._grippers = (leader_spec.gripper, own_gripper) if leader_spec.gripper and own_gripper else None
        self._on_setpoint = on_setpoint
        self._epoch = controller.stop_count if epoch is None else epoch
        self._tick = threading.Event()
        self._lock = threading.Lock()
        self._status = FollowStatus(True, port, controller.arm.joint_names)
        self._silent = 0
        self._gripper_sent: float | None = None
        self._thread: threading.Thread | None = None

    def status(self) -> FollowStatus:
        """The current status (a snapshot)."""
        with self._lock:
            return self._status

    def start(self) -> None:
        """Torque the leader off, read it, and start the move to its pose; then follow in a thread of its own.

        Returns once the move is queued; what refuses it (a fault, a collision, a leader that does
        not answer) raises here, and nothing moves.
        """
        self._leader.torque(False)
        state = self._leader.read_state()
        silent = [f"{r.id} ({r.joint})" for r in state.servos if not r.ok]
        if silent:
            port = self._status.leader_port
            raise BusCommandError(f"follow: leader servo {', '.join(silent)} did not answer on {port}", {"bus": port})
        goal = np.clip(state.positions[self._pairs], self._controller.arm.lower, self._controller.arm.upper)
        approach = self._controller.move_joints(goal, epoch=self._epoch)
        self._controller.add_tick_listener(self._tick.set)
        self._thread = threading.Thread(target=self._run, args=(approach,), name="armd-follow", daemon=True)
        self._thread.start()

    def end(self, reason: str, timeout: float = 5.0) -> FollowStatus:
        """End following (the arm brakes and holds) and wait for the thread to let go of the leader's bus."""
        if self._end(reason, stopped=True):
            self._controller.stop()
        self._tick.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        return self.status()

    def _run(self, approach: Waitable) -> None:
        """The follow thread: wait for the approach, then one setpoint per control cycle; close the bus."""
        try:
            if self._approached(approach):
                while self.status().following:
                    self._tick.wait(TICK_TIMEOUT)
                    self._tick.clear()
                    if self.status().following:
                        self.step()
        except Exception as error:  # a bug here must end following, never leave the arm streaming
            log.exception("following failed")
            self._lose(f"internal error: {error!r}")
        finally:
            self._controller.remove_tick_listener(self._tick.set)
            self._leader.close()
            log.info("following ended: %s", self.status().ended)

    def _approached(self, approach: Waitable) -> bool:
        """Whether the move to the leader's pose arrived and following goes on."""
        try:
            approach.wait(APPROACH_TIMEOUT)
        except (MotionError, TimeoutError) as error:
            self._refused_or_ended(error, "the move to the leader's pose")
            return False
        return self.status().following

    def step(self) -> None:
        """Read the leader once and send its pose (and gripper) as a streamed setpoint."""
        state = self._read()
        if state is None:
            return
        asked = state.positions[self._pairs]
        try:
            goal = self._controller.servo(asked, epoch=self._epoch, clamp=True)
        except (MotionError, InvalidParam) as error:
            self._refused_or_ended(error, "a setpoint")
            return
        if self._on_setpoint is not None:
            self._on_setpoint(state)
        self._update(setpoints=self._status.setpoints + 1,
                     clamped=self._status.clamped + int(not np.allclose(goal, asked, rtol=0.0, atol=1e-9)))
        self._follow_gripper(state)

    def _follow_gripper(self, state: BusState) -> None:
        """The leader's gripper as a width for this arm's, sent when it changed by more than GRIPPER_DEADBAND."""
        if self._grippers is None or state.gripper is None:
            return
        width = gripper_width(*self._grippers, state.gripper)
        if self._gripper_sent is not None and abs(width - self._gripper_sent) < GRIPPER_DEADBAND:
            return
        try:
            self._controller.gripper(width=width, epoch=self._epoch)
        except (MotionError, InvalidParam) as error:
            self._refused_or_ended(error, "the gripper")
            return
        self._gripper_sent = width

    def _read(self) -> BusState | None:
        """One leader reading with every servo's position, or None (counted: enough in a row lose the leader)."""
        try:
            state = self._leader.read_state()
        except BusError as error:
            problem = f"reading the leader failed: {error}"
        else:
            silent = [f"{r.id} ({r.joint})" for r in state.servos if not r.ok]
            if not silent:
                self._silent = 0
                return state
            problem = f"leader servo {', '.join(silent)} did not answer"
        self._silent += 1
        if self._silent >= LEADER_MISSING_CYCLES:
            self._lose(f"leader lost on {self._status.leader_port}: {problem} ({self._silent} readings in a row)")
        return None

    def _refused_or_ended(self, error: Exception, what: str) -> None:
        """A collision skips one setpoint (the arm holds if they keep coming); a stop or a fault ends following."""
        if isinstance(error, CollisionError):
            if self._status.refused != str(error):
                log.info("following: %s was refused: %s", what, error)
            self._update(refused=str(error))
        elif isinstance(error, MotionInterrupted):
            self._end("stopped (armd stop, or the socket's stop)", stopped=True)
        else:
            self._lose(f"{what} was refused: {error}")

    def _lose(self, reason: str) -> None:
        """End following for ``reason`` and brake the arm to a hold."""
        if self._end(reason):
            log.warning("following ended: %s; the arm holds", reason)
            self._controller.stop()

    def _end(self, reason: str, *, stopped: bool = False) -> bool:
        """Mark following ended for ``reason`` (``stopped``: by a stop); False when it had already ended."""
        with self._lock:
            if not self._status.following:
                return False
            self._status = replace(self._status, following=False, ended=reason, stopped=stopped)
        self._tick.set()
        return True

    def _update(self, **changes: object) -> None:
        """Replace status fields (the follow thread's counts and refusals)."""
        with self._lock:
            self._status = replace(self._status, **changes)  # type: ignore[arg-type]
