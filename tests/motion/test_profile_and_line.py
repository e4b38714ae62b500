"""Trajectories: limits never exceeded, joints arrive together, endpoints exact, blends continuous, lines straight."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armd import load_arm
from armd.errors import UnreachableError
from armd.motion import line
from armd.motion.line import plan_line
from armd.motion.profile import plan_joint_move, plan_stop, scaled_limits

DT = 1e-3  # sampling step of the fixed-duration checks [s]
SAMPLES = 1500  # samples per trajectory in the randomised checks
EPS = 1e-9  # float slack of the checks


def step_for(trajectory) -> float:
    """A sampling step giving about SAMPLES samples over the trajectory."""
    return max(trajectory.duration / SAMPLES, 1e-4)


def sample_all(motion, dt: float = DT):
    """Times, positions and velocities sampled every dt through the end (and a bit past it)."""
    times = np.arange(0.0, motion.duration + 5 * dt, dt)
    samples = [motion.sample(t) for t in times]
    return times, np.array([s[0] for s in samples]), np.array([s[1] for s in samples])


def assert_within_limits(trajectory, vmax, amax, v0=None) -> None:
    """Velocity within max(vmax, |v0|), acceleration (finite differences of velocity) within amax."""
    dt = step_for(trajectory)
    _, positions, velocities = sample_all(trajectory, dt)
    speed_bound = np.maximum(vmax, np.abs(v0)) if v0 is not None else vmax
    assert np.all(np.abs(velocities) <= speed_bound * (1 + 1e-9) + EPS)
    accelerations = np.diff(velocities, axis=0) / dt
    assert np.all(np.abs(accelerations) <= amax * (1 + 1e-6) + 1e-6)
    # velocity is the derivative of position: no position jump hides behind a smooth velocity
    mean_velocity = np.diff(positions, axis=0) / dt
    assert np.all(np.abs(mean_velocity) <= speed_bound * (1 + 1e-6) + 1e-6)


dofs = st.integers(min_value=1, max_value=6)


@st.composite
def moves(draw, moving_start: bool = False):
    """A random start, goal, limit set (and start velocity) for 1..6 joints."""
    n = draw(dofs)
    floats = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)
    start = np.array(draw(st.lists(floats, min_size=n, max_size=n)))
    goal = np.array(draw(st.lists(floats, min_size=n, max_size=n)))
    vmax = np.array(draw(st.lists(st.floats(0.1, 5.0), min_size=n, max_size=n)))
    amax = np.array(draw(st.lists(st.floats(0.2, 20.0), min_size=n, max_size=n)))
    if not moving_start:
        return start, goal, vmax, amax, np.zeros(n)
    fraction = np.array(draw(st.lists(st.floats(-1.5, 1.5), min_size=n, max_size=n)))
    return start, goal, vmax, amax, fraction * vmax


@settings(max_examples=60, deadline=None, derandomize=True)
@given(moves())
def test_joint_move_from_rest_respects_limits_and_arrives_together(move) -> None:
    start, goal, vmax, amax, _ = move
    trajectory = plan_joint_move(start, goal, vmax, amax)
    assert_within_limits(trajectory, vmax, amax)
    position, velocity = trajectory.sample(trajectory.duration)
    assert np.array_equal(position, goal) and np.all(velocity == 0.0)
    np.testing.assert_allclose(trajectory.sample(0.0)[0], start, atol=1e-12)
    # every joint that has somewhere to go is still moving just before the end: they arrive together
    _, late_velocity = trajectory.sample(trajectory.duration * (1 - 1e-3))
    moving = np.abs(goal - start) > 1e-6
    assert np.all(np.abs(late_velocity[moving]) > 0.0)
    # and the continuous end matches the exact goal
    np.testing.assert_allclose(trajectory.sample(trajectory.duration - 1e-9)[0], goal, atol=1e-6)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(moves(moving_start=True))
def test_blend_from_motion_respects_limits_and_starts_with_current_velocity(move) -> None:
    start, goal, vmax, amax, v0 = move
    trajectory = plan_joint_move(start, goal, vmax, amax, v0)
    assert_within_limits(trajectory, vmax, amax, v0)
    position, velocity = trajectory.sample(0.0)
    np.testing.assert_allclose(position, start, atol=1e-12)
    np.testing.assert_allclose(velocity, v0, atol=1e-12)
    assert np.array_equal(trajectory.sample(trajectory.duration + 1.0)[0], goal)
    np.testing.assert_allclose(trajectory.sample(trajectory.duration - 1e-9)[0], goal, atol=1e-6)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(moves(moving_start=True))
def test_positions_at_many_times_are_the_samples_at_each(move) -> None:
    start, goal, vmax, amax, v0 = move
    trajectory = plan_joint_move(start, goal, vmax, amax, v0)
    times = np.linspace(-0.1, trajectory.duration + 0.1, 37)
    expected = np.array([trajectory.sample(t)[0] for t in times])
    np.testing.assert_array_equal(trajectory.positions(times), expected)


def test_slowest_joint_moves_time_optimally() -> None:
    # joint 0: 2 rad at 1 rad/s and 1 rad/s²: ramp 1 s, cruise 1 s, ramp 1 s
    trajectory = plan_joint_move([0.0, 0.0], [2.0, 0.1], np.array([1.0, 1.0]), np.array([1.0, 1.0]))
    assert trajectory.duration == pytest.approx(3.0)
    assert trajectory.sample(1.5)[1][0] == pytest.approx(1.0)


def test_triangular_move_when_the_cruise_speed_is_never_reached() -> None:
    trajectory = plan_joint_move([0.0], [1.0], np.array([10.0]), np.array([1.0]))
    assert trajectory.duration == pytest.approx(2.0)
    assert trajectory.sample(1.0)[1][0] == pytest.approx(1.0)


def test_goal_equal_to_start_is_an_empty_move() -> None:
    trajectory = plan_joint_move([0.5, -0.2], [0.5, -0.2], np.ones(2), np.ones(2))
    assert trajectory.duration == 0.0
    assert np.array_equal(trajectory.sample(0.0)[0], [0.5, -0.2])


def test_blend_toward_a_goal_behind_reverses_without_velocity_jump() -> None:
    trajectory = plan_joint_move([0.0], [-0.5], np.array([1.0]), np.array([2.0]), [1.0])
    _, positions, velocities = sample_all(trajectory)
    assert positions.max() == pytest.approx(0.25, abs=1e-3)  # the stopping distance v²/2a
    assert np.all(np.abs(np.diff(velocities[:, 0])) <= 2.0 * DT + EPS)
    assert positions[-1, 0] == -0.5


def test_blend_brakes_harder_than_its_speed_scale_to_stay_inside_the_range() -> None:
    # moving at 1 rad/s, 0.1 rad below the upper limit: a=0.5 would need 1 rad to stop
    lower, upper = np.array([-1.0]), np.array([1.0])
    trajectory = plan_joint_move(
        [0.9], [0.0], np.array([0.5]), np.array([0.5]), [1.0], brake_limit=np.array([10.0]), lower=lower, upper=upper
    )
    _, positions, _ = sample_all(trajectory)
    assert positions.max() <= upper[0] + EPS


@settings(max_examples=40, deadline=None, derandomize=True)
@given(moves(moving_start=True))
def test_stop_decelerates_within_limits_and_holds(move) -> None:
    start, _, vmax, amax, v0 = move
    trajectory = plan_stop(start, v0, amax)
    assert_within_limits(trajectory, vmax, amax, v0)
    np.testing.assert_allclose(trajectory.sample(0.0)[1], v0, atol=1e-12)
    position, velocity = trajectory.sample(trajectory.duration)
    assert np.all(velocity == 0.0)
    np.testing.assert_allclose(position, trajectory.sample(trajectory.duration - 1e-9)[0], atol=1e-6)
    # the joints keep their velocity ratio: the arm stops along its direction of motion
    direction = position - start
    if np.linalg.norm(v0) > 0:
        cross = np.linalg.norm(direction * np.linalg.norm(v0) - v0 * (direction @ v0) / np.linalg.norm(v0))
        assert cross <= 1e-9


LINE_TOLERANCE = 0.001  # the tool may leave the segment by this much [m]
LINE_ARMS = {name: load_arm(name) for name in ("wx250s", "openmanipulator_x")}
# (start joint angles, tool displacement [m]) per arm: lines through the workspace in several directions
LINES = {
    "wx250s": [
        (np.array([0.0, -0.35, 0.52, 0.0, 0.79, 0.0]), np.array([0.05, 0.08, -0.06])),
        (np.array([0.4, 0.1, 0.2, 0.3, 0.5, -0.2]), np.array([-0.10, -0.05, 0.04])),
    ],
    "openmanipulator_x": [
        (np.array([0.0, -0.3, 0.4, 0.6]), np.array([0.04, 0.05, -0.03])),
        (np.array([-0.5, 0.2, -0.1, 0.4]), np.array([-0.03, 0.06, 0.05])),
    ],
}


def distance_to_segment(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance of each point (N, 3) to the segment start..end."""
    direction = end - start
    along = np.clip((points - start) @ direction / (direction @ direction), 0.0, 1.0)
    return np.linalg.norm(points - (start + along[:, None] * direction), axis=1)


