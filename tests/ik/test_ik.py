"""Inverse kinematics: round trips on every arm, method and target kind; closed forms; properties; errors."""

from __future__ import annotations

import math
import zlib
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armd import Arm
from armd.description.yaml_reader import bundled_configs
from armd.ik import METHODS
from armd.ik.target import make_target
from tests.support.chains import planar_two_link, skewed_six, without_comfort
from tests.support.kinematic import kinematic_arm

POSITION_TOLERANCE = 1e-4  # [m], the settings' default
ROTATION_TOLERANCE = 1e-3  # [rad]
SIX_DOF_KINDS = ("position", "pose", "axis")
# How many seeded targets each method gets per arm and kind in the round trips, and the share of
# them it must solve. The first-order methods are slow references: fewer targets, lower floors.
SAMPLES = {"lm": 8, "scipy": 4, "jt": 3, "ccd": 3}
NO_CLOCK_S = 1e6  # iterations and restarts bound these solves; the wall clock must not (a busy machine)
SOLVE_RATE_FLOOR = {"lm": 1.0, "scipy": 0.75, "jt": 0.6, "ccd": 0.6}


@cache
def arm_named(name: str) -> Arm:
    """A bundled arm by name, or one of the test chains (loaded once per session)."""
    return Arm(skewed_six()) if name == "skewed_six" else kinematic_arm(name)


def kinds_of(arm: Arm) -> tuple[str, ...]:
    """The target kinds an arm can take in general: a full pose needs six joints."""
    return SIX_DOF_KINDS if arm.dof >= 6 else ("position", "axis")


ARMS = [*bundled_configs(), "skewed_six"]
CASES = [(name, kind) for name in ARMS for kind in kinds_of(arm_named(name))]


def target_of(arm: Arm, q: np.ndarray, kind: str) -> dict:
    """The IK arguments that ask for the tool pose of q: position, and rotation or axis by kind."""
    pose = arm.fk(q)
    target = {"position": pose[:3, 3]}
    if kind == "pose":
        target["rotation"] = pose[:3, :3]
    elif kind == "axis":
        target["axis"] = pose[:3, :3] @ arm.chain.approach
    return target


def errors_of(arm: Arm, q: np.ndarray, target: dict) -> tuple[float, float]:
    """Position [m] and orientation [rad] errors of FK(q) against a target, computed independently."""
    pose = arm.fk(q)
    position_error = float(np.linalg.norm(pose[:3, 3] - target["position"]))
    if "rotation" in target:
        cos_angle = (np.trace(target["rotation"].T @ pose[:3, :3]) - 1.0) / 2.0
        return position_error, math.acos(max(-1.0, min(1.0, cos_angle)))
    if "axis" in target:
        return position_error, math.acos(max(-1.0, min(1.0, float(pose[:3, :3] @ arm.chain.approach @ target["axis"]))))
    return position_error, 0.0


def random_q(arm: Arm, rng: np.random.Generator, count: int) -> np.ndarray:
    """Seeded random configurations within the limits."""
    return rng.uniform(arm.lower, arm.upper, size=(count, arm.dof))


def assert_within_limits(arm: Arm, q: np.ndarray) -> None:
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper), f"q {q} outside the limits"


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize(("name", "kind"), CASES)
def test_round_trip_fk_ik_fk(name, kind, method):
    arm = arm_named(name)
    rng = np.random.default_rng(zlib.crc32(f"{name}/{kind}".encode()))
    solved = 0
    for q in random_q(arm, rng, SAMPLES[method]):
        target = target_of(arm, q, kind)
        result = arm.ik(
            target["position"], target.get("rotation"), axis=target.get("axis"), method=method, time_limit=NO_CLOCK_S
        )
        assert_within_limits(arm, result.q)
        position_error, rotation_error = errors_of(arm, result.q, target)
        # The reported errors are those of the returned q, and success is judged on them.
        assert result.position_error == pytest.approx(position_error, abs=1e-9)
        assert result.rotation_error == pytest.approx(rotation_error, abs=1e-6)
        assert result.success == (position_error <= POSITION_TOLERANCE and rotation_error <= ROTATION_TOLERANCE)
        assert result.method == method
        solved += result.success
    assert solved >= SOLVE_RATE_FLOOR[method] * SAMPLES[method]


