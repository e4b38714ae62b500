"""The load model: gravity torque from the links' masses, current and overload from it, a gripper's grasp."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from armd.dynamixel.control_table import HardwareError
from armd.dynamixel.models import model_facts
from armd.kinematics.chain import Chain
from armd.sim.load import GRAVITY, LINK_KG_PER_M, ArmLoad, link_masses
from armd.sim.power_up import build_servos
from armd.spec import ArmSpec, BusSpec, Inertial, JointSpec, Limits, Origin, ServoSpec, ToolSpec
from tests.support.chains import skewed_six
from tests.support.sim_arm import sim_arm
from tests.support.sim_rig import widowx_like_spec

REACH_M = 0.2
WAIST_TO_SHOULDER_M = 0.05


def shoulder_arm(model: str = "XM430-W350", reach: float = REACH_M) -> ArmSpec:
    """A waist (z) and a shoulder (y) whose link runs ``reach`` along x to the tool: horizontal at q = 0."""
    limits = Limits(-2.0, 2.0, 2.0, 4.0)
    waist = JointSpec("waist", "revolute", Origin(), (0.0, 0.0, 1.0), limits, (ServoSpec(1, model),))
    shoulder = JointSpec("shoulder", "revolute", Origin((0.0, 0.0, WAIST_TO_SHOULDER_M)), (0.0, 1.0, 0.0), limits,
                         (ServoSpec(2, model),))
    return ArmSpec(name="shoulder", joints=(waist, shoulder), tool=ToolSpec(origin=Origin((reach, 0.0, 0.0))),
                   rest=(0.0, 0.0), bus=BusSpec(port="/dev/null"))


def test_gravity_torque_is_the_link_weight_times_its_lever() -> None:
    spec = shoulder_arm()
    load = ArmLoad(spec, build_servos(spec))
    weight = LINK_KG_PER_M * REACH_M * -GRAVITY[2]
    waist, shoulder = load.joint_torques(np.zeros(2))
    assert waist == pytest.approx(0.0, abs=1e-12)
    assert shoulder == pytest.approx(weight * REACH_M / 2)  # pulls the tool down: + about y
    assert load.joint_torques(np.array([0.0, math.pi / 2]))[1] == pytest.approx(0.0, abs=1e-12)  # pointing down


def test_gravity_torques_match_the_sum_over_every_mass_with_the_chains_own_frames() -> None:
    spec = skewed_six()
    joints = list(spec.joints)
    joints[2] = dataclasses.replace(joints[2], inertial=Inertial(0.4, (0.03, -0.02, 0.05)))
    joints[4] = dataclasses.replace(joints[4], inertial=Inertial(0.1, (0.0, 0.01, 0.0)))
    spec = dataclasses.replace(spec, joints=tuple(joints), base_origin=Origin((0.1, 0.0, 0.0), (0.2, -0.1, 0.3)))
    masses, moments = link_masses(spec)
    load = ArmLoad(spec, [])
    chain = Chain(spec)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-2.0, 2.0, size=(5, spec.dof)):
        frames = chain.joint_frames(q[None, :])[0, 1 : spec.dof + 1]
        coms = [frame[:3, 3] + frame[:3, :3] @ (moment / mass)
                for frame, mass, moment in zip(frames, masses, moments, strict=True)]
        expected = []
        for i, frame in enumerate(frames):
            axis = frame[:3, :3] @ np.asarray(spec.joints[i].axis, dtype=float)
            total = sum(np.cross(coms[k] - frame[:3, 3], masses[k] * GRAVITY) for k in range(i, spec.dof))
            expected.append(axis @ total)
        assert load.joint_torques(q) == pytest.approx(expected, abs=1e-12)


def test_present_current_shows_the_holding_current_through_the_hal() -> None:
    spec = shoulder_arm()
    with sim_arm(spec, load=True) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.advance(0.1)
        state = arm.bus.read_state()
        facts = model_facts("XM430-W350")
        expected = -LINK_KG_PER_M * REACH_M * -GRAVITY[2] * REACH_M / 2 / facts.torque_per_amp
        assert state.servos[1].current == pytest.approx(expected, abs=2 * facts.amps_per_current_unit)
        assert state.servos[0].current == pytest.approx(0.0, abs=2 * facts.amps_per_current_unit)


def shoulder_current(spec: ArmSpec) -> float:
    """The shoulder servo's Present Current [A] read through the HAL, torque on, after 0.1 s at rest."""
    with sim_arm(spec, load=True) as arm:
        arm.bus.configure()
        arm.bus.torque(True)
        arm.advance(0.1)
        current = arm.bus.read_state().servos[1].current
        assert current is not None
        return current


def test_a_heavier_link_raises_its_joint_s_current_by_its_gravity_torque() -> None:
    spec = shoulder_arm()
    light, heavy = (dataclasses.replace(spec, joints=(spec.joints[0], dataclasses.replace(
        spec.joints[1], inertial=Inertial(mass, (0.1, 0.0, 0.0))))) for mass in (0.2, 0.5))
    facts = model_facts("XM430-W350")
    extra_torque = 0.3 * -GRAVITY[2] * 0.1  # 0.3 kg more, 0.1 m out along the horizontal link
    rise = shoulder_current(light) - shoulder_current(heavy)  # the load pulls the shaft the - way
    assert rise == pytest.approx(extra_torque / facts.torque_per_amp, abs=2 * facts.amps_per_current_unit)


def test_a_load_beyond_the_current_limit_stalls_then_shuts_down_by_overload() -> None:
    spec = shoulder_arm("XL330-M288", reach=1.0)  # 0.25 kg at 0.5 m: twice what an XL330 holds
    servos = build_servos(spec)
    load = ArmLoad(spec, servos)
    shoulder = servos[1]
    torque = shoulder.table["Torque Enable"]
    assert shoulder.write(torque.address, torque.encode(1)) == 0
    for _ in range(30):  # 3 s of simulated time, the load recomputed every 0.1 s
        load.apply(shoulder.time)
        shoulder.advance(shoulder.time + 0.1)
    assert shoulder.hardware_error & HardwareError.OVERLOAD
    assert not shoulder.torque_on, "Overload is in the XL330's default Shutdown mask"


def test_closing_the_gripper_on_an_object_stops_at_its_width_with_the_current_at_the_limit() -> None:
    spec = widowx_like_spec()
    gripper = spec.gripper
    assert gripper is not None
    with sim_arm(spec, load=True) as arm:
        assert arm.sim.load is not None
        arm.sim.load.place_object(0.015)  # half way between closed (0 m) and open (0.03 m)
        arm.bus.configure()
        arm.bus.torque(True)
        arm.bus.write_gripper(gripper.closed_angle)
        arm.advance(0.5)
        state = arm.bus.read_state()
        reading = next(r for r in state.servos if r.id == gripper.servo.id)
        assert state.gripper == pytest.approx(0.0, abs=0.01)  # the object's angle
        units = arm.servo(gripper.servo.id).get("Current Limit")
        limit = units * model_facts(gripper.servo.model).amps_per_current_unit
        assert reading.current is not None and abs(reading.current) == pytest.approx(limit, rel=0.01)
