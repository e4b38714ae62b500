"""``armd.hal.calibration``: offsets, directions and limits from readings, wrap, seam and refusals."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from armd.hal.calibration import (
    CalibrationRefused,
    JointCalibration,
    calibrate_joint,
    calibrated_spec,
    moved_servo,
)
from armd.spec import JointSpec, Limits, Origin, ServoSpec
from tests.support.sim_rig import widowx_like_spec

TICK = 2 * math.pi / 4096
MARGIN = math.radians(2)


def joint(*servos: ServoSpec) -> JointSpec:
    return JointSpec("elbow", "revolute", Origin(), (0.0, 1.0, 0.0), Limits(-2.0, 2.0, 1.0, 1.0), servos)


ELBOW = joint(ServoSpec(4, "XM430-W350"), ServoSpec(5, "XM430-W350", direction=-1, follows=4))


def test_offset_and_direction_put_the_reference_pose_at_the_reference_tick() -> None:
    reference = {4: 2048 + 300, 5: 2048 - 300}
    move = (reference, {4: 2048 + 100, 5: 2048 - 100})  # the joint's positive way lowers the primary's ticks
    result = calibrate_joint(ELBOW, 0.5, reference, move, ({4: 1000, 5: 3096}, {4: 3000, 5: 1096}), MARGIN)
    primary, shadow = result.joint.servos
    assert primary.direction == -1 and shadow.direction == 1
    assert primary.offset == pytest.approx(300 * TICK + 0.5)  # q = d (angle - offset) is 0.5 at tick 2348
    assert -1 * ((2348 - 2048) * TICK - primary.offset) == pytest.approx(0.5)
    assert result.notes == ()  # the shadow mirrors its primary exactly
    assert result.joint.limits.lower == pytest.approx(-((3000 - 2048) * TICK - primary.offset) + MARGIN)
    assert result.joint.limits.upper == pytest.approx(-((1000 - 2048) * TICK - primary.offset) - MARGIN)


def test_a_reference_read_past_4095_or_below_0_is_taken_within_one_turn() -> None:
    servo = joint(ServoSpec(4, "XM430-W350"))
    for turns in (-1, 1, 2):
        reference = {4: 100 + turns * 4096}
        move = (reference, {4: reference[4] + 200})
        ends = ({4: reference[4] - 50}, {4: reference[4] + 500})
        result = calibrate_joint(servo, 0.0, reference, move, ends, MARGIN)
        assert result.joint.servos[0].offset == pytest.approx((100 - 2048) * TICK)
        assert result.joint.limits.lower == pytest.approx(-50 * TICK + MARGIN)
        assert result.joint.limits.upper == pytest.approx(500 * TICK - MARGIN)
        assert result.notes == ()


def test_a_sweep_past_the_seam_stops_the_limit_at_the_seam_and_says_so() -> None:
    servo = joint(ServoSpec(4, "XM430-W350"))
    reference = {4: 4000}
    result = calibrate_joint(servo, 0.0, reference, (reference, {4: 4100}), ({4: 3000}, {4: 4300}), MARGIN)
    assert result.joint.limits.upper == pytest.approx(95 * TICK - MARGIN)
    assert result.notes == ("the sweep passed servo 4's 0/4095 seam (tick 4300): the limit stops at the seam",)


def test_a_shadow_off_its_primary_is_reported_in_ticks() -> None:
    reference = {4: 2048, 5: 2048 + 12}
    result = calibrate_joint(ELBOW, 0.0, reference, (reference, {4: 2248, 5: 1860}), None, MARGIN)
    assert result.notes == ("shadow servo 5 stands 12 ticks off its primary 4",)
    assert result.joint.limits == ELBOW.limits  # no sweep: the configured limits are kept


def test_too_small_a_move_or_sweep_is_refused_naming_it() -> None:
    servo = joint(ServoSpec(4, "XM430-W350"))
    reference = {4: 2048}
    with pytest.raises(CalibrationRefused, match="servo 4 moved only 10 ticks"):
        calibrate_joint(servo, 0.0, reference, (reference, {4: 2058}), None, MARGIN)
    with pytest.raises(CalibrationRefused, match=r"elbow: the sweep covered only 3\.5 deg"):
        calibrate_joint(servo, 0.0, reference, (reference, {4: 2148}), ({4: 2028}, {4: 2068}), MARGIN)


def test_the_joint_that_moved_most_is_found_and_none_below_the_threshold() -> None:
    spec = widowx_like_spec()
    before = {s.id: 2048 for j in spec.joints for s in j.servos}
    assert moved_servo(spec.joints, before, {**before, 4: 2148}) == (spec.joints[2].name, 100)
    assert moved_servo(spec.joints, before, {**before, 4: 2058}) is None


def test_limits_that_exclude_the_rest_or_a_named_pose_are_refused_naming_both() -> None:
    spec = widowx_like_spec()
    spec = replace(spec, rest=(0.0,) * spec.dof, poses={"reach": (0.0, 0.9, *(0.0,) * (spec.dof - 2))})
    narrowed = [replace(j, limits=replace(j.limits, lower=-0.5, upper=0.5)) for j in spec.joints]
    with pytest.raises(CalibrationRefused) as refused:
        calibrated_spec(spec, [JointCalibration(j) for j in narrowed])
    name = spec.joints[1].name
    assert refused.value.problems == [
        f"pose 'reach' puts {name} at 51.57 deg, outside the new limits -28.65..28.65 deg"]
    assert calibrated_spec(spec, [JointCalibration(j) for j in spec.joints]).joints == spec.joints
