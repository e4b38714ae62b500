"""A simulated X-series servo: control-table memory, the register rules, and a small physical model.

Register rules (what a host sees):
- EEPROM items (addresses < 64) refuse writes with Access Error while Torque Enable = 1;
  read-only items and gaps refuse writes with Access Error; a write covering part of an item
  gets Data Length Error; a value outside the item's range gets Data Range Error; a goal beyond
  a configured limit (Goal Position outside Min/Max Position Limit in Position mode, Goal
  Velocity/Current/PWM beyond their limits) gets Data Limit Error, or is clamped when the
  servo's ``goal_limit_policy`` is ``"clamp"``. A write is all or nothing.
- Changing Operating Mode zeroes the profile and sets Goal PWM/Current to their limits;
  entering Position mode, enabling torque in Position mode, Clear and reboot bring Present
  Position back within one turn (Homing Offset kept). Goal Position is set to Present Position
  at power-up and reboot; enabling torque drives toward whatever Goal Position holds.
- Homing Offset and Drive Mode's reverse bit map the shaft to Present Position:
  present = ±shaft + offset.
- A hardware error whose bit is in Shutdown (63) turns torque off and latches: Torque Enable
  writes are acknowledged but ignored until reboot. Other hardware errors only raise the alert.
- Drive Mode bit 3 (torque on by goal update): a goal written with torque off turns it on.
- Bus Watchdog (98): with torque on, if no instruction reaches the servo for value × 20 ms, the
  servo holds where it is, the register reads −1 and goal writes get Data Range Error until 0
  is written to it.
- Indirect Address n holds an address in the RAM area (64 up to the last Indirect Data byte;
  Data Range Error outside it); Indirect Data n then stands for that byte, with its properties.
  An access that covers Indirect Data bytes is carried out on the bytes they stand for: a read
  returns them, a write is split into runs of consecutive target bytes, each checked by the
  rules above (an item of 2 or 4 bytes needs all its bytes mapped in order, else Data Length
  Error), and applied only if every run passes. Indirect Addresses are RAM: reboot resets them,
  so each Indirect Data byte stands for itself again.

Physical model (integrated in steps of at most 1 ms of simulated time):
- A profile generator turns Goal Position (or Goal Velocity) into Position/Velocity Trajectory:
  velocity-based (Profile Velocity × 0.229 rpm, Profile Acceleration × 214.577 rev/min²; 0 means
  unlimited) or time-based (Drive Mode bit 2: the same registers in ms, acceleration time capped
  at half the move), always capped at Velocity Limit. A new goal blends from the current motion.
- The shaft follows the trajectory as a first-order lag with time constant ``TRACKING_TAU_S``
  (it stays put while a ``stall`` fault blocks it, or while torque is off).
- Current [A] = ``CURRENT_PER_TICK_A`` × following error + ``CURRENT_PER_ACCEL_A`` × trajectory
  acceleration + friction ``FRICTION_A`` while moving, saturated at the current limit. Present
  PWM is current / limit × 885; XL430 reports it as Present Load (0.1 %).
- Sustained current above ``OVERLOAD_FRACTION`` of the limit for ``OVERLOAD_TIME_S`` raises
  Overload. Temperature obeys dT/dt = (``HEATING_C_PER_A2`` × I² − (T − ambient)) /
  ``THERMAL_TAU_S``, and Overheating is raised above Temperature Limit. Input voltage is the
  model's nominal supply unless a ``voltage`` fault sags it; outside the voltage limits it
  raises Input Voltage error. Each latches or not per Shutdown, as above.
- Load (``armd.sim.load``): ``load_torque`` [N·m] pushes the shaft in its + direction; holding
  it takes −load_torque / (stall torque / stall current) of extra current. A load the current
  limit cannot hold stalls the shaft where it is. ``obstacle`` (tick, direction) stops the
  shaft at that tick when it moves that way (a gripper closing on an object); pressed against
  it, the controller winds up and the current goes to the limit. The e-Manual gives no time for Overload;
  ``OVERLOAD_TIME_S`` is this model's.
- Current and PWM modes hold the shaft still (no dynamics to accelerate).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from armd.dynamixel.blocks import STRUCT_CODES, RegisterBlock, block_span
from armd.dynamixel.control_table import (
    BAUD_RATES,
    BUS_WATCHDOG_TRIPPED,
    BUS_WATCHDOG_UNIT_S,
    RETURN_DELAY_UNIT_S,
    TICKS_PER_TURN,
    DriveMode,
    HardwareError,
    OperatingMode,
    Register,
    indirect_address_name,
    table_for,
)
from armd.dynamixel.models import model_facts
from armd.dynamixel.protocol import ALERT_BIT, ErrorNumber, FactoryResetOption
from armd.dynamixel.units import VELOCITY_UNIT_RPM, VOLTS_PER_UNIT
from armd.sim.injection import ServoFaults

TICKS_PER_S_PER_VELOCITY_UNIT = VELOCITY_UNIT_RPM * TICKS_PER_TURN / 60.0
ACCEL_UNIT_REV_PER_MIN2 = 214.577
TICKS_PER_S2_PER_ACCEL_UNIT = ACCEL_UNIT_REV_PER_MIN2 * TICKS_PER_TURN / 3600.0
MS = 1e-3
PWM_FULL_SCALE = 885
LOAD_FULL_SCALE = 1000

MAX_SUBSTEP_S = 0.001
TRACKING_TAU_S = 0.010
CURRENT_PER_TICK_A = 0.005
CURRENT_PER_ACCEL_A = 2e-6
FRICTION_A = 0.03
OVERLOAD_FRACTION = 0.95
OVERLOAD_TIME_S = 1.0
AMBIENT_C = 25.0
HEATING_C_PER_A2 = 40.0
THERMAL_TAU_S = 120.0
IN_POSITION_TICKS = 2
FOLLOWING_ERROR_TICKS = 128
SETTLED_TICKS = 0.05

PRESENT_FIRST, PRESENT_LAST = "Realtime Tick", "Present Temperature"
"""The registers the model's state is written into, as one block (the HAL reads the same table)."""
REALTIME_TICK_WRAP = 32768
KNOWN_SPANS = 256
"""How many write ranges a servo remembers the registers of (a host writes a few, again and again)."""

