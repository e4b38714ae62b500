"""``armd calibrate`` end to end: ``armd sim-bus`` plays an arm whose true calibration is known, its
joints turned "by hand" with ``move ID ANGLE``, while the scripted answers go to ``armd calibrate``.

The true arm (the simulator's config) differs from the config being calibrated in every servo's
offset, in the waist's and wrist_angle's directions, and in that forearm_roll's servo sits near its
seam, so its sweep reads past tick 4095. Before calibrating, "another tool" leaves a Homing Offset
on the elbow and the shoulder and the Drive Mode reverse bit on wrist_rotate.
"""

from __future__ import annotations

import math
import queue
import re
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from armd.description.locate import resolve_config
from armd.description.yaml_reader import load_spec
from armd.dynamixel.control_table import DriveMode, table_for
from armd.hal.sdk import SdkLink
from armd.spec import ArmSpec
from tests.support.service_process import SimBus, sim_bus

LINE_TIMEOUT_S = 60.0  # one prompt or acknowledgement; each takes well under a second
TICK = 2 * math.pi / 4096
MARGIN = math.radians(2.0)
BUNDLED = resolve_config("wx250s").read_text(encoding="utf-8")
TRUE_SERVOS = {  # the simulator's calibration (offset [deg], direction) per primary servo line
    "{id: 1, model: XM430-W350}": "{id: 1, model: XM430-W350, offset: 12.5deg, direction: -1}",
    "{id: 2, model: XM430-W350}": "{id: 2, model: XM430-W350, offset: -15deg}",
    "{id: 4, model: XM430-W350}": "{id: 4, model: XM430-W350, offset: 25.3deg}",
    "{id: 6, model: XM430-W350}": "{id: 6, model: XM430-W350, offset: 170deg}",
    "{id: 7, model: XM430-W350, direction: -1}": "{id: 7, model: XM430-W350, offset: -30deg, direction: -1}",
    "{id: 8, model: XL430-W250}": "{id: 8, model: XL430-W250, offset: 40deg}",
}
SWEEP_DEG = {  # where the "hand" takes each joint to: its two ends
    "waist": (-150.0, 160.0), "shoulder": (-106.0, 110.0), "elbow": (-115.0, 91.0),
    "forearm_roll": (-90.0, 30.0), "wrist_angle": (-95.0, 115.0), "wrist_rotate": (-170.0, 130.0),
}
HOMING_PRESETS = {4: 300, 2: -200}
REVERSED_PRESET = 8


def true_config(tmp_path: Path) -> Path:
    """The simulated arm's own config: the bundled wx250s with the true servo calibration."""
    text = BUNDLED
    for bundled, true in TRUE_SERVOS.items():
        assert bundled in text
        text = text.replace(bundled, true)
    path = tmp_path / "true.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def config_to_calibrate(tmp_path: Path, text: str = BUNDLED) -> Path:
    """The user's config: the bundled wx250s, uncalibrated (every offset 0), with its comments."""
    path = tmp_path / "arm.yaml"
    path.write_text(text.replace("servo: {id: 7, model: XM430-W350, direction: -1}",
                                 "servo: {id: 7, model: XM430-W350}"), encoding="utf-8")
    return path


class Lines:
    """A pipe's lines, read by a thread, taken one at a time with a timeout."""

    def __init__(self, stream: object) -> None:
        self.queue: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream: object) -> None:
        for line in iter(stream.readline, ""):  # type: ignore[attr-defined]
            self.queue.put(line)
        self.queue.put("")

    def next(self) -> str:
        return self.queue.get(timeout=LINE_TIMEOUT_S)


@pytest.fixture
def truth(tmp_path: Path) -> ArmSpec:
    return load_spec(true_config(tmp_path))


@pytest.fixture
def sim(tmp_path: Path) -> Iterator[SimBus]:
    with sim_bus(true_config(tmp_path)) as bus:
        yield bus


def hand(sim: SimBus, line: str) -> None:
    """A ``move`` command to the simulated bus, acknowledged."""
    assert sim.command(line) == f"ok {line}"


def preset_other_tools_calibration(device: str) -> None:
    """What another tool left in the servos: Homing Offsets, and a Drive Mode reverse bit."""
    link = SdkLink(device, 1_000_000)
    link.open()
    try:
        table = table_for("XM430-W350")
        for dxl_id, offset in HOMING_PRESETS.items():
            reg = table["Homing Offset"]
            link.write(dxl_id, reg.address, reg.encode(offset), "presetting Homing Offset")
        reg = table_for("XL430-W250")["Drive Mode"]
        link.write(REVERSED_PRESET, reg.address, reg.encode(int(DriveMode.REVERSE)), "presetting Drive Mode")
    finally:
        link.close()


