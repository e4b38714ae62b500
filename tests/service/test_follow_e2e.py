"""End to end over two simulated buses: a Koch leader turned by hand drives `armd serve --sim` (the follower).

The leader is a simulated bus in its own process (``start_sim_bus``), its servos turned by hand the way
a person turns a limp servo; the follower is the service's own simulated bus.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Iterator

import numpy as np
import pytest

from armd.client import ArmClient, InvalidParams
from armd.description.yaml_reader import load_spec, resolve_config
from armd.dynamixel.units import joint_to_ticks
from armd.errors import BusCommandError
from armd.sim.injection import parse_fault_option
from armd.sim.process import SimBusProcess, start_sim_bus
from armd.spec import ArmSpec
from tests.support.service_process import REPO, START_TIMEOUT_S, Service, environment, running_service, wait_for

LEADER = resolve_config("koch_leader")
FOLLOWER = load_spec(resolve_config("koch_follower"))
TOLERANCE = 0.02  # the follower holds within this of the leader's angle once it has caught up [rad]
HELD_STATES = 20  # state notifications (at 50 Hz) during which a stopped follower must not move


@pytest.fixture(scope="module")
def service() -> Iterator[Service]:
    """A simulated Koch follower."""
    with running_service("--sim", "--config", "koch_follower") as running:
        yield running


@pytest.fixture
def leader(service: Service) -> Iterator[SimBusProcess]:
    """A simulated Koch leader (at its rest pose, limp); following is ended and faults cleared after each test."""
    with start_sim_bus(load_spec(LEADER), wire_timing=True) as simulated:
        yield simulated
        with service.client() as client:
            client.follow_stop()
    service.clear_left_faults()


def turn(leader: SimBusProcess, spec: ArmSpec, **angles: float) -> None:
    """Turn the leader's joints (and ``gripper``) by hand to these angles [rad]."""
    servos = {joint.name: joint.servos[0] for joint in spec.joints}
    if spec.gripper is not None:
        servos["gripper"] = spec.gripper.servo
    for name, angle in angles.items():
        leader.move_by_hand(servos[name].id, joint_to_ticks(angle, servos[name]))


def follow(client: ArmClient, leader: SimBusProcess) -> dict[str, object]:
    """Start following the simulated leader."""
    return client.follow(leader.device, LEADER.read_text(), leader_name=LEADER.name)


def joint(name: str) -> int:
    """The follower's index of a joint."""
    return FOLLOWER.joint_names.index(name)


def caught_up(client: ArmClient, goal: np.ndarray, upper_seen: list[float]) -> bool:
    """Whether the follower is within TOLERANCE of ``goal``; records the shoulder_pan angles it went through."""
    state = client.state()
    q = np.array(state["q"], dtype=float)
    upper_seen.append(float(q[joint("shoulder_pan")]))
    return bool(np.all(np.abs(q - goal) < TOLERANCE))


def test_the_follower_follows_the_leader_clamped_to_its_limits_and_a_stop_ends_it(
    service: Service, leader: SimBusProcess
) -> None:
    spec = load_spec(LEADER)
    pose = {"shoulder_pan": 0.3, "shoulder_lift": 0.2, "elbow_flex": -0.2, "wrist_flex": 0.1, "wrist_roll": -0.3}
    turn(leader, spec, **pose, gripper=0.4)  # the trigger half pulled
    seen: list[float] = []
    with service.client() as client:
        started = follow(client, leader)
        assert started["following"] and started["joints"] == list(FOLLOWER.joint_names)
        wait_for(lambda: caught_up(client, np.array(list(pose.values())), seen), what="the follower to catch up")
        wait_for(lambda: abs(client.state()["gripper_width"] - 0.035) < 0.003, what="the gripper half closed")

        beyond = math.radians(125.0)  # the leader's pan goes further than the follower's 110 deg
        turn(leader, spec, shoulder_pan=beyond)
        clamped = np.array(list(pose.values()))
        clamped[joint("shoulder_pan")] = FOLLOWER.joints[joint("shoulder_pan")].limits.upper
        wait_for(lambda: caught_up(client, clamped, seen), what="the follower at its pan limit")
        assert max(seen) <= FOLLOWER.joints[joint("shoulder_pan")].limits.upper + TOLERANCE
        assert client.state()["q_goal"][joint("shoulder_pan")] <= clamped[joint("shoulder_pan")]
        assert client.follow_status()["clamped"] > 0

        client.stop()
        wait_for(lambda: not client.follow_status()["following"], what="following to end")
        status = client.follow_status()
        assert status["stopped"] and "stopped" in status["ended"]
        wait_for(lambda: client.state()["state"] == "holding", what="the follower to hold")
        held = np.array(client.state()["q"])
        turn(leader, spec, shoulder_pan=0.0)
        client.subscribe(50.0)
        states = client.states()
        for _ in range(HELD_STATES):
            assert np.all(np.abs(np.array(next(states)["q"]) - held) < TOLERANCE / 2)


def test_losing_the_leader_holds_the_follower_and_says_why(service: Service, leader: SimBusProcess) -> None:
    with service.client() as client:
        follow(client, leader)
        wait_for(lambda: client.follow_status()["setpoints"] > 0, what="setpoints to flow")
        leader.inject(parse_fault_option("3:unplugged"))
        wait_for(lambda: not client.follow_status()["following"], what="following to end")
        status = client.follow_status()
        assert not status["stopped"]
        assert status["ended"].startswith(f"leader lost on {leader.device}: leader servo 3 (elbow_flex)"), status
        wait_for(lambda: client.state()["state"] == "holding", what="the follower to hold")


def test_follow_refuses_a_leader_without_the_followers_joints_and_a_missing_port(
    service: Service, leader: SimBusProcess
) -> None:
    wrong = resolve_config("wx250s").read_text()
    with service.client() as client:
        with pytest.raises(InvalidParams, match="no joint shoulder_pan") as caught:
            client.follow(leader.device, wrong, leader_name="wx250s.yaml")
        assert caught.value.data == {"param": "leader_config"}
        with pytest.raises(BusCommandError, match="the leader's bus on /dev/armd-no-such-port"):
            client.follow("/dev/armd-no-such-port", LEADER.read_text())
        assert not client.follow_status()["following"]


def test_armd_follow_runs_until_armd_stop(service: Service, leader: SimBusProcess) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "follow", "--leader-port", leader.device, "--leader-config", "koch_leader",
         "--json", "--socket", service.socket],
        cwd=REPO, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    with service.client() as client:
        wait_for(lambda: process.poll() is not None or client.follow_status()["setpoints"] > 0, what="following")
    assert service.cli("stop").returncode == 0
    out, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 0, err
    status = json.loads(out)
    assert status["stopped"] and not status["following"] and status["leader_port"] == leader.device


def test_armd_follow_sim_serves_its_own_leader_until_follow_stop(service: Service) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "follow", "--sim", "--leader-config", "koch_leader", "--json",
         "--socket", service.socket],
        cwd=REPO, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    with service.client() as client:
        wait_for(lambda: process.poll() is not None or client.follow_status()["setpoints"] > 0, what="following")
    stopped = service.cli("follow", "--stop", "--json")
    assert stopped.returncode == 0, stopped.stderr
    assert json.loads(stopped.stdout)["ended"] == "follow stop"
    out, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 0, err
    assert json.loads(out)["stopped"]
    service.clear_left_faults()
