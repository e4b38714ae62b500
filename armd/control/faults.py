"""The control loop's per-cycle fault checks: missing servos, bus failures, hardware errors, heat, voltage, lag.

A ``FaultMonitor`` keeps what the checks need across cycles (how long a servo has been silent,
since when a joint has lagged) and turns one cycle's BusState into new ``Fault`` records.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armd.dynamixel.models import MODEL_INPUT_VOLTAGE, UNKNOWN_MODEL_VOLTAGE
from armd.errors import FaultLatchedError
from armd.hal.bus_errors import describe_hardware_error
from armd.hal.interface import BusState
from armd.spec import ArmSpec, ControllerSpec, ServoSpec

FAULT_REASONS = ("missing", "comm", "hardware_error", "overheating", "voltage", "following_error", "estop")
ESTOP = "estop"
"""The reason of the fault an emergency stop latches; enabling torque again releases it."""



@dataclass(frozen=True)
class Fault:
    """One latched fault: a reason from FAULT_REASONS, a sentence, and the servo and joint (None: the whole bus)."""

    reason: str
    message: str
    joint: str | None = None
    servo_id: int | None = None

    def as_dict(self) -> dict:
        """The contract's fault record."""
        return {"joint": self.joint, "servo_id": self.servo_id, "reason": self.reason, "message": self.message}


def estop_fault() -> Fault:
    """The fault ``stop(estop=True)`` latches, so that no motion follows an emergency stop by itself."""
    return Fault(ESTOP, "emergency stop")


def only_estop(faults: Sequence[Fault]) -> bool:
    """Whether every latched fault is an emergency stop (which torque-on releases)."""
    return bool(faults) and all(f.reason == ESTOP for f in faults)


def latched_error(faults: Sequence[Fault]) -> FaultLatchedError:
    """The error refusing a command while faults are latched; data carries them all."""
    remedy = "enable torque (torque on) to resume" if only_estop(faults) else "clear_faults first"
    return FaultLatchedError(
        f"a fault is latched ({faults[0].message}); {remedy}", {"faults": [f.as_dict() for f in faults]}
    )


def _all_servos(spec: ArmSpec) -> list[ServoSpec]:
    """Every servo of the arm, joints' (primaries and shadows) then the gripper's."""
    servos = [servo for joint in spec.joints for servo in joint.servos]
    if spec.gripper is not None:
        servos.append(spec.gripper.servo)
    return servos