def point_down_configurations(arm: Arm, rng: np.random.Generator, count: int) -> np.ndarray:
    """OpenMANIPULATOR-X configurations whose tool points straight down: pitch q2 + q3 + q4 = π/2."""
    found = []
    while len(found) < count:
        q = rng.uniform(arm.lower, arm.upper)
        q[3] = math.pi / 2 - q[1] - q[2]
        if arm.lower[3] <= q[3] <= arm.upper[3]:
            found.append(q)
    return np.array(found)


@pytest.mark.parametrize("method", ["lm", "scipy"])
def test_four_dof_arm_points_down(method):
    arm = arm_named("openmanipulator_x")
    down = np.array([0.0, 0.0, -1.0])
    for q in point_down_configurations(arm, np.random.default_rng(4), 6):
        position = arm.fk(q)[:3, 3]
        result = arm.ik(position, axis=down, method=method)
        assert result.success, (q, result)
        assert np.allclose(arm.fk(result.q)[:3, 3], position, atol=POSITION_TOLERANCE)
        assert arm.fk(result.q)[:3, :3] @ arm.chain.approach @ down >= math.cos(ROTATION_TOLERANCE)


def test_four_dof_arm_cannot_take_an_axis_outside_its_vertical_plane():
    arm = arm_named("openmanipulator_x")
    # A point straight ahead with the gripper pointing sideways: no 4-DOF pose has that.
    sideways = np.array([0.0, 1.0, 0.0])
    result = arm.ik([0.2, 0.0, 0.1], axis=sideways)
    assert not result.success
    assert_within_limits(arm, result.q)
    # The remaining angle is reported, that of the returned q.
    _, angle = errors_of(arm, result.q, {"position": np.zeros(3), "axis": sideways})
    assert result.rotation_error == pytest.approx(angle, abs=1e-6)
    assert result.rotation_error > ROTATION_TOLERANCE


def planar_solutions(l1: float, l2: float, x: float, y: float) -> list[np.ndarray]:
    """Both closed-form solutions (elbow up, elbow down) of the planar two-link arm."""
    cos_elbow = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    solutions = []
    for elbow in (math.acos(cos_elbow), -math.acos(cos_elbow)):
        shoulder = math.atan2(y, x) - math.atan2(l2 * math.sin(elbow), l1 + l2 * math.cos(elbow))
        solutions.append(np.array([shoulder, elbow]))
    return solutions


@pytest.mark.parametrize("method", list(METHODS))
def test_planar_arm_matches_the_closed_form_on_both_elbow_branches(method):
    arm = Arm(planar_two_link(0.3, 0.2))
    for x, y in [(0.35, 0.1), (0.1, 0.3), (-0.2, -0.25)]:
        for expected in planar_solutions(0.3, 0.2, x, y):
            seed = expected + np.array([0.15, -0.2])  # near this branch
            result = arm.ik([x, y, 0.0], seed=seed, method=method)
            assert result.success, (method, x, y, result)
            wrapped = (result.q - expected + math.pi) % (2 * math.pi) - math.pi
            assert np.allclose(wrapped, 0.0, atol=1e-3), (result.q, expected)


def test_unreachable_point_gives_the_closest_point_on_the_reach_sphere():
    arm = Arm(planar_two_link(0.3, 0.2))
    target = np.array([0.4, 0.6, 0.0])  # 0.72 m away; the arm reaches 0.5 m
    result = arm.ik(target)
    assert not result.success
    tool = arm.fk(result.q)[:3, 3]
    closest = target / np.linalg.norm(target) * 0.5
    assert np.allclose(tool, closest, atol=1e-3)
    assert result.position_error == pytest.approx(np.linalg.norm(target) - 0.5, abs=1e-3)
    assert abs(result.q[1]) < 0.05  # straight out, no wild elbow


