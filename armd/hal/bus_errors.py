"""Classified bus failures: each exception names the servo and says in a sentence what went wrong.

The SDK reports a failure as a COMM_* result code plus the status packet's error byte; this
module turns those into exceptions a person (and the controller) can act on:

- ``ServoTimeout``: no reply at all (unplugged, powered off, wrong id or baud rate).
- ``CorruptReply``: a reply that failed its CRC or was cut short (noise, a bad cable).
- ``ServoErrorReply``: the servo answered with an error number (Access, Data Limit, ...).
- ``HardwareAlert``: the servo's alert bit, with Hardware Error Status decoded.
- ``PortError`` and subclasses: the serial port itself (missing, permission, busy, lost).
- ``StartupCheckError``: configured servos that are missing or of the wrong model.
"""

from __future__ import annotations

from dynamixel_sdk import (
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
)

from armd.dynamixel.control_table import HardwareError
from armd.dynamixel.protocol import ALERT_BIT, ERROR_NUMBER_MASK
from armd.errors import BusError

ERROR_NUMBERS: dict[int, str] = {
    0x01: "Result Fail (the instruction could not be processed)",
    0x02: "Instruction Error (undefined instruction, or Action without Reg Write)",
    0x03: "CRC Error (the servo received a damaged packet)",
    0x04: "Data Range Error (value outside the register's range)",
    0x05: "Data Length Error (wrong number of bytes for the register)",
    0x06: "Data Limit Error (value beyond a configured limit)",
    0x07: "Access Error (read-only or undefined address, or EEPROM written with torque on)",
}
"""Protocol 2.0 status error numbers (bits 0-6 of the error byte) and what they mean."""

HARDWARE_ERROR_TEXT: dict[HardwareError, str] = {
    HardwareError.INPUT_VOLTAGE: "input voltage out of range",
    HardwareError.OVERHEATING: "overheating",
    HardwareError.MOTOR_ENCODER: "motor encoder error",
    HardwareError.ELECTRICAL_SHOCK: "electrical shock or insufficient power",
    HardwareError.OVERLOAD: "overload",
}


def describe_hardware_error(bits: int) -> str:
    """The Hardware Error Status bits as words ("overload, overheating"), or "no error"."""
    words = [text for flag, text in HARDWARE_ERROR_TEXT.items() if bits & flag]
    unknown = bits & ~sum(HARDWARE_ERROR_TEXT)
    if unknown:
        words.append(f"unknown bits 0x{unknown:02X}")
    return ", ".join(words) if words else "no error"


class BusFault(BusError):
    """A failure involving one servo (``servo_id``, None for the whole bus) and what was being done."""

    def __init__(self, servo_id: int | None, sentence: str) -> None:
        self.servo_id = servo_id
        self.sentence = sentence
        super().__init__(sentence)


class ServoTimeout(BusFault):
    """The servo did not answer within the packet timeout."""


class CorruptReply(BusFault):
    """The reply failed its CRC check or was incomplete."""


class ServoErrorReply(BusFault):
    """The servo answered with a Protocol 2.0 error number (``number``)."""

    def __init__(self, servo_id: int | None, sentence: str, number: int) -> None:
        self.number = number
        super().__init__(servo_id, sentence)


class HardwareAlert(BusFault):
    """The servo reports a hardware error (alert bit); ``bits`` is Hardware Error Status, if read."""

    def __init__(self, servo_id: int, sentence: str, bits: int | None = None) -> None:
        self.bits = bits
        super().__init__(servo_id, sentence)


class PortError(BusError):
    """The serial port cannot be used; the message says why and what to do."""


class PortMissingError(PortError):
    """The serial device does not exist."""


class PortPermissionError(PortError):
    """The user may not open the serial device."""


class PortBusyError(PortError):
    """Another process (or another DynamixelBus) holds the serial device."""


class PortLostError(PortError):
    """The adapter disappeared during use (unplugged USB); it is reopened once it is back."""


class StartupCheckError(BusError):
    """Configured servos that did not answer, or answered with another model."""

    def __init__(self, missing: list[int], mismatched: dict[int, tuple[str, str]], port: str, baudrate: int) -> None:
        self.missing = list(missing)
        self.mismatched = dict(mismatched)
        parts = []
        if missing:
            parts.append("no answer from servo id(s) " + ", ".join(str(i) for i in missing))
        for servo_id, (wanted, found) in sorted(mismatched.items()):
            parts.append(f"servo id {servo_id} is a {found}, the config says {wanted}")
        super().__init__(
            f"start-up check failed on {port} at {baudrate} baud: " + "; ".join(parts)
            + f". Run `armd scan --port {port} --all-bauds` to see which servos answer, at which baud rate."
        )


def classify(result: int, error: int, servo_id: int | None, doing: str) -> BusFault | None:
    """The exception for an SDK (result, error byte) pair, or None on success without error number.

    The alert bit alone is not returned here: a reply with only the alert bit set still carries
    valid data, so callers flag it (``is_alert``) rather than discard the reply.
    """
    who = "the bus" if servo_id is None else f"servo {servo_id}"
    if result == COMM_RX_TIMEOUT:
        return ServoTimeout(servo_id, f"{who} did not answer while {doing} (timed out)")
    if result == COMM_RX_CORRUPT:
        return CorruptReply(servo_id, f"{who} sent a corrupt or incomplete reply while {doing}")
    if result in (COMM_TX_FAIL, COMM_TX_ERROR, COMM_RX_FAIL, COMM_PORT_BUSY):
        return BusFault(servo_id, f"the serial port failed while {doing} ({_COMM_TEXT.get(result, result)})")
    if result != COMM_SUCCESS:
        return BusFault(servo_id, f"communication failed while {doing} (SDK result {result})")
    number = error & ERROR_NUMBER_MASK
    if number:
        meaning = ERROR_NUMBERS.get(number, f"unknown error number {number}")
        return ServoErrorReply(servo_id, f"{who} refused {doing}: {meaning}", number)
    return None


def is_alert(error: int) -> bool:
    """Whether a status error byte carries the hardware alert bit."""
    return bool(error & ALERT_BIT)


_COMM_TEXT = {
    COMM_TX_FAIL: "could not send the packet",
    COMM_TX_ERROR: "the packet was malformed",
    COMM_RX_FAIL: "could not receive",
    COMM_PORT_BUSY: "port marked in use",
}
