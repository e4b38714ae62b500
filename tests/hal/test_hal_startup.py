"""Start-up tolerates transient misses: each of its exchanges is retried before the arm is refused."""

from __future__ import annotations

from dataclasses import replace

from armd.hal.bus_errors import BusFault, StartupCheckError
from armd.sim.bus import BusOptions
from tests.support.sim_arm import TEST_TIMING, sim_arm
from tests.support.sim_rig import six_joint_spec

SEED = 4
"""A seed under which servo 2's lost replies come in runs that one retry does not outlast."""


def test_start_up_outlasts_a_servo_that_loses_four_replies_in_ten() -> None:
    spec = six_joint_spec()
    with sim_arm(spec, options=BusOptions(baudrate=spec.bus.baudrate, seed=SEED), open_bus=False) as arm:
        arm.inject("2:drop=0.4")
        arm.bus.open()
        arm.clear()
        assert all(reading.ok for reading in arm.bus.read_state().servos)


def start_up_with_servo_2_dropping(patience_s: float) -> bool:
    """Whether start-up succeeds with one attempt per exchange and ``patience_s`` of retrying, while
    servo 2 loses each reply with probability 0.6 (seeded: the same losses on every run)."""
    spec = six_joint_spec()
    timing = replace(TEST_TIMING, startup_retries=0, startup_patience_s=patience_s)
    with sim_arm(spec, options=BusOptions(baudrate=spec.bus.baudrate, seed=SEED), open_bus=False, timing=timing) as arm:
        arm.inject("2:drop=0.6")
        try:
            arm.bus.open()
        except (BusFault, StartupCheckError):
            return False
        arm.clear()
        return all(reading.ok for reading in arm.bus.read_state().servos)


def test_start_up_keeps_retrying_for_its_patience_once_its_retries_are_spent() -> None:
    # A busy host can leave replies late for longer than a few attempts last: start-up retries a
    # read for startup_patience_s (20 s here: hundreds of the 50 ms attempts the run needs) before
    # it refuses the arm. Without that time, the first lost reply refuses it.
    assert not start_up_with_servo_2_dropping(patience_s=0.0)
    assert start_up_with_servo_2_dropping(patience_s=20.0)
