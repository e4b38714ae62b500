"""Recordings (format 1, CSV) round-trip and refuse bad files; playback follows them within the limits."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest

from armd.errors import ConfigError
from armd.motion.playback import plan_playback
from armd.motion.recording import FORMAT_LINE, Recording, RecordingWriter, parse_recording, read_recording

NAMES = ("j1", "j2")
REVOLUTE = (True, False)
VELOCITY = np.array([2.0, 0.5])
ACCELERATION = np.array([5.0, 2.0])


def recorded(t: np.ndarray, q: np.ndarray, gripper: np.ndarray | None = None) -> str:
    stream = io.StringIO()
    writer = RecordingWriter(stream, NAMES, REVOLUTE, gripper is not None)
    for index, time in enumerate(t):
        writer.write(float(time), q[index], None if gripper is None else float(gripper[index]))
    return stream.getvalue()


def test_a_recording_reads_back_exactly_with_the_standard_library_and_ours(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 51)
    q = np.column_stack([np.sin(t), 0.1 * t])
    text = recorded(t, q, gripper=np.full(51, 0.25))
    assert text.splitlines()[:2] == [FORMAT_LINE, "t [s],j1 [rad],j2 [m],gripper [rad]"]
    path = tmp_path / "wave.csv"
    path.write_text(text)
    back = read_recording(path, NAMES, REVOLUTE)
    np.testing.assert_array_equal(back.t, t)
    np.testing.assert_array_equal(back.q, q)
    assert back.gripper is not None and np.all(back.gripper == 0.25)
    import csv

    rows = list(csv.DictReader(text.splitlines()[1:]))
    assert float(rows[10]["j1 [rad]"]) == q[10, 0]


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("t,j1\n", "x.csv:1: not an armd recording"),
        (f"{FORMAT_LINE}\n", "x.csv:2: the header row is missing"),
        (f"{FORMAT_LINE}\nt [s],j2 [m],j1 [rad]\n0,0,0\n", "x.csv:2: the columns are t [s], j2 [m], j1 [rad]"),
        (f"{FORMAT_LINE}\nt [s],j1 [rad],j2 [m]\n", "x.csv:3: the recording has no samples"),
        (f"{FORMAT_LINE}\nt [s],j1 [rad],j2 [m]\n0,0,0\n0.1,0\n", "x.csv:4: 2 values for 3 columns"),
        (f"{FORMAT_LINE}\nt [s],j1 [rad],j2 [m]\n0,0,0\n0.1,nan,0\n", "x.csv:4:2: j1 [rad]: 'nan' is not finite"),
        (f"{FORMAT_LINE}\nt [s],j1 [rad],j2 [m]\n0,0,zero\n", "x.csv:3:3: j2 [m]: 'zero' is not a number"),
        (f"{FORMAT_LINE}\nt [s],j1 [rad],j2 [m]\n0,0,0\n0.2,0,0\n0.2,0,0\n", "x.csv:5: t [s] must increase"),
    ],
    ids=["no-format-line", "no-header", "wrong-columns", "empty", "short-row", "nan", "text", "time-repeats"],
)
def test_a_bad_recording_names_the_line_and_column(text: str, problem: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_recording(text, "x.csv", NAMES, REVOLUTE)
    assert caught.value.problems[0].startswith(problem), caught.value.problems


def sampled(trajectory, steps: int = 4000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times = np.linspace(0.0, trajectory.duration, steps)
    positions, velocities = zip(*(trajectory.sample(float(time)) for time in times), strict=True)
    return times, np.array(positions), np.array(velocities)


def test_a_gentle_recording_plays_at_its_own_pace_through_every_sample() -> None:
    """A recording that starts and ends still (as a person's does) and stays well inside the limits."""
    t = np.linspace(0.0, 2.0, 41)
    still_ends = 1.0 - np.cos(np.pi * t / 2.0)
    q = np.column_stack([0.3 * still_ends, 0.05 * still_ends])
    trajectory = plan_playback(Recording(NAMES, t, q, None), VELOCITY, ACCELERATION)
    assert trajectory.slowed == 1.0 and trajectory.duration == pytest.approx(2.0)
    for time, expected in zip(t[::5], q[::5], strict=True):
        np.testing.assert_allclose(trajectory.sample(float(time))[0], expected, atol=1e-12)
    np.testing.assert_array_equal(trajectory.sample(99.0)[0], q[-1])


def test_playback_starts_and_ends_at_rest() -> None:
    t = np.linspace(0.0, 1.0, 11)
    q = np.column_stack([t, 0.1 * t])  # moving at constant speed from the first sample to the last
    trajectory = plan_playback(Recording(NAMES, t, q, None), VELOCITY, ACCELERATION)
    np.testing.assert_array_equal(trajectory.sample(0.0)[1], np.zeros(2))
    np.testing.assert_allclose(trajectory.sample(trajectory.duration - 1e-12)[1], np.zeros(2), atol=1e-9)


def test_a_recording_too_fast_for_the_limits_is_slowed_and_stays_within_them() -> None:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 26)
    q = np.column_stack([np.cumsum(rng.normal(0, 0.2, 26)), np.cumsum(rng.normal(0, 0.05, 26))])
    trajectory = plan_playback(Recording(NAMES, t, q, None), VELOCITY, ACCELERATION, speed=2.0)
    assert trajectory.slowed > 1.0
    times, positions, velocities = sampled(trajectory)
    assert np.all(np.abs(velocities) <= VELOCITY * (1 + 1e-9))
    accelerations = np.diff(velocities, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(accelerations) <= ACCELERATION * 1.01)
    assert np.all(positions >= q.min(axis=0) - 1e-12) and np.all(positions <= q.max(axis=0) + 1e-12)


