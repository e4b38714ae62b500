"""Teaching by hand on the simulated bus: chosen joints limp, the state streams, leaving teach never jumps.

The controller is stepped by hand with the simulation's stepped clock (one ``step()`` then one
period of simulated time), so every run sees the same positions.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from armd import load_arm
from armd.arm import Arm
from armd.control.controller import Controller
from armd.errors import InvalidParam, TorqueOffError
from tests.support.hand import TICK, signed_register, turn_by_hand
from tests.support.sim_arm import SimArm, sim_arm
from tests.support.stepped import stepped_controller

PERIOD = 0.01
ARM = load_arm("wx250s")
SHOULDER, ELBOW = 1, 2


@contextmanager
def teaching_rig() -> Iterator[tuple[Controller, SimArm, Arm]]:
    """A manually stepped controller on a simulated wx250s, torque on, holding at power-up."""
    with sim_arm(ARM.spec) as sim:
        controller = Controller(ARM, sim.bus, clock=sim.sim.clock.now)
        controller.start(thread=False)
        controller.torque(True)
        yield controller, sim, ARM


def cycle(controller: Controller, sim: SimArm, cycles: int = 1) -> None:
    """Run ``cycles`` control cycles, one period of simulated time each."""
    for _ in range(cycles):
        controller.step()
        sim.advance(PERIOD)


def torque_of(sim: SimArm, arm: Arm) -> dict[str, list[int]]:
    """Torque Enable of every joint's servos, by joint name."""
    return {j.name: [sim.servo(s.id).get("Torque Enable") for s in j.servos] for j in arm.spec.joints}


def test_teach_makes_all_but_the_base_limp_and_the_state_says_so() -> None:
    with teaching_rig() as (controller, sim, arm):
        limp = controller.teach()
        cycle(controller, sim)
        assert limp == arm.joint_names[1:]
        torque = torque_of(sim, arm)
        assert torque["waist"] == [1]
        assert all(value == [0] * len(value) for name, value in torque.items() if name != "waist")
        state = controller.state()
        assert state.mode.value == "teaching"
        assert state.teaching == arm.joint_names[1:]


def test_named_joints_go_limp_and_unknown_names_are_refused() -> None:
    with teaching_rig() as (controller, sim, arm):
        with pytest.raises(InvalidParam, match="unknown joint 'knee'"):
            controller.teach(["knee"])
        assert controller.state().mode.value == "holding"
        assert controller.teach(["elbow", "waist"]) == ("waist", "elbow")
        torque = torque_of(sim, arm)
        assert torque["waist"] == [0] and torque["elbow"] == [0, 0] and torque["shoulder"] == [1, 1]


def test_the_state_follows_the_hand_without_a_following_error() -> None:
    with teaching_rig() as (controller, sim, arm):
        controller.teach()
        cycle(controller, sim)
        before = controller.state().q.copy()
        turn_by_hand(sim, arm, ELBOW, 0.8)  # far beyond the following-error threshold (0.3 rad)
        settings = controller.settings
        cycle(controller, sim, int(2 * settings.following_time / PERIOD))
        state = controller.state()
        assert state.faults == ()
        assert state.q[ELBOW] == pytest.approx(before[ELBOW] + 0.8, abs=2 * TICK)


def test_leaving_teach_holds_where_the_hand_left_each_joint() -> None:
    with teaching_rig() as (controller, sim, arm):
        controller.teach()
        cycle(controller, sim)
        turn_by_hand(sim, arm, SHOULDER, -0.3)
        turn_by_hand(sim, arm, ELBOW, 0.5)
        cycle(controller, sim, 3)
        left = controller.state().q.copy()
        assert controller.end_teach() == arm.joint_names[1:]
        cycle(controller, sim, 50)
        state = controller.state()
        assert state.mode.value == "holding" and state.teaching == ()
        assert all(value == [1] * len(value) for value in torque_of(sim, arm).values())
        np.testing.assert_allclose(state.q, left, atol=2 * TICK)  # nothing moved when torque came back
        np.testing.assert_allclose(state.q_goal, left, atol=2 * TICK)
        for joint in arm.spec.joints:
            servo = joint.servos[0].id
            gap = signed_register(sim, servo, "Goal Position") - signed_register(sim, servo, "Present Position")
            assert abs(gap) <= 1, (joint.name, gap)


def test_a_motion_while_teaching_is_refused_and_nothing_moves() -> None:
    with teaching_rig() as (controller, sim, arm):
        controller.teach()
        cycle(controller, sim)
        before = controller.state().q.copy()
        with pytest.raises(TorqueOffError, match="teaching: shoulder"):
            controller.move_joints(arm.rest)
        cycle(controller, sim, 20)
        np.testing.assert_allclose(controller.state().q, before, atol=TICK)
        assert controller.state().mode.value == "teaching"


def test_leaving_teach_outside_a_range_is_refused_until_the_joint_is_back() -> None:
    with teaching_rig() as (controller, sim, arm):
        controller.teach(["elbow"])
        cycle(controller, sim)
        now = controller.state().q[ELBOW]
        past = arm.upper[ELBOW] + 0.1 - now
        turn_by_hand(sim, arm, ELBOW, past)
        cycle(controller, sim)
        with pytest.raises(TorqueOffError, match="joint elbow is at"):
            controller.end_teach()
        assert controller.state().mode.value == "teaching"
        assert torque_of(sim, arm)["elbow"] == [0, 0]
        turn_by_hand(sim, arm, ELBOW, -past)
        cycle(controller, sim)
        assert controller.end_teach() == ("elbow",)
        assert controller.state().mode.value == "holding"


def test_torque_off_ends_teach_and_teach_on_a_limp_arm_holds_the_base_first() -> None:
    with teaching_rig() as (controller, sim, arm):
        controller.teach()
        controller.torque(False)
        cycle(controller, sim)
        assert controller.state().mode.value == "disabled" and controller.state().teaching == ()
        controller.teach()
        cycle(controller, sim)
        assert torque_of(sim, arm)["waist"] == [1]
        assert controller.state().mode.value == "teaching"


def test_clearing_a_fault_while_teaching_keeps_teaching_and_the_taught_joints_limp() -> None:
    controller, bus, clock = stepped_controller(ARM, np.array(ARM.rest))
    controller.teach([ARM.joint_names[ELBOW]])
    elbow_servo = ARM.spec.joints[ELBOW].servos[0].id
    bus.hardware_error[elbow_servo] = 0x04  # overheating: latched
    controller.step()
    clock.advance(PERIOD)
    assert controller.state().mode.value == "fault"
    controller.clear_faults()
    controller.step()
    clock.advance(PERIOD)
    state = controller.state()
    assert state.mode.value == "teaching" and state.teaching == (ARM.joint_names[ELBOW],)
    assert ELBOW in bus.limp  # a rebooted taught servo goes limp again: the hand still moves it
