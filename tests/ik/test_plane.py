"""The plane constraint: chosen joint origins in a plane, a task term with an exact Jacobian."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.ik import IKInputError
from armd.ik.plane import arm_points, plane_task
from armd.spec import IKSettings, PlaneSpec
from tests.support.chains import skewed_six

TOLERANCE = 1e-4  # [m] the default position tolerance, which the plane is met to
DIFFERENCE = 1e-7  # [rad] the finite-difference step of the Jacobian check
NO_CUT = 60.0  # [s] a time_limit no solve here comes near, so that the outcome does not depend on the load


def points(arm: Arm, q: np.ndarray, indices) -> np.ndarray:
    """The world origins of the joints ``indices`` (joint_frames lists the base first)."""
    return arm.joint_frames(q)[[i + 1 for i in indices], :3, 3]


def arm_plane_distances(arm: Arm, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Distances of the elbow-to-wrist origins from the vertical plane through the base axis and the target."""
    frames = arm.joint_frames(q)
    base, axis = frames[1, :3, 3], frames[1, :3, 2]
    normal = np.cross(axis, target - base)
    normal /= np.linalg.norm(normal)
    return (points(arm, q, arm_points(arm.dof)) - base) @ normal


@pytest.mark.parametrize("make", [lambda: load_arm("wx250s"), lambda: Arm(skewed_six())], ids=["wx250s", "skewed"])
def test_the_plane_rows_gradient_matches_finite_differences(make):
    arm = make()
    rng = np.random.default_rng(2)
    task = plane_task(arm.chain, PlaneSpec(), arm.joint_names, np.array([0.2, 0.15, 0.1]))
    assert task is not None
    for q in rng.uniform(-1.5, 1.5, (5, arm.dof)):
        distances, gradients = task.rows(q)
        shifted = np.array([task.rows(q + DIFFERENCE * step)[0] for step in np.eye(arm.dof)])
        np.testing.assert_allclose((shifted - distances).T / DIFFERENCE, gradients, atol=1e-6)


def test_plane_arm_keeps_the_wx250s_elbow_and_wrist_in_the_arm_s_plane():
    arm = load_arm("wx250s")
    twisted = np.radians([0.0, 0.0, 30.0, 80.0, 40.0, 0.0])  # a forearm rolled 80°: the wrist leaves the plane
    for target in ([-0.3, 0.2, 0.1], [0.0, 0.3, 0.1], [0.3, 0.1, 0.2], [0.25, -0.2, 0.05]):
        target = np.array(target)
        free = arm.ik(target, seed=twisted)
        assert free.success and np.abs(arm_plane_distances(arm, free.q, target)).max() > 10 * TOLERANCE
        result = arm.ik(target, seed=twisted, plane="arm")
        assert result.success and result.plane_error <= TOLERANCE
        assert np.abs(arm_plane_distances(arm, result.q, target)).max() <= TOLERANCE
        assert np.linalg.norm(arm.fk(result.q)[:3, 3] - target) <= TOLERANCE


def test_plane_arm_on_a_skewed_chain_is_met_or_reported_unmet_with_the_position_met():
    arm = Arm(skewed_six())
    rng = np.random.default_rng(4)
    met = 0
    for q in rng.uniform(-1.5, 1.5, (6, arm.dof)):
        target = arm.fk(q)[:3, 3]
        result = arm.ik(target, plane="arm", time_limit=NO_CUT)
        distances = np.abs(arm_plane_distances(arm, result.q, target))
        assert result.plane_error == pytest.approx(distances.max(), abs=1e-9)
        assert result.position_error <= TOLERANCE  # an unmet plane never costs the position
        assert result.success == (result.plane_error <= TOLERANCE)
        met += result.success
    assert met >= 4


def test_an_explicit_plane_is_met_for_the_links_chosen():
    arm = Arm(skewed_six())
    q0 = np.array([0.4, -0.5, 0.8, 0.3, -0.6, 0.2])
    elbow, wrist = points(arm, q0, (2, 4))
    normal = np.cross(wrist - elbow, [0.0, 0.0, 1.0])  # a vertical plane through both points of q0
    normal /= np.linalg.norm(normal)
    plane = {"normal": normal.tolist(), "point": elbow.tolist(), "links": ["j2", "j4"]}
    target = arm.fk(q0)[:3, 3]
    result = arm.ik(target, plane=plane, time_limit=NO_CUT)
    assert result.success and result.plane_error <= TOLERANCE
    assert np.abs((points(arm, result.q, (2, 4)) - elbow) @ normal).max() <= TOLERANCE


def test_an_impossible_plane_is_reported_unmet_like_an_orientation():
    arm = load_arm("wx250s")
    target = [0.3, 0.0, 0.2]
    result = arm.ik(target, plane=(0.0, 0.0, 1.0, 0.0, 0.0, 0.9), time_limit=NO_CUT)  # 0.9 m up: out of reach
    assert not result.success
    assert result.plane_error > 0.4
    assert result.position_error <= TOLERANCE  # the position first, as for an orientation


def test_the_config_default_plane_applies_and_a_call_can_turn_it_off():
    arm = Arm(dataclasses.replace(load_arm("wx250s").spec, ik=IKSettings(plane=PlaneSpec())))
    twisted = np.radians([0.0, 0.0, 30.0, 80.0, 40.0, 0.0])
    target = np.array([0.0, 0.3, 0.1])
    assert np.abs(arm_plane_distances(arm, arm.ik(target, seed=twisted).q, target)).max() <= TOLERANCE
    off = arm.ik(target, seed=twisted, plane="none")
    assert off.success and np.abs(arm_plane_distances(arm, off.q, target)).max() > 10 * TOLERANCE


@pytest.mark.parametrize(
    ("plane", "argument"),
    [
        ("sideways", "plane"),
        ((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), "plane.normal"),
        ((0.0, 1.0, 0.0), "plane"),
        ({"normal": [0, 1, 0]}, "plane"),
        ({"normal": [0, 1, 0], "point": [0, 0, float("nan")]}, "plane.point"),
        ({"normal": [0, 1, 0], "point": [0, 0, 0], "links": ["knee"]}, "plane"),
    ],
)
def test_a_bad_plane_is_refused_naming_it(plane, argument):
    with pytest.raises(IKInputError) as caught:
        load_arm("wx250s").ik([0.3, 0.0, 0.2], plane=plane)
    assert caught.value.argument == argument
