"""The ServoBus interface: the narrow surface through which the controller reaches the servos.

Everything is in joint space and SI units (rad, rad/s, A, °C, V); ticks, registers and the SDK stay
behind it. One implementation talks to real or simulated Dynamixels (``armd.hal.dynamixel``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class ServoReading:
    """One servo's feedback from one read cycle; ``ok`` False means it did not answer (``error`` says why).

    ``position`` and ``velocity`` are in the joint's space (calibration applied), so a shadow servo's
    reading can be compared with its primary's directly. With ``ok`` True, ``error`` is None unless
    the servo answered but something is wrong: a hardware error (``hardware_error`` holds the bits)
    or a shadow that disagrees with its primary. ``silent`` tells a servo that did not answer at
    all (a timeout) from one whose reply was unusable (corrupt, or an error number).
    """

    id: int
    joint: str
    ok: bool
    position: float = float("nan")
    velocity: float = float("nan")
    current: float | None = None
    load: float | None = None
    temperature: float = float("nan")
    voltage: float = float("nan")
    hardware_error: int = 0
    moving: bool = False
    torque: bool = False
    error: str | None = None
    silent: bool = False


@dataclass(frozen=True)
class BusState:
    """Feedback of every configured servo: per-joint arrays from the primaries, and each servo's reading.

    ``positions``/``velocities`` have one entry per IK joint (NaN where the primary did not answer);
    ``gripper`` is the gripper servo's angle [rad] or None when the arm has none or it did not answer.
    """

    positions: np.ndarray
    velocities: np.ndarray
    servos: tuple[ServoReading, ...]
    gripper: float | None = None
    timestamp: float = 0.0

    @property
    def all_ok(self) -> bool:
        """Whether every servo answered this cycle."""
        return all(s.ok for s in self.servos)


@dataclass(frozen=True)
class ConfigureReport:
    """What ``configure()`` found: registers written, and differences deferred until torque is off."""

    written: tuple[str, ...] = ()
    deferred: tuple[str, ...] = ()


@dataclass(frozen=True)
class ScanEntry:
    """A servo found on the bus by ``scan()``."""

    id: int
    model_number: int
    model: str | None
    firmware: int
    baudrate: int
    torque: bool
    position_ticks: int
    homing_offset: int
    drive_mode: int
    hardware_error: int
    extra: dict[str, object] = field(default_factory=dict)


class ServoBus(Protocol):
    """What the controller needs from the servos. Implementations are safe to call from one owner thread.

    Every position write is clamped to the configured joint limits inside the implementation, and a
    joint found outside its range may only be commanded between where it is and its range.
    """

    def open(self) -> None:
        """Open the port and check that every configured servo answers with its configured model."""

    def close(self) -> None:
        """Release the port; never changes torque."""

    def read_state(self) -> BusState:
        """Read every servo's feedback in as few transactions as possible."""

    def write_positions(self, q: np.ndarray) -> np.ndarray:
        """Command joint goals q [rad] (dof,); returns the goals actually sent, after clamping."""

    def write_gripper(self, angle: float) -> float:
        """Command the gripper servo [rad], clamped to its range; returns what was sent."""

    def torque(self, on: bool, ids: list[int] | None = None) -> None:
        """Enable or disable torque of every servo (or of ``ids``); enabling first sets goal = present (no jump)."""

    def reboot(self, ids: list[int]) -> None:
        """Reboot servos (clears latched hardware errors; they come back with torque off)."""

    def configure(self, ids: list[int] | None = None) -> ConfigureReport:
        """Bring servo-side guards (mode, limits, profiles, return delay) of every servo (or of ``ids``) to the
        config's values."""

    def scan(self) -> list[ScanEntry]:
        """Every servo that answers on the bus, configured or not."""
