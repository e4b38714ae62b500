"""The simulated bus of an arm spec: servo set-up, its own process, and the sim-bus command."""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler

from armd.cli.sim_bus import add_sim_bus_arguments
from armd.description.locate import resolve_config
from armd.description.yaml_reader import load_spec
from armd.dynamixel.units import joint_to_ticks
from armd.sim.injection import FaultCommand, parse_command, parse_fault_option
from armd.sim.power_up import build_servos
from armd.sim.process import SIM_NICENESS, SimBusProcess, start_sim_bus
from tests.support.sim_rig import BAUD, PatientPortHandler, widowx_like_spec

COMMAND_TIMEOUT_S = 20
REPO_ROOT = Path(__file__).resolve().parents[2]


def test_build_servos_of_the_bundled_wx250s_pairs_its_shadows() -> None:
    servos = {s.id: s for s in build_servos(load_spec(resolve_config("wx250s")))}
    assert sorted(servos) == list(range(1, 10))
    for shadow, primary in ((3, 2), (5, 4)):
        assert servos[shadow].secondary_id == primary
        assert servos[shadow].get("Drive Mode") & 1
        assert servos[shadow].get("Present Position") == servos[primary].get("Present Position")
    assert servos[7].secondary_id == 255 and not servos[7].get("Drive Mode") & 1


def test_build_servos_places_ids_models_shadows_and_rest_pose() -> None:
    spec = widowx_like_spec()
    servos = {s.id: s for s in build_servos(spec)}
    assert sorted(servos) == [1, 2, 3, 4, 5, 6]
    assert servos[4].model == "XL430-W250" and servos[5].model == "XL330-M288"
    assert all(s.get("Baud Rate") == 3 and not s.torque_on for s in servos.values())
    assert servos[3].secondary_id == 2 and servos[3].get("Drive Mode") & 1
    assert servos[2].secondary_id == 255 and not servos[2].get("Drive Mode") & 1
    shoulder = spec.joints[1].servos[0]
    assert servos[2].get("Present Position") == joint_to_ticks(-0.5, shoulder)
    assert servos[3].get("Present Position") == servos[2].get("Present Position")
    elbow = spec.joints[2].servos[0]
    assert servos[4].get("Present Position") == 2048 + round((1.0 + 0.1) * 4096 / (2 * math.pi))
    assert servos[4].get("Present Position") == joint_to_ticks(1.0, elbow)
    assert servos[5].get("Present Position") == joint_to_ticks(0.5, spec.gripper.servo)


@pytest.fixture(scope="module")
def sim_process() -> Iterator[SimBusProcess]:
    with start_sim_bus(widowx_like_spec(), faults=[parse_fault_option("6:corrupt")]) as sim:
        yield sim


def open_port(device: str) -> PortHandler:
    """An SDK port on ``device`` at the test baud rate."""
    port = PatientPortHandler(device)
    assert port.openPort() and port.setBaudRate(BAUD)
    return port


def test_bus_in_its_own_process_answers_and_takes_faults(sim_process: SimBusProcess) -> None:
    port = open_port(sim_process.device)
    ph = PacketHandler(2.0)
    try:
        assert ph.ping(port, 4) == (1060, COMM_SUCCESS, 0)
        assert ph.ping(port, 3)[1] == COMM_SUCCESS
        assert ph.ping(port, 6)[1] != COMM_SUCCESS  # the --fault given at start
        sim_process.inject(FaultCommand(4, "unplugged"))
        assert ph.ping(port, 4)[1] == COMM_RX_TIMEOUT
        sim_process.clear()
        assert ph.ping(port, 4)[1] == COMM_SUCCESS
        assert ph.ping(port, 6)[1] == COMM_SUCCESS
        with pytest.raises(ValueError, match="no simulated servo with ID 9"):
            sim_process.inject(FaultCommand(9, "unplugged"))
        sim_process.move_by_hand(1, 1000)
        assert ph.read4ByteTxRx(port, 1, 132) == (1000, COMM_SUCCESS, 0)
        assert ph.write1ByteTxRx(port, 1, 64, 1) == (COMM_SUCCESS, 0)
        with pytest.raises(RuntimeError, match="torque is on"):
            sim_process.move_by_hand(1, 2000)
    finally:
        port.closePort()


def priority_may_be_raised() -> bool:
    """Whether a process of ours may lower its niceness (root or CAP_SYS_NICE), tried in a child."""
    probe = "import os; os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0) - 1)"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


def test_the_simulator_runs_ahead_of_the_host_where_allowed(sim_process: SimBusProcess) -> None:
    ours = os.getpriority(os.PRIO_PROCESS, 0)
    theirs = os.getpriority(os.PRIO_PROCESS, sim_process.process.pid)
    if priority_may_be_raised():
        assert theirs == min(SIM_NICENESS, ours) < ours
    else:
        assert theirs == ours


def test_fault_texts_parse_and_bad_ones_say_why() -> None:
    assert parse_fault_option("3:unplugged") == FaultCommand(3, "unplugged")
    assert parse_fault_option("all:drop=0.05") == FaultCommand("all", "drop", 0.05)
    assert parse_command("fault 2 drop 0.05") == FaultCommand(2, "drop", 0.05)
    assert parse_command("fault 2 hardware_error=0x20") == FaultCommand(2, "hardware_error", 32.0)
    for bad, message in [("3", "ID:KIND"), ("x:stall", "servo id"), ("3:melt", "unknown fault"),
                         ("3:drop", "needs a value"), ("3:drop=2", "within 0..1")]:
        with pytest.raises(ValueError, match=message):
            parse_fault_option(bad)
    parser = argparse.ArgumentParser()
    add_sim_bus_arguments(parser)
    args = parser.parse_args(["--fault", "1:stall", "--fault", "2:late=0.1", "--realtime-wire"])
    assert args.fault == [FaultCommand(1, "stall"), FaultCommand(2, "late", 0.1)]
    assert args.realtime_wire


def test_sim_bus_command_prints_device_obeys_stdin_and_stops_on_sigterm() -> None:
    command = [sys.executable, "-m", "armd", "sim-bus", "--config", "wx250s", "--fault", "5:unplugged"]
    proc = subprocess.Popen(command, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, bufsize=1, cwd=REPO_ROOT)
    try:
        device = proc.stdout.readline().strip()
        assert device.startswith("/dev/pts/")
        port = open_port(device)
        ph = PacketHandler(2.0)
        assert ph.ping(port, 5)[1] == COMM_RX_TIMEOUT  # the elbow's shadow, unplugged by --fault
        assert ph.ping(port, 9) == (1060, COMM_SUCCESS, 0)  # the gripper's XL430
        for line, reply in [("fault 1 unplugged", "ok fault 1 unplugged"),
                            ("fault 1 melt", "error: unknown fault kind 'melt'"),
                            ("clear all", "ok clear all")]:
            proc.stdin.write(line + "\n")
            proc.stdin.flush()
            assert proc.stdout.readline().startswith(reply)
            if line == "fault 1 unplugged":
                assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT
        assert ph.ping(port, 1)[1] == COMM_SUCCESS
        assert ph.ping(port, 5)[1] == COMM_SUCCESS
        port.closePort()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(COMMAND_TIMEOUT_S) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