def test_unreachable_target_of_a_six_dof_arm_is_the_straight_reach_toward_it():
    arm = arm_named("wx250s")
    target = np.array([0.0, 0.9, 0.4])
    result = arm.ik(target)
    assert not result.success
    assert_within_limits(arm, result.q)
    tool = arm.fk(result.q)[:3, 3]
    # The tool ends on the line from the shoulder toward the target, as far out as the arm goes.
    shoulder = arm.joint_frames(arm.rest)[2, :3, 3]
    toward = (target - shoulder) / np.linalg.norm(target - shoulder)
    assert np.linalg.norm(np.cross(tool - shoulder, toward)) < 5e-3
    assert result.position_error == pytest.approx(np.linalg.norm(target - tool))
    # No wild angles: the rolls, which do not move the tool of a straight arm, stay as they rest.
    assert abs(result.q[3] - arm.rest[3]) < 0.05 and abs(result.q[5] - arm.rest[5]) < 0.05


@pytest.mark.parametrize("kind", ["position", "axis"])
def test_redundant_arm_returns_the_solution_near_its_seed(kind):
    arm = Arm(without_comfort(arm_named("wx250s").spec))
    rng = np.random.default_rng(11)
    for q in random_q(arm, rng, 4):
        target = target_of(arm, q, kind)
        seed = q + rng.normal(0.0, 0.05, arm.dof)
        seed = np.clip(seed, arm.lower, arm.upper)
        result = arm.ik(target["position"], axis=target.get("axis"), seed=seed)
        assert result.success
        assert np.linalg.norm(result.q - seed) <= np.linalg.norm(q - seed) + 0.05
        assert result.restarts == 0


def test_solution_near_the_seed_is_kept_for_a_full_pose():
    arm = Arm(without_comfort(arm_named("wx250s").spec))
    rng = np.random.default_rng(12)
    for q in random_q(arm, rng, 4):
        target = target_of(arm, q, "pose")
        seed = np.clip(q + rng.normal(0.0, 0.05, arm.dof), arm.lower, arm.upper)
        result = arm.ik(target["position"], target["rotation"], seed=seed)
        assert result.success
        assert np.allclose(result.q, q, atol=1e-2)


def test_a_seed_on_the_solution_returns_it_at_once():
    arm = arm_named("wx250s")
    q = np.array([0.4, -0.3, 0.5, 0.2, 0.6, -0.1])
    target = target_of(arm, q, "pose")
    result = arm.ik(target["position"], target["rotation"], seed=q)
    assert result.success and result.iterations == 0
    assert np.array_equal(result.q, q)


def test_a_target_needing_a_joint_at_its_limit_is_met():
    arm = arm_named("wx250s")
    q = np.array([0.3, arm.upper[1], -0.4, 0.2, arm.lower[4], 0.1])
    for kind in SIX_DOF_KINDS:
        target = target_of(arm, q, kind)
        result = arm.ik(target["position"], target.get("rotation"), axis=target.get("axis"))
        assert result.success, (kind, result)


def test_margin_penalty_does_not_stop_a_target_inside_the_margin():
    arm = arm_named("wx250s")
    q = np.array([0.3, arm.upper[1] - 0.01, -0.4, 0.2, 0.5, 0.1])
    target = target_of(arm, q, "pose")
    result = arm.ik(target["position"], target["rotation"], limit_margin=0.1)
    assert result.success


def test_restarts_are_counted_and_the_same_inputs_give_the_same_q():
    arm = arm_named("wx250s")
    rng = np.random.default_rng(13)
    for q in random_q(arm, rng, 5):
        target = target_of(arm, q, "pose")
        first = arm.ik(target["position"], target["rotation"])
        again = arm.ik(target["position"], target["rotation"])
        fresh = Arm(arm.spec).ik(target["position"], target["rotation"])
        assert np.array_equal(first.q, again.q) and np.array_equal(first.q, fresh.q)
        assert first.iterations == again.iterations and first.restarts == again.restarts


def test_no_restarts_when_told_so():
    arm = arm_named("openmanipulator_x")
    result = arm.ik([0.2, 0.3, 0.9], restarts=0)
    assert not result.success and result.restarts == 0


