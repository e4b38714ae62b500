"""A controller stepped by hand on a fake bus: what the controller-layer tests drive cycle by cycle."""

from __future__ import annotations

import numpy as np

from armd.arm import Arm
from armd.control.controller import Controller
from tests.support.fake_bus import FakeBus, FakeClock


def stepped_controller(arm: Arm, q: np.ndarray) -> tuple[Controller, FakeBus, FakeClock]:
    """A manually stepped controller on a fake bus standing at ``q``, torque on."""
    clock = FakeClock()
    bus = FakeBus(arm.spec, q, torque=True)
    controller = Controller(arm, bus, clock=clock)
    controller.start(thread=False)
    return controller, bus, clock
