"""What the config asks of each servo: its role, calibration, servo-side limits and register values.

Built once from an ArmSpec, before any byte is sent, so a config that cannot be driven safely
(a joint range that does not fit in the servo's 0..4095 ticks, a shadow whose primary is
missing) is refused up front. ``DynamixelBus`` works from these plans only.

Calibration: joint angle q = direction * (servo angle − offset), servo angle 0 at tick 2048.
A shadow servo follows its primary's Goal Position ticks through Secondary ID; when it is mounted
the other way round (its direction differs from the primary's) its Drive Mode reverse bit is set,
so it reports positions mirrored: its readings are then converted with direction and offset
negated (``read_spec``), which puts them in joint space like the primary's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from armd.dynamixel.control_table import (
    TICKS_PER_TURN,
    ControlTable,
    DriveMode,
    OperatingMode,
    table_for,
)
from armd.dynamixel.units import current_to_units, joint_to_ticks, velocity_to_units
from armd.errors import ConfigError
from armd.spec import ArmSpec, ServoSpec

PRIMARY, SHADOW, GRIPPER = "primary", "shadow", "gripper"
SECONDARY_ID_OFF = 255
"""Secondary ID value meaning "follow nobody"."""
MAX_TICK = TICKS_PER_TURN - 1
SEAM_TOLERANCE_TICKS = 1
"""How far past 0..4095 a range end may map and still be accepted (pulled in to the seam)."""
GRIPPER_SPEED_RAD_S = math.pi
"""Profile Velocity / Velocity Limit of the gripper servo, whose config has no speed limit."""
MANAGED_DRIVE_BITS = DriveMode.TIME_BASED_PROFILE | DriveMode.TORQUE_ON_BY_GOAL_UPDATE
"""Drive Mode bits armd always clears: a time-based profile would turn Profile Velocity into
milliseconds, and torque-on-by-goal-update would let a goal write enable torque."""

EEPROM_ORDER = (
    "Operating Mode",
    "Return Delay Time",
    "Drive Mode",
    "Secondary ID",
    "Min Position Limit",
    "Max Position Limit",
    "Velocity Limit",
    "Current Limit",
)
"""The EEPROM registers configure() manages, in writing order (Operating Mode first: changing it
resets the profile registers)."""
BUS_WATCHDOG_OFF = 0
"""Bus Watchdog disabled: armd does not use it, and a tripped one silently refuses every goal."""


@dataclass(frozen=True)
class ServoPlan:
    """One servo as the HAL drives it (``id`` is ``spec.id``, kept at hand for the hot path).

    ``lower``/``upper`` [rad] is its joint's range (the gripper's open..closed span);
    ``min_tick``/``max_tick`` the same range in its Goal Position ticks, which are also its
    Min/Max Position Limit registers; ``eeprom`` and ``ram`` the register values configure()
    brings it to (Drive Mode is handled bit-wise: see ``wanted_drive_mode``); the RAM ones are
    safe to write with torque on and are lost on reboot.
    """

    spec: ServoSpec
    id: int
    role: str
    joint: str
    index: int | None
    table: ControlTable
    read_spec: ServoSpec
    lower: float
    upper: float
    min_tick: int
    max_tick: int
    mode: OperatingMode
    eeprom: dict[str, int]
    ram: dict[str, int]
    reverse_differs: bool = False

    def wanted_drive_mode(self, current: int, primary_drive_mode: int | None) -> int:
        """The Drive Mode to write given the current one: managed bits cleared; for a shadow, the
        reverse bit set to the primary's, flipped when mounted the other way round."""
        value = current & ~MANAGED_DRIVE_BITS
        if self.role == SHADOW and primary_drive_mode is not None:
            reverse = bool(primary_drive_mode & DriveMode.REVERSE) ^ self.reverse_differs
            value = (value & ~DriveMode.REVERSE) | (DriveMode.REVERSE if reverse else 0)
        return int(value)


def _tick_ends(servo: ServoSpec, lower: float, upper: float) -> tuple[int, int]:
    """The Goal Position ticks of a joint range's ends for ``servo``, one tick past the seam pulled in.

    A range end one tick beyond (a full ±180° range ends at tick 4096) is pulled in to the last
    tick rather than refused; the HAL clips goals to these ticks as well.
    """
    ends = sorted((joint_to_ticks(lower, servo), joint_to_ticks(upper, servo)))
    return (max(ends[0], 0) if ends[0] >= -SEAM_TOLERANCE_TICKS else ends[0],
            min(ends[1], MAX_TICK) if ends[1] <= MAX_TICK + SEAM_TOLERANCE_TICKS else ends[1])


def _range_problem(servo: ServoSpec, lower: float, upper: float, where: str) -> str | None:
    """Why a joint range does not fit in ``servo``'s 0..4095 ticks, or None when it does."""
    first, last = _tick_ends(servo, lower, upper)
    if first >= 0 and last <= MAX_TICK:
        return None
    return (
        f"{where}: servo {servo.id}: range {math.degrees(lower):.1f}..{math.degrees(upper):.1f} deg maps "
        f"to ticks {first}..{last}, outside the servo's 0..{MAX_TICK}: change its offset or the limits"
    )


def tick_range(servo: ServoSpec, lower: float, upper: float, where: str) -> tuple[int, int]:
    """The Goal Position ticks of a joint range for ``servo``; ConfigError if outside 0..4095."""
    problem = _range_problem(servo, lower, upper, where)
    if problem is not None:
        raise ConfigError([problem])
    return _tick_ends(servo, lower, upper)