def test_the_wall_clock_cap_cuts_short_and_says_so():
    arm = arm_named("wx250s")
    result = arm.ik([2.0, 0.0, 0.0], time_limit=1e-9, restarts=50)
    assert result.timed_out and not result.success
    assert result.restarts < 50
    assert_within_limits(arm, result.q)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    position=st.tuples(*[st.floats(-0.8, 0.8)] * 3),
    seed=st.lists(st.floats(-4.0, 4.0), min_size=6, max_size=6),
    method=st.sampled_from(["lm", "jt", "ccd"]),
)
def test_any_target_from_any_seed_gives_q_within_limits_and_deterministic(position, seed, method):
    # Deterministic by counts: the wall-clock cap (1 s by default) is lifted far beyond the ~0.05 s
    # of CPU these solves take, else a loaded machine makes one of the two calls stop early.
    arm = arm_named("wx250s")
    result = arm.ik(position, seed=seed, method=method, restarts=2, max_iterations=20, time_limit=60.0)
    assert_within_limits(arm, result.q)
    assert np.all(np.isfinite(result.q))
    again = arm.ik(position, seed=seed, method=method, restarts=2, max_iterations=20, time_limit=60.0)
    assert np.array_equal(result.q, again.q)


@settings(max_examples=25, deadline=None)
@given(
    rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3),
    position=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
)
def test_any_pose_target_gives_q_within_limits(rpy, position):
    from armd import rpy_to_matrix

    arm = arm_named("wx250s")
    result = arm.ik(position, rpy_to_matrix(*rpy), restarts=1, max_iterations=20)
    assert_within_limits(arm, result.q)
    met = result.position_error <= POSITION_TOLERANCE and result.rotation_error <= ROTATION_TOLERANCE
    assert result.success == met


BAD_CALLS = [
    ({"position": [0.1, 0.2]}, "position"),
    ({"position": [0.1, math.nan, 0.2]}, "position"),
    ({"position": [0.1, math.inf, 0.2]}, "position"),
    ({"position": "here"}, "position"),
    ({"position": [0.2, 0, 0.1], "rotation": np.eye(3) * 2}, "rotation"),
    ({"position": [0.2, 0, 0.1], "rotation": np.diag([1.0, 1.0, -1.0])}, "rotation"),
    ({"position": [0.2, 0, 0.1], "rotation": np.eye(2)}, "rotation"),
    ({"position": [0.2, 0, 0.1], "rotation": np.full((3, 3), math.nan)}, "rotation"),
    ({"position": [0.2, 0, 0.1], "rotation": np.eye(3), "axis": [0, 0, -1]}, "rotation, axis"),
    ({"position": [0.2, 0, 0.1], "axis": [0, 0, 0]}, "axis"),
    ({"position": [0.2, 0, 0.1], "axis": [0, math.nan, 1]}, "axis"),
    ({"position": [0.2, 0, 0.1], "seed": [0.0] * 5}, "seed"),
    ({"position": [0.2, 0, 0.1], "seed": [math.nan] * 6}, "seed"),
    ({"position": np.array([0.1, math.nan, 0.2])}, "position"),  # float64 arrays: ``make_target``'s fast path
    ({"position": np.array([0.1, -math.inf, 0.2])}, "position"),
    ({"position": [0.2, 0, 0.1], "rotation": np.eye(3) + 1e-5}, "rotation"),
    ({"position": [0.2, 0, 0.1], "seed": np.full(6, math.inf)}, "seed"),
    ({"position": [0.2, 0, 0.1], "method": "newton"}, "method"),
    ({"position": [0.2, 0, 0.1], "tolerance": 1e-3}, "options"),
    ({"position": [0.2, 0, 0.1], "max_iterations": 0}, "max_iterations"),
    ({"position": [0.2, 0, 0.1], "position_tolerance": -1.0}, "position_tolerance"),
]


@pytest.mark.parametrize(("call", "named"), BAD_CALLS)
def test_bad_input_is_refused_naming_the_argument(call, named):
    arm = arm_named("wx250s")
    with pytest.raises(ValueError, match=f"^{named}:"):
        arm.ik(**call)