POSITION_MODES = (
    OperatingMode.POSITION,
    OperatingMode.EXTENDED_POSITION,
    OperatingMode.CURRENT_BASED_POSITION,
)
MOTION_MODES = frozenset(int(mode) for mode in (*POSITION_MODES, OperatingMode.VELOCITY))
"""The modes in which the shaft follows a trajectory (as plain ints: compared on every step)."""
REVERSE_BIT, TIME_BASED_BIT, TORQUE_ON_BY_GOAL_BIT = (
    int(DriveMode.REVERSE), int(DriveMode.TIME_BASED_PROFILE), int(DriveMode.TORQUE_ON_BY_GOAL_UPDATE))
"""Drive Mode's bits as plain ints (an IntFlag operation costs a Python call)."""
GOAL_REGISTERS = ("Goal Position", "Goal Velocity", "Goal Current", "Goal PWM")
REPLY_REGISTERS = ("ID", "Secondary ID", "Baud Rate", "Return Delay Time", "Status Return Level",
                   "Hardware Error Status")
"""What decides whether, under which ID, when and with which alert bit a servo's status packet goes out."""
COMPARED_WITH_OLD = frozenset({"Homing Offset", "Drive Mode", "Torque Enable", "Operating Mode"})
"""The registers whose write's side effects depend on the value it replaces."""
GOAL_LIMITS = {"Goal Velocity": "Velocity Limit", "Goal Current": "Current Limit",
               "Goal PWM": "PWM Limit"}

_UNPACKERS = {key: struct.Struct("<" + code).unpack_from for key, code in STRUCT_CODES.items()}
"""(size, signed) -> the unpack_from of a little-endian register of that width."""

PROFILE_STEP, PROFILE_RECTANGULAR, PROFILE_TRIANGULAR, PROFILE_TRAPEZOIDAL = 0, 1, 2, 3
MOVING_STATUS_IN_POSITION = 0x01
MOVING_STATUS_PROFILE_ONGOING = 0x02
MOVING_STATUS_FOLLOWING_ERROR = 0x08
MOVING_STATUS_PROFILE_SHIFT = 4


@dataclass
class _Staged:
    """A Reg Write waiting for Action."""

    address: int
    data: bytes


