"""The HAL at every baud rate a config accepts, against a simulated bus that takes the wire's time.

Start-up (ping, configuration reads) and the cycle (one group read, one sync write) must work
at each rate: every timeout follows from the baud rate, the packet lengths and Return Delay Time.
The rates the SDK cannot open are refused with a message that says so.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from armd.dynamixel.control_table import BAUD_RATES
from armd.errors import BusError
from armd.hal.dynamixel import DynamixelBus
from armd.hal.sdk import SDK_BAUD_MAX
from armd.spec import ArmSpec, BusSpec
from tests.support.sim_arm import TEST_TIMING, sim_arm
from tests.support.sim_rig import joint, servo_spec

CYCLES = 5
PATIENT = replace(TEST_TIMING, margin_s=1.0)
"""Ten times the slowest exchange (about 0.1 s at 9600 baud): the in-process simulator may be starved
on a busy machine. That the timeouts themselves follow the baud rate is tested in test_hal_sdk."""


def two_joint_spec(baudrate: int) -> ArmSpec:
    """Two XM430 joints at ``baudrate``."""
    return ArmSpec(name="two", joints=(joint("a", servo_spec(1)), joint("b", servo_spec(2))), rest=(0.0, 0.0),
                   bus=BusSpec(port="/dev/null", baudrate=baudrate))


@pytest.mark.parametrize("baudrate", [rate for rate in BAUD_RATES.values() if rate <= SDK_BAUD_MAX])
def test_start_up_and_the_cycle_work_with_wire_timing_at(baudrate: int) -> None:
    with sim_arm(two_joint_spec(baudrate), wire_timing=True, timing=PATIENT) as arm:
        arm.bus.configure()
        for _ in range(CYCLES):
            state = arm.bus.read_state()
            assert all(reading.ok for reading in state.servos), [r.error for r in state.servos]
            arm.bus.write_positions(np.zeros(2))


def test_a_rate_the_sdk_cannot_open_is_refused_with_a_reason() -> None:
    spec = two_joint_spec(max(BAUD_RATES.values()))
    with sim_arm(spec, open_bus=False) as arm, pytest.raises(BusError, match="not supported by dynamixel-sdk"):
        DynamixelBus(spec, arm.device, spec.bus.baudrate).open()
