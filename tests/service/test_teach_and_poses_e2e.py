"""End to end: `armd teach` and `armd pose` against `armd serve --sim`, through the CLI and the socket methods."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armd.client import InvalidParams
from armd.description.yaml_reader import bundled_dir
from tests.support.service_process import REPO, START_TIMEOUT_S, Service, environment, running_service, wait_for

STREAM_PERIOD_S = 0.02


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """A simulated wx250s served from a copy of its config (so that poses can be written to it)."""
    config = tmp_path_factory.mktemp("teach") / "arm.yaml"
    shutil.copy(bundled_dir() / "wx250s.yaml", config)
    with running_service("--sim", "--config", str(config)) as running:
        yield running


@pytest.fixture(autouse=True)
def unfaulted(service: Service) -> None:
    """Each test starts holding, without a fault latched or joints left limp by a test before it."""
    service.clear_left_faults()
    with service.client() as client:
        if client.state()["teaching"]:
            client.teach_stop()


def mode(service: Service) -> str:
    """The service's state name."""
    with service.client() as client:
        return client.state()["state"]


def teach_in_background(service: Service) -> subprocess.Popen[str]:
    """`armd teach` (waiting for Ctrl-C) in a subprocess, once the arm is teaching."""
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "teach", "--socket", service.socket],
        cwd=REPO, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    wait_for(lambda: process.poll() is not None or mode(service) == "teaching", what="the arm to be teaching")
    assert process.poll() is None, process.communicate()
    return process


def test_teach_no_wait_then_stop_through_the_cli(service: Service) -> None:
    started = service.cli("teach", "--joints", "elbow", "--no-wait", "--json")
    assert started.returncode == 0, started.stderr
    assert json.loads(started.stdout) == {"teaching": ["elbow"]}
    with service.client() as client:
        state = client.state()
    assert state["state"] == "teaching" and state["teaching"] == ["elbow"]
    refused = service.cli("home")
    assert refused.returncode == 1 and "teaching: elbow limp" in refused.stderr
    stopped = service.cli("teach", "--stop", "--json")
    assert json.loads(stopped.stdout) == {"held": ["elbow"]}
    assert mode(service) == "holding"


def test_ctrl_c_ends_teach_holding(service: Service) -> None:
    process = teach_in_background(service)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 0, err
    assert "holding: shoulder, elbow" in out
    with service.client() as client:
        state = client.state()
    assert state["state"] == "holding" and state["teaching"] == []


def test_teach_ended_by_another_client_ends_the_watch(service: Service) -> None:
    process = teach_in_background(service)
    with service.client() as client:
        assert client.teach_stop()["held"] == ["shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate"]
    out, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 0, err
    assert "ended by another client" in out


def test_teach_params_are_checked(service: Service) -> None:
    with service.client() as client:
        for params, param in (({"joints": "elbow"}, "joints"), ({"joints": ["knee"]}, "joints"), ({"x": 1}, "x")):
            with pytest.raises(InvalidParams, match=param):
                client.call("teach", params)
    assert mode(service) == "holding"


def config_path(service: Service) -> Path:
    """The config file the service runs."""
    with service.client() as client:
        return Path(client.config()["source"])


def test_pose_save_writes_the_measured_pose_keeping_comments_and_home_goes_there(service: Service) -> None:
    q = [0.2, -0.3, 0.4, 0.1, 0.3, -0.2]
    assert service.cli("joints", *map(str, q), "--speed", "1").returncode == 0
    path = config_path(service)
    before = path.read_text()
    saved = service.cli("pose", "save", "bench_top", "--json")
    assert saved.returncode == 0, saved.stderr
    result = json.loads(saved.stdout)
    assert result["name"] == "bench_top" and result["file"] == str(path)
    assert "+  bench_top: {waist: 11.4" in result["diff"]
    after = path.read_text()
    assert after.startswith(before.split("\nposes:")[0])  # comments and layout above the poses kept
    listed = json.loads(service.cli("pose", "list", "--json").stdout)["poses"]
    np.testing.assert_allclose(listed["bench_top"], q, atol=0.002)
    assert service.cli("home", "--speed", "1").returncode == 0
    home = service.cli("home", "bench_top", "--speed", "1", "--json")
    assert home.returncode == 0, home.stderr
    np.testing.assert_allclose(json.loads(home.stdout)["measured_q"], q, atol=0.01)


