"""End to end: `armd record` and `armd play` against `armd serve --sim`."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armd.arm import load_arm
from armd.motion.recording import RecordingWriter, read_recording
from tests.support.service_process import REPO, START_TIMEOUT_S, Service, environment, running_service, wait_for

ARM = load_arm("wx250s")
REVOLUTE = [joint.type == "revolute" for joint in ARM.spec.joints]
POSE = [0.3, -0.2, 0.3, 0.2, 0.4, -0.3]


@pytest.fixture(scope="module")
def service() -> Iterator[Service]:
    with running_service("--sim", "--config", "wx250s") as running:
        yield running


@pytest.fixture(autouse=True)
def unfaulted(service: Service) -> None:
    """Each test starts without a fault left latched by a test before it."""
    service.clear_left_faults()


def write_recording(path: Path, t: np.ndarray, q: np.ndarray) -> None:
    """A recording file of these samples."""
    with path.open("w") as stream:
        writer = RecordingWriter(stream, ARM.joint_names, REVOLUTE, gripper=False)
        for time, row in zip(t, q, strict=True):
            writer.write(float(time), row.tolist())


def start_recording(service: Service, path: Path, rate: str) -> subprocess.Popen[str]:
    """`armd record PATH --rate RATE` in the background, once its first samples are in the file."""
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "record", str(path), "--rate", rate, "--socket", service.socket],
        cwd=REPO, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    wait_for(lambda: process.poll() is not None or (path.exists() and path.read_text().count("\n") > 5),
             what="the first samples")  # fmt: skip
    return process


def test_record_until_ctrl_c_writes_the_measured_motion(service: Service, tmp_path: Path) -> None:
    assert service.cli("home", "--speed", "1").returncode == 0
    path = tmp_path / "take.csv"
    process = start_recording(service, path, "20")
    moved = service.cli("joints", *map(str, POSE), "--speed", "1")
    assert moved.returncode == 0, service.log()[-2000:]
    # The row written last may hold a state read a period before the move ended: wait for two more.
    rows = path.read_text().count("\n")
    wait_for(lambda: path.read_text().count("\n") >= rows + 2, what="two samples after the move")
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 0, err
    take = read_recording(path, ARM.joint_names, REVOLUTE)
    assert f"recorded {len(take.t)} samples" in out
    assert take.t[0] == 0.0
    np.testing.assert_allclose(take.q[0], ARM.rest, atol=0.01)
    np.testing.assert_allclose(take.q[-1], POSE, atol=0.01)  # the whole move is in it


def test_record_for_a_duration_and_never_over_a_file(service: Service, tmp_path: Path) -> None:
    path = tmp_path / "short.csv"
    recorded = service.cli("record", str(path), "--duration", "0.3", "--rate", "50", "--json")
    assert recorded.returncode == 0, recorded.stderr
    summary = json.loads(recorded.stdout)
    assert 2 <= summary["samples"] <= 17 and summary["duration"] <= 0.3
    assert len(read_recording(path, ARM.joint_names, REVOLUTE).t) == summary["samples"]
    refused = service.cli("record", str(path))
    assert refused.returncode == 2 and "--force" in refused.stderr


def test_play_goes_to_the_start_then_ends_at_the_last_sample(service: Service, tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 51)
    swing = (1.0 - np.cos(np.pi * t)) / 2
    q = np.array(ARM.rest) + np.outer(swing, np.array(POSE) - np.array(ARM.rest))
    path = tmp_path / "swing.csv"
    write_recording(path, t, q)
    assert service.cli("home", "--speed", "1").returncode == 0
    played = service.cli("play", str(path), "--json")
    with service.client() as client:
        assert played.returncode == 0, (played.stdout, client.state()["faults"])
    result = json.loads(played.stdout)
    np.testing.assert_allclose(result["measured_q"], q[-1], atol=0.01)
    assert result["loops"] == 1 and result["slowed"] >= 1.0


def test_stop_interrupts_a_playback(service: Service, tmp_path: Path) -> None:
    t = np.linspace(0.0, 20.0, 201)
    q = np.array(ARM.rest) + np.outer(np.sin(np.pi * t / 20.0), [0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    path = tmp_path / "slow.csv"
    write_recording(path, t, q)
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "play", str(path), "--socket", service.socket],
        cwd=REPO, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip

    def moving() -> bool:
        with service.client() as client:
            return process.poll() is not None or client.state()["state"] == "moving"

    wait_for(moving, what="the playback to start")
    assert service.cli("stop").returncode == 0
    _, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 1 and "interrupted (stop)" in err


def test_bad_recordings_and_speeds_are_refused_naming_what(service: Service, tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("# armd recording 1\nt [s],waist [rad]\n0,0\n")
    bad = service.cli("play", str(path))
    assert bad.returncode == 2 and "recording:2: the columns are" in bad.stderr
    good = tmp_path / "good.csv"
    write_recording(good, np.array([0.0, 1.0]), np.array([ARM.rest, ARM.rest]))
    fast = service.cli("play", str(good), "--speed", "50")
    assert fast.returncode == 2 and "speed: must be within" in fast.stderr


def test_record_writes_the_gripper_as_its_last_column(service: Service, tmp_path: Path) -> None:
    gripper = ARM.spec.gripper
    assert gripper is not None
    assert service.cli("gripper", "open").returncode == 0
    path = tmp_path / "grip.csv"
    process = start_recording(service, path, "50")
    assert service.cli("gripper", "close").returncode == 0
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=START_TIMEOUT_S)
    assert process.returncode == 0, err
    assert path.read_text().splitlines()[1].endswith(",gripper [rad]")
    take = read_recording(path, ARM.joint_names, REVOLUTE)
    assert take.gripper is not None
    assert take.gripper[0] == pytest.approx(gripper.open_angle, abs=0.01)
    assert take.gripper[-1] == pytest.approx(gripper.closed_angle, abs=0.05)


def test_play_moves_the_gripper_as_recorded(service: Service, tmp_path: Path) -> None:
    gripper = ARM.spec.gripper
    assert gripper is not None
    assert service.cli("gripper", "open").returncode == 0
    t = np.linspace(0.0, 2.0, 41)
    q = np.tile(np.array(ARM.rest), (len(t), 1))
    middle = (gripper.open_angle + gripper.closed_angle) / 2
    angle = np.where(t < 1.0, gripper.open_angle + (middle - gripper.open_angle) * t, middle)
    path = tmp_path / "grip.csv"
    with path.open("w") as stream:
        writer = RecordingWriter(stream, ARM.joint_names, REVOLUTE, gripper=True)
        for time, row, g in zip(t, q, angle, strict=True):
            writer.write(float(time), row.tolist(), float(g))
    played = service.cli("play", str(path))
    assert played.returncode == 0, played.stderr
    with service.client() as client:
        assert client.state()["gripper_angle"] == pytest.approx(middle, abs=0.02)
    path.write_text(path.read_text().replace(f",{float(angle[-1])!r}\n", ",3.0\n"))
    refused = service.cli("play", str(path))
    assert refused.returncode == 2 and "gripper 3 is outside its open..closed span" in refused.stderr