def test_a_float64_target_is_copied_and_a_finite_one_accepted_whatever_its_sum():
    position, rotation = np.array([0.3, 0.0, 0.2]), np.eye(3)
    target = make_target(position, rotation)
    position[0] = rotation[0, 0] = 9.0  # the caller's arrays change afterwards: the target does not
    assert target.position[0] == 0.3 and target.rotation[0, 0] == 1.0
    huge = make_target(np.array([1e308, 1e308, 0.0]))  # finite, though the fast path's sum overflows
    assert huge.position.tolist() == [1e308, 1e308, 0.0]



def test_a_result_owns_its_q_when_the_default_seed_answers():
    arm = arm_named("wx250s")
    rest = arm.model.rest.copy()
    pose = arm.fk(rest)
    result = arm.ik(pose[:3, 3], pose[:3, :3])  # no seed: the rest pose meets the target and is the answer
    assert np.array_equal(result.q, rest) and result.method == "closed_form"
    result.q[:] = 0.5  # the caller's to change: the model's rest pose, the next solves' default seed, does not
    assert np.array_equal(arm.model.rest, rest)


BATCH_CASES = [
    (name, kind) for name in bundled_configs() for kind in ("position", "pose")
    if kind == "position" or arm_named(name).dof >= 6  # a full pose needs six joints
]  # fmt: skip


@pytest.mark.parametrize(("name", "kind"), BATCH_CASES)
def test_batch_solves_what_single_solves_and_reports_honestly(name, kind):
    arm = arm_named(name)
    rng = np.random.default_rng(21)
    poses = arm.fk(random_q(arm, rng, 60))
    rotations = poses[:, :3, :3] if kind == "pose" else None
    result = arm.ik_batch(poses[:, :3, 3], rotations)
    assert result.q.shape == (60, arm.dof) and result.success.shape == (60,)
    assert np.all((result.q >= arm.lower) & (result.q <= arm.upper))
    assert result.solve_rate >= 0.98
    reached = arm.fk(result.q)
    position_error = np.linalg.norm(reached[:, :3, 3] - poses[:, :3, 3], axis=1)
    assert np.allclose(result.position_error, position_error)
    assert np.all(position_error[result.success] <= POSITION_TOLERANCE)
    if rotations is not None:
        cos_angle = (np.trace(np.transpose(rotations, (0, 2, 1)) @ reached[:, :3, :3], axis1=1, axis2=2) - 1) / 2
        assert np.allclose(result.rotation_error, np.arccos(np.clip(cos_angle, -1, 1)), atol=1e-6)
        assert np.all(result.rotation_error[result.success] <= ROTATION_TOLERANCE)
    else:
        assert np.all(result.rotation_error == 0.0)


def test_batch_from_seeds_is_deterministic_and_takes_unreachable_rows():
    arm = arm_named("wx250s")
    rng = np.random.default_rng(22)
    poses = arm.fk(random_q(arm, rng, 40))
    positions = poses[:, :3, 3].copy()
    positions[:5] = [3.0, 0.0, 0.5]  # out of reach
    seeds = random_q(arm, rng, 40)
    first = arm.ik_batch(positions, seeds=seeds)
    again = arm.ik_batch(positions, seeds=seeds)
    assert np.array_equal(first.q, again.q)
    assert not first.success[:5].any() and first.success[5:].all()
    assert np.all(first.position_error[:5] > 2.0)
    assert np.all((first.q >= arm.lower) & (first.q <= arm.upper))


BAD_BATCHES = [
    ({"positions": np.zeros((4, 2))}, "positions"),
    ({"positions": [[0.1, math.nan, 0.2]]}, "positions"),
    ({"positions": np.zeros((2, 3)), "rotations": np.stack([np.eye(3)] * 3)}, "rotations"),
    ({"positions": np.zeros((2, 3)), "rotations": np.stack([np.eye(3), 2 * np.eye(3)])}, "rotations"),
    ({"positions": np.zeros((2, 3)), "seeds": np.zeros((2, 5))}, "seeds"),
    ({"positions": np.zeros((2, 3)), "seeds": np.full((2, 6), math.inf)}, "seeds"),
]