def range_problems(spec: ArmSpec) -> list[str]:
    """Every servo whose range does not fit in its ticks: what ``armd check`` and the HAL both refuse.

    A shadow obeys its primary's Goal Position ticks, so only primaries and the gripper are checked;
    joints without a servo are left to ``build_plans`` (``check`` accepts them for fk/ik use).
    """
    ranges = [(joint.servos[0], joint.limits.lower, joint.limits.upper, f"joints[{index}] ({joint.name})")
              for index, joint in enumerate(spec.joints) if joint.servos]
    if spec.gripper is not None:
        low, high = sorted((spec.gripper.open_angle, spec.gripper.closed_angle))
        ranges.append((spec.gripper.servo, low, high, "gripper"))
    problems = (_range_problem(*entry) for entry in ranges)
    return [problem for problem in problems if problem is not None]


def _speed_units(table: ControlTable, speed: float) -> int:
    """A speed [rad/s] in velocity units, at least 1 (0 means unlimited) and within Velocity Limit's range."""
    return max(1, min(velocity_to_units(speed), table["Velocity Limit"].maximum))


def _plan(
    servo: ServoSpec,
    role: str,
    joint: str,
    index: int | None,
    lower: float,
    upper: float,
    speed: float,
    *,
    ticks_from: ServoSpec,
    read_spec: ServoSpec,
    mode: OperatingMode = OperatingMode.POSITION,
    current_limit: float | None = None,
    reverse_differs: bool = False,
    secondary_id: int = SECONDARY_ID_OFF,
) -> ServoPlan:
    """One servo's plan; ``ticks_from`` is whose calibration turns the range into Goal ticks (a
    shadow takes its primary's: it obeys the primary's goals)."""
    table = table_for(servo.model)
    min_tick, max_tick = tick_range(ticks_from, lower, upper, joint)
    speed_units = _speed_units(table, speed)
    eeprom = {
        "Operating Mode": int(mode),
        "Return Delay Time": 0,
        "Secondary ID": secondary_id,
        "Min Position Limit": min_tick,
        "Max Position Limit": max_tick,
        "Velocity Limit": speed_units,
    }
    if current_limit is not None and "Current Limit" in table:
        units = current_to_units(current_limit, servo.model)
        eeprom["Current Limit"] = max(0, min(units, table["Current Limit"].maximum))
    return ServoPlan(
        spec=servo,
        id=servo.id,
        role=role,
        joint=joint,
        index=index,
        table=table,
        read_spec=read_spec,
        lower=lower,
        upper=upper,
        min_tick=min_tick,
        max_tick=max_tick,
        mode=mode,
        eeprom=eeprom,
        ram={"Profile Velocity": speed_units, "Bus Watchdog": BUS_WATCHDOG_OFF},
        reverse_differs=reverse_differs,
    )


def build_plans(spec: ArmSpec) -> tuple[ServoPlan, ...]:
    """Every servo's plan: primaries (joint order), then the gripper, then shadows; ConfigError if unsafe."""
    problems = range_problems(spec)
    if problems:
        raise ConfigError(problems)
    primaries: list[ServoPlan] = []
    shadows: list[ServoPlan] = []
    for index, joint in enumerate(spec.joints):
        if not joint.servos:
            raise ConfigError([f"joints[{index}] ({joint.name}): no servo drives this joint"])
        primary, *followers = joint.servos
        limits = joint.limits
        primaries.append(
            _plan(primary, PRIMARY, joint.name, index, limits.lower, limits.upper, limits.velocity,
                  ticks_from=primary, read_spec=primary)
        )
        for shadow in followers:
            if shadow.follows not in (None, primary.id):
                raise ConfigError(
                    [f"{joint.name}: shadow servo {shadow.id} follows {shadow.follows}, not the primary {primary.id}"]
                )
            differs = shadow.direction != primary.direction
            read_spec = replace(shadow, direction=-shadow.direction, offset=-shadow.offset) if differs else shadow
            shadows.append(
                _plan(shadow, SHADOW, joint.name, index, limits.lower, limits.upper, limits.velocity,
                      ticks_from=primary, read_spec=read_spec, reverse_differs=differs, secondary_id=primary.id)
            )
    plans = primaries
    if spec.gripper is not None:
        gripper = spec.gripper
        servo = gripper.servo
        table = table_for(servo.model)
        modes = table["Operating Mode"].choices
        current_mode = "Current Limit" in table and OperatingMode.CURRENT_BASED_POSITION in modes
        mode = OperatingMode.CURRENT_BASED_POSITION if current_mode else OperatingMode.POSITION
        low, high = sorted((gripper.open_angle, gripper.closed_angle))
        plans.append(
            _plan(servo, GRIPPER, "gripper", None, low, high, GRIPPER_SPEED_RAD_S, ticks_from=servo,
                  read_spec=servo, mode=mode, current_limit=gripper.current_limit)
        )
    plans = plans + shadows
    _check_unique_ids(plans)
    return tuple(plans)


def _check_unique_ids(plans: list[ServoPlan]) -> None:
    """ConfigError when two servos share an id (they would answer at once and garble the bus)."""
    seen: dict[int, str] = {}
    for plan in plans:
        if plan.id in seen:
            raise ConfigError([f"servo id {plan.id} is used by both {seen[plan.id]} and {plan.joint}"])
        seen[plan.id] = plan.joint
