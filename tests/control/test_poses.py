"""The controller's named poses: set from the measured pose or given angles, used by home, deleted."""

from __future__ import annotations

import numpy as np
import pytest

from armd import load_arm
from armd.control.controller import Controller
from armd.errors import InvalidParam
from tests.support.fake_bus import FakeBus, FakeClock

ARM = load_arm("openmanipulator_x")
PERIOD = 0.01


def started(positions: np.ndarray) -> tuple[Controller, FakeClock]:
    """A manually stepped controller on a fake bus whose servos stand at ``positions``."""
    clock = FakeClock()
    controller = Controller(ARM, FakeBus(ARM.spec, positions, torque=True), clock=clock)
    controller.start(thread=False)
    return controller, clock


def test_a_pose_set_from_the_measured_position_is_where_home_goes() -> None:
    here = np.array([0.3, -0.2, 0.4, 0.1])
    controller, clock = started(here)
    np.testing.assert_allclose(controller.set_pose("here", None), here)
    controller.home()  # somewhere else first
    for _ in range(2000):
        controller.step()
        clock.advance(PERIOD)
    motion = controller.home("here", speed=1.0)
    for _ in range(2000):
        if motion.done:
            break
        controller.step()
        clock.advance(PERIOD)
    np.testing.assert_allclose(motion.wait(0).q, here)
    assert "here" in controller.poses()


def test_bad_names_and_angles_are_refused_and_change_nothing() -> None:
    controller, _ = started(np.array(ARM.rest))
    before = controller.poses()
    with pytest.raises(InvalidParam, match="reserved"):
        controller.set_pose("rest", None)
    with pytest.raises(InvalidParam, match="use letters"):
        controller.set_pose("two words", None)
    with pytest.raises(InvalidParam, match="outside"):
        controller.set_pose("far", ARM.upper + 0.1)
    with pytest.raises(InvalidParam, match="unknown pose 'nothing'"):
        controller.delete_pose("nothing")
    assert controller.poses().keys() == before.keys()


def test_a_deleted_pose_is_unknown_to_home() -> None:
    controller, _ = started(np.array(ARM.rest))
    controller.set_pose("spot", np.zeros(ARM.dof))
    controller.delete_pose("spot")
    with pytest.raises(InvalidParam, match="unknown pose 'spot'"):
        controller.home("spot")