@pytest.mark.parametrize(("name", "line"), [(n, i) for n in LINES for i in range(len(LINES[n]))])
def test_line_stays_within_1_mm_of_the_segment_and_within_the_limits(name: str, line: int) -> None:
    arm = LINE_ARMS[name]
    start_q, displacement = LINES[name][line]
    start_pose = arm.fk(start_q)
    target = start_pose[:3, 3] + displacement
    rotation = start_pose[:3, :3] if arm.dof >= 6 else None  # a 6-DOF arm keeps its orientation
    vmax, amax = scaled_limits(arm, 1.0)
    line_motion, last = plan_line(arm, start_q, target, vmax, amax, rotation=rotation)
    _, positions, _ = sample_all(line_motion, step_for(line_motion))
    tool = arm.fk(positions)[:, :3, 3]
    assert np.max(distance_to_segment(tool, start_pose[:3, 3], target)) <= LINE_TOLERANCE
    assert np.linalg.norm(tool[-1] - target) <= 1e-4 and last.success
    np.testing.assert_allclose(positions[0], start_q, atol=1e-12)
    assert np.all(positions >= arm.lower) and np.all(positions <= arm.upper)
    assert_within_limits(line_motion, vmax, amax)


def test_line_out_of_reach_fails_naming_where_along_the_line() -> None:
    arm = LINE_ARMS["wx250s"]
    start_q = np.array(arm.rest)
    start = arm.fk(start_q)[:3, 3]
    far = start + np.array([0.8, 0.0, 0.0])  # the arm reaches about 0.65 m
    vmax, amax = scaled_limits(arm, 1.0)
    with pytest.raises(UnreachableError) as caught:
        plan_line(arm, start_q, far, vmax, amax)
    data = caught.value.data
    assert 0.0 < data["fraction"] < 1.0
    assert data["along"] == pytest.approx(data["fraction"] * 0.8)
    assert f"{data['along']:.3f} m" in str(caught.value) and "nothing moved" in str(caught.value)


