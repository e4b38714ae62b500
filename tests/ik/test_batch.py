"""ik_batch answers each row as ik would: the closed form vectorised where it applies, the rest row by row."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.description.urdf_reader import load_urdf
from armd.ik import IKInputError
from armd.ik.batch import VECTORISED_ROWS
from armd.spec import PlaneSpec
from tests.support.chains import without_comfort
from tests.support.kinematic import kinematic_arm, without_collisions
from tests.support.urdf_arms import PANDA

ROWS = VECTORISED_ROWS + 6  # enough for the vectorised closed form on full poses


@cache
def arm_named(name: str) -> Arm:
    return kinematic_arm(name)


def _targets(arm: Arm, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    poses = arm.fk(rng.uniform(arm.lower, arm.upper, size=(ROWS, arm.dof)))
    seeds = rng.uniform(arm.lower, arm.upper, size=(ROWS, arm.dof))
    return poses, seeds


@pytest.mark.parametrize("name, kind", [("wx250s", "pose"), ("wx250s", "position"), ("openmanipulator_x", "position")])
def test_a_batch_gives_each_row_what_ik_gives_it(name, kind):
    arm = arm_named(name)
    poses, seeds = _targets(arm, 31)
    positions = poses[:, :3, 3].copy()
    positions[:3] = [3.0, 0.0, 0.5]  # out of reach: the numerical solver's rows, inside the batch
    rotations = poses[:, :3, :3] if kind == "pose" else None
    batch = arm.ik_batch(positions, rotations, seeds=seeds)
    for row in range(3, ROWS):  # the far rows' end-game may meet the wall-clock cap on a busy machine
        single = arm.ik(positions[row], None if rotations is None else rotations[row], seed=seeds[row])
        assert np.allclose(batch.q[row], single.q, atol=1e-9)
        assert batch.success[row] == single.success
        assert batch.position_error[row] == pytest.approx(single.position_error, abs=1e-12)
        assert batch.rotation_error[row] == pytest.approx(single.rotation_error, abs=1e-9)
    assert not batch.success[:3].any() and np.all(batch.position_error[:3] > 2.0) and batch.success[3:].all()


def test_a_seed_on_its_pose_stays_in_a_batch_as_in_a_single_solve():
    # Without comfortable ranges: an uncomfortable seed on its pose gives way to a comfortable branch
    # (in a batch as in a single solve, which the test above covers).
    arm = without_collisions(without_comfort(load_arm("wx250s").spec))
    rng = np.random.default_rng(32)
    q = rng.uniform(arm.lower, arm.upper, size=(ROWS, arm.dof))
    poses = arm.fk(q)
    batch = arm.ik_batch(poses[:, :3, 3], poses[:, :3, :3], seeds=q)
    assert np.array_equal(batch.q, q)


def test_the_vectorised_lm_is_still_there_as_method_lm():
    arm = arm_named("wx250s")
    poses, seeds = _targets(arm, 33)
    batch = arm.ik_batch(poses[:, :3, 3], poses[:, :3, :3], seeds=seeds, method="lm")
    assert batch.solve_rate >= 0.98 and batch.iterations.sum() > 0


def test_an_unknown_batch_method_is_refused():
    with pytest.raises(IKInputError, match=r"^method:"):
        arm_named("wx250s").ik_batch(np.zeros((2, 3)), method="newton")


def _rows_equal(arm: Arm, batch, positions, rotations, seeds, **options) -> None:
    """Each row of ``batch`` is what ``ik`` gives that row with the same options."""
    for row in range(len(positions)):
        single = arm.ik(positions[row], None if rotations is None else rotations[row], seed=seeds[row], **options)
        assert np.allclose(batch.q[row], single.q, atol=1e-9)
        assert batch.success[row] == single.success
        assert batch.position_error[row] == pytest.approx(single.position_error, abs=1e-12)


PLANE_ROWS = VECTORISED_ROWS  # a batch of poses this long would take the vectorised closed form
NO_CUT = 60.0  # [s] a time_limit no solve here comes near, so that no row's answer depends on the load


def _uncut(arm: Arm, **settings) -> Arm:
    """``arm`` with a wall-clock cap no solve meets (and ``settings``), so batch and loop answers agree."""
    return Arm(dataclasses.replace(arm.spec, ik=dataclasses.replace(arm.spec.ik, time_limit=NO_CUT, **settings)))


def _in_plane_targets(arm: Arm, seed: int, through_y0: bool) -> tuple[np.ndarray, np.ndarray]:
    """Tool poses the wx250s reaches with its forearm unrolled (elbow and wrist in the arm's plane; with
    ``through_y0`` also the waist at 0, so in the plane y = 0), and random seeds."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.lower, arm.upper, size=(PLANE_ROWS, arm.dof))
    q[:, 3] = 0.0
    if through_y0:
        q[:, 0] = 0.0
    return arm.fk(q), rng.uniform(arm.lower, arm.upper, size=(PLANE_ROWS, arm.dof))


