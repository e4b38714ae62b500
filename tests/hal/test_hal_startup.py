"""Start-up tolerates transient misses: each of its exchanges is retried before the arm is refused."""

from __future__ import annotations

from armd.sim.bus import BusOptions
from tests.support.sim_arm import sim_arm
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
