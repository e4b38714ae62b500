"""What the controller hands back: a motion's result and the arm's state, as typed values.

Angles are in rad, positions in m; a value the servos did not give is NaN in an array and None in
a scalar. The socket layer (``armd.rpc.api``) turns these into the contract's JSON.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armd.control.faults import Fault
from armd.control.loop import Mode
from armd.control.recovery import Limp
from armd.hal.interface import ServoReading


@dataclass(frozen=True)
class JointResult:
    """A finished joint-space motion (``move_joints``, ``home``): the goal and the pose measured at the end."""

    q: np.ndarray
    measured_q: np.ndarray
    measured_position: np.ndarray | None  # FK of measured_q; None when a joint is unknown


@dataclass(frozen=True)
class ReachResult:
    """A finished ``reach``: the solver's figures, then the pose measured from the servos."""

    q: np.ndarray
    reached: bool
    position_error: float
    rotation_error: float
    measured_position: np.ndarray | None
    measured_error: float | None


@dataclass(frozen=True)
class PlayResult:
    """A finished ``play``: where it ended, measured, and how it was timed."""

    q: np.ndarray
    measured_q: np.ndarray
    measured_position: np.ndarray | None
    duration: float  # of the whole motion, the approach included [s]
    slowed: float  # how much slower than asked the joint limits made the playback (1.0: not at all)
    loops: int


@dataclass(frozen=True)
class GripperResult:
    """A finished gripper motion; ``holding`` when it stopped short of its goal (on an object)."""

    angle: float
    width: float
    measured_angle: float
    measured_width: float
    holding: bool


MotionResult = JointResult | ReachResult | GripperResult | PlayResult


@dataclass(frozen=True)
class ArmState:
    """The controller's snapshot: mode, measured and goal joints, tool, torque, faults, servos, loop timing, limp."""

    mode: Mode
    q: np.ndarray | None  # measured; None before the first read
    q_goal: np.ndarray | None  # the goal of the current or last motion
    tool_position: np.ndarray | None
    torque: bool
    faults: tuple[Fault, ...]
    servos: tuple[ServoReading, ...]
    loop_hz: float | None
    loop_jitter_ms: float | None
    gripper_width: float | None  # None: no gripper, or it did not answer
    teaching: tuple[str, ...] = ()  # the joints limp for teaching by hand
    time: float | None = None  # when the servos were read [s, monotonic clock]; None before the first read
    limp: tuple[Limp, ...] = ()  # servos without torque while the rest of the arm holds
    obstacles_version: int = 0  # how many times the run-time obstacles were set: a client refetches them on a change

    @property
    def moving(self) -> bool:
        """Whether a trajectory is being followed."""
        return self.mode is Mode.MOVING