@pytest.mark.parametrize("kind", ["pose", "position"])
@pytest.mark.parametrize("plane", ["arm", (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)], ids=["arm", "explicit"])
def test_a_batch_keeps_the_plane_of_each_row_as_ik(kind, plane):
    arm = _uncut(arm_named("wx250s"))
    poses, seeds = _in_plane_targets(arm, 34, through_y0=plane != "arm")
    positions = poses[:, :3, 3]
    rotations = poses[:, :3, :3] if kind == "pose" else None
    batch = arm.ik_batch(positions, rotations, seeds=seeds, plane=plane)
    _rows_equal(arm, batch, positions, rotations, seeds, plane=plane)
    assert batch.success.all()
    if kind == "position":  # a full pose of a 6-DOF arm has few solutions, which the plane may not change
        assert not np.allclose(batch.q, arm.ik_batch(positions, seeds=seeds).q)


def test_a_batch_keeps_the_config_default_plane_and_a_call_can_turn_it_off():
    arm = _uncut(arm_named("wx250s"), plane=PlaneSpec())
    poses, seeds = _in_plane_targets(arm, 35, through_y0=False)
    positions, rotations = poses[:, :3, 3], poses[:, :3, :3]
    _rows_equal(arm, arm.ik_batch(positions, rotations, seeds=seeds), positions, rotations, seeds)
    off = arm.ik_batch(positions, rotations, seeds=seeds, plane="none")
    _rows_equal(arm, off, positions, rotations, seeds, plane="none")


@pytest.mark.parametrize("kind", ["pose", "position"])
def test_a_batch_prefers_known_poses_as_ik(kind):
    arm = _uncut(arm_named("wx250s"))
    poses, seeds = _targets(arm, 36)
    known = [arm.rest, np.radians([90.0, 0.0, 0.0, 0.0, 30.0, 0.0]), np.radians([-90.0, 20.0, 10.0, 0.0, 40.0, 0.0])]
    positions, seeds = poses[:PLANE_ROWS, :3, 3], seeds[:PLANE_ROWS]
    rotations = poses[:PLANE_ROWS, :3, :3] if kind == "pose" else None
    batch = arm.ik_batch(positions, rotations, seeds=seeds, prefer="known", known=known)
    _rows_equal(arm, batch, positions, rotations, seeds, prefer="known", known=known)
    plain = arm.ik_batch(positions, rotations, seeds=seeds)
    assert not np.allclose(batch.q, plain.q)  # the reference changed some answers


def test_a_bad_batch_plane_or_preference_is_refused_naming_it():
    arm = arm_named("wx250s")
    with pytest.raises(IKInputError, match=r"^plane"):
        arm.ik_batch(np.zeros((2, 3)), plane="sideways")
    with pytest.raises(IKInputError, match=r"^prefer:"):
        arm.ik_batch(np.zeros((2, 3)), prefer="nearby")


SMALL_SIZES = (1, 2, 5)  # below VECTORISED_ROWS: every row is solved one by one
SMALL_CASES = [("wx250s", "pose"), ("wx250s", "position"), ("openmanipulator_x", "position"), ("panda", "pose")]


@cache
def uncut_arm(name: str) -> Arm:
    """A bundled arm, or the Panda's URDF, on its kinematics alone and with no wall-clock cut (``_uncut``)."""
    if name == "panda":
        return _uncut(without_collisions(load_urdf(PANDA.path, base=PANDA.base, tip=PANDA.tip)))
    return _uncut(arm_named(name))