@pytest.mark.parametrize(("call", "named"), BAD_BATCHES)
def test_bad_batch_input_is_refused_naming_the_argument(call, named):
    with pytest.raises(ValueError, match=f"^{named}:"):
        arm_named("wx250s").ik_batch(**call)


def test_restart_starts_are_the_seed_the_named_poses_then_a_fixed_spread_within_limits():
    from armd.ik import KinematicModel

    arm = arm_named("wx250s")
    seed = np.full(arm.dof, 0.1)
    starts = list(arm.model.starts(seed, 12))
    again = list(KinematicModel(arm.spec).starts(seed, 12))
    assert len(starts) == 13 and all(np.array_equal(a, b) for a, b in zip(starts, again, strict=True))
    assert np.array_equal(starts[0], seed)
    named = [arm.rest, *(np.array(pose) for pose in arm.spec.poses.values())]
    assert all(np.allclose(start, pose) for start, pose in zip(starts[1:], named, strict=False))
    spread = np.array(starts[1 + len(named):])
    assert np.all((spread >= arm.lower) & (spread <= arm.upper))
    assert len({tuple(row) for row in spread.round(6)}) == len(spread)


# Targets the arm cannot meet: the closest pose, free joints left as they were, position first.

FAR_POINT = np.array([2.0, 0.0, 0.1])  # far beyond the wx250s's reach, straight ahead
WRIST_SAMPLES = 37  # the scan over the OpenMANIPULATOR-X's wrist: steps of 0.1 rad, an angle found to 0.2°


def max_reach_from_shoulder(arm: Arm) -> tuple[np.ndarray, float]:
    """The shoulder point and the longest distance the tool gets from it: the stretched arm, found
    by maximising that distance over the elbow and wrist angles (FK only, not the IK solver)."""
    from scipy.optimize import minimize

    shoulder = arm.joint_frames(arm.rest)[2, :3, 3]

    def reach(angles: np.ndarray) -> float:
        q = np.zeros(arm.dof)
        q[2], q[4] = angles
        return float(np.linalg.norm(arm.fk(q)[:3, 3] - shoulder))

    grid = [(elbow, wrist) for elbow in np.linspace(arm.lower[2], arm.upper[2], 25)
            for wrist in np.linspace(arm.lower[4], arm.upper[4], 25)]
    start = max(grid, key=lambda angles: reach(np.array(angles)))
    best = minimize(lambda angles: -reach(angles), start, method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-12})
    return shoulder, -float(best.fun)


def assert_stretched_toward(arm: Arm, q: np.ndarray, position_error: float, target: np.ndarray) -> None:
    """The error is the target's distance beyond the reach, and the rolls the task does not need rest."""
    shoulder, reach = max_reach_from_shoulder(arm)
    assert position_error == pytest.approx(np.linalg.norm(target - shoulder) - reach, abs=2e-3)
    forearm_roll, wrist_rotate = 3, 5
    assert abs(q[forearm_roll] - arm.rest[forearm_roll]) < 0.05, q
    assert abs(q[wrist_rotate] - arm.rest[wrist_rotate]) < 0.05, q


def test_far_target_of_a_six_dof_arm_from_rest_keeps_the_free_rolls_at_rest():
    arm = arm_named("wx250s")
    result = arm.ik(FAR_POINT)
    assert not result.success
    assert_within_limits(arm, result.q)
    assert_stretched_toward(arm, result.q, result.position_error, FAR_POINT)
    again = arm.ik(FAR_POINT)
    assert np.array_equal(result.q, again.q)


@pytest.mark.parametrize("reachable_rows", [0, 14])  # the batch's end-game alone; the stragglers' too
def test_far_target_in_a_batch_keeps_the_free_rolls_at_rest(reachable_rows):
    arm = arm_named("wx250s")
    reachable = arm.fk(random_q(arm, np.random.default_rng(23), reachable_rows))[:, :3, 3]
    positions = np.vstack([np.tile(FAR_POINT, (2, 1)), reachable.reshape(-1, 3)])
    result = arm.ik_batch(positions)
    assert result.success[2:].all() and not result.success[:2].any()
    for row in range(2):
        assert_stretched_toward(arm, result.q[row], result.position_error[row], FAR_POINT)
    assert np.array_equal(result.q, arm.ik_batch(positions).q)


