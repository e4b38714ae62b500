"""Every per-model fact armd uses, in one table: what the HAL, the simulator and the fault checks know of a model.

Values come from the ROBOTIS e-Manual pages of each model (specifications and control table).
The control tables (``armd.dynamixel.control_table``) are built from the register facts here;
nothing else in armd writes a model's name next to a number.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType


@dataclass(frozen=True)
class IndirectBank:
    """``count`` Indirect Address registers (2 bytes each) from ``address``, mapping the data bytes from ``data``."""

    address: int
    data: int
    count: int


@dataclass(frozen=True)
class ServoModel:
    """One servo model: identity, electrical ratings, firmware features and the facts its control table needs."""

    name: str
    model_number: int
    firmware: int
    """The firmware version the simulated servo reports."""
    fast_sync_read_firmware: int
    """The first firmware version that answers Fast Sync Read."""
    rated_voltage_v: tuple[float, float]
    """The input voltage range of the specification [V]."""
    nominal_supply_v: float
    """The recommended supply [V] (what the simulated supply delivers)."""
    stall_torque_nm: float
    """Stall torque at the nominal supply [N·m]."""
    stall_current_a: float
    """Stall current at the nominal supply [A]."""
    mass_kg: float
    """The servo's own mass [kg]."""
    amps_per_current_unit: float | None
    """Amps per unit of Current Limit / Goal / Present Current; None: no current sensing (Present Load instead)."""
    register_defaults: Mapping[str, int]
    """Factory values of the registers whose default differs between models."""
    voltage_limit_range: tuple[int, int]
    """Range of Min/Max Voltage Limit [0.1 V]."""
    velocity_limit_max: int
    current_limit_max: int | None
    baud_max: int
    """The highest Baud Rate register value."""
    operating_modes: tuple[int, ...]
    indirect_banks: tuple[IndirectBank, ...]
    has_pwm_slope: bool = False
    """Whether the model has PWM Slope (62) in EEPROM."""
    indirect_target_max: int = field(init=False)
    """The highest address an Indirect Address may point at (the last Indirect Data byte)."""

    def __post_init__(self) -> None:
        last = max(bank.data + bank.count - 1 for bank in self.indirect_banks)
        object.__setattr__(self, "indirect_target_max", last)

    @property
    def has_current_sensing(self) -> bool:
        """Whether the model reports Present Current (else Present Load, as XL430-W250 does)."""
        return self.amps_per_current_unit is not None

    @property
    def torque_per_amp(self) -> float:
        """Motor torque constant at the output [N·m/A], from the stall rating."""
        return self.stall_torque_nm / self.stall_current_a


X430_INDIRECT = (IndirectBank(168, 224, 28), IndirectBank(578, 634, 28))
"""Indirect Address 1-28 (data 224-251) and 29-56 (data 634-661) of the X430 models."""
X330_INDIRECT = (IndirectBank(168, 208, 20),)
"""Indirect Address 1-20 (data 208-227) of the XL330 models."""

XL330_M288 = ServoModel(
    name="XL330-M288", model_number=1200, firmware=52, fast_sync_read_firmware=46,
    rated_voltage_v=(3.7, 6.0), nominal_supply_v=5.0,
    stall_torque_nm=0.52, stall_current_a=1.47, mass_kg=0.018, amps_per_current_unit=1.0e-3,
    register_defaults=MappingProxyType({
        "Temperature Limit": 70, "Max Voltage Limit": 70, "Min Voltage Limit": 35,
        "Current Limit": 1750, "Velocity Limit": 445, "Shutdown": 0x35,
        "Velocity I Gain": 1600, "Velocity P Gain": 180, "Position D Gain": 0,
        "Position I Gain": 0, "Position P Gain": 400,
    }),
    voltage_limit_range=(31, 70), velocity_limit_max=2047, current_limit_max=1750,
    baud_max=6, operating_modes=(0, 1, 3, 4, 5, 16),
    indirect_banks=X330_INDIRECT, has_pwm_slope=True,
)
"""The XL330-M288 (the Koch arms' follower wrists and grippers)."""


def _xl330_m077() -> ServoModel:
    """The XL330-M288's body and table with a 77.5:1 gear, easy to turn by hand (leader arms): its own
    stall torque, Velocity Limit and gains (e-Manual, XL330-M077)."""
    return replace(
        XL330_M288, name="XL330-M077", model_number=1190, stall_torque_nm=0.215,
        register_defaults=MappingProxyType({
            **XL330_M288.register_defaults,
            "Velocity Limit": 1620, "Velocity I Gain": 400, "Velocity P Gain": 40, "Position I Gain": 400,
        }),
    )


MODELS: Mapping[str, ServoModel] = MappingProxyType({
    m.name: m
    for m in (
        ServoModel(
            name="XM430-W350", model_number=1020, firmware=48, fast_sync_read_firmware=45,
            rated_voltage_v=(10.0, 14.8), nominal_supply_v=12.0,
            stall_torque_nm=4.1, stall_current_a=2.3, mass_kg=0.082, amps_per_current_unit=2.69e-3,
            register_defaults=MappingProxyType({
                "Temperature Limit": 80, "Max Voltage Limit": 160, "Min Voltage Limit": 95,
                "Current Limit": 1193, "Velocity Limit": 200, "Shutdown": 0x34,
                "Velocity I Gain": 1920, "Velocity P Gain": 100, "Position D Gain": 0,
                "Position I Gain": 0, "Position P Gain": 800,
            }),
            voltage_limit_range=(95, 160), velocity_limit_max=1023, current_limit_max=1193,
            baud_max=7, operating_modes=(0, 1, 3, 4, 5, 16), indirect_banks=X430_INDIRECT,
        ),
        ServoModel(
            name="XL430-W250", model_number=1060, firmware=48, fast_sync_read_firmware=45,
            rated_voltage_v=(6.5, 12.0), nominal_supply_v=11.1,
            stall_torque_nm=1.4, stall_current_a=1.3, mass_kg=0.0572, amps_per_current_unit=None,
            register_defaults=MappingProxyType({
                "Temperature Limit": 72, "Max Voltage Limit": 140, "Min Voltage Limit": 60,
                "Velocity Limit": 265, "Shutdown": 0x34,
                "Velocity I Gain": 1000, "Velocity P Gain": 100, "Position D Gain": 4000,
                "Position I Gain": 0, "Position P Gain": 640,
            }),
            voltage_limit_range=(60, 140), velocity_limit_max=1023, current_limit_max=None,
            baud_max=7, operating_modes=(1, 3, 4, 16), indirect_banks=X430_INDIRECT,
        ),
        XL330_M288,
        _xl330_m077(),
    )
})
"""Every model armd supports, by the name printed on the servo."""

MODEL_NUMBERS: Mapping[str, int] = MappingProxyType({name: m.model_number for name, m in MODELS.items()})
"""Model name → the value of its Model Number register."""

MODEL_INPUT_VOLTAGE: Mapping[str, tuple[float, float]] = MappingProxyType(
    {name: m.rated_voltage_v for name, m in MODELS.items()})
"""Rated input voltage range [V] by model name."""

UNKNOWN_MODEL_VOLTAGE = (0.0, math.inf)
"""The voltage range of a model without a rated range: not voltage-checked."""


def model_facts(name: str) -> ServoModel:
    """The facts of the model called ``name``; a KeyError listing the known models otherwise."""
    try:
        return MODELS[name]
    except KeyError:
        raise KeyError(f"unknown servo model {name!r}; known models: {', '.join(sorted(MODELS))}") from None
