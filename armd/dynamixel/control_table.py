"""Control tables of the X-series servos armd supports, as data: the one source of register facts.

Register names are the ROBOTIS e-Manual's ("Goal Position", "Present Current"); addresses, sizes,
access, EEPROM/RAM area, value ranges and signedness come from the e-Manual tables of
XM430-W350, XL430-W250, XL330-M288 and XL330-M077; what differs between models (defaults, ranges, the
Indirect banks) comes from ``armd.dynamixel.models``. Both the HAL and the simulated servos read
these tables, so a fact is written here once.

Usage::

    table = table_for("XM430-W350")
    goal = table["Goal Position"]          # Register(address=116, size=4, ...)
    goal.encode(2048)                      # b"\\x00\\x08\\x00\\x00"
    model_name(1020)                       # "XM430-W350"

Defaults are power-up values of current firmware; a real servo's values should be read back,
never assumed (Velocity Limit defaults, for one, changed in firmware v42). The tables follow
current firmware (Startup Configuration and Backup Ready present on all three models). Indirect
Address n (2 bytes) holds the address whose byte Indirect Data n stands for (see ``armd.sim.servo``).
A read may span the reserved gaps between items (they read as 0), so one block read of
64-147 gets torque, hardware error, moving, current/load, velocity, position, voltage and
temperature at once.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from functools import cached_property

from armd.dynamixel.models import MODEL_NUMBERS, MODELS, ServoModel

READ_ONLY = "R"
READ_WRITE = "RW"

MODEL_NAMES: dict[int, str] = {number: name for name, number in MODEL_NUMBERS.items()}
"""Model name by the value of the Model Number register."""

BAUD_RATES: dict[int, int] = {
    0: 9_600,
    1: 57_600,
    2: 115_200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}
"""Baud Rate register value → bit/s (XL330 stops at 6 = 4 Mbps)."""

RETURN_DELAY_UNIT_S = 2e-6
"""One unit of Return Delay Time (register 9) in seconds."""

BUS_WATCHDOG_UNIT_S = 0.020
"""One unit of Bus Watchdog (register 98) in seconds."""

BUS_WATCHDOG_TRIPPED = -1
"""The value Bus Watchdog reads after it has stopped the servo (a host may write only 0-127)."""

EEPROM_END = 64
"""Addresses below this are the EEPROM area, writable only with Torque Enable = 0."""

TICKS_PER_TURN = 4096
"""Position pulses per revolution on every supported model."""


class OperatingMode(IntEnum):
    """Values of Operating Mode (register 11)."""

    CURRENT = 0
    VELOCITY = 1
    POSITION = 3
    EXTENDED_POSITION = 4
    CURRENT_BASED_POSITION = 5
    PWM = 16


class DriveMode(IntFlag):
    """Bits of Drive Mode (register 10)."""

    REVERSE = 0x01
    TIME_BASED_PROFILE = 0x04
    TORQUE_ON_BY_GOAL_UPDATE = 0x08


class HardwareError(IntFlag):
    """Bits of Hardware Error Status (register 70) and of the Shutdown mask (register 63)."""

    INPUT_VOLTAGE = 0x01
    OVERHEATING = 0x04
    MOTOR_ENCODER = 0x08
    ELECTRICAL_SHOCK = 0x10
    OVERLOAD = 0x20


@dataclass(frozen=True)
class Register:
    """One control-table item: where it is, how wide, who may write it and which values it takes.

    ``minimum``/``maximum`` is the static range of the item (Data Range Error outside it);
    ``choices``, when not empty, lists the only valid values (Operating Mode, Baud Rate).
    Limits that depend on other registers (Goal Position within the position limits, Goal
    Current within Current Limit) are behaviour, not data, and live with the servo model.
    """

    name: str
    address: int
    size: int
    access: str
    eeprom: bool
    default: int
    minimum: int
    maximum: int
    signed: bool = False
    choices: tuple[int, ...] = ()

    @cached_property
    def end(self) -> int:
        """The first address after this item."""
        return self.address + self.size

    @property
    def writable(self) -> bool:
        """Whether a host may write the item at all."""
        return self.access == READ_WRITE

    def accepts(self, value: int) -> bool:
        """Whether ``value`` lies within the item's static range (and its choices, if any)."""
        if self.choices and value not in self.choices:
            return False
        return self.minimum <= value <= self.maximum

    def encode(self, value: int) -> bytes:
        """The item's little-endian wire bytes for ``value`` (two's complement if signed)."""
        return int(value).to_bytes(self.size, "little", signed=self.signed and value < 0)

    def decode(self, data: bytes) -> int:
        """The value of the item's little-endian wire bytes ``data``."""
        if len(data) != self.size:
            raise ValueError(f"{self.name}: expected {self.size} bytes, got {len(data)}")
        return int.from_bytes(data, "little", signed=self.signed)