@pytest.mark.parametrize("speed", [0.0, -1.0, 1e-9, 100.0, math.nan])
def test_playback_speed_outside_its_range_is_refused(speed: float) -> None:
    t = np.linspace(0.0, 1.0, 3)
    with pytest.raises(ValueError, match="speed: must be within"):
        plan_playback(Recording(NAMES, t, np.zeros((3, 2)), None), VELOCITY, ACCELERATION, speed=speed)


def test_the_gripper_column_plays_through_every_sample_on_the_joints_time_scale() -> None:
    t = np.linspace(0.0, 1.0, 11)
    q = np.column_stack([8.0 * t, 0.0 * t])  # too fast for j1: the playback is stretched
    gripper = 0.5 - 0.8 * t
    trajectory = plan_playback(Recording(NAMES, t, q, gripper), VELOCITY, ACCELERATION)
    assert trajectory.stretch > 1.0
    for time, expected in zip(t, gripper, strict=True):
        assert trajectory.gripper_goal(float(time) * trajectory.stretch) == pytest.approx(expected, abs=1e-12)
    assert trajectory.gripper_goal(99.0) == pytest.approx(gripper[-1])
    assert plan_playback(Recording(NAMES, t, q, None), VELOCITY, ACCELERATION).gripper_goal(0.5) is None


def test_a_sequence_asks_the_gripper_for_the_running_playback_or_the_next_ones_start() -> None:
    from armd.motion.profile import plan_joint_move
    from armd.motion.sequence import TrajectorySequence

    t = np.linspace(0.0, 1.0, 11)
    q = np.column_stack([0.1 * t, 0.0 * t])
    playback = plan_playback(Recording(NAMES, t, q, 0.2 + 0.1 * t), VELOCITY, ACCELERATION)
    approach = plan_joint_move(np.array([0.5, 0.1]), q[0], VELOCITY, ACCELERATION)
    sequence = TrajectorySequence([approach, playback])
    assert sequence.gripper_goal(0.0) == pytest.approx(0.2)  # on the way to the first sample
    assert sequence.gripper_goal(approach.duration + playback.duration) == pytest.approx(0.3)
    assert TrajectorySequence([approach]).gripper_goal(0.0) is None