class FaultMonitor:
    """Per-cycle fault checks against a ControllerSpec's thresholds."""

    def __init__(self, spec: ArmSpec, settings: ControllerSpec) -> None:
        self._settings = settings
        self._joint_names = spec.joint_names
        self._voltage_range: dict[int, tuple[float, float]] = {}
        for servo in _all_servos(spec):
            low, high = MODEL_INPUT_VOLTAGE.get(servo.model, UNKNOWN_MODEL_VOLTAGE)
            low = settings.voltage_min if settings.voltage_min is not None else low
            high = settings.voltage_max if settings.voltage_max is not None else high
            self._voltage_range[servo.id] = (low, high)
        self._silent_cycles: dict[int, int] = {}
        self._silent_since: dict[int, float] = {}
        self._reported: set[int] = set()
        self._bus_failures = 0
        self._lagging_since = np.full(spec.dof, np.nan)

    def threshold(self, fault: Fault) -> str:
        """The threshold that latched ``fault``, in words for the log (its message has the measured value)."""
        settings = self._settings
        if fault.reason == "missing":
            return f"{settings.missing_cycles} silent cycles in a row over {settings.missing_time:g} s"
        if fault.reason == "comm":
            return f"{settings.missing_cycles} failed cycles in a row"
        if fault.reason == "overheating":
            return f"{settings.temperature_limit:g} °C"
        if fault.reason == "voltage" and fault.servo_id is not None:
            low, high = self._voltage_range.get(fault.servo_id, UNKNOWN_MODEL_VOLTAGE)
            return f"{low:g}..{high:g} V"
        if fault.reason == "following_error":
            return f"{settings.following_error:g} rad for {settings.following_time:g} s"
        if fault.reason == "hardware_error":
            return "any Hardware Error Status bit"
        return "none"

    def reset(self) -> None:
        """Forget counters and timers (after clear_faults)."""
        self._silent_cycles.clear()
        self._silent_since.clear()
        self._reported.clear()
        self._bus_failures = 0
        self._lagging_since[:] = np.nan

    def bus_failed(self, error: Exception) -> list[Fault]:
        """A whole read failed; after ``missing_cycles`` such cycles in a row, a comm fault of the bus."""
        self._bus_failures += 1
        if self._bus_failures != self._settings.missing_cycles:
            return []
        message = f"the bus failed {self._bus_failures} cycles in a row: {error}"
        return [Fault("comm", message)]

    def check(self, state: BusState, setpoint: np.ndarray | None, now: float) -> list[Fault]:
        """New faults in one cycle's feedback; ``setpoint`` None (torque off) skips the following-error check."""
        self._bus_failures = 0
        faults: list[Fault] = []
        settings = self._settings
        for reading in state.servos:
            where = f"servo {reading.id} ({reading.joint})"
            if not reading.ok:
                # A transient miss (a busy host, a USB hiccup) is tolerated: missing takes both
                # missing_cycles silent cycles in a row and missing_time since the first of them.
                count = self._silent_cycles.get(reading.id, 0) + 1
                self._silent_cycles[reading.id] = count
                since = self._silent_since.setdefault(reading.id, now)
                due = count >= settings.missing_cycles and now - since >= settings.missing_time
                if due and reading.id not in self._reported:
                    self._reported.add(reading.id)
                    silent = reading.silent or not reading.error
                    why = f": {reading.error}" if reading.error else ""
                    span = f"{count} cycles ({(now - since) * 1000:.0f} ms)"
                    if silent:
                        message = f"{where} did not answer for {span}{why}"
                    else:
                        message = f"{where} gave no usable reply for {span}{why}"
                    faults.append(Fault("missing" if silent else "comm", message, reading.joint, reading.id))
                continue
            self._silent_cycles[reading.id] = 0
            self._silent_since.pop(reading.id, None)
            self._reported.discard(reading.id)
            if reading.hardware_error:
                bits = describe_hardware_error(reading.hardware_error)
                message = f"{where} reports a hardware error: {bits}"
                faults.append(Fault("hardware_error", message, reading.joint, reading.id))
            elif reading.error:  # answered, no hardware error: a shadow not following its primary
                faults.append(Fault("following_error", reading.error, reading.joint, reading.id))
            if reading.temperature > settings.temperature_limit:
                limit = settings.temperature_limit
                message = f"{where} is at {reading.temperature:.0f} °C, over the limit {limit:.0f} °C"
                faults.append(Fault("overheating", message, reading.joint, reading.id))
            low, high = self._voltage_range.get(reading.id, UNKNOWN_MODEL_VOLTAGE)
            if not low <= reading.voltage <= high and math.isfinite(reading.voltage):
                message = f"{where} input voltage {reading.voltage:.1f} V is outside [{low:.1f}, {high:.1f}] V"
                faults.append(Fault("voltage", message, reading.joint, reading.id))
        if setpoint is not None:
            faults.extend(self._following(state, setpoint, now))
        return faults

    def _following(self, state: BusState, setpoint: np.ndarray, now: float) -> list[Fault]:
        """Joints whose measured position has been off the setpoint by more than the threshold for too long."""
        settings = self._settings
        error = np.abs(state.positions - setpoint)
        lagging = error > settings.following_error  # NaN (silent servo) compares False
        self._lagging_since = np.where(lagging, np.fmin(self._lagging_since, now), np.nan)
        tripped = np.flatnonzero(lagging & (now - self._lagging_since >= settings.following_time))
        faults = []
        for i in tripped:
            name = self._joint_names[i]
            servo_id = next((r.id for r in state.servos if r.joint == name), None)
            message = (
                f"joint {name} is {error[i]:.3f} rad from its setpoint (threshold {settings.following_error:.3f} rad) "
                f"for {now - self._lagging_since[i]:.2f} s"
            )
            faults.append(Fault("following_error", message, name, servo_id))
            self._lagging_since[i] = np.nan  # report once; the latch keeps it
        return faults
