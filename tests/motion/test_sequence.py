"""Trajectories back to back: continuous at the joins, the goal of the last, at rest after."""

from __future__ import annotations

import numpy as np
import pytest

from armd.motion.profile import plan_joint_move
from armd.motion.sequence import TrajectorySequence

LIMITS = (np.array([1.0, 2.0]), np.array([3.0, 4.0]))


def test_parts_are_sampled_from_their_own_starts_and_join_without_a_step() -> None:
    first = plan_joint_move([0.0, 0.0], [0.5, -0.3], *LIMITS)
    second = plan_joint_move([0.5, -0.3], [0.1, 0.4], *LIMITS)
    both = TrajectorySequence([first, second])
    assert both.duration == pytest.approx(first.duration + second.duration)
    np.testing.assert_allclose(both.sample(0.3 * first.duration)[0], first.sample(0.3 * first.duration)[0])
    later = first.duration + 0.4 * second.duration
    np.testing.assert_allclose(both.sample(later)[0], second.sample(0.4 * second.duration)[0])
    times = np.linspace(0.0, both.duration, 2001)
    positions = np.array([both.sample(t)[0] for t in times])
    assert np.max(np.abs(np.diff(positions, axis=0))) < 2.0 * (times[1] - times[0]) * 1.01  # within v_max: no step
    q, v = both.sample(both.duration + 1.0)
    np.testing.assert_allclose(q, [0.1, 0.4])
    np.testing.assert_allclose(v, 0.0)


def test_an_empty_sequence_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one part"):
        TrajectorySequence([])
