"""The HAL's cycle through Indirect Data: one read carries torque, hardware error and feedback."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from armd.dynamixel.control_table import HardwareError, indirect_address_name
from armd.hal.dynamixel import DynamixelBus
from armd.sim.bus import Reply, SimBus
from armd.sim.codec import Frame
from tests.support.sim_arm import SimArm, sim_arm
from tests.support.sim_rig import six_joint_spec, widowx_like_spec

TICK = 2 * math.pi / 4096


@contextmanager
def counting(sim: SimBus) -> Iterator[list[int]]:
    """Record the instruction of every frame the simulated bus handles inside the block."""
    seen: list[int] = []
    replies_to = sim.replies_to

    def recording(frame: Frame) -> Iterator[Reply]:
        seen.append(getattr(frame, "instruction", -1))
        return replies_to(frame)

    sim.replies_to = recording  # type: ignore[method-assign]
    try:
        yield seen
    finally:
        sim.replies_to = replies_to  # type: ignore[method-assign]


def settle(arm: SimArm) -> None:
    """Let the HAL's start-up traffic reach the simulator before counting."""
    arm.advance(0.0)


def test_a_bus_of_x430_servos_reads_its_cycle_through_indirect_data() -> None:
    with sim_arm(six_joint_spec()) as arm:
        assert arm.bus.uses_indirect
        state = arm.bus.read_state()
        np.testing.assert_allclose(state.positions, np.zeros(6), atol=TICK)
        assert arm.servo(1).get(indirect_address_name(1)) == arm.servo(1).table["Torque Enable"].address


def test_a_hardware_error_is_read_in_the_same_single_read_as_the_feedback() -> None:
    with sim_arm(six_joint_spec()) as arm:
        arm.servo(3).raise_hardware_error(HardwareError.MOTOR_ENCODER)  # not in Shutdown: alert only
        settle(arm)
        with counting(arm.sim) as frames:
            state = arm.bus.read_state()
        assert len(frames) == 1
        assert state.servos[2].hardware_error == HardwareError.MOTOR_ENCODER


def test_the_direct_path_needs_a_second_read_for_the_hardware_error() -> None:
    spec = six_joint_spec()
    with (sim_arm(spec, open_bus=False) as arm,
          DynamixelBus(spec, arm.device, timing=arm.bus.link.timing, indirect=False) as direct):
        assert not direct.uses_indirect
        arm.servo(3).raise_hardware_error(HardwareError.MOTOR_ENCODER)
        direct.link.ping(1)
        with counting(arm.sim) as frames:
            state = direct.read_state()
        assert len(frames) == 2
        assert state.servos[2].hardware_error == HardwareError.MOTOR_ENCODER


def test_a_servo_that_lost_its_mapping_is_mapped_again_and_read_correctly() -> None:
    with sim_arm(six_joint_spec()) as arm:
        arm.servo(2).move_by_hand(3000)
        arm.servo(2).reboot(arm.sim.clock.now())  # power blip: RAM, Indirect Addresses included, reset
        settle(arm)
        state = arm.bus.read_state()
        assert state.servos[1].ok
        assert state.positions[1] == pytest.approx((3000 - 2048) * TICK, abs=TICK)
        assert arm.servo(2).get(indirect_address_name(1)) == arm.servo(2).table["Torque Enable"].address
        assert arm.bus.read_state().positions[1] == pytest.approx((3000 - 2048) * TICK, abs=TICK)


def test_mixed_models_whose_indirect_data_differ_read_the_direct_block() -> None:
    with sim_arm(widowx_like_spec()) as arm:  # XL330's Indirect Data starts at 208, the X430's at 224
        assert not arm.bus.uses_indirect
        assert all(r.ok for r in arm.bus.read_state().servos)
