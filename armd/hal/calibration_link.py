"""The bus side of ``armd calibrate``: joint servos made limp and raw, then read.

Raw means Homing Offset 0 and the Drive Mode reverse bit clear, so that Present Position is the
shaft's own tick and the config's calibration (``armd.hal.calibration``) is the only one: a servo
that another tool reversed or offset is not reversed or offset a second time by armd. Clearing
them is an EEPROM write, allowed only with torque off, which is where calibration starts anyway.
The gripper servo is left alone: its open and closed angles are calibrated in its own terms.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from armd.dynamixel.control_table import MODEL_NAMES, DriveMode, table_for
from armd.errors import BusError
from armd.hal.bus_errors import BusFault
from armd.hal.sdk import SdkLink, Timing
from armd.spec import ServoSpec

PATIENT = Timing(margin_s=0.05, retries=5)
"""Calibration waits for a person, not a control period: a reply may take 50 ms more, and a miss is retried 5 times
(a busy host must not end a calibration half-way)."""


@dataclass(frozen=True)
class ServoCalibrationFound:
    """What a servo carried before calibration cleared it: its Homing Offset and whether it was reversed."""

    id: int
    homing_offset: int
    reversed: bool


class CalibrationLink:
    """The joint servos of an arm on an open port, for calibration (a context manager closing the port)."""

    def __init__(self, port: str, baudrate: int, servos: Sequence[ServoSpec]) -> None:
        self.link = SdkLink(port, baudrate, PATIENT)
        self.servos = tuple(servos)
        self.tables = {servo.id: table_for(servo.model) for servo in self.servos}
        self.link.open()

    def __enter__(self) -> CalibrationLink:
        """The link itself."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the port."""
        self.link.close()

    def check_models(self) -> None:
        """BusError naming the first servo that does not answer or is not the model the config says."""
        for servo in self.servos:
            try:
                number = self.link.ping(servo.id)
            except BusFault as fault:
                raise BusError(f"servo {servo.id} does not answer on {self.link.port_name} ({fault}); "
                               f"check the bus with `armd scan --port {self.link.port_name}`") from fault
            found = MODEL_NAMES.get(number, f"model number {number}")
            if found != servo.model:
                raise BusError(f"servo {servo.id} is a {found}, the config says {servo.model}")

    def release(self) -> None:
        """Torque off on every joint servo (the arm goes limp)."""
        for servo in self.servos:
            self._write(servo.id, "Torque Enable", 0)

    def clear_servo_calibration(self) -> list[ServoCalibrationFound]:
        """Set Homing Offset to 0 and clear the reverse bit where another tool set them; what was found."""
        found = []
        for servo in self.servos:
            offset = self._read(servo.id, "Homing Offset")
            drive = self._read(servo.id, "Drive Mode")
            reversed_ = bool(drive & DriveMode.REVERSE)
            if offset:
                self._write(servo.id, "Homing Offset", 0)
            if reversed_:
                self._write(servo.id, "Drive Mode", drive & ~DriveMode.REVERSE)
            if offset or reversed_:
                found.append(ServoCalibrationFound(servo.id, offset, reversed_))
        return found

    def restore(self, found: Sequence[ServoCalibrationFound]) -> None:
        """Put back the Homing Offset and reverse bit ``clear_servo_calibration`` found (nothing calibrated)."""
        for servo in found:
            self._write(servo.id, "Homing Offset", servo.homing_offset)
            drive = self._read(servo.id, "Drive Mode")
            self._write(servo.id, "Drive Mode", drive | DriveMode.REVERSE if servo.reversed else drive)

    def read_ticks(self) -> dict[int, int]:
        """Every joint servo's Present Position [ticks], as it reads (a limp servo counts turns)."""
        return {servo.id: self._read(servo.id, "Present Position") for servo in self.servos}

    def _read(self, dxl_id: int, name: str) -> int:
        """Register ``name`` of servo ``dxl_id``."""
        reg = self.tables[dxl_id][name]
        return reg.decode(self.link.read(dxl_id, reg.address, reg.size, f"reading {name}").data)

    def _write(self, dxl_id: int, name: str, value: int) -> None:
        """Write register ``name`` of servo ``dxl_id``."""
        reg = self.tables[dxl_id][name]
        self.link.write(dxl_id, reg.address, reg.encode(value), f"writing {name} = {value}")
