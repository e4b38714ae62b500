"""``armd scan`` and ``armd setup-servo`` against simulated buses."""

from __future__ import annotations

import io
import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from armd.cli.main import main
from armd.sim.bus import BusOptions, SimBus
from armd.sim.clock import SimClock
from armd.sim.servo import SimServo
from armd.sim.transport import PtyBus
from tests.support.sim_arm import sim_arm
from tests.support.sim_rig import widowx_like_spec

FACTORY_BAUD = 57_600
FAST_BAUD = 1_000_000
BAUD_REGISTER_1M = 3


@contextmanager
def factory_bus(*ids: int, seed: int = 0) -> Iterator[tuple[PtyBus, list[SimServo]]]:
    """New servos (factory settings, 57600 baud) with the given ids on a simulated bus (``seed``: its drop faults)."""
    servos = [SimServo("XM430-W350", i) for i in ids]
    bus = SimBus(servos, clock=SimClock(stepped=True), options=BusOptions(baudrate=FACTORY_BAUD, seed=seed))
    with PtyBus(bus) as pty:
        yield pty, servos


def test_scan_lists_every_configured_servo(capsys: pytest.CaptureFixture[str]) -> None:
    spec = widowx_like_spec()
    with sim_arm(spec, open_bus=False) as arm:
        assert main(["scan", "--port", arm.device, "--baud", str(spec.bus.baudrate)]) == 0
        lines = capsys.readouterr().out.splitlines()
        assert lines[0].split()[:3] == ["id", "model", "fw"]
        rows = {int(line.split()[0]): line.split() for line in lines[1:]}
        assert sorted(rows) == [1, 2, 3, 4, 5, 6]
        assert rows[4][1] == "XL430-W250" and rows[3][7] == "0x01" and rows[1][-1] == "none"


def test_scan_says_when_no_servo_answers(capsys: pytest.CaptureFixture[str]) -> None:
    with factory_bus(1) as (pty, _):
        assert main(["scan", "--port", pty.device, "--baud", str(FAST_BAUD)]) == 1
        assert "no servo answered" in capsys.readouterr().err


def test_setup_servo_gives_a_new_servo_its_id_and_baud_rate(capsys: pytest.CaptureFixture[str]) -> None:
    with factory_bus(1) as (pty, servos):
        code = main(["setup-servo", "--port", pty.device, "--id", "1", "--new-id", "7", "--baud", str(FAST_BAUD)])
        assert code == 0
        assert "id 1 -> 7" in capsys.readouterr().out
        assert servos[0].id == 7 and servos[0].get("Baud Rate") == BAUD_REGISTER_1M


def test_setup_servo_refuses_an_id_already_on_the_bus(capsys: pytest.CaptureFixture[str]) -> None:
    with factory_bus(1, 2) as (pty, servos):
        assert main(["setup-servo", "--port", pty.device, "--id", "1", "--new-id", "2"]) == 1
        assert "already taken" in capsys.readouterr().err
        assert [s.id for s in servos] == [1, 2]


def test_setup_servo_takes_no_lost_reply_for_a_free_id(capsys: pytest.CaptureFixture[str]) -> None:
    """Servo 12 loses half its replies; with seed 1 the first ping to it is lost (one ping wrote a duplicate id)."""
    with factory_bus(1, 12, seed=1) as (pty, servos):
        servos[1].faults.drop = 0.5
        assert main(["setup-servo", "--port", pty.device, "--id", "1", "--new-id", "12"]) == 1
        assert "already taken" in capsys.readouterr().err
        assert [s.id for s in servos] == [1, 12]


def test_setup_servo_refuses_a_servo_with_torque_on(capsys: pytest.CaptureFixture[str]) -> None:
    with factory_bus(1) as (pty, servos):
        servos[0].set("Torque Enable", 1)
        assert main(["setup-servo", "--port", pty.device, "--id", "1", "--new-id", "3"]) == 1
        assert "torque on" in capsys.readouterr().err
        assert servos[0].id == 1


def test_setup_servo_says_when_no_servo_answers(capsys: pytest.CaptureFixture[str]) -> None:
    with factory_bus(1) as (pty, _):
        assert main(["setup-servo", "--port", pty.device, "--id", "4", "--new-id", "5"]) == 1
        assert "armd scan" in capsys.readouterr().err


