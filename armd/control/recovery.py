"""Clearing faults without dropping the arm: reboot only what needs it, bring each servo back where it is.

``recover`` works on the bus for the control loop's ``clear_faults``: servos with a latched hardware
error are rebooted (the only way to clear one), every servo named by a fault is configured again
(a reboot or a power cycle resets its RAM settings), and, while the arm holds, each such servo's
joint is given torque at its measured position (goal = present: no jump). Healthy servos are never
touched beyond the HAL's checks, so they keep holding throughout. A servo that cannot be brought
back stays limp, and the ``Limp`` record says why.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from armd.control.faults import ESTOP, Fault
from armd.errors import BusError
from armd.hal.interface import BusState, ServoBus, ServoReading

log = logging.getLogger(__name__)

REBOOT_REASONS = frozenset({"hardware_error"})
"""Fault reasons that only a reboot clears (the servo's Shutdown latch, per the e-Manual)."""


@dataclass(frozen=True)
class Limp:
    """A servo left without torque while the rest of the arm holds, and why."""

    servo_id: int
    joint: str
    reason: str

    def as_dict(self) -> dict:
        """The socket API's record of a limp servo."""
        return {"joint": self.joint, "servo_id": self.servo_id, "message": self.reason}


@dataclass(frozen=True)
class Recovery:
    """What clearing did: servos rebooted, servos holding again, servos left limp, faults that stay latched."""

    rebooted: tuple[int, ...]
    restored: tuple[int, ...]
    limp: tuple[Limp, ...]
    kept: tuple[Fault, ...]
    state: BusState


def recover(bus: ServoBus, faults: Sequence[Fault], *, holding: bool) -> Recovery:
    """Reboot, reconfigure and (``holding``) re-enable the servos the faults name; the others are left alone.

    Raises BusError only from the first read, before anything was changed (the port is gone). A
    fault of the whole bus (no servo named, not an e-stop) names every servo: any may have lost power.
    """
    state = bus.read_state()
    readings = {r.id: r for r in state.servos}
    named = {f.servo_id for f in faults if f.servo_id is not None}
    whole_bus = any(f.servo_id is None and f.reason != ESTOP for f in faults)
    affected = set(readings) if whole_bus else named & set(readings)
    limp = {i: Limp(i, readings[i].joint, f"does not answer: {readings[i].error}") for i in affected
            if not readings[i].ok}  # fmt: skip
    unreachable = set(limp)
    reboot = {f.servo_id for f in faults if f.reason in REBOOT_REASONS and f.servo_id is not None}
    reboot |= {i for i in affected if readings[i].ok and readings[i].hardware_error}
    rebooted = []
    for servo_id in sorted(reboot - unreachable):
        try:
            bus.reboot([servo_id])
        except BusError as error:
            limp[servo_id] = Limp(servo_id, readings[servo_id].joint, f"its reboot failed: {error}")
            unreachable.add(servo_id)
            continue
        rebooted.append(servo_id)
        log.info("servo %d (%s) rebooted", servo_id, readings[servo_id].joint)
    for servo_id in sorted(affected - unreachable):
        try:
            bus.configure([servo_id])
        except BusError as error:
            limp[servo_id] = Limp(servo_id, readings[servo_id].joint, f"configuring it failed: {error}")
    restored: list[int] = []
    if holding:
        for joint, ids in _by_joint(readings.values(), affected - set(limp)).items():
            try:
                bus.torque(True, ids)
            except BusError as error:
                limp.update({i: Limp(i, joint, f"it cannot hold: {error}") for i in ids})
                continue
            restored += ids
    kept = tuple(f for f in faults if f.servo_id in unreachable)
    return Recovery(tuple(rebooted), tuple(restored), tuple(limp[i] for i in sorted(limp)), kept, bus.read_state())


def _by_joint(readings: Iterable[ServoReading], ids: set[int]) -> dict[str, list[int]]:
    """The servo ids of ``ids`` grouped by the joint they drive (a primary and its shadows come on together)."""
    groups: dict[str, list[int]] = {}
    for reading in readings:
        if reading.id in ids:
            groups.setdefault(reading.joint, []).append(reading.id)
    return groups
