"""The missing-servo rule: consecutive silent cycles AND a minimum time, so a transient miss is tolerated."""

from __future__ import annotations

import numpy as np

from armd.control.faults import FaultMonitor
from armd.hal.interface import BusState, ServoReading
from armd.spec import ArmSpec, BusSpec, ControllerSpec
from tests.support.sim_rig import joint, servo_spec

PERIOD_S = 0.01
SPEC = ArmSpec(name="one", joints=(joint("a", servo_spec(1)),), rest=(0.0,), bus=BusSpec(port="/dev/null"))
SETTINGS = ControllerSpec(missing_cycles=3, missing_time=0.05)


def state(ok: bool) -> BusState:
    """One cycle's feedback: servo 1 answered (at 0 rad, 12 V, 30 °C) or was silent."""
    reading = (ServoReading(id=1, joint="a", ok=True, position=0.0, velocity=0.0, temperature=30.0, voltage=12.0)
               if ok else ServoReading(id=1, joint="a", ok=False, error="timed out", silent=True))
    return BusState(np.zeros(1), np.zeros(1), (reading,))


def cycles_until_missing(monitor: FaultMonitor, silent_cycles: int, start: float = 0.0) -> int | None:
    """Feed ``silent_cycles`` silent cycles one period apart; the cycle (1-based) that latched missing."""
    for k in range(silent_cycles):
        faults = monitor.check(state(False), None, start + k * PERIOD_S)
        if any(f.reason == "missing" for f in faults):
            return k + 1
    return None


def test_consecutive_misses_shorter_than_the_minimum_time_are_tolerated() -> None:
    monitor = FaultMonitor(SPEC, SETTINGS)
    assert cycles_until_missing(monitor, 5) is None  # 3 cycles passed, but only 40 ms
    monitor.check(state(True), None, 0.05)
    assert cycles_until_missing(monitor, 5, start=0.06) is None


def test_a_real_unplug_latches_within_three_periods_of_the_minimum_time() -> None:
    monitor = FaultMonitor(SPEC, SETTINGS)
    latched = cycles_until_missing(monitor, 20)
    assert latched is not None
    assert (latched - 1) * PERIOD_S <= SETTINGS.missing_time + 3 * PERIOD_S


def test_missing_is_reported_once_per_outage() -> None:
    monitor = FaultMonitor(SPEC, SETTINGS)
    reports = [f for k in range(20) for f in monitor.check(state(False), None, k * PERIOD_S)]
    assert [f.reason for f in reports] == ["missing"]


def test_by_default_a_busy_hosts_quarter_second_of_silence_is_no_missing_servo() -> None:
    # A run of the suite at a load of 8 on two cores saw a servo silent for 276 ms (5 cycles): with
    # the old default of 50 ms it was latched missing, though it had never gone.
    monitor = FaultMonitor(SPEC, ControllerSpec())
    assert cycles_until_missing(monitor, 28) is None  # 280 ms of silent cycles, 10 ms apart
    assert cycles_until_missing(monitor, 40, start=0.28) is not None  # still latched once it lasts