def test_pose_delete_removes_it_from_the_file_and_the_service(service: Service) -> None:
    assert service.cli("pose", "save", "doomed").returncode == 0
    deleted = service.cli("pose", "delete", "doomed")
    assert deleted.returncode == 0, deleted.stderr
    assert "-  doomed:" in deleted.stdout
    assert "doomed" not in config_path(service).read_text()
    refused = service.cli("home", "doomed")
    assert refused.returncode == 2 and "unknown pose 'doomed'" in refused.stderr


def test_pose_save_refuses_bad_names_and_bundled_configs_changing_nothing(service: Service) -> None:
    path = config_path(service)
    before = path.read_text()
    bad = service.cli("pose", "save", "rest")
    assert bad.returncode == 2 and "reserved" in bad.stderr
    bundled = service.cli("pose", "save", "spot", "--config", str(bundled_dir() / "wx250s.yaml"))
    assert bundled.returncode == 2 and "bundled config" in bundled.stderr
    missing = service.cli("pose", "delete", "never_saved")
    assert missing.returncode == 2 and "no pose 'never_saved'" in missing.stderr
    assert path.read_text() == before
    assert "spot" not in json.loads(service.cli("pose", "list", "--json").stdout)["poses"]


def test_reach_relative_moves_the_tool_by_the_offset(service: Service) -> None:
    with service.client() as client:
        before = np.array(client.state()["tool_position"])
    moved = service.cli("reach", "--relative", "0", "0", "0.02", "--speed", "1", "--json")
    assert moved.returncode == 0, moved.stderr
    after = np.array(json.loads(moved.stdout)["measured_position"])
    np.testing.assert_allclose(after - before, [0.0, 0.0, 0.02], atol=0.002)
    bad = service.cli("reach", "--relative", "0", "0", "0.02", "--frame", "world")
    assert bad.returncode == 2 and "invalid choice" in bad.stderr


def test_servo_setpoints_stream_then_the_arm_holds(service: Service) -> None:
    with service.client() as client:
        start = np.array(client.state()["q"])
        step = np.zeros(len(start))
        step[0] = 0.02
        for k in range(1, 16):
            client.servo((start + k * step).tolist())
            time.sleep(STREAM_PERIOD_S)  # a client streaming at 50 Hz (a late one only makes the arm brake sooner)

        def held_further_on() -> bool:
            state = client.state()
            return state["state"] == "holding" and state["q_goal"][0] > start[0] + 0.05

        wait_for(held_further_on, what=f"the arm to follow the stream, then hold (from {start[0]})")
        state = client.state()
        assert state["q"][0] <= start[0] + 15 * 0.02 + 0.01
        with pytest.raises(InvalidParams, match="would step"):
            client.servo((np.array(state["q"]) + 20 * step).tolist())


def jog(service: Service, keys: str, *options: str) -> subprocess.CompletedProcess[str]:
    """`armd jog` with scripted keys on stdin."""
    return subprocess.run(
        [sys.executable, "-m", "armd", "jog", *options, "--socket", service.socket], input=keys,
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip


def test_jog_keys_move_one_joint_and_the_tool(service: Service) -> None:
    with service.client() as client:
        before = np.array(client.state()["q"])
    joint = jog(service, "2+q", "--speed", "1")
    assert joint.returncode == 0, joint.stderr
    with service.client() as client:
        moved = client.state()
    assert moved["q"][1] == pytest.approx(before[1] + np.radians(5.0), abs=0.01)
    assert "*shoulder" in joint.stdout.splitlines()[-1]
    up = jog(service, "zz", "--speed", "1", "--step", "0.01")
    assert up.returncode == 0, up.stderr
    with service.client() as client:
        after = np.array(client.state()["tool_position"])
    np.testing.assert_allclose(after - np.array(moved["tool_position"]), [0.0, 0.0, 0.02], atol=0.004)
