"""Bus faults under a running service: a killed bus process (the port gone, then back); an overloaded servo."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from armd.description.yaml_reader import bundled_dir
from armd.errors import BusCommandError
from tests.support.service_process import running_service, sim_bus, wait_for


def _point(link: Path, device: str) -> None:
    """(Re)point the stable port name at a device, as udev does for /dev/dynamixel when the adapter comes back."""
    fresh = link.with_name(link.name + ".new")
    fresh.symlink_to(device)
    os.replace(fresh, link)


def test_clear_faults_after_the_bus_process_is_killed_says_the_port_is_gone_then_recovers() -> None:
    config = bundled_dir() / "wx250s.yaml"
    with tempfile.TemporaryDirectory(prefix="armd-port-", dir="/tmp") as directory:
        link = Path(directory) / "dynamixel"
        with sim_bus(config) as first:
            _point(link, first.device)
            with running_service("--config", str(config), "--port", str(link)) as service, service.client() as client:
                client.home()
                first.process.kill()  # kill -9: the pty vanishes with it
                first.process.wait()
                wait_for(lambda: client.state()["state"] == "fault", what="the lost bus to latch a fault")
                with pytest.raises(BusCommandError) as refused:
                    client.clear_faults()
                assert str(link) in str(refused.value) and "unavailable" in str(refused.value)
                assert client.state()["faults"]  # still latched, still serving
                with sim_bus(config) as second:
                    _point(link, second.device)
                    result = client.clear_faults()
                    assert result["cleared"] and result["limp"] == [], result
                    state = client.state()
                    assert state["state"] == "holding" and state["torque"] and state["faults"] == []
                    assert all(servo["ok"] for servo in state["servos"])
                    client.home()
                log = service.log()
        assert "Traceback" not in log and "internal error" not in log, log
        assert log.count("writing setpoints failed") <= 5, log  # once per outage (a few here), not once a cycle


def test_armd_clear_reboots_the_overloaded_servo_and_the_arm_keeps_holding() -> None:
    config = bundled_dir() / "wx250s.yaml"
    with sim_bus(config) as bus, running_service("--config", str(config), "--port", bus.device) as service:
        client = service.client()
        client.home()
        assert bus.command("fault 7 hardware_error 0x20").startswith("ok")
        wait_for(lambda: client.state()["state"] == "fault", what="the overload to latch")
        assert bus.command("clear 7").startswith("ok")  # the overload is over; the servo's latch is not
        cleared = service.cli("clear")
        assert cleared.returncode == 0, cleared.stdout + cleared.stderr
        assert "rebooted servo(s) 7" in cleared.stdout and "holds where it is" in cleared.stdout
        state = client.state()
        assert state["state"] == "holding" and state["torque"] and state["limp"] == []
        shown = service.cli("state")
        assert "state holding" in shown.stdout and "faults: none" in shown.stdout
        client.close()
        log = service.log()
    assert "fault latched: hardware_error (joint wrist_angle, servo 7)" in log and "overload" in log
    assert "servo 7 (wrist_angle) rebooted" in log