def test_line_with_a_joint_jump_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    arm = LINE_ARMS["wx250s"]
    monkeypatch.setattr(line, "MAX_JOINT_STEP", 1e-5)
    start_q = np.array(arm.rest)
    target = arm.fk(start_q)[:3, 3] + np.array([0.0, 0.05, 0.0])
    vmax, amax = scaled_limits(arm, 1.0)
    with pytest.raises(UnreachableError, match="would jump"):
        plan_line(arm, start_q, target, vmax, amax)


@st.composite
def blends_inside_a_range(draw):
    """Joints moving inside [-1, 1], each still able to stop there at full acceleration; a new goal; a lower scale."""
    n = draw(dofs)
    full = np.array(draw(st.lists(st.floats(0.5, 20.0), min_size=n, max_size=n)))
    start = np.array(draw(st.lists(st.floats(-0.99, 0.99), min_size=n, max_size=n)))
    direction = np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=n, max_size=n)))
    room = np.where(direction > 0, 1.0 - start, start + 1.0)
    fraction = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)))
    v0 = direction * np.sqrt(2.0 * full * room) * fraction  # stoppable within the range at full acceleration
    goal = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
    scale = draw(st.floats(0.05, 1.0))
    vmax = np.maximum(np.abs(v0), 0.1) * scale
    return start, goal, v0, vmax, full * scale * scale, full


@settings(max_examples=60, deadline=None, derandomize=True)
@given(blends_inside_a_range())
def test_a_blend_never_leaves_the_joint_range(blend) -> None:
    start, goal, v0, vmax, scaled, full = blend
    lower, upper = -np.ones(len(start)), np.ones(len(start))
    motion = plan_joint_move(start, goal, vmax, scaled, v0, brake_limit=full, lower=lower, upper=upper)
    _, positions, _ = sample_all(motion, step_for(motion))
    assert np.all(positions >= lower - 1e-9) and np.all(positions <= upper + 1e-9)
    assert_within_limits(motion, vmax, full, v0)