def calibrate(sim: SimBus, spec: ArmSpec, config: Path, sweep: dict[str, tuple[float, float]],
              write: str = "y") -> tuple[int, str]:
    """Run ``armd calibrate`` on ``config``, the hand doing what each question asks; (exit code, output)."""
    primary = {joint.name: joint.servos[0].id for joint in spec.joints}
    rest = dict(zip(spec.joint_names, spec.rest, strict=True))
    actions: dict[str, Callable[[str], None]] = {
        "reference": lambda _joint: [hand(sim, f"move {primary[j]} {q}") for j, q in rest.items()] and None,
        "direction": lambda joint: hand(sim, f"move {primary[joint]} {rest[joint] + math.radians(20)}"),
        "end-1": lambda joint: hand(sim, f"move {primary[joint]} {sweep[joint][0]}deg"),
        "end-2": lambda joint: hand(sim, f"move {primary[joint]} {sweep[joint][1]}deg"),
    }
    process = subprocess.Popen([sys.executable, "-m", "armd", "calibrate", "--config", str(config),
                                "--port", sim.device], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    assert process.stdin is not None
    lines, output = Lines(process.stdout), []
    while line := lines.next():
        output.append(line)
        question = re.match(r"\? \[(\S+)(?: (\S+))?\]", line)
        if question is None:
            continue
        step, joint = question.groups()
        if step in actions:
            actions[step](joint)
        process.stdin.write((write if step == "write" else "") + "\n")
        process.stdin.flush()
    return process.wait(LINE_TIMEOUT_S), "".join(output)


def test_calibrate_finds_offsets_directions_and_limits_of_the_simulated_arm(
        sim: SimBus, truth: ArmSpec, tmp_path: Path) -> None:
    preset_other_tools_calibration(sim.device)
    config = config_to_calibrate(tmp_path)
    code, output = calibrate(sim, truth, config, SWEEP_DEG)
    assert code == 0, output
    assert "Reference pose: 'rest'" in output
    assert "servo 4: cleared what another tool left in it (Homing Offset 300" in output
    assert "servo 8: cleared what another tool left in it (Homing Offset 0, Drive Mode reverse bit" in output
    assert "forearm_roll: the sweep passed servo 6's 0/4095 seam" in output
    text = config.read_text(encoding="utf-8")
    assert "# Interbotix WidowX-250 6DOF" in text and "Where the numbers come from" in text  # comments kept
    calibrated = load_spec(config)
    for found, true in zip(calibrated.joints, truth.joints, strict=True):
        for servo, true_servo in zip(found.servos, true.servos, strict=True):
            assert servo.direction == true_servo.direction, (found.name, servo.id)
            assert abs(servo.offset - true_servo.offset) <= TICK, (found.name, servo.id)
        low, high = (math.radians(a) for a in SWEEP_DEG[found.name])
        if found.name == "forearm_roll":  # the seam, at tick 4095, stops the upper limit short of +30 deg
            high = true.servos[0].direction * ((4095 - 2048) * TICK - true.servos[0].offset)
        assert abs(found.limits.lower - (low + MARGIN)) <= 1.5 * TICK, found.name
        assert abs(found.limits.upper - (high - MARGIN)) <= 1.5 * TICK, found.name
        assert found.limits.velocity == true.limits.velocity


def servo_calibration(device: str) -> tuple[int, int]:
    """Servo 4's Homing Offset and servo 8's Drive Mode, as another tool would read them."""
    link = SdkLink(device, 1_000_000)
    link.open()
    try:
        offset, drive = table_for("XM430-W350")["Homing Offset"], table_for("XL430-W250")["Drive Mode"]
        return (offset.decode(link.read(4, offset.address, offset.size, "reading Homing Offset").data),
                drive.decode(link.read(REVERSED_PRESET, drive.address, drive.size, "reading Drive Mode").data))
    finally:
        link.close()


def test_calibrate_refuses_limits_that_leave_the_rest_pose_outside_and_leaves_the_servos_as_found(
        sim: SimBus, truth: ArmSpec, tmp_path: Path) -> None:
    preset_other_tools_calibration(sim.device)
    config = config_to_calibrate(tmp_path)
    before = config.read_text(encoding="utf-8")
    narrow = {**SWEEP_DEG, "shoulder": (-10.0, 100.0)}  # the rest pose has the shoulder at -20 deg
    code, output = calibrate(sim, truth, config, narrow)
    assert code == 1, output
    assert "calibration refused, nothing written" in output
    limits = r"-(8\.00|7\.9\d)\.\.(98\.00|97\.9\d)"
    assert re.search(rf"pose 'rest' puts shoulder at -20\.00 deg, outside the new limits {limits} deg", output), output
    assert config.read_text(encoding="utf-8") == before
    assert "put back the Homing Offset and Drive Mode found in servo(s) 2, 3, 4, 5, 8" in output
    assert servo_calibration(sim.device) == (HOMING_PRESETS[4], int(DriveMode.REVERSE))