@dataclass(frozen=True)
class ControlTable:
    """The registers of one servo model, looked up by name or address."""

    model: str
    model_number: int
    registers: tuple[Register, ...]
    _by_name: dict[str, Register] = field(init=False, repr=False, compare=False)
    _by_address: dict[int, Register] = field(init=False, repr=False, compare=False)
    size: int = field(init=False, compare=False)
    """The first address after the last register."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_name", {r.name: r for r in self.registers})
        covering = {a: r for r in self.registers for a in range(r.address, r.end)}
        object.__setattr__(self, "_by_address", covering)
        object.__setattr__(self, "size", max(r.end for r in self.registers))

    def __getitem__(self, name: str) -> Register:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"{self.model} has no register named {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __iter__(self) -> Iterator[Register]:
        return iter(self.registers)

    def get(self, name: str) -> Register | None:
        """The register called ``name``, or None when this model lacks it (XL430: Goal Current)."""
        return self._by_name.get(name)

    def covering(self, address: int) -> Register | None:
        """The register that holds the byte at ``address``, or None in a gap."""
        return self._by_address.get(address)


def _x_series_registers(model: ServoModel) -> tuple[Register, ...]:
    """The X-series register list with ``model``'s defaults and ranges filled in."""
    d = model.register_defaults
    e, ram, r, rw = True, False, READ_ONLY, READ_WRITE
    gain = (0, 16383)
    position_span = 1_048_575
    current_regs: tuple[Register, ...] = ()
    goal_current: tuple[Register, ...] = ()
    if model.current_limit_max is not None:
        limit = model.current_limit_max
        current_regs = (Register("Current Limit", 38, 2, rw, e, d["Current Limit"], 0, limit),)
        goal_current = (Register("Goal Current", 102, 2, rw, ram, d["Current Limit"], -limit, limit, signed=True),)
    pwm_slope = (Register("PWM Slope", 62, 1, rw, e, 140, 1, 255),) if model.has_pwm_slope else ()
    present_current_name = "Present Current" if model.has_current_sensing else "Present Load"
    baud_choices = tuple(v for v in BAUD_RATES if v <= model.baud_max)
    velocity_max = model.velocity_limit_max
    regs = (
        Register("Model Number", 0, 2, r, e, model.model_number, 0, 0xFFFF),
        Register("Model Information", 2, 4, r, e, 0, 0, 0xFFFFFFFF),
        Register("Firmware Version", 6, 1, r, e, model.firmware, 0, 0xFF),
        Register("ID", 7, 1, rw, e, 1, 0, 252),
        Register("Baud Rate", 8, 1, rw, e, 1, 0, model.baud_max, choices=baud_choices),
        Register("Return Delay Time", 9, 1, rw, e, 250, 0, 254),
        Register("Drive Mode", 10, 1, rw, e, 0, 0, 0x0D),
        Register("Operating Mode", 11, 1, rw, e, 3, 0, 16, choices=model.operating_modes),
        Register("Secondary ID", 12, 1, rw, e, 255, 0, 255),
        Register("Protocol Type", 13, 1, rw, e, 2, 1, 2),
        Register("Homing Offset", 20, 4, rw, e, 0, -1_044_479, 1_044_479, signed=True),
        Register("Moving Threshold", 24, 4, rw, e, 10, 0, 1023),
        Register("Temperature Limit", 31, 1, rw, e, d["Temperature Limit"], 0, 100),
        Register("Max Voltage Limit", 32, 2, rw, e, d["Max Voltage Limit"], *model.voltage_limit_range),
        Register("Min Voltage Limit", 34, 2, rw, e, d["Min Voltage Limit"], *model.voltage_limit_range),
        Register("PWM Limit", 36, 2, rw, e, 885, 0, 885),
        *current_regs,
        Register("Velocity Limit", 44, 4, rw, e, d["Velocity Limit"], 0, velocity_max),
        Register("Max Position Limit", 48, 4, rw, e, 4095, 0, 4095),
        Register("Min Position Limit", 52, 4, rw, e, 0, 0, 4095),
        Register("Startup Configuration", 60, 1, rw, e, 0, 0, 3),
        *pwm_slope,
        Register("Shutdown", 63, 1, rw, e, d["Shutdown"], 0, 0xFF),
        Register("Torque Enable", 64, 1, rw, ram, 0, 0, 1),
        Register("LED", 65, 1, rw, ram, 0, 0, 1),
        Register("Status Return Level", 68, 1, rw, ram, 2, 0, 2),
        Register("Registered Instruction", 69, 1, r, ram, 0, 0, 1),
        Register("Hardware Error Status", 70, 1, r, ram, 0, 0, 0xFF),
        Register("Velocity I Gain", 76, 2, rw, ram, d["Velocity I Gain"], *gain),
        Register("Velocity P Gain", 78, 2, rw, ram, d["Velocity P Gain"], *gain),
        Register("Position D Gain", 80, 2, rw, ram, d["Position D Gain"], *gain),
        Register("Position I Gain", 82, 2, rw, ram, d["Position I Gain"], *gain),
        Register("Position P Gain", 84, 2, rw, ram, d["Position P Gain"], *gain),
        Register("Feedforward 2nd Gain", 88, 2, rw, ram, 0, *gain),
        Register("Feedforward 1st Gain", 90, 2, rw, ram, 0, *gain),
        Register("Bus Watchdog", 98, 1, rw, ram, 0, 0, 127, signed=True),
        Register("Goal PWM", 100, 2, rw, ram, 885, -885, 885, signed=True),
        *goal_current,
        Register("Goal Velocity", 104, 4, rw, ram, 0, -velocity_max, velocity_max, signed=True),
        Register("Profile Acceleration", 108, 4, rw, ram, 0, 0, 32767),
        Register("Profile Velocity", 112, 4, rw, ram, 0, 0, 32767),
        Register("Goal Position", 116, 4, rw, ram, 0, -position_span, position_span, signed=True),
        Register("Realtime Tick", 120, 2, r, ram, 0, 0, 32767),
        Register("Moving", 122, 1, r, ram, 0, 0, 1),
        Register("Moving Status", 123, 1, r, ram, 0, 0, 0xFF),
        Register("Present PWM", 124, 2, r, ram, 0, -885, 885, signed=True),
        Register(present_current_name, 126, 2, r, ram, 0, -32768, 32767, signed=True),
        Register("Present Velocity", 128, 4, r, ram, 0, -(2**31), 2**31 - 1, signed=True),
        Register("Present Position", 132, 4, r, ram, 0, -(2**31), 2**31 - 1, signed=True),
        Register("Velocity Trajectory", 136, 4, r, ram, 0, -(2**31), 2**31 - 1, signed=True),
        Register("Position Trajectory", 140, 4, r, ram, 0, -(2**31), 2**31 - 1, signed=True),
        Register("Present Input Voltage", 144, 2, r, ram, 0, 0, 0xFFFF),
        Register("Present Temperature", 146, 1, r, ram, 0, 0, 0xFF),
        Register("Backup Ready", 147, 1, r, ram, 0, 0, 1),
        *_indirect_registers(model),
    )
    return tuple(sorted(regs, key=lambda reg: reg.address))


