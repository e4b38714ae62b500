"""What ``armd calibrate`` concludes from servo readings: each joint's offset, direction and limits.

The servos are read raw: limp (Present Position then counts turns), with Homing Offset 0 and the
Drive Mode reverse bit clear (``armd.hal.calibration_link`` clears what other tools left), so the
config's ``offset`` and ``direction`` become the only calibration and nothing is reversed twice.

For a joint whose primary read ``r`` at the reference pose q_ref, moved Δ ticks when turned by hand
in the joint's positive direction, and ``e1``, ``e2`` at the two ends of its travel:

- direction d = sign(Δ) (a move of fewer than ``MIN_MOVE_TICKS`` is no answer);
- with torque on in Position mode the servo reads within one turn, so the reference tick is
  t = r mod 4096, and every other reading is taken relative to it: t + (reading − r). That is the
  multi-turn wrap: a limp servo turned past its seam reads past 4095 or below 0;
- offset = servo angle(t) − d · q_ref (servo angle 0 at tick 2048), so q = d · (angle − offset);
- limits: the ends' joint angles, ``margin`` inside each, so the servo is never driven into the
  stop the user found. An end beyond the seam (tick below 0 or above 4095) cannot be reached in
  Position mode: the limit stops at the seam, and the result says so.

A shadow takes its own direction and offset from its own readings (the HAL mirrors it when its
direction differs from the primary's); the ticks by which it disagrees with its primary are
reported, since only its horn can fix that.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from armd.dynamixel.units import RAD_PER_TICK, TICKS_PER_TURN, ticks_to_servo_angle
from armd.hal.servo_setup import range_problems
from armd.spec import ArmSpec, JointSpec, ServoSpec

MIN_MOVE_TICKS = 23
"""The least a joint must move (about 2 deg) for its direction to count."""
MAX_TICK = TICKS_PER_TURN - 1

Readings = Mapping[int, int]
"""Present Position [ticks] by servo id, as read (multi-turn)."""


class CalibrationRefused(ValueError):
    """A calibration that cannot be written: every reason, each naming the joint (and pose)."""

    def __init__(self, problems: Sequence[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = list(problems)


@dataclass(frozen=True)
class JointCalibration:
    """One joint's result: its servos recalibrated, its new limits, and what the user should know."""

    joint: JointSpec
    notes: tuple[str, ...] = ()


def moved_servo(joints: Sequence[JointSpec], before: Readings, after: Readings) -> tuple[str, int] | None:
    """(joint name, ticks) of the primary servo that moved most between two readings; None if none moved enough."""
    moves = [(abs(after[j.servos[0].id] - before[j.servos[0].id]), j.name) for j in joints]
    ticks, name = max(moves)
    return (name, ticks) if ticks >= MIN_MOVE_TICKS else None


def _sign(delta: int, who: str) -> int:
    """+1 or -1 for a move of ``delta`` ticks; CalibrationRefused when it is too small to tell."""
    if abs(delta) < MIN_MOVE_TICKS:
        raise CalibrationRefused([f"{who} moved only {delta} ticks: too little to tell its direction"])
    return 1 if delta > 0 else -1


def _calibrated(servo: ServoSpec, reference: Readings, move: tuple[Readings, Readings], q_ref: float) -> ServoSpec:
    """``servo`` with the direction its positive move showed and the offset that puts q_ref at its reference tick."""
    before, after = move
    direction = _sign(after[servo.id] - before[servo.id], f"servo {servo.id}")
    offset = ticks_to_servo_angle(reference[servo.id] % TICKS_PER_TURN) - direction * q_ref
    return replace(servo, offset=offset, direction=direction)


def calibrate_joint(joint: JointSpec, q_ref: float, reference: Readings, move: tuple[Readings, Readings],
                    ends: tuple[Readings, Readings] | None, margin: float) -> JointCalibration:
    """A joint's new calibration and limits (module docstring) from its readings at the reference pose, before and
    after its move in the positive direction, and at the ends of its sweep (None keeps its configured limits);
    CalibrationRefused if unusable."""
    primary, *shadows = joint.servos
    new_primary = _calibrated(primary, reference, move, q_ref)
    notes: list[str] = []
    new_shadows = []
    for shadow in shadows:
        new_shadow = _calibrated(shadow, reference, move, q_ref)
        mirror = new_shadow.direction * new_primary.direction
        disagree = round((new_shadow.offset - mirror * new_primary.offset) / RAD_PER_TICK)
        if disagree:
            notes.append(f"shadow servo {shadow.id} stands {disagree} ticks off its primary {primary.id}")
        new_shadows.append(new_shadow)
    servos = (new_primary, *new_shadows)
    if ends is None:
        return JointCalibration(replace(joint, servos=servos), tuple(notes))
    reference_tick = reference[primary.id] % TICKS_PER_TURN
    angles = []
    for end in ends:
        tick = reference_tick + end[primary.id] - reference[primary.id]
        if not 0 <= tick <= MAX_TICK:
            notes.append(f"the sweep passed servo {primary.id}'s 0/4095 seam (tick {tick}): "
                         "the limit stops at the seam")
            tick = min(max(tick, 0), MAX_TICK)
        angles.append(new_primary.direction * (ticks_to_servo_angle(tick) - new_primary.offset))
    lower, upper = min(angles) + margin, max(angles) - margin
    if upper <= lower:
        raise CalibrationRefused([
            f"{joint.name}: the sweep covered only {math.degrees(max(angles) - min(angles)):.1f} deg, "
            f"not more than twice the {math.degrees(margin):.1f} deg margin: sweep it to both ends of its travel"
        ])
    limits = replace(joint.limits, lower=lower, upper=upper)
    return JointCalibration(replace(joint, limits=limits, servos=servos), tuple(notes))


def calibrated_spec(spec: ArmSpec, joints: Sequence[JointCalibration]) -> ArmSpec:
    """``spec`` with the calibrated joints; CalibrationRefused naming each pose and joint the new limits exclude."""
    new = replace(spec, joints=tuple(result.joint for result in joints))
    poses = ([("rest", spec.rest)] if spec.rest else []) + list(spec.poses.items())
    problems = [
        f"pose {name!r} puts {joint.name} at {math.degrees(value):.2f} deg, outside the new limits "
        f"{math.degrees(joint.limits.lower):.2f}..{math.degrees(joint.limits.upper):.2f} deg"
        for name, q in poses for joint, value in zip(new.joints, q, strict=True)
        if not joint.limits.lower <= value <= joint.limits.upper
    ]
    problems += range_problems(new)
    if problems:
        raise CalibrationRefused(problems)
    return new

