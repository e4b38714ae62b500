"""The controller checks every motion for collisions before queueing it; a stop during the check cancels it."""

from __future__ import annotations

import numpy as np
import pytest

import armd.control.controller as controller_module
from armd import load_arm
from armd.control.controller import Controller
from armd.errors import CollisionError, MotionInterrupted
from armd.spec import ControllerSpec
from tests.support.fake_bus import FakeBus, FakeClock

ARM = load_arm("wx250s")
PERIOD = 0.01


def make() -> tuple[Controller, FakeBus, FakeClock]:
    clock = FakeClock()
    bus = FakeBus(ARM.spec, ARM.rest, torque=True)
    controller = Controller(ARM, bus, ControllerSpec(), clock=clock)
    controller.start(thread=False)
    return controller, bus, clock


def test_a_move_through_the_table_is_refused_before_it_is_queued() -> None:
    controller, bus, clock = make()
    written = len(bus.writes)
    with pytest.raises(CollisionError) as refused:
        controller.move_joints(np.array([0.0, 1.9, 0.0, 0.0, 0.0, 0.0]))
    assert refused.value.data["pair"][1] == "floor"
    clock.advance(PERIOD)
    controller.step()
    assert controller.state().mode == "holding"
    assert all(np.allclose(w, ARM.rest) for w in bus.writes[written:])  # nothing moved


def test_a_stop_during_the_check_cancels_the_motion(monkeypatch: pytest.MonkeyPatch) -> None:
    controller, bus, clock = make()
    checked = controller_module.check_request

    def check_then_stop(*args: object) -> None:
        checked(*args)
        controller.stop()  # what a second client does while the first one's move is being checked

    monkeypatch.setattr(controller_module, "check_request", check_then_stop)
    with pytest.raises(MotionInterrupted) as interrupted:
        controller.move_joints(np.array([0.5, *ARM.rest[1:]]))
    assert interrupted.value.data["reason"] == "stop"
    for _ in range(5):
        clock.advance(PERIOD)
        controller.step()
    assert controller.state().mode == "holding"
    assert all(np.allclose(w, ARM.rest) for w in bus.writes)  # the cancelled move never started