def _indirect_registers(model: ServoModel) -> tuple[Register, ...]:
    """Indirect Address n (2 bytes, default: its own data byte) and Indirect Data n (1 byte) of ``model``."""
    regs: list[Register] = []
    number = 1
    for bank in model.indirect_banks:
        for k in range(bank.count):
            data = bank.data + k
            regs.append(Register(indirect_address_name(number), bank.address + 2 * k, 2, READ_WRITE, False,
                                 data, EEPROM_END, model.indirect_target_max))
            regs.append(Register(indirect_data_name(number), data, 1, READ_WRITE, False, 0, 0, 0xFF))
            number += 1
    return tuple(regs)


def indirect_address_name(number: int) -> str:
    """The register name of Indirect Address ``number`` (1-based, as in the e-Manual)."""
    return f"Indirect Address {number}"


def indirect_data_name(number: int) -> str:
    """The register name of Indirect Data ``number`` (1-based)."""
    return f"Indirect Data {number}"


TABLES: dict[str, ControlTable] = {
    m.name: ControlTable(m.name, m.model_number, _x_series_registers(m)) for m in MODELS.values()
}
"""Every supported model's control table, by model name."""


def table_for(model: str) -> ControlTable:
    """The control table of the model named ``model`` (as printed on the servo, "XM430-W350")."""
    try:
        return TABLES[model]
    except KeyError:
        known = ", ".join(sorted(TABLES))
        raise KeyError(f"unknown servo model {model!r}; known models: {known}") from None


def model_name(model_number: int) -> str:
    """The model name whose Model Number register reads ``model_number``."""
    try:
        return MODEL_NAMES[model_number]
    except KeyError:
        known = ", ".join(f"{n} ({name})" for n, name in sorted(MODEL_NAMES.items()))
        raise KeyError(f"unknown model number {model_number}; known: {known}") from None


def baud_register_value(baudrate: int) -> int:
    """The Baud Rate register value that selects ``baudrate`` bit/s."""
    for value, rate in BAUD_RATES.items():
        if rate == baudrate:
            return value
    known = ", ".join(str(r) for r in BAUD_RATES.values())
    raise ValueError(f"baud rate {baudrate} is not a Dynamixel rate; choose one of {known}")
