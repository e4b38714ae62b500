"""DynamixelBus: the ServoBus over dynamixel-sdk, the only code that commands real (or simulated) servos.

One read cycle is one fast sync read from every servo that answered last time (where the
firmware lacks fast sync read, a plain sync read) of the cycle's registers mapped onto Indirect
Data (``armd.hal.indirect``: torque, hardware error and feedback, 17 bytes), or, where the
servos cannot all be mapped alike (mixed models) or ``indirect=False``, of the contiguous
Present block (Moving .. Present Temperature, 25 bytes). If the combined reply fails, it falls
back to a plain sync read and then to per-servo reads, so a failing servo is named and the
others still return values. A servo that failed is read on its own (one try per cycle) until it
answers again.

Hardware errors: the indirect block carries Hardware Error Status and Torque Enable. The direct
Present block does not contain Hardware Error Status (70), but every status packet's error byte
carries the alert bit, and this HAL keeps it per servo (the SDK's group read drops it). So a
hardware error is seen in the very cycle it appears; on the direct path, Torque Enable and
Hardware Error Status (one sync read of 64..70) are then read in the same cycle, and also every
``status_every`` cycles as a check.

Late replies: a reply that arrives after its timeout is drained when it follows at once; one
later still can be taken for the same servo's reply to a later request of the same length
(Protocol 2.0 has no sequence numbers), whose data is then as old as the reply was late. Real
servos are not late by more than the timeout's margin once Return Delay Time and the USB latency
timer are counted, which they are.

Safety (see ``armd.hal.limits`` and ``armd.hal.servo_setup``): every goal is clamped here; configure()
never toggles torque; torque-on first sets Goal Position = Present Position and refuses a joint
the servo would not be allowed to hold.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from armd.dynamixel.blocks import CONFIG_FIRST, CONFIG_LAST, RegisterBlock, block_span, register_value
from armd.dynamixel.control_table import (
    RETURN_DELAY_UNIT_S,
    TICKS_PER_TURN,
    OperatingMode,
    Register,
    model_name,
)
from armd.dynamixel.models import model_facts
from armd.dynamixel.units import (
    VOLTS_PER_UNIT,
    has_current_sensing,
    joint_to_ticks,
    ticks_to_joint,
    units_to_current,
    units_to_joint_velocity,
    units_to_load,
)
from armd.errors import BusError
from armd.hal.bus_errors import (
    BusFault,
    HardwareAlert,
    ServoTimeout,
    StartupCheckError,
    describe_hardware_error,
    is_alert,
)
from armd.hal.indirect import IndirectState, indirect_state
from armd.hal.interface import BusState, ConfigureReport, ScanEntry, ServoReading
from armd.hal.limits import clamp_goals, clamp_scalar
from armd.hal.scan import scan_link
from armd.hal.sdk import MS_PER_S, SLOW_LATENCY_MS, SdkLink, SlotResult, Timing, latency_advice, usb_latency_ms
from armd.hal.servo_setup import EEPROM_ORDER, GRIPPER, PRIMARY, SHADOW, ServoPlan, build_plans
from armd.spec import ArmSpec

STATE_FIRST, STATE_LAST = "Moving", "Present Temperature"
"""The contiguous Present block read every cycle."""
STATUS_FIRST, STATUS_LAST = "Torque Enable", "Hardware Error Status"
"""The block holding torque and hardware error state (not contiguous with the Present block)."""
DEFAULT_STATUS_EVERY = 10
"""Read Torque Enable / Hardware Error Status at least every this many cycles."""
SHADOW_DISAGREEMENT_RAD = math.radians(5.0)
"""A shadow further than this from its primary is reported (the pair is fighting or slipped)."""
STATUS_RETURN_ALL = 2
"""Status Return Level at which a servo answers every instruction."""
REBOOT_TIMEOUT_S = 2.0
REBOOT_POLL_S = 0.02


class TorqueRefusedError(BusError):
    """Torque-on refused, nothing changed: a servo is missing, or a joint is where it may not be held."""


@dataclass
class _Known:
    """What the HAL last learned about one servo."""

    ticks: int | None = None
    torque: bool = False
    hardware_error: int = 0
    drive_mode: int | None = None
    min_limit: int | None = None
    max_limit: int | None = None
    mode: int | None = None
    return_delay: int | None = None


class DynamixelBus:
    """ServoBus over dynamixel-sdk for the servos of ``spec`` (port/baud default to ``spec.bus``).

    Thread-safe: every method takes the link's lock. Use as a context manager or open()/close().
    """

    def __init__(
        self,
        spec: ArmSpec,
        port: str | None = None,
        baudrate: int | None = None,
        *,
        timing: Timing | None = None,
        status_every: int = DEFAULT_STATUS_EVERY,
        indirect: bool = True,
    ) -> None:
        self.spec = spec
        self.plans = build_plans(spec)
        self.by_id = {p.id: p for p in self.plans}
        self.port_name = port or spec.bus.port
        self.baudrate = baudrate or spec.bus.baudrate
        self.link = SdkLink(self.port_name, self.baudrate, timing)
        self.status_every = max(1, status_every)
        self.warnings: list[str] = []
        self.fast_read = False
        self._primaries = [p for p in self.plans if p.role == PRIMARY]
        self._gripper = next((p for p in self.plans if p.role == GRIPPER), None)
        self._known = {p.id: _Known() for p in self.plans}
        self._suspects: set[int] = set()
        self._deferred: set[int] = set()
        self._cycle = 0
        self._seen_reconnects = 0
        table = self.plans[0].table
        self._state_span = block_span(table, STATE_FIRST, STATE_LAST)
        self._status_span = block_span(table, STATUS_FIRST, STATUS_LAST)
        self._config_span = block_span(table, CONFIG_FIRST, CONFIG_LAST)
        self._check_common_layout()
        self._decoders = {p.id: RegisterBlock(p.table, *self._state_span, _state_registers(p)) for p in self.plans}
        self._indirect = _common_indirect_states(self.plans) if indirect else None
        """Each servo's Indirect Data mapping, or None: the direct Present block is read."""

    # ----- lifecycle --------------------------------------------------------------------------

    def __enter__(self) -> DynamixelBus:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Open the port exclusively, check every servo's model, learn firmware, limits and positions."""
        latency = usb_latency_ms(self.port_name)
        if latency is not None:
            self.link.use_latency(latency / MS_PER_S)
            if latency > SLOW_LATENCY_MS:
                self.warnings.append(latency_advice(self.port_name, latency))
        self.link.open()
        try:
            with self.link.patient():
                self._startup_check()
                self._ask_for_replies()
                self._learn_servo_state()
                self._map_indirect([p.id for p in self.plans])
            self.read_state()
        except BaseException:
            self.link.close()
            raise

    def close(self) -> None:
        """Release the port; torque is left as it is."""
        self.link.close()

    # ----- reading ----------------------------------------------------------------------------

    @property
    def uses_indirect(self) -> bool:
        """Whether the cycle reads its registers through Indirect Data."""
        return self._indirect is not None

    def read_state(self) -> BusState:
        """Every servo's feedback; failed servos are marked, the others' values are still returned."""
        with self.link.lock:
            self._cycle += 1
            ids = [p.id for p in self.plans]
            if self._indirect is not None:
                first = self._indirect[ids[0]]
                slots = self._group_read(first.address, first.size, ids)
                values = self._decode_indirect(slots)
            else:
                slots = self._group_read(*self._state_span, ids)
                values = {i: self._decoders[i].decode(s.data) for i, s in slots.items() if s.data is not None and s.ok}
            alert = any(is_alert(s.error) for s in slots.values())
            reopened = self.link.reconnects != self._seen_reconnects
            self._seen_reconnects = self.link.reconnects
            without_status = [i for i, v in values.items() if "Torque Enable" not in v]
            if alert or reopened or self._cycle % self.status_every == 0:
                self._refresh_status(without_status)
            stamp = time.monotonic()
            readings = {p.id: self._reading(p, slots[p.id], values.get(p.id)) for p in self.plans}
        return self._assemble(readings, stamp)

    def _decode_indirect(self, slots: dict[int, SlotResult]) -> dict[int, dict[str, int]]:
        """Decoded indirect slots; a servo whose mapping was lost is mapped again and read directly."""
        values: dict[int, dict[str, int]] = {}
        if self._indirect is None:
            return values
        for dxl_id, slot in slots.items():
            if slot.data is None or not slot.ok:
                continue
            decoded = self._indirect[dxl_id].decode(slot.data)
            if decoded is not None:
                values[dxl_id] = decoded
                continue
            try:
                self._map_indirect([dxl_id])
                reply = self.link.read(dxl_id, *self._state_span, "reading its Present block")
            except BusFault as fault:
                slots[dxl_id] = SlotResult(None, 0, fault)
                continue
            slots[dxl_id] = SlotResult(reply.data, reply.error)
            values[dxl_id] = self._decoders[dxl_id].decode(reply.data)
        return values

    def _map_indirect(self, ids: list[int]) -> None:
        """Point Indirect Address 1.. of ``ids`` at the cycle's registers (RAM: safe with torque on)."""
        if self._indirect is None:
            return
        for dxl_id in ids:
            state = self._indirect[dxl_id]
            self.link.write(dxl_id, state.first_address, state.mapping(), "mapping its Indirect Addresses")

    def _group_read(self, address: int, size: int, ids: list[int]) -> dict[int, SlotResult]:
        """Values of ``ids`` at ``address`` by the cheapest path that works (see module docstring)."""
        group = [i for i in ids if i not in self._suspects]
        slots: dict[int, SlotResult] = {}
        if group and self.fast_read:
            slots = self.link.sync_read(address, size, group, fast=True)
            if not all(s.ok for s in slots.values()):
                slots = {}
        if group and not slots:
            slots = {i: s for i, s in self.link.sync_read(address, size, group, fast=False).items() if s.ok}
        for dxl_id in ids:
            if dxl_id in slots:
                continue
            retries = 0 if dxl_id in self._suspects else None
            try:
                reply = self.link.read(dxl_id, address, size, f"reading {size} bytes at {address}", retries)
                slots[dxl_id] = SlotResult(reply.data, reply.error)
            except BusFault as fault:
                slots[dxl_id] = SlotResult(None, 0, fault)
        for dxl_id, slot in slots.items():
            (self._suspects.discard if slot.ok else self._suspects.add)(dxl_id)
        return slots

    def _refresh_status(self, ids: list[int]) -> None:
        """Read Torque Enable and Hardware Error Status of ``ids`` (a sync read of 64..70)."""
        if not ids:
            return
        address, size = self._status_span
        slots = self.link.sync_read(address, size, ids, fast=self.fast_read)
        for dxl_id in ids:
            slot = slots.get(dxl_id)
            data = slot.data if slot is not None and slot.ok else None
            if data is None:
                try:
                    data = self.link.read(dxl_id, address, size, "reading torque and hardware error status").data
                except BusFault:
                    continue
            table = self.by_id[dxl_id].table
            known = self._known[dxl_id]
            known.torque = bool(register_value(table, "Torque Enable", data, address))
            known.hardware_error = register_value(table, "Hardware Error Status", data, address)

    def _reading(self, plan: ServoPlan, slot: SlotResult, values: dict[str, int] | None) -> ServoReading:
        """One servo's SI feedback from its decoded slot (``values``; None when it failed)."""
        known = self._known[plan.id]
        if values is None or slot.fault is not None:
            return ServoReading(id=plan.id, joint=plan.joint, ok=False, torque=known.torque,
                                hardware_error=known.hardware_error, error=str(slot.fault),
                                silent=isinstance(slot.fault, ServoTimeout))
        if "Torque Enable" in values:
            known.torque = bool(values["Torque Enable"])
            known.hardware_error = values["Hardware Error Status"]
        ticks = values["Present Position"]
        mode = plan.mode if known.mode is None else known.mode
        if mode == OperatingMode.POSITION:  # limp servos count turns; Position mode holds within one
            ticks %= TICKS_PER_TURN
        known.ticks = ticks
        current = load = None
        if has_current_sensing(plan.spec.model):
            current = units_to_current(values["Present Current"], plan.spec.model)
        else:
            load = units_to_load(values["Present Load"])
        if not is_alert(slot.error):
            known.hardware_error = 0
        hardware_error = known.hardware_error
        message = None
        if is_alert(slot.error):
            words = describe_hardware_error(hardware_error)
            message = f"servo {plan.id} ({plan.joint}) reports a hardware error: {words}"
        return ServoReading(
            id=plan.id,
            joint=plan.joint,
            ok=True,
            position=ticks_to_joint(ticks, plan.read_spec),
            velocity=units_to_joint_velocity(values["Present Velocity"], plan.read_spec),
            current=current,
            load=load,
            temperature=float(values["Present Temperature"]),
            voltage=values["Present Input Voltage"] * VOLTS_PER_UNIT,
            hardware_error=hardware_error,
            moving=bool(values["Moving"]),
            torque=known.torque,
            error=message,
        )

    def _assemble(self, readings: dict[int, ServoReading], stamp: float) -> BusState:
        """Per-joint arrays from the primaries, shadow disagreement marked, the gripper angle."""
        positions = np.full(self.spec.dof, np.nan)
        velocities = np.full(self.spec.dof, np.nan)
        for plan in self._primaries:
            reading = readings[plan.id]
            if reading.ok:
                positions[plan.index] = reading.position
                velocities[plan.index] = reading.velocity
        for plan in self.plans:
            reading = readings[plan.id]
            if plan.role != SHADOW or not reading.ok or reading.error:
                continue
            gap = reading.position - positions[plan.index]
            if abs(gap) > SHADOW_DISAGREEMENT_RAD:
                readings[plan.id] = _with_error(
                    reading, f"shadow servo {plan.id} disagrees with its primary on {plan.joint} by "
                    f"{math.degrees(gap):+.1f} deg"
                )
        gripper = None
        if self._gripper is not None and readings[self._gripper.id].ok:
            gripper = readings[self._gripper.id].position
        return BusState(positions, velocities, tuple(readings[p.id] for p in self.plans), gripper, stamp)

    # ----- commanding -------------------------------------------------------------------------

    def write_positions(self, q: np.ndarray) -> np.ndarray:
        """Clamp goals ``q`` [rad] (dof,) and send them to the primaries in one sync write; returns them."""
        with self.link.lock:
            present = np.array([self._present_joint(p) for p in self._primaries])
            goals = clamp_goals(q, self.spec.lower, self.spec.upper, present, self.spec.joint_names)
            items = {p.id: self._goal_bytes(p, float(goal)) for p, goal in zip(self._primaries, goals, strict=True)}
            self.link.sync_write(self._goal_register().address, self._goal_register().size, items)
        return goals

    def write_gripper(self, angle: float) -> float:
        """Clamp the gripper goal [rad] to its open..closed span and send it; returns what was sent."""
        if self._gripper is None:
            raise BusError(f"{self.spec.name} has no gripper")
        plan = self._gripper
        with self.link.lock:
            goal = clamp_scalar(angle, plan.lower, plan.upper, self._present_joint(plan), "the gripper")
            self.link.sync_write(self._goal_register().address, self._goal_register().size,
                                 {plan.id: self._goal_bytes(plan, goal)})
        return goal

    def _present_joint(self, plan: ServoPlan) -> float:
        """The last measured joint angle of ``plan``'s servo (NaN if it never answered)."""
        ticks = self._known[plan.id].ticks
        return math.nan if ticks is None else ticks_to_joint(ticks, plan.read_spec)

    def _goal_bytes(self, plan: ServoPlan, goal: float) -> bytes:
        """Goal Position bytes for an already clamped joint goal, clipped again in ticks (belt and braces)."""
        ticks = joint_to_ticks(goal, plan.spec)
        present = self._known[plan.id].ticks
        low = plan.min_tick if present is None else min(plan.min_tick, present)
        high = plan.max_tick if present is None else max(plan.max_tick, present)
        return plan.table["Goal Position"].encode(min(max(ticks, low), high))

    def _goal_register(self) -> Register:
        """Goal Position (same address on every supported model)."""
        return self.plans[0].table["Goal Position"]

    def torque(self, on: bool, ids: list[int] | None = None) -> None:
        """Torque on (goal = present first, refused if a joint cannot be held) or off (then deferred config),
        of every servo or only of ``ids`` (the others are left as they are)."""
        plans = list(self.plans) if ids is None else [p for p in self.plans if p.id in ids]
        with self.link.lock:
            if on:
                self._torque_on(plans)
            else:
                self._torque_off(plans)

    def _torque_off(self, plans: list[ServoPlan]) -> None:
        """Torque off on ``plans``' servos (all are tried), then apply configuration deferred while holding."""
        failures = []
        for plan in plans:
            try:
                self._write(plan, "Torque Enable", 0)
                self._known[plan.id].torque = False
            except BusFault as fault:
                failures.append(str(fault))
        if failures:
            raise BusError("torque off failed: " + "; ".join(failures))
        if self._deferred:
            try:
                self.configure()
            except BusError as exc:
                raise BusError(f"torque is off, but applying the deferred configuration failed: {exc}") from exc

    def _torque_on(self, plans: list[ServoPlan]) -> None:
        """Refuse unless each of ``plans``' servos answers, none is faulted or fighting and all can be held;
        then goal = present on every limp one (shadows first, by their own id) and torque on. Servos
        already holding are left alone (re-setting their goal would let a loaded joint sag)."""
        chosen = {p.id for p in plans}
        servos = [r for r in self.read_state().servos if r.id in chosen]
        missing = [f"{r.joint} (servo {r.id}): {r.error}" for r in servos if not r.ok]
        if missing:
            raise TorqueRefusedError("torque not enabled, some servos did not answer: " + "; ".join(missing))
        faulted = [r for r in servos if r.hardware_error]
        if faulted:
            words = "; ".join(f"servo {r.id} ({r.joint}): {describe_hardware_error(r.hardware_error)}" for r in faulted)
            raise HardwareAlert(
                faulted[0].id, f"torque not enabled, hardware error latched (reboot to clear): {words}",
                faulted[0].hardware_error,
            )
        fighting = [r.error for r in servos if self.by_id[r.id].role == SHADOW and r.error]
        if fighting:
            raise TorqueRefusedError("torque not enabled, the pair would fight: " + "; ".join(fighting))
        self._refresh_status([p.id for p in plans])
        limp = [p for p in plans if not self._known[p.id].torque]  # holding servos keep their goal
        self._check_holdable(limp)
        order = [p for p in limp if p.role == SHADOW] + [p for p in limp if p.role != SHADOW]
        for plan in order:
            ticks = self._known[plan.id].ticks
            if ticks is None:
                raise TorqueRefusedError(f"torque not enabled: servo {plan.id} ({plan.joint}) has no known position")
            self._write(plan, "Goal Position", ticks)
        for plan in reversed(order):
            if is_alert(self._write(plan, "Torque Enable", 1)):
                raise HardwareAlert(plan.id, f"servo {plan.id} ({plan.joint}) raised a hardware error as torque "
                                    "came on; it will not hold until rebooted")
            self._known[plan.id].torque = True

    def _check_holdable(self, plans: list[ServoPlan]) -> None:
        """Refuse torque-on when a servo stands outside the Position Limits it enforces: goal =
        present would be refused there, and the servo would run to its stale goal instead."""
        outside = []
        for plan in plans:
            known = self._known[plan.id]
            low, high, ticks = known.min_limit, known.max_limit, known.ticks
            if known.mode != OperatingMode.POSITION or low is None or high is None or ticks is None:
                continue
            if not low <= ticks <= high:
                angle = ticks_to_joint(ticks, plan.read_spec)
                outside.append(
                    f"{plan.joint} (servo {plan.id}) is at {math.degrees(angle):+.1f} deg, outside its range "
                    f"{math.degrees(plan.lower):+.1f}..{math.degrees(plan.upper):+.1f} deg"
                )
        if outside:
            raise TorqueRefusedError(
                "torque not enabled: " + "; ".join(outside) + ". Move it back into range by hand first."
            )

    def reboot(self, ids: list[int]) -> None:
        """Reboot servos (clears latched errors); waits until they answer, re-applies their RAM settings."""
        followers = [p.id for p in self.plans if p.role == SHADOW and p.spec.follows in ids]
        with self.link.lock:
            for dxl_id in ids:
                self.link.reboot(dxl_id)
            for dxl_id in dict.fromkeys([*ids, *followers]):  # a shadow reboots with its primary
                self._wait_answering(dxl_id)
                if dxl_id in self.by_id:
                    known = self._known[dxl_id]
                    known.torque, known.hardware_error = False, 0
                    self._apply_ram(self.by_id[dxl_id], [])
                    self._map_indirect([dxl_id])

    def _wait_answering(self, dxl_id: int) -> None:
        """Ping ``dxl_id`` until it answers (it is booting), at most REBOOT_TIMEOUT_S."""
        deadline = time.monotonic() + REBOOT_TIMEOUT_S
        while True:
            try:
                self.link.ping(dxl_id, retries=0)
                return
            except BusFault:
                if time.monotonic() > deadline:
                    raise
                time.sleep(REBOOT_POLL_S)

    # ----- configuration ----------------------------------------------------------------------

    def configure(self, ids: list[int] | None = None) -> ConfigureReport:
        """Bring mode, limits, speeds, return delay and shadow setup to the config's values (of every
        servo, or only of ``ids``).

        EEPROM values are written only where they differ and only on servos whose torque is
        already off; on a holding servo the differences are reported as deferred and applied by
        the next torque(False). Torque is never toggled here.
        """
        written: list[str] = []
        deferred: list[str] = []
        plans = self.plans if ids is None else [p for p in self.plans if p.id in ids]
        with self.link.lock:
            drive_modes = {i: k.drive_mode for i, k in self._known.items() if k.drive_mode is not None}
            for plan in plans:
                block = self._read_config_block(plan)
                torque_on = bool(register_value(plan.table, "Torque Enable", block, self._config_span[0]))
                follows = plan.spec.follows
                primary_drive = drive_modes.get(follows) if plan.role == SHADOW and follows is not None else None
                diffs = self._eeprom_diffs(plan, block, primary_drive)
                if diffs and torque_on:
                    deferred += [f"servo {plan.id} ({plan.joint}) {name}: {old} -> {new}" for name, old, new in diffs]
                    self._deferred.add(plan.id)
                else:
                    for name, old, new in diffs:
                        self._write(plan, name, new)
                        written.append(f"servo {plan.id} ({plan.joint}) {name}: {old} -> {new}")
                    self._deferred.discard(plan.id)
                self._apply_ram(plan, written)
                block = self._read_config_block(plan) if diffs and not torque_on else block
                drive_modes[plan.id] = register_value(plan.table, "Drive Mode", block, self._config_span[0])
                self._remember_limits(plan, block)
        return ConfigureReport(tuple(written), tuple(deferred))

    def _eeprom_diffs(self, plan: ServoPlan, block: bytes, primary_drive: int | None) -> list[tuple[str, int, int]]:
        """(register, current, wanted) for every managed EEPROM register that differs."""
        start = self._config_span[0]
        wanted = dict(plan.eeprom)
        drive_mode = register_value(plan.table, "Drive Mode", block, start)
        wanted["Drive Mode"] = plan.wanted_drive_mode(drive_mode, primary_drive)
        diffs = []
        for name in EEPROM_ORDER:
            if name in wanted and name in plan.table:
                current = register_value(plan.table, name, block, start)
                if current != wanted[name]:
                    diffs.append((name, current, wanted[name]))
        return diffs

    def _apply_ram(self, plan: ServoPlan, written: list[str]) -> None:
        """Write the RAM settings (Profile Velocity) that differ; safe with torque on."""
        for name, value in plan.ram.items():
            reg = plan.table[name]
            current = reg.decode(self.link.read(plan.id, reg.address, reg.size, f"reading {name}").data)
            if current != value:
                self._write(plan, name, value)
                written.append(f"servo {plan.id} ({plan.joint}) {name}: {current} -> {value}")

    def _read_config_block(self, plan: ServoPlan) -> bytes:
        """Model Number .. Hardware Error Status of ``plan``'s servo in one read."""
        address, size = self._config_span
        return self.link.read(plan.id, address, size, "reading its configuration").data

    def _remember_limits(self, plan: ServoPlan, block: bytes) -> None:
        """What the configuration block says about the servo (mode, limits, torque, errors, delay)."""
        start, known = self._config_span[0], self._known[plan.id]
        known.return_delay = register_value(plan.table, "Return Delay Time", block, start)
        delays = [k.return_delay for k in self._known.values() if k.return_delay is not None]
        self.link.use_return_delay(max(delays) * RETURN_DELAY_UNIT_S)
        known.mode = register_value(plan.table, "Operating Mode", block, start)
        known.min_limit = register_value(plan.table, "Min Position Limit", block, start)
        known.max_limit = register_value(plan.table, "Max Position Limit", block, start)
        known.drive_mode = register_value(plan.table, "Drive Mode", block, start)
        known.torque = bool(register_value(plan.table, "Torque Enable", block, start))
        known.hardware_error = register_value(plan.table, "Hardware Error Status", block, start)

    def _write(self, plan: ServoPlan, name: str, value: int) -> int:
        """Write register ``name`` of ``plan``'s servo, wait for its acknowledgement; its error byte."""
        reg = plan.table[name]
        return self.link.write(plan.id, reg.address, reg.encode(value), f"writing {name} = {value}")

    def read_register(self, servo_id: int, name: str) -> int:
        """One register of one servo by name (diagnostics and tests)."""
        table = self.by_id[servo_id].table
        reg = table[name]
        return reg.decode(self.link.read(servo_id, reg.address, reg.size, f"reading {name}").data)

    # ----- start-up and scan ------------------------------------------------------------------

    def _startup_check(self) -> None:
        """Every configured servo answers with its model; StartupCheckError listing the others."""
        missing: list[int] = []
        mismatched: dict[int, tuple[str, str]] = {}
        for plan in self.plans:
            try:
                number = self.link.ping(plan.id)
            except BusFault:
                missing.append(plan.id)
                continue
            if number != plan.table.model_number:
                try:
                    found = model_name(number)
                except KeyError:
                    found = f"model number {number}"
                mismatched[plan.id] = (plan.spec.model, found)
        if missing or mismatched:
            raise StartupCheckError(missing, mismatched, self.port_name, self.baudrate)

    def _ask_for_replies(self) -> None:
        """Status Return Level 2 on every servo (a RAM value another tool may have lowered: at 0 a
        servo answers pings only). Written without waiting, as a lowered servo would not reply."""
        for plan in self.plans:
            reg = plan.table["Status Return Level"]
            self.link.write_no_reply(plan.id, reg.address, reg.encode(STATUS_RETURN_ALL))
        self.link.drain()

    def _learn_servo_state(self) -> None:
        """Firmware (for fast sync read), mode, position limits, torque and errors of every servo."""
        fast = True
        for plan in self.plans:
            block = self._read_config_block(plan)
            firmware = register_value(plan.table, "Firmware Version", block, self._config_span[0])
            fast &= firmware >= model_facts(plan.spec.model).fast_sync_read_firmware
            self._remember_limits(plan, block)
        self.fast_read = fast

    def scan(self) -> list[ScanEntry]:
        """Every servo answering at the bus's baud rate, configured or not."""
        with self.link.lock:
            return scan_link(self.link)

    def _check_common_layout(self) -> None:
        """All models must share the block addresses read in one go (true for the X series)."""
        first = self.plans[0].table
        for plan in self.plans[1:]:
            for name in (STATE_FIRST, STATE_LAST, STATUS_FIRST, STATUS_LAST, "Goal Position", "Present Position"):
                if plan.table[name].address != first[name].address:
                    raise BusError(f"{plan.spec.model} has {name} at another address than {first.model}")