def test_scan_all_bauds_finds_each_servo_at_its_own_rate(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import armd.hal.scan as scan

    monkeypatch.setattr(scan, "ALL_BAUDRATES", (FACTORY_BAUD, FAST_BAUD))  # the full list takes ~10 s
    with factory_bus(1, 2) as (pty, servos):
        servos[1].set("Baud Rate", BAUD_REGISTER_1M)
        assert main(["scan", "--port", pty.device, "--all-bauds", "--json"]) == 0
        found = [(s["id"], s["model"], s["baudrate"]) for s in json.loads(capsys.readouterr().out)["servos"]]
        assert found == [(1, "XM430-W350", FACTORY_BAUD), (2, "XM430-W350", FAST_BAUD)]


def test_the_cli_default_is_the_factory_baud_rate() -> None:
    from armd.cli.servos import FACTORY_BAUDRATE
    from armd.hal import provision

    assert FACTORY_BAUDRATE == provision.FACTORY_BAUDRATE == FACTORY_BAUD


class Terminal(io.StringIO):
    """A stderr that says it is a terminal, to see what a person at one would see."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def likely_ports(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The likely-port patterns pointed at an empty directory the test fills with links to ptys."""
    import armd.cli.ports as ports

    monkeypatch.setattr(ports, "PORT_PATTERNS", (str(tmp_path / "ttyUSB*"), str(tmp_path / "ttyACM*")))
    return tmp_path


def test_scan_without_a_port_tries_the_likely_ones_and_says_which(
    likely_ports: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with factory_bus(1) as (pty, _), factory_bus(2) as (other, _):
        (likely_ports / "ttyACM0").symlink_to(pty.device)
        (likely_ports / "ttyUSB0").symlink_to(other.device)
        assert main(["scan", "--baud", str(FACTORY_BAUD)]) == 0
        out, err = capsys.readouterr()
    assert f"trying {likely_ports / 'ttyUSB0'}, {likely_ports / 'ttyACM0'}" in err
    rows = [line.split() for line in out.splitlines()[1:]]
    expected = [(2, str(likely_ports / "ttyUSB0")), (1, str(likely_ports / "ttyACM0"))]
    assert [(int(row[0]), row[-1]) for row in rows] == expected


def test_scan_without_a_port_and_no_likely_device_says_how_to_find_it(
    likely_ports: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["scan"]) == 1
    assert "armd find-port" in capsys.readouterr().err


def test_scan_at_the_wrong_baud_rate_suggests_all_bauds(capsys: pytest.CaptureFixture[str]) -> None:
    with factory_bus(1) as (pty, _):
        assert main(["scan", "--port", pty.device, "--baud", str(FAST_BAUD)]) == 1
        assert f"try `armd scan --port {pty.device} --all-bauds`" in capsys.readouterr().err


def test_scan_shows_progress_on_a_terminal_only(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import armd.hal.scan as scan

    monkeypatch.setattr(scan, "ALL_BAUDRATES", (FACTORY_BAUD, FAST_BAUD))
    with factory_bus(1) as (pty, _):
        terminal = Terminal()
        monkeypatch.setattr(sys, "stderr", terminal)
        assert main(["scan", "--port", pty.device, "--all-bauds"]) == 0
        shown = terminal.getvalue()
        assert f"1/2 {pty.device} at {FACTORY_BAUD} baud: 1 servo(s) found" in shown
        assert f"2/2 {pty.device} at {FAST_BAUD} baud: 1 servo(s) found" in shown
        assert shown.endswith("\r\x1b[K")  # erased before the table
        terminal.seek(0)
        terminal.truncate()
        assert main(["scan", "--port", pty.device, "--all-bauds", "--json"]) == 0
        assert terminal.getvalue() == ""
        monkeypatch.undo()
        monkeypatch.setattr(scan, "ALL_BAUDRATES", (FACTORY_BAUD, FAST_BAUD))
        capsys.readouterr()
        assert main(["scan", "--port", pty.device, "--all-bauds"]) == 0
        assert capsys.readouterr().err == ""  # a pipe, not a terminal
