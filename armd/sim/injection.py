"""Injected faults: what can go wrong with one simulated servo, and the text forms that name them.

Kinds (``ID:KIND[=VALUE]`` on the command line, ``fault ID KIND [VALUE]`` on stdin):

- ``unplugged``: the servo hears nothing and says nothing.
- ``drop=P``: each reply is lost with probability P (the instruction still takes effect).
- ``corrupt``: replies go out with a wrong CRC.
- ``late=S``: replies leave S seconds late (default 0.05 s, past the SDK's ~34 ms timeout).
- ``hardware_error=BITS``: latch Hardware Error Status bits now (default 0x20, overload).
- ``stall``: a load blocks the joint; current climbs until the overload error latches.
- ``voltage=V``: the supply sags (or rises) to V volts.

ID may be ``all`` to break every servo on the bus at once.

Besides faults, ``move ID ANGLE`` turns a limp joint by hand (``armd.sim.hand``): the joint that
servo ID drives goes to joint angle ANGLE (rad, or with a ``deg`` suffix) of the simulator's config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from armd.dynamixel.control_table import HardwareError

ALL = "all"
DEFAULT_LATE_S = 0.05
KINDS = ("unplugged", "drop", "corrupt", "late", "hardware_error", "stall", "voltage")
_NEEDS_VALUE = ("drop", "voltage")


@dataclass
class ServoFaults:
    """The faults currently injected into one servo (a latched hardware error is servo state)."""

    unplugged: bool = False
    drop: float = 0.0
    corrupt: bool = False
    late: float = 0.0
    stall: bool = False
    voltage: float | None = None
    changes: ClassVar[int] = 0
    """How many times a field of an existing ServoFaults was set, any instance: what ``ReplyMemo`` checks."""

    def __setattr__(self, name: str, value: object) -> None:
        """Set a field, counting it in ``changes`` unless the instance is being made."""
        if name in self.__dict__:
            ServoFaults.changes += 1
        object.__setattr__(self, name, value)

    @property
    def any(self) -> bool:
        """Whether any fault is active."""
        return self != ServoFaults()


@dataclass(frozen=True)
class FaultCommand:
    """One fault to inject: target servo id (or ``all``), kind, and numeric value if any."""

    target: int | str
    kind: str
    value: float | None = None


def parse_target(text: str) -> int | str:
    """A servo id or ``all``; ValueError naming the text otherwise."""
    if text.lower() == ALL:
        return ALL
    try:
        target = int(text)
    except ValueError:
        raise ValueError(f"servo id must be a number or 'all', got {text!r}") from None
    if not 0 <= target <= 252:
        raise ValueError(f"servo id must be 0..252, got {target}")
    return target


def make_fault(target: int | str, kind: str, value_text: str | None) -> FaultCommand:
    """A checked FaultCommand from its parts as text; ValueError says what is wrong."""
    kind = kind.lower().replace("-", "_")
    if kind not in KINDS:
        raise ValueError(f"unknown fault kind {kind!r}; known kinds: {', '.join(KINDS)}")
    value: float | None = None
    if value_text is not None:
        try:
            value = float(int(value_text, 0)) if kind == "hardware_error" else float(value_text)
        except ValueError:
            raise ValueError(f"fault {kind}: value must be a number, got {value_text!r}") from None
    elif kind in _NEEDS_VALUE:
        raise ValueError(f"fault {kind} needs a value, e.g. {kind}=0.1")
    if kind == "drop" and value is not None and not 0.0 <= value <= 1.0:
        raise ValueError(f"fault drop: probability must be within 0..1, got {value}")
    if kind in ("late", "voltage") and value is not None and value < 0.0:
        raise ValueError(f"fault {kind}: value must not be negative, got {value}")
    return FaultCommand(target, kind, value)


def parse_fault_option(text: str) -> FaultCommand:
    """Parse ``ID:KIND[=VALUE]`` (the ``--fault`` option)."""
    target_text, sep, rest = text.partition(":")
    if not sep or not rest:
        raise ValueError(f"fault {text!r}: expected ID:KIND[=VALUE], e.g. 3:unplugged or 2:drop=0.05")
    kind, eq, value_text = rest.partition("=")
    return make_fault(parse_target(target_text), kind, value_text if eq else None)


def apply_fault(faults: ServoFaults, command: FaultCommand) -> None:
    """Switch on ``command``'s fault in ``faults`` (a hardware error is applied by the servo)."""
    kind, value = command.kind, command.value
    if kind == "unplugged":
        faults.unplugged = True
    elif kind == "drop":
        faults.drop = float(value if value is not None else 0.0)
    elif kind == "corrupt":
        faults.corrupt = True
    elif kind == "late":
        faults.late = DEFAULT_LATE_S if value is None else value
    elif kind == "stall":
        faults.stall = True
    elif kind == "voltage":
        faults.voltage = value


def hardware_error_bits(command: FaultCommand) -> int:
    """The Hardware Error Status bits a ``hardware_error`` fault latches."""
    return int(command.value) if command.value is not None else int(HardwareError.OVERLOAD)


@dataclass(frozen=True)
class ClearCommand:
    """Remove the injected faults of one servo id, or of ``all``."""

    target: int | str


@dataclass(frozen=True)
class MoveCommand:
    """Turn the limp joint that servo ``target`` drives to joint angle ``angle`` [rad], by hand."""

    target: int
    angle: float


COMMANDS = "'fault ID KIND [VALUE]', 'clear ID|all' or 'move ID ANGLE'"


def parse_angle(text: str) -> float:
    """An angle in rad, or in degrees with a ``deg`` suffix; ValueError naming the text otherwise."""
    stripped = text.strip().lower()
    scale = 1.0
    if stripped.endswith("deg"):
        stripped, scale = stripped[:-3], math.pi / 180.0
    try:
        value = float(stripped) * scale
    except ValueError:
        raise ValueError(f"angle must be a number (rad, or with a deg suffix), got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"angle must be finite, got {text!r}")
    return value


def parse_command(line: str) -> FaultCommand | ClearCommand | MoveCommand:
    """Parse a stdin command: ``fault ID KIND [VALUE]`` (or ``KIND=VALUE``), ``clear ID|all`` or ``move ID ANGLE``."""
    words = line.split()
    if not words:
        raise ValueError(f"empty command; expected {COMMANDS}")
    verb, args = words[0].lower(), words[1:]
    if verb == "clear" and len(args) == 1:
        return ClearCommand(parse_target(args[0]))
    if verb == "move" and len(args) == 2:
        target = parse_target(args[0])
        if not isinstance(target, int):
            raise ValueError(f"{line.strip()!r}: move one servo's joint at a time, not {ALL}")
        return MoveCommand(target, parse_angle(args[1]))
    if verb == "fault" and len(args) in (2, 3):
        kind, eq, value_text = args[1].partition("=")
        if eq and len(args) == 3:
            raise ValueError(f"{line.strip()!r}: give the value once, as KIND=VALUE or KIND VALUE")
        value = value_text if eq else (args[2] if len(args) == 3 else None)
        return make_fault(parse_target(args[0]), kind, value)
    raise ValueError(f"{line.strip()!r}: expected {COMMANDS}")
