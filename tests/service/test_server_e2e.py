"""End to end: `armd serve` in a subprocess on the simulated bus, driven by the CLI and by socket clients."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armd.arm import load_arm
from armd.collision.model import CollisionModel
from armd.description.yaml_reader import bundled_configs, bundled_dir
from armd.errors import ConfigError, MotionInterrupted
from armd.hal.dynamixel import DynamixelBus
from armd.hal.servo_setup import build_plans
from tests.support.line_client import MALFORMED, LineClient
from tests.support.service_process import REPO, Service, environment, running_service, sim_bus, wait_for

MAX_MEASURED_ERROR_M = 0.002
TARGETS_PER_ARM = 2
CANDIDATES = 50  # random poses drawn, of which the first TARGETS_PER_ARM clear ones are used
TARGET_CLEARANCE = 0.005  # [m] a target pose at least this far beyond the collision margin
LIMIT_SHRINK = 0.6  # random poses well inside the limits, where the IK converges from anywhere
SEED = 7
SLOW = "0.15"  # a speed fraction that makes a long move last long enough to interrupt
SETTLED_RAD = 0.01  # a servo that just arrived may still creep this much while it settles


def _hal_accepts(name: str) -> None:
    """xfail (with the HAL's reason) a bundled arm that the HAL refuses to drive."""
    try:
        build_plans(load_arm(name).spec)
    except ConfigError as exc:
        pytest.xfail(f"the HAL refuses the bundled {name} config: {exc}")


@pytest.fixture(scope="module")
def wx250s() -> Iterator[Service]:
    with running_service("--sim", "--config", "wx250s") as service:
        yield service


def fk_targets(name: str) -> list[list[float]]:
    """Tool positions of seeded random joint angles well inside the limits, clear of the table and the arm."""
    arm = load_arm(name)
    model = CollisionModel(arm.spec)
    rng = np.random.default_rng(SEED)
    middle, half = (arm.upper + arm.lower) / 2, (arm.upper - arm.lower) / 2 * LIMIT_SHRINK
    qs = middle + half * rng.uniform(-1.0, 1.0, size=(CANDIDATES, arm.dof))
    clear = qs[model.clearance(qs).value >= TARGET_CLEARANCE][:TARGETS_PER_ARM]
    assert len(clear) == TARGETS_PER_ARM
    return [arm.fk(q)[:3, 3].tolist() for q in clear]


@pytest.mark.parametrize("name", bundled_configs())
def test_reach_fk_targets_of_the_bundled_arms(name: str) -> None:
    _hal_accepts(name)
    with running_service("--sim", "--config", name) as service:
        for target in fk_targets(name):
            result = service.cli("reach", *map(str, target), "--speed", "1", "--json")
            assert result.returncode == 0, result.stdout + result.stderr
            reply = json.loads(result.stdout)
            assert reply["reached"] is True
            assert reply["measured_error"] <= MAX_MEASURED_ERROR_M
            assert np.allclose(reply["measured_position"], target, atol=MAX_MEASURED_ERROR_M)


def test_human_reach_output(wx250s: Service) -> None:
    result = wx250s.cli("reach", "0.3", "0", "0.2", "--point-down", "--speed", "1")
    assert result.returncode == 0, result.stderr
    assert "waist" in result.stdout and "tool at" in result.stdout and "mm" in result.stdout


def test_unreachable_exits_3_and_nothing_moves(wx250s: Service) -> None:
    with wx250s.client() as client:
        before = client.state()
    result = wx250s.cli("reach", "3", "0", "0.2")
    assert result.returncode == 3 and "nothing moved" in result.stderr
    with wx250s.client() as client:
        after = client.state()
    assert after["state"] != "moving" and after["q_goal"] == before["q_goal"]  # no motion was commanded
    assert np.allclose(after["q"], before["q"], atol=SETTLED_RAD)


def test_stop_from_a_second_client_mid_move(wx250s: Service) -> None:
    arm = load_arm("wx250s")
    far = [0.8 * arm.upper[0], *arm.rest[1:]]
    with wx250s.client() as mover, wx250s.client() as stopper:
        mover.home()
        outcome: list[BaseException] = []

        def move() -> None:
            try:
                mover.move_joints(far, speed=float(SLOW))
            except MotionInterrupted as exc:
                outcome.append(exc)

        thread = threading.Thread(target=move)
        thread.start()
        wait_for(lambda: stopper.state()["moving"], what="the move to start")
        stopper.stop()
        thread.join(timeout=30)
        assert outcome and outcome[0].data["reason"] == "stop"
        wait_for(lambda: stopper.state()["state"] == "holding", what="the arm to hold")
        assert abs(stopper.state()["q"][0] - far[0]) > 0.05  # it stopped short of the goal


def test_estop_latches_until_torque_on(wx250s: Service) -> None:
    assert wx250s.cli("home", "--speed", "1").returncode == 0
    stopped = wx250s.cli("stop", "--estop")
    assert stopped.returncode == 0 and "latched" in stopped.stdout
    refused = wx250s.cli("home")
    assert refused.returncode == 1 and "torque on" in refused.stderr
    with wx250s.client() as client:
        assert [f["reason"] for f in client.state()["faults"]] == ["estop"]
    assert wx250s.cli("torque", "on").returncode == 0
    assert wx250s.cli("home", "--speed", "1").returncode == 0


def test_clear_after_an_estop_keeps_the_arm_holding(wx250s: Service) -> None:
    assert wx250s.cli("home", "--speed", "1").returncode == 0
    assert wx250s.cli("stop", "--estop").returncode == 0
    cleared = wx250s.cli("clear")
    assert cleared.returncode == 0 and "holds where it is" in cleared.stdout
    with wx250s.client() as client:
        state = client.state()
    assert state["torque"] and state["faults"] == [] and state["state"] == "holding"


def test_two_subscribers_while_a_third_commands(wx250s: Service) -> None:
    watchers = [wx250s.client(), wx250s.client()]
    for watcher in watchers:
        watcher.subscribe(20)
    with wx250s.client() as commander:
        rest = commander.home()["q"]
        commander.move_joints([rest[0] + 0.3, *rest[1:]])
        commander.home()
    for watcher in watchers:
        states = watcher.states(timeout=30)
        seen = [next(states) for _ in range(10)]
        assert all(set(state) >= {"state", "q", "faults", "loop_hz"} for state in seen)
        watcher.close()


@pytest.mark.parametrize(("line", "code"), list(MALFORMED.values()), ids=list(MALFORMED))
def test_malformed_requests_are_answered_and_the_service_keeps_serving(wx250s: Service, line: bytes, code: int) -> None:
    client = LineClient(Path(wx250s.socket))
    client.send_raw(line + b"\n")
    reply = client.reply()
    assert reply["error"]["code"] == code
    assert "result" in client.call("state")
    client.close()


def test_oversized_line_is_refused_and_others_are_served(wx250s: Service) -> None:
    client = LineClient(Path(wx250s.socket))
    client.send_raw(b'{"jsonrpc": "2.0", "id": 1, "method": "state", "pad": "' + b"x" * (2 << 20) + b'"}\n')
    reply = client.read()
    assert reply["id"] is None and reply["error"]["code"] == -32600
    assert "result" in client.call("state")
    client.close()
    with wx250s.client() as other:
        assert other.state()["state"] in ("holding", "disabled")


def test_a_second_serve_on_the_same_socket_refuses(wx250s: Service) -> None:
    second = subprocess.run(
        [sys.executable, "-m", "armd", "serve", "--sim", "--socket", wx250s.socket],
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert second.returncode == 1 and "already serving" in second.stderr
    with wx250s.client() as client:
        assert "state" in client.state()


def _park_config(tmp_path: Path) -> Path:
    path = tmp_path / "park.yaml"
    path.write_text((bundled_dir() / "wx250s.yaml").read_text() + "\nservice: {exit_policy: park}\n")
    return path


def test_sigterm_applies_the_exit_policy_and_exits_0(tmp_path: Path) -> None:
    config = _park_config(tmp_path)
    arm = load_arm(config)
    with sim_bus(config) as bus, running_service("--config", str(config), "--port", bus.device) as service:
        with service.client() as client:
            client.move_joints([*(arm.rest[:1] + 0.4), *arm.rest[1:]])
            assert client.state()["torque"] is True
        code, log = service.terminate()
        assert code == 0, log
        assert "stopping" in log
        with DynamixelBus(arm.spec, port=bus.device) as hal:
            state = hal.read_state()
        assert not any(servo.torque for servo in state.servos)  # parked (in the sleep pose), then torque off
        assert np.allclose(state.positions, arm.spec.poses["sleep"], atol=0.02)


def test_unplugged_servo_mid_move_latches_a_fault_shown_by_state(tmp_path: Path) -> None:
    config = bundled_dir() / "wx250s.yaml"
    arm = load_arm(config)
    with sim_bus(config) as bus, running_service("--config", str(config), "--port", bus.device) as service:
        with service.client() as mover, service.client() as watcher:
            mover.home()
            motion = mover.move_joints([*(arm.rest[:1] + 1.0), *arm.rest[1:]], speed=float(SLOW), wait=False)
            assert motion == {"started": True}
            wait_for(lambda: watcher.state()["moving"], what="the move to start")
            servo_id = arm.spec.joints[0].servos[0].id
            assert bus.command(f"fault {servo_id} unplugged").startswith("ok")
            wait_for(lambda: watcher.state()["state"] == "fault", what="the fault to latch")
        result = service.cli("state")
        assert result.returncode == 0
        assert "fault" in result.stdout and f"servo {servo_id}" in result.stdout
        service.process.send_signal(signal.SIGTERM)
