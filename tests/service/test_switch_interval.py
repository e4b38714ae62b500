"""The service's controller keeps its period while the event loop is busy: the GIL switches often (issue 14 item 1)."""

from __future__ import annotations

import sys

import pytest

from armd import load_arm
from armd.service.daemon import SWITCH_INTERVAL_S, start_controller
from tests.support.fake_bus import FakeBus


def test_starting_the_controller_shortens_the_gil_switch_interval() -> None:
    arm = load_arm("wx250s")
    before = sys.getswitchinterval()
    try:
        sys.setswitchinterval(0.005)  # Python's default: a busy event loop delays the loop thread by this, per switch
        controller = start_controller(arm, FakeBus(arm.spec))
        try:
            assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S, rel=1e-6) and SWITCH_INTERVAL_S <= 0.001
        finally:
            controller.close("hold")
    finally:
        sys.setswitchinterval(before)