def cycle_read_size(plans: Sequence[ServoPlan]) -> int:
    """Bytes per servo of the cycle's read: Indirect Data when all servos map it alike, else the Present block."""
    states = _common_indirect_states(plans)
    if states is not None:
        return next(iter(states.values())).size
    return block_span(plans[0].table, STATE_FIRST, STATE_LAST)[1]


def _common_indirect_states(plans: Sequence[ServoPlan]) -> dict[int, IndirectState] | None:
    """Each servo's indirect mapping if all of them map the same block at the same address, else None."""
    states = {p.id: indirect_state(p.table, _effort_register(p)) for p in plans}
    spans = {(s.address, s.size) if s is not None else None for s in states.values()}
    if None in spans or len(spans) != 1:
        return None
    return {dxl_id: state for dxl_id, state in states.items() if state is not None}


def _effort_register(plan: ServoPlan) -> str:
    """Present Current, or Present Load on models without current sensing."""
    return "Present Current" if has_current_sensing(plan.spec.model) else "Present Load"


def _state_registers(plan: ServoPlan) -> tuple[str, ...]:
    """The registers read_state() takes from the Present block of ``plan``'s model."""
    return ("Moving", _effort_register(plan), "Present Velocity", "Present Position", "Present Input Voltage",
            "Present Temperature")


def _with_error(reading: ServoReading, message: str) -> ServoReading:
    """A copy of ``reading`` carrying ``message`` (ok stays True: the servo answered)."""
    return replace(reading, error=message)