@pytest.mark.parametrize("name, kind", SMALL_CASES)
def test_a_small_batch_gives_each_row_every_field_ik_gives_it(name, kind):
    arm = uncut_arm(name)
    poses, seeds = _targets(arm, 37)
    positions = poses[:5, :3, 3].copy()
    positions[1] = [3.0, 0.0, 0.5]  # out of reach: the restarts and the end-game, inside the batch
    rotations = poses[:5, :3, :3] if kind == "pose" else None
    row_rotations = [None] * 5 if rotations is None else list(rotations)
    singles = [arm.ik(positions[row], row_rotations[row], seed=seeds[row]) for row in range(5)]
    for size in SMALL_SIZES:
        batch = arm.ik_batch(positions[:size], None if rotations is None else rotations[:size], seeds=seeds[:size])
        for row, single in enumerate(singles[:size]):
            assert np.array_equal(batch.q[row], single.q)
            assert batch.success[row] == single.success and batch.iterations[row] == single.iterations
            assert batch.position_error[row] == single.position_error
            assert batch.rotation_error[row] == single.rotation_error
    assert not singles[1].success and all(single.success for single in singles[:1] + singles[2:])


@pytest.mark.parametrize("name, kind", SMALL_CASES)
def test_one_seed_for_every_row_of_a_small_batch_gives_each_row_what_ik_gives_it_from_that_seed(name, kind):
    arm = uncut_arm(name)
    poses, seeds = _targets(arm, 41)
    positions = poses[:5, :3, 3]
    rotations = poses[:5, :3, :3] if kind == "pose" else None
    seed = seeds[0].copy()  # the batch checks it once and starts every row from it
    batch = arm.ik_batch(positions, rotations, seeds=seed)
    for row in range(5):
        single = arm.ik(positions[row], None if rotations is None else rotations[row], seed=seed)
        assert np.array_equal(batch.q[row], single.q)
        assert batch.iterations[row] == single.iterations
    assert np.array_equal(seed, seeds[0])  # no row changed the seed it was given


def _bad_row(argument: str, positions: np.ndarray, rotations: np.ndarray, seeds: np.ndarray) -> None:
    """Make row 1 of ``argument`` malformed: a NaN position, a reflection, an infinite seed."""
    if argument == "positions":
        positions[1, 1] = np.nan
    elif argument == "rotations":
        rotations[1] = np.diag([1.0, 1.0, -1.0])
    else:
        seeds[1, 0] = np.inf


BATCH_TO_SINGLE = [("positions", "position"), ("rotations", "rotation"), ("seeds", "seed")]


@pytest.mark.parametrize("argument, single_name", BATCH_TO_SINGLE)
def test_a_bad_row_of_a_small_batch_is_refused_as_ik_refuses_it_naming_the_row(argument, single_name):
    arm = arm_named("wx250s")
    poses, seeds = _targets(arm, 38)
    positions, rotations, seeds = poses[:3, :3, 3].copy(), poses[:3, :3, :3].copy(), seeds[:3].copy()
    _bad_row(argument, positions, rotations, seeds)
    with pytest.raises(IKInputError) as single:
        arm.ik(positions[1], rotations[1], seed=seeds[1])
    with pytest.raises(IKInputError) as batch:
        arm.ik_batch(positions, rotations, seeds=seeds)
    assert single.value.argument == single_name
    assert batch.value.argument == argument and batch.value.reason == f"row 1: {single.value.reason}"
    assert str(batch.value) == f"{argument}: row 1: {single.value.reason}"


def test_one_bad_seed_for_a_small_batch_is_refused_at_its_first_row():
    arm = arm_named("wx250s")
    seed = np.full(arm.dof, np.nan)
    with pytest.raises(IKInputError) as single:
        arm.ik([0.3, 0.0, 0.2], seed=seed)
    with pytest.raises(IKInputError) as batch:
        arm.ik_batch([[0.3, 0.0, 0.2], [0.3, 0.1, 0.2]], seeds=seed)
    assert str(batch.value) == f"seeds: row 0: {single.value.reason}"