def position_solutions(arm: Arm, position: np.ndarray, wrists: int) -> np.ndarray:
    """OpenMANIPULATOR-X configurations within limits putting the tool at ``position``: for each of
    ``wrists`` wrist angles, waist, shoulder and elbow fitted by scipy on FK alone (both headings)."""
    from scipy.optimize import least_squares

    found = []
    waist_axis = arm.joint_frames(arm.rest)[1, :3, 3]
    heading = math.atan2(position[1] - waist_axis[1], position[0] - waist_axis[0])
    for waist in (heading, heading - math.copysign(math.pi, heading or 1.0)):
        start = np.array([waist, 0.0, 0.0])
        for wrist in np.linspace(arm.lower[3], arm.upper[3], wrists):
            def miss(angles, wrist=wrist):
                return arm.fk(np.array([*angles, wrist]))[:3, 3] - position

            fit = least_squares(miss, start, bounds=(arm.lower[:3], arm.upper[:3]), xtol=1e-12, ftol=1e-12)
            if np.linalg.norm(fit.fun) < 1e-7:
                found.append([*fit.x, wrist])
                start = fit.x  # the next wrist angle's solution lies near this one
    return np.array(found)


def test_four_dof_arm_meets_the_position_and_turns_as_close_to_an_impossible_axis_as_it_can():
    arm = arm_named("openmanipulator_x")
    position, sideways = np.array([0.2, 0.0, 0.1]), np.array([0.0, 1.0, 0.0])
    result = arm.ik(position, axis=sideways)
    assert not result.success
    assert result.position_error <= POSITION_TOLERANCE
    solutions = position_solutions(arm, position, WRIST_SAMPLES)
    axes = arm.fk(solutions)[:, :3, :3] @ arm.chain.approach
    smallest = float(np.arccos(np.clip(axes @ sideways, -1.0, 1.0)).min())
    assert result.rotation_error == pytest.approx(smallest, abs=math.radians(0.5))


def rotation_about(vector: np.ndarray) -> np.ndarray:
    """The rotation by a rotation vector [rad] (scipy's Rodrigues)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(vector).as_matrix()


def test_four_dof_arm_meets_the_position_of_a_rotation_it_cannot_take():
    arm = arm_named("openmanipulator_x")
    pose = arm.fk(np.array([0.3, -0.2, 0.4, 0.5]))
    roll = math.radians(30.0)  # about the approach axis: the one turn a 4-DOF arm lacks
    rotation = pose[:3, :3] @ rotation_about(arm.chain.approach * roll)
    result = arm.ik(pose[:3, 3], rotation)
    assert not result.success
    assert result.position_error <= POSITION_TOLERANCE
    solutions = position_solutions(arm, pose[:3, 3], WRIST_SAMPLES)
    turns = np.transpose(arm.fk(solutions)[:, :3, :3], (0, 2, 1)) @ rotation
    smallest = float(np.arccos(np.clip((np.trace(turns, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)).min())
    assert result.rotation_error == pytest.approx(smallest, abs=math.radians(0.5))


def test_an_unreachable_position_with_an_impossible_axis_takes_the_closest_position_first():
    arm = arm_named("openmanipulator_x")
    far = np.array([2.0, 0.0, 0.1])
    closest = arm.ik(far).position_error
    result = arm.ik(far, axis=(0.0, 1.0, 0.0))
    assert not result.success
    assert result.position_error == pytest.approx(closest, abs=1e-5)


def test_targets_next_to_a_limit_are_still_met():
    inside = 0.01  # [rad] inside the limits
    wx = arm_named("wx250s")
    q = np.array([0.3, wx.upper[1] - inside, -0.4, wx.lower[3] + inside, wx.lower[4] + inside, 0.1])
    target = target_of(wx, q, "pose")
    assert wx.ik(target["position"], target["rotation"]).success
    om = arm_named("openmanipulator_x")
    q = np.array([0.2, om.lower[1] + inside, 0.5, om.upper[3] - inside])
    target = target_of(om, q, "axis")
    assert om.ik(target["position"], axis=target["axis"]).success