class SimServo:
    """One simulated servo of a given model; the bus feeds it instructions and time."""

    def __init__(self, model: str, dxl_id: int = 1, *, goal_limit_policy: str = "reject",
                 boot_time: float = 0.0) -> None:
        if goal_limit_policy not in ("reject", "clamp"):
            raise ValueError(f"goal_limit_policy must be 'reject' or 'clamp', not {goal_limit_policy!r}")
        self.model = model
        self.facts = model_facts(model)
        self.table = table_for(model)
        self.memory = bytearray(self.table.size)
        self._layout = {r.name: (_UNPACKERS[(r.size, r.signed)], r.address) for r in self.table}
        """Register name -> (its struct's unpack_from, address): ``_get`` runs on nearly every step."""
        self._address = {r.name: r.address for r in self.table}
        """Register name → address, for the one-byte registers read on every packet."""
        self._reply_addresses = tuple(self._address[name] for name in REPLY_REGISTERS)
        motion_flags = (self._address["Moving"], self._address["Moving Status"])
        goals = [self.table[name] for name in GOAL_REGISTERS if name in self.table]
        self._goal_footprints = {(reg.address, reg.size): (*range(reg.address, reg.end), *motion_flags)
                                 for reg in goals}
        """(address, size) of each goal register -> what a write of it alone can change (goal_write_footprint)."""
        self._spans: dict[tuple[int, int], tuple[int, tuple[Register, ...]]] = {}
        """(address, end) of a write -> what ``_registers_written`` found for it."""
        self._dirty = False
        self.goal_limit_policy = goal_limit_policy
        self.boot_time = boot_time
        self.faults = ServoFaults()
        self.has_current_register = "Current Limit" in self.table
        effort = "Present Current" if self.facts.has_current_sensing else "Present Load"
        self._pointers: dict[int, Register] = {}
        """Indirect Data byte's address -> the Indirect Address register that maps it."""
        first = 1
        for bank in self.facts.indirect_banks:
            for k in range(bank.count):
                self._pointers[bank.data + k] = self.table[indirect_address_name(first + k)]
            first += bank.count
        self._indirect_data = bytearray(self.table.size)
        """1 at each Indirect Data byte's address, else 0 (searched in C on every access)."""
        for bank in self.facts.indirect_banks:
            self._indirect_data[bank.data : bank.data + bank.count] = b"\x01" * bank.count
        self._present = RegisterBlock(self.table, *block_span(self.table, PRESENT_FIRST, PRESENT_LAST), (
            "Realtime Tick", "Moving", "Moving Status", "Present PWM", effort, "Present Velocity",
            "Present Position", "Velocity Trajectory", "Position Trajectory", "Present Input Voltage",
            "Present Temperature"))
        for reg in self.table:
            self._store(reg, reg.default)
        self.set("ID", dxl_id)
        self.position = float(TICKS_PER_TURN // 2)
        self.velocity = 0.0
        self.current = 0.0
        self.temperature = AMBIENT_C
        self.time = 0.0
        self.booted_at = 0.0
        self.latched = False
        self.watchdog_tripped = False
        self.last_instruction_at = 0.0
        self.staged: _Staged | None = None
        self.load_torque = 0.0
        self.obstacle: tuple[float, int] | None = None
        self._overload_time = 0.0
        self._traj_position = self.position
        self._traj_velocity = 0.0
        self._traj_accel = 0.0
        self._target = self.position
        self._time_based_limits: tuple[float, float] | None = None
        self._profile_type = PROFILE_STEP
        self._power_up()

    # ----- registers -----------------------------------------------------------------------

    def get(self, name: str) -> int:
        """The current value of register ``name`` (Present values as of the last ``advance``)."""
        if self._dirty:
            self._refresh_registers()
        return self._get(name)

    def _get_register(self, reg: Register) -> int:
        """Register ``reg``'s stored value."""
        return int.from_bytes(self.memory[reg.address : reg.end], "little", signed=reg.signed)

    def _get(self, name: str) -> int:
        """Register ``name`` as stored, without bringing the Present registers up to date."""
        try:
            unpack_from, address = self._layout[name]
        except KeyError:
            raise KeyError(f"{self.model} has no register named {name!r}") from None
        return unpack_from(self.memory, address)[0]

    def set(self, name: str, value: int) -> None:
        """Store ``value`` in register ``name`` with no checks or side effects (setup, tests)."""
        self._store(self.table[name], value)

    def _store(self, reg: Register, value: int) -> None:
        """Write ``value`` into ``reg``'s bytes (wrapped to its width, as memory would)."""
        value = int(value) & ((1 << (8 * reg.size)) - 1)
        self.memory[reg.address : reg.end] = value.to_bytes(reg.size, "little")

    @property
    def id(self) -> int:
        """The servo's ID register."""
        return self.memory[self._address["ID"]]

    @property
    def secondary_id(self) -> int:
        """The Secondary (Shadow) ID register (255 or above 252 means off)."""
        return self.memory[self._address["Secondary ID"]]

    @property
    def baud_rate(self) -> int | None:
        """The baud rate [bit/s] the Baud Rate register selects."""
        return BAUD_RATES.get(self.memory[self._address["Baud Rate"]])

    @property
    def status_return_level(self) -> int:
        """Status Return Level: 0 ping only, 1 ping and reads, 2 everything."""
        return self.memory[self._address["Status Return Level"]]

    @property
    def return_delay(self) -> float:
        """Return Delay Time in seconds."""
        return self.memory[self._address["Return Delay Time"]] * RETURN_DELAY_UNIT_S

    @property
    def torque_on(self) -> bool:
        """Whether Torque Enable is 1."""
        return self.memory[self._address["Torque Enable"]] == 1

    @property
    def hardware_error(self) -> int:
        """Hardware Error Status bits."""
        return self.memory[self._address["Hardware Error Status"]]

    @property
    def mode(self) -> int:
        """Operating Mode."""
        return self.memory[self._address["Operating Mode"]]

    def status_error(self, number: int) -> int:
        """A status packet's ERR byte: ``number`` plus the alert bit if a hardware error is set."""
        return number | (ALERT_BIT if self.hardware_error else 0)

    def available(self, now: float) -> bool:
        """Whether the servo is powered, connected and done booting at time ``now``."""
        return not self.faults.unplugged and now >= self.booted_at

    # ----- host access ---------------------------------------------------------------------

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """A host read: (error number, bytes); gaps inside the range read as zero, Indirect Data as its targets."""
        end = address + length
        if length <= 0 or end > self.table.size or self.table.covering(address) is None:
            return ErrorNumber.ACCESS, b""
        if self._dirty:
            self._refresh_registers()
        if not self._touches_indirect_data(address, end):
            return ErrorNumber.NONE, bytes(self.memory[address:end])
        return ErrorNumber.NONE, bytes(map(self.memory.__getitem__, self._targets(address, end)))

    def write(self, address: int, data: bytes, *, through_secondary: bool = False) -> int:
        """A host write: checked, then applied entirely or not at all; returns the error number.

        ``through_secondary``: the instruction reached this servo by its Secondary ID, through
        which the EEPROM area cannot be changed (Access Error, nothing applied).
        """
        error, items = self.check_write(address, data, through_secondary=through_secondary)
        if error == ErrorNumber.NONE:
            for reg, value in items:
                self._apply(reg, value)
        return error

    def _touches_indirect_data(self, address: int, end: int) -> bool:
        """Whether [address, end) covers any Indirect Data byte."""
        return self._indirect_data.find(1, address, end) >= 0

    def _mapped_address(self, address: int) -> int:
        """The byte an access to ``address`` reaches: an Indirect Data byte's mapped address, else itself."""
        pointer = self._pointer(address)
        return address if pointer is None else self._get_register(pointer)

    def _indirect_runs(self, address: int, end: int) -> list[tuple[int, int, int]]:
        """The Indirect Data bytes in [address, end) as runs (first, end, address of the first's Indirect Address)."""
        runs = []
        for bank in self.facts.indirect_banks:
            first, last = max(address, bank.data), min(end, bank.data + bank.count)
            if first < last:
                runs.append((first, last, bank.address + 2 * (first - bank.data)))
        return runs

    def _targets(self, address: int, end: int) -> list[int]:
        """The byte each address of [address, end) stands for: an Indirect Data byte's mapped address, else itself."""
        targets = list(range(address, end))
        for first, last, pointers in self._indirect_runs(address, end):
            targets[first - address : last - address] = struct.unpack_from(f"<{last - first}H", self.memory, pointers)
        return targets

    def _pointer(self, address: int) -> Register | None:
        """The Indirect Address register that maps ``address``, if it is an Indirect Data byte."""
        return self._pointers.get(address)

    def reply_sources(self, address: int, length: int) -> tuple[int, ...]:
        """Every memory address the status packet answering a read of [address, address + length) is made from.

        The REPLY_REGISTERS, then each byte read, or for an Indirect Data byte the Indirect
        Address that maps it and the byte it maps (as the memory stands now).
        """
        end = min(address + length, self.table.size)
        if not self._touches_indirect_data(address, end):
            return self._reply_addresses + tuple(range(address, end))
        sources = [*self._reply_addresses, *self._targets(address, end)]
        for first, last, pointers in self._indirect_runs(address, end):
            sources += range(pointers, pointers + 2 * (last - first))
        return tuple(sources)

    def reply_state(self, read: Callable[[bytearray], object], now: float) -> tuple[object, bool]:
        """What this servo's status packets are made from now, besides the bus and its faults: the memory
        ``read`` picks (Present registers refreshed first), and whether it is available."""
        if self._dirty:
            self._refresh_registers()
        return read(self.memory), self.available(now)

    def goal_write_footprint(self, address: int, length: int) -> tuple[int, ...] | None:
        """The addresses a host write of exactly one goal register can change: its bytes, Moving and Moving Status.

        Checked or refused, such a write changes no other byte of memory (the goal's planning is
        model state, seen only through Moving, Moving Status and the physics). None for any other
        write, and for a goal write that would switch torque on (Drive Mode bit 3), which changes more.
        """
        footprint = self._goal_footprints.get((address, length))
        if footprint is None or (not self.torque_on and not self.latched
                                 and self._get("Drive Mode") & TORQUE_ON_BY_GOAL_BIT):
            return None
        return footprint

    def _runs(self, address: int, data: bytes) -> list[tuple[int, bytes]]:
        """A write of ``data`` at ``address`` as runs of consecutive target bytes: (target address, bytes)."""
        runs: list[tuple[int, bytearray]] = []
        for offset, byte in enumerate(data):
            target = self._mapped_address(address + offset)
            if runs and runs[-1][0] + len(runs[-1][1]) == target:
                runs[-1][1].append(byte)
            else:
                runs.append((target, bytearray([byte])))
        return [(start, bytes(chunk)) for start, chunk in runs]

    def check_write(self, address: int, data: bytes, *,
                    through_secondary: bool = False) -> tuple[int, list[tuple[Register, int]]]:
        """Validate a host write; return (error number, the (register, value) pairs it sets)."""
        end = address + len(data)
        if data and end <= self.table.size and self._touches_indirect_data(address, end):
            checked: list[tuple[Register, int]] = []
            for start, chunk in self._runs(address, data):
                error, items = self._check_direct_write(start, chunk, through_secondary)
                if error != ErrorNumber.NONE:
                    return error, []
                checked += items
            return ErrorNumber.NONE, checked
        return self._check_direct_write(address, data, through_secondary)

    def _check_direct_write(self, address: int, data: bytes,
                            through_secondary: bool) -> tuple[int, list[tuple[Register, int]]]:
        """Validate a write of ``data`` at ``address`` taken literally (no Indirect Data mapping)."""
        error, registers = self._registers_written(address, address + len(data))
        if error != ErrorNumber.NONE:
            return error, []
        items = [(reg, reg.decode(data[reg.address - address : reg.end - address])) for reg in registers]
        for reg, _ in items:
            if not reg.writable or (reg.eeprom and (self.torque_on or through_secondary)):
                return ErrorNumber.ACCESS, []
        checked: list[tuple[Register, int]] = []
        for reg, value in items:
            if not reg.accepts(value):
                return ErrorNumber.DATA_RANGE, []
            if reg.name == "Bus Watchdog" and self.watchdog_tripped and value != 0:
                return ErrorNumber.DATA_RANGE, []
            if reg.name in GOAL_REGISTERS and self.watchdog_tripped:
                return ErrorNumber.DATA_RANGE, []
            limited = self._within_goal_limit(reg, value, items)
            if limited is None:
                return ErrorNumber.DATA_LIMIT, []
            checked.append((reg, limited))
        return ErrorNumber.NONE, checked

    def _registers_written(self, address: int, end: int) -> tuple[int, tuple[Register, ...]]:
        """The registers a literal write of [address, end) covers, each whole, in order; or the error if it cannot.

        Empty: Data Length Error; past the table or over a gap: Access Error; part of an item:
        Data Length Error. It depends on the table alone, so it is worked out once per range.
        """
        known = self._spans.get((address, end))
        if known is not None:
            return known
        registers: list[Register] = []
        cursor = address
        error = ErrorNumber.DATA_LENGTH if end == address else ErrorNumber.ACCESS if end > self.table.size else None
        while error is None and cursor < end:
            reg = self.table.covering(cursor)
            if reg is None:
                error = ErrorNumber.ACCESS
            elif reg.address != cursor or reg.end > end:
                error = ErrorNumber.DATA_LENGTH
            else:
                registers.append(reg)
                cursor = reg.end
        if len(self._spans) >= KNOWN_SPANS:
            self._spans.clear()
        found = self._spans[(address, end)] = (ErrorNumber.NONE if error is None else error, tuple(registers))
        return found

    def _within_goal_limit(self, reg: Register, value: int,
                           items: list[tuple[Register, int]]) -> int | None:
        """``value`` if within its configured limit, clamped under the clamp policy, else None."""
        name = reg.name
        if name == "Goal Position":
            if self._written_or_stored("Operating Mode", items) != OperatingMode.POSITION:
                return value
            low = self._written_or_stored("Min Position Limit", items)
            high = self._written_or_stored("Max Position Limit", items)
        elif name in GOAL_LIMITS:
            high = self._written_or_stored(GOAL_LIMITS[name], items)
            low = -high
        else:
            return value
        if low <= value <= high:
            return value
        return min(max(value, low), high) if self.goal_limit_policy == "clamp" else None

    def _written_or_stored(self, name: str, items: list[tuple[Register, int]]) -> int:
        """Register ``name``'s value in the write ``items`` being checked, else as stored."""
        for reg, value in items:
            if reg.name == name:
                return value
        return self._get(name)

    def _apply(self, reg: Register, value: int) -> None:
        """Store a checked host write and run its side effects."""
        name = reg.name
        old = self._get(name) if name in COMPARED_WITH_OLD else 0
        if name == "Torque Enable" and value == 1 and self.latched:
            return
        self._store(reg, value)
        if name == "Homing Offset":
            self._remap_to_current(old, self._reverse)
        elif name == "Drive Mode":
            self._remap_to_current(self._get("Homing Offset"), bool(old & REVERSE_BIT))
        elif name == "Torque Enable" and value != old:
            self._torque_changed(bool(value))
        elif name == "Operating Mode" and value != old:
            self._mode_changed()
        elif name == "Goal Position":
            self._new_position_goal(value)
        if name in GOAL_REGISTERS and not self.torque_on and not self.latched and (
            self._get("Drive Mode") & TORQUE_ON_BY_GOAL_BIT
        ):
            self._store(self.table["Torque Enable"], 1)
            self._torque_changed(True)
        elif name in GOAL_REGISTERS:
            self._refresh_motion_flags()
            return
        elif name == "Bus Watchdog" and value == 0:
            self.watchdog_tripped = False
        self._dirty = True

    # ----- instructions other than read/write ---------------------------------------------------

    def reg_write(self, address: int, data: bytes, *, through_secondary: bool = False) -> int:
        """Stage a write for Action; returns the error number of its check (EEPROM refused as in ``write``)."""
        error, _ = self.check_write(address, data, through_secondary=through_secondary)
        if error == ErrorNumber.NONE:
            self.staged = _Staged(address, bytes(data))
            self.set("Registered Instruction", 1)
        return error

    def action(self) -> int:
        """Run the staged write; Instruction Error if nothing is staged."""
        if self.staged is None:
            return ErrorNumber.INSTRUCTION
        staged, self.staged = self.staged, None
        self.set("Registered Instruction", 0)
        return self.write(staged.address, staged.data)

    def reboot(self, now: float) -> None:
        """Restart: RAM back to defaults, errors cleared, silent for ``boot_time`` seconds."""
        for reg in self.table:
            if not reg.eeprom:
                self._store(reg, reg.default)
        self.latched = False
        self.watchdog_tripped = False
        self.staged = None
        self.booted_at = now + self.boot_time
        self._power_up()

    def factory_reset(self, option: int, now: float) -> None:
        """Restore EEPROM defaults (keeping ID, or ID and baud rate, per ``option``), then reboot."""
        kept: dict[int, tuple[str, ...]] = {FactoryResetOption.KEEP_ID: ("ID",),
                                            FactoryResetOption.KEEP_ID_AND_BAUD: ("ID", "Baud Rate")}
        keep = kept.get(option, ())
        old_offset, old_reverse = self._get("Homing Offset"), self._reverse
        for reg in self.table:
            if reg.eeprom and reg.name not in keep:
                self._store(reg, reg.default)
        self._remap_to_current(old_offset, old_reverse)
        self.reboot(now)

    def clear_multi_turn(self) -> int:
        """Bring Present Position back within one turn; Result Fail while moving.

        The e-Manual says only that the count of turns is reset while the servo stands still;
        it is silent on Goal Position. Here Goal Position drops by the same whole turns, so a
        Clear never makes the servo move: not at once, and not when torque comes on later.
        """
        if self.get("Moving"):
            return ErrorNumber.RESULT_FAIL
        shift = self._wrap_to_one_turn()
        goal = self.table["Goal Position"]
        self._store(goal, min(max(self._get("Goal Position") + shift, goal.minimum), goal.maximum))
        self._refresh_registers()
        return ErrorNumber.NONE

    def note_instruction(self, now: float) -> None:
        """Record that an instruction reached this servo at ``now`` (feeds the Bus Watchdog).

        The latest one counts: a deferred write applied after a later read does not set the clock back.
        """
        if now > self.last_instruction_at:
            self.last_instruction_at = now

    def raise_hardware_error(self, bits: int) -> None:
        """Set Hardware Error Status ``bits``; those in the Shutdown mask turn torque off and latch."""
        self.set("Hardware Error Status", self.hardware_error | bits)
        if bits & self._get("Shutdown"):
            self.latched = True
            if self.torque_on:
                self.set("Torque Enable", 0)
                self._torque_changed(False)
        self._refresh_registers()

    # ----- state set-up (not reachable from the bus) ---------------------------------------------

    def set_shaft_position(self, ticks: float) -> None:
        """Power up with the shaft at ``ticks`` in its own unreversed frame, before Homing Offset.

        Present Position then reads ±ticks + Homing Offset brought within one turn, as after a
        power cycle (a reversed servo at shaft tick 2048 + x reads 2048 − x).
        """
        sign = -1.0 if self._reverse else 1.0
        self.position = sign * float(ticks) + self._get("Homing Offset")
        self._power_up()

    def move_by_hand(self, ticks: float) -> None:
        """Turn a limp servo to Present Position ``ticks``, as a person would; torque must be off."""
        if self.torque_on:
            raise RuntimeError(f"servo {self.id}: cannot move it by hand while torque is on")
        self.position = float(ticks)
        self._hold_here()
        self._refresh_registers()

    def turn_shaft_by_hand(self, ticks: float) -> None:
        """Turn a limp servo's shaft to ``ticks`` (its own unreversed frame, before Homing Offset), as a hand
        would; Present Position follows without wrapping (a limp servo counts turns, so it may read past
        4095 or below 0)."""
        if self.torque_on:
            raise RuntimeError(f"servo {self.id}: cannot move it by hand while torque is on")
        sign = -1.0 if self._reverse else 1.0
        self.position = sign * float(ticks) + self._get("Homing Offset")
        self._hold_here()
        self._refresh_registers()

    # ----- physics -------------------------------------------------------------------------------

    def advance(self, now: float) -> None:
        """Integrate the model from its last time up to ``now`` [s] of simulated time."""
        remaining = now - self.time
        if remaining <= 0.0:
            return
        if self._idle():
            self._rest(remaining)
            remaining = 0.0
        steps = math.ceil(remaining / MAX_SUBSTEP_S - 1e-9)
        dt = remaining / steps if steps else 0.0
        for _ in range(steps):
            self._substep(dt)
            self.time += dt
        self.time = now
        self._check_watchdog(now)
        self._check_supply()
        self._dirty = True

    def _idle(self) -> bool:
        """Whether nothing but holding and cooling can happen: limp, or settled under a load it can hold."""
        if not self.torque_on or self.mode not in MOTION_MODES:
            return True
        if self._overloaded():
            return False
        at_rest = self._traj_velocity == 0.0 and self.position == self._traj_position
        if self.mode == OperatingMode.VELOCITY:
            return at_rest and (self.watchdog_tripped or self._get("Goal Velocity") == 0)
        return at_rest and self._traj_position == self._target

    def _rest(self, dt: float) -> None:
        """Advance an idle servo by ``dt`` at once: no motion, the holding current, heating or cooling toward it."""
        if not self.torque_on:
            self._hold_here()
        self.velocity = 0.0
        self.current = self._holding_current()
        self._traj_accel = 0.0
        self._update_overload(dt)
        settled = AMBIENT_C + HEATING_C_PER_A2 * self.current**2
        self.temperature = settled + (self.temperature - settled) * math.exp(-dt / THERMAL_TAU_S)

    def _substep(self, dt: float) -> None:
        """One integration step of motion, current, overload and temperature."""
        previous = self.position
        if self.torque_on and self.mode in POSITION_MODES:
            self._step_profile(dt)
        elif self.torque_on and self.mode == OperatingMode.VELOCITY:
            self._step_velocity_profile(dt)
        else:
            self._hold_here()
        if self.torque_on and not self.faults.stall and not self._overloaded() and self.mode in MOTION_MODES:
            error = self._traj_position - self.position
            if abs(error) > SETTLED_TICKS or self._traj_velocity:
                self.position += error * (1.0 - math.exp(-dt / TRACKING_TAU_S))
            else:
                self.position = self._traj_position
            self._stop_at_obstacle()
        self.velocity = (self.position - previous) / dt
        self._update_current()
        self._update_overload(dt)
        self._update_temperature(dt)

    def _velocity_limit(self) -> float:
        """Velocity Limit in ticks/s (0 is taken as the model's maximum)."""
        limit = self._get("Velocity Limit") or self.table["Velocity Limit"].maximum
        return limit * TICKS_PER_S_PER_VELOCITY_UNIT

    def _profile_limits(self) -> tuple[float, float]:
        """The profile's (max speed [ticks/s], max acceleration [ticks/s²]); inf = unlimited."""
        vlimit = self._velocity_limit()
        if self._time_based_limits is not None:
            vmax, amax = self._time_based_limits
            return min(vmax, vlimit), amax
        pv, pa = self._get("Profile Velocity"), self._get("Profile Acceleration")
        vmax = pv * TICKS_PER_S_PER_VELOCITY_UNIT if pv else vlimit
        amax = pa * TICKS_PER_S2_PER_ACCEL_UNIT if pa else math.inf
        return min(vmax, vlimit), amax

    def _step_profile(self, dt: float) -> None:
        """Advance the position trajectory toward the target under the profile's limits."""
        vmax, amax = self._profile_limits()
        error = self._target - self._traj_position
        old_velocity = self._traj_velocity
        if error == 0.0 and old_velocity == 0.0:
            self._traj_accel = 0.0
            return
        direction = math.copysign(1.0, error)
        if math.isinf(amax):
            desired = direction * min(vmax, abs(error) / dt)
            velocity = desired
        else:
            desired = direction * min(vmax, math.sqrt(2.0 * amax * abs(error)))
            change = max(-amax * dt, min(amax * dt, desired - old_velocity))
            velocity = old_velocity + change
        step = velocity * dt
        if abs(step) >= abs(error) and (step == 0.0 or math.copysign(1.0, step) == direction):
            self._traj_position = self._target
            velocity = 0.0
        else:
            self._traj_position += step
        self._traj_accel = (velocity - old_velocity) / dt
        self._traj_velocity = velocity

    def _step_velocity_profile(self, dt: float) -> None:
        """Advance the velocity trajectory toward Goal Velocity under Profile Acceleration."""
        vlimit = self._velocity_limit()
        goal = 0.0 if self.watchdog_tripped else self._get("Goal Velocity") * TICKS_PER_S_PER_VELOCITY_UNIT
        goal = max(-vlimit, min(vlimit, goal))
        pa = self._get("Profile Acceleration")
        old = self._traj_velocity
        if pa:
            limit = pa * TICKS_PER_S2_PER_ACCEL_UNIT * dt
            self._traj_velocity = old + max(-limit, min(limit, goal - old))
        else:
            self._traj_velocity = goal
        self._traj_accel = (self._traj_velocity - old) / dt
        self._traj_position += self._traj_velocity * dt

    def _holding_current(self) -> float:
        """The current [A] that holds ``load_torque`` (0 with torque off)."""
        return -self.load_torque / self.facts.torque_per_amp if self.torque_on else 0.0

    def _overloaded(self) -> bool:
        """Whether the load needs more current than the limit gives: the shaft cannot hold it."""
        return abs(self._holding_current()) > self._current_limit()

    def _pressing_obstacle(self, error: float) -> bool:
        """Whether the shaft stands at ``obstacle`` with the trajectory beyond it."""
        if self.obstacle is None:
            return False
        tick, direction = self.obstacle
        return self.position == tick and error * direction > SETTLED_TICKS

    def _stop_at_obstacle(self) -> None:
        """Keep the shaft from moving past ``obstacle`` in its direction."""
        if self.obstacle is not None:
            tick, direction = self.obstacle
            if (self.position - tick) * direction > 0.0:
                self.position = tick

    def _update_current(self) -> None:
        """Motor current from following error, acceleration, friction and load, within the limit."""
        if not self.torque_on:
            self.current = 0.0
            return
        error = self._traj_position - self.position
        current = CURRENT_PER_TICK_A * error + CURRENT_PER_ACCEL_A * self._traj_accel + self._holding_current()
        if self._pressing_obstacle(error):  # the controller's integral winds up against it
            current = math.copysign(math.inf, error)
        if abs(self.velocity) > SETTLED_TICKS:
            current += math.copysign(FRICTION_A, self.velocity)
        limit = self._current_limit()
        self.current = max(-limit, min(limit, current))

    def _current_limit(self) -> float:
        """The current limit [A]: Current Limit where the model has one, else its stall current."""
        if self.has_current_register:
            return self._get("Current Limit") * self._amps_per_unit
        return self.facts.stall_current_a

    def _update_overload(self, dt: float) -> None:
        """Latch Overload after sustained current near the limit."""
        if self.current and abs(self.current) >= OVERLOAD_FRACTION * self._current_limit() > 0.0:
            self._overload_time += dt
            if self._overload_time >= OVERLOAD_TIME_S:
                self._overload_time = 0.0
                self.raise_hardware_error(HardwareError.OVERLOAD)
        else:
            self._overload_time = 0.0

    def _update_temperature(self, dt: float) -> None:
        """First-order heating by I² toward ambient; latch Overheating above the limit."""
        rise = HEATING_C_PER_A2 * self.current**2 - (self.temperature - AMBIENT_C)
        self.temperature += rise * dt / THERMAL_TAU_S
        if self.temperature > self._get("Temperature Limit") and not (
            self.hardware_error & HardwareError.OVERHEATING
        ):
            self.raise_hardware_error(HardwareError.OVERHEATING)

    @property
    def supply_voltage(self) -> float:
        """The input voltage [V] now: nominal, or what a ``voltage`` fault set."""
        if self.faults.voltage is not None:
            return self.faults.voltage
        return self.facts.nominal_supply_v

    def _check_supply(self) -> None:
        """Latch Input Voltage error when the supply is outside the voltage limits."""
        decivolts = round(self.supply_voltage / VOLTS_PER_UNIT)
        outside = not self._get("Min Voltage Limit") <= decivolts <= self._get("Max Voltage Limit")
        if outside and not self.hardware_error & HardwareError.INPUT_VOLTAGE:
            self.raise_hardware_error(HardwareError.INPUT_VOLTAGE)

    def _check_watchdog(self, now: float) -> None:
        """Trip the Bus Watchdog when the host has been silent too long with torque on."""
        if not self.torque_on or self.watchdog_tripped:
            return
        period = self._get("Bus Watchdog")
        if period <= 0:
            return
        if now - self.last_instruction_at > period * BUS_WATCHDOG_UNIT_S:
            self.watchdog_tripped = True
            self.set("Bus Watchdog", BUS_WATCHDOG_TRIPPED)
            self._target = self._traj_position
            self._traj_velocity = 0.0
            self.set("Goal Velocity", 0)

    # ----- helpers -------------------------------------------------------------------------------

    @property
    def _reverse(self) -> bool:
        """Whether Drive Mode's reverse bit is set."""
        return bool(self._get("Drive Mode") & REVERSE_BIT)

    def _remap_to_current(self, old_offset: int, old_reverse: bool) -> None:
        """Recompute Present Position after Homing Offset or the reverse bit changed.

        present = ±shaft + Homing Offset, with − when Drive Mode's reverse bit is set.
        """
        shaft = (-1.0 if old_reverse else 1.0) * (self.position - old_offset)
        self.position = (-1.0 if self._reverse else 1.0) * shaft + self._get("Homing Offset")
        self._hold_here()

    def _wrap_to_one_turn(self) -> int:
        """Present Position back within one turn, keeping Homing Offset; returns the shift [ticks], whole turns."""
        offset = self._get("Homing Offset")
        turns = math.floor((self.position - offset) / TICKS_PER_TURN)
        shift = -turns * TICKS_PER_TURN
        self.position += shift
        self._traj_position += shift
        self._target += shift
        return shift

    def _hold_here(self) -> None:
        """Make the trajectory stand at the shaft's position with no motion."""
        self._traj_position = self.position
        self._traj_velocity = 0.0
        self._traj_accel = 0.0
        self._target = self.position
        self._time_based_limits = None

    def _power_up(self) -> None:
        """What power-on and reboot do: one-turn position, Goal = Present, goal limits, watchdog."""
        self._wrap_to_one_turn()
        self._hold_here()
        self.set("Goal Position", round(self.position))
        self.set("Goal PWM", self._get("PWM Limit"))
        if self.has_current_register:
            self.set("Goal Current", self._get("Current Limit"))
        self.last_instruction_at = self.booted_at
        self._refresh_registers()

    def _torque_changed(self, on: bool) -> None:
        """Torque switched: on drives toward Goal Position; off leaves the shaft limp."""
        self._hold_here()
        if on:
            if self.mode == OperatingMode.POSITION:
                self._wrap_to_one_turn()
                self._hold_here()
            self._overload_time = 0.0
            self._new_position_goal(self._get("Goal Position"))

    def _mode_changed(self) -> None:
        """Operating Mode switched: profile zeroed, goals reset, one-turn position if Position."""
        self.set("Profile Velocity", 0)
        self.set("Profile Acceleration", 0)
        self.set("Goal PWM", self._get("PWM Limit"))
        if self.has_current_register:
            self.set("Goal Current", self._get("Current Limit"))
        if self.mode == OperatingMode.POSITION:
            self._wrap_to_one_turn()
        self._hold_here()

    def _new_position_goal(self, goal: int) -> None:
        """Plan toward a new Goal Position (time-based profiles size their limits now)."""
        self._target = float(goal)
        self._time_based_limits = None
        distance = abs(self._target - self._traj_position)
        if self._time_based:
            self._time_based_limits = self._time_based_limits_for(distance)
            finite = math.isfinite(self._time_based_limits[1])
            self._profile_type = PROFILE_TRAPEZOIDAL if finite else PROFILE_RECTANGULAR
            return
        pv, pa = self._get("Profile Velocity"), self._get("Profile Acceleration")
        if not pv:
            self._profile_type = PROFILE_STEP
        elif not pa:
            self._profile_type = PROFILE_RECTANGULAR
        else:
            vmax, amax = self._profile_limits()
            self._profile_type = PROFILE_TRIANGULAR if distance < vmax**2 / amax else PROFILE_TRAPEZOIDAL

    @property
    def _time_based(self) -> bool:
        """Whether Drive Mode selects the time-based profile."""
        return bool(self._get("Drive Mode") & TIME_BASED_BIT)

    def _time_based_limits_for(self, distance: float) -> tuple[float, float]:
        """Max speed and acceleration that cover ``distance`` ticks in the time-based profile's time."""
        total = self._get("Profile Velocity") * MS
        accel_time = min(self._get("Profile Acceleration") * MS, total / 2.0)
        if total <= 0.0:
            return self._velocity_limit(), math.inf
        if accel_time <= 0.0:
            return distance / total, math.inf
        vmax = distance / (total - accel_time)
        return vmax, vmax / accel_time

    def refresh(self) -> None:
        """Bring the Present registers up to date with the model, if they lag it (before a read)."""
        if self._dirty:
            self._refresh_registers()

    def _motion_flags(self, velocity_units: int) -> tuple[int, int]:
        """Moving and Moving Status from the profile's state (both 0 with torque off)."""
        if not self.torque_on:
            return 0, 0
        profiling = self._traj_position != self._target or self._traj_velocity != 0.0
        moving = profiling or abs(velocity_units) > self._get("Moving Threshold")
        status = self._profile_type << MOVING_STATUS_PROFILE_SHIFT
        if profiling:
            status |= MOVING_STATUS_PROFILE_ONGOING
        if abs(self._target - self.position) <= IN_POSITION_TICKS:
            status |= MOVING_STATUS_IN_POSITION
        if abs(self._traj_position - self.position) > FOLLOWING_ERROR_TICKS:
            status |= MOVING_STATUS_FOLLOWING_ERROR
        return int(moving), status

    def _refresh_motion_flags(self) -> None:
        """Rewrite Moving and Moving Status alone: what a new goal changes in the Present block before physics."""
        if self._dirty:  # the whole block is rewritten before the next read anyway
            return
        velocity_units = round(self.velocity / TICKS_PER_S_PER_VELOCITY_UNIT)
        self.memory[self._address["Moving"]], self.memory[self._address["Moving Status"]] = (
            self._motion_flags(velocity_units))

    def _refresh_registers(self) -> None:
        """Write the model's state into the Present/Trajectory/status registers (the Present block)."""
        self._dirty = False
        limit = self._current_limit()
        if self.has_current_register:
            current_units = round(self.current / self._amps_per_unit)
        else:
            current_units = round(self.current / limit * LOAD_FULL_SCALE)
        velocity_units = round(self.velocity / TICKS_PER_S_PER_VELOCITY_UNIT)
        moving, status = self._motion_flags(velocity_units)
        self._present.pack_into(self.memory, (
            round(self.time / MS) % REALTIME_TICK_WRAP,
            moving,
            status,
            round(self.current / limit * PWM_FULL_SCALE),
            current_units,
            velocity_units,
            round(self.position),
            round(self._traj_velocity / TICKS_PER_S_PER_VELOCITY_UNIT),
            round(self._traj_position),
            round(self.supply_voltage / VOLTS_PER_UNIT),
            round(self.temperature),
        ))

    @property
    def _amps_per_unit(self) -> float:
        """Amps per current unit of a model with current sensing."""
        amps = self.facts.amps_per_current_unit
        if amps is None:
            raise ValueError(f"{self.model} has no current sensing")
        return amps
