"""The systemd unit (systemd-analyze verify, no warnings), the udev rule, and sd_notify over a real datagram socket."""

from __future__ import annotations

import fnmatch
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from armd.service.systemd import WATCHDOG_FRACTION, Notifier, WatchdogPinger, watchdog_interval
from tests.support.service_process import running_service

SYSTEMD_DIR = Path(__file__).resolve().parents[2] / "systemd"
UNIT = SYSTEMD_DIR / "armd.service"
RULE = SYSTEMD_DIR / "99-armd-dynamixel.rules"
VERIFY_TIMEOUT_S = 60


def _verify(unit_text: str) -> subprocess.CompletedProcess[str]:
    """systemd-analyze verify on a copy of the unit whose ExecStart binary exists here."""
    with tempfile.TemporaryDirectory() as directory:
        unit = Path(directory) / "armd.service"
        unit.write_text(re.sub(r"^ExecStart=\S+", f"ExecStart={sys.executable}", unit_text, flags=re.M))
        return subprocess.run(
            ["systemd-analyze", "verify", str(unit)], capture_output=True, text=True, timeout=VERIFY_TIMEOUT_S
        )


needs_systemd_analyze = pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")


@needs_systemd_analyze
def test_the_unit_verifies_without_a_single_warning() -> None:
    result = _verify(UNIT.read_text())
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == "" and result.stdout.strip() == ""


@needs_systemd_analyze
def test_verify_does_report_a_broken_unit() -> None:
    # verify exits 0 on unknown keys, so the test above must rely on the warnings: check they appear.
    result = _verify(UNIT.read_text().replace("[Service]\n", "[Service]\nWatchdogSecs=5s\n"))
    assert "WatchdogSecs" in result.stderr


def _settings(text: str) -> dict[str, list[str]]:
    values: dict[str, list[str]] = {}
    for line in text.splitlines():
        if "=" in line and not line.startswith(("#", "[")):
            key, _, value = line.partition("=")
            values.setdefault(key.strip(), []).append(value.strip())
    return values


def test_the_unit_has_the_settings_the_service_relies_on() -> None:
    settings = _settings(UNIT.read_text())
    expected = {
        "Type": "notify", "NotifyAccess": "main", "Restart": "on-failure", "RuntimeDirectory": "armd",
        "User": "armd", "SupplementaryGroups": "dialout", "ProtectHome": "yes", "ProtectSystem": "strict",
        "BindsTo": "dev-dynamixel.device", "DevicePolicy": "closed",
    }  # fmt: skip
    for key, value in expected.items():
        assert settings.get(key) == [value], key
    assert settings["ExecStart"][0].startswith("/opt/")  # outside /home, which ProtectHome hides
    watchdog = int(settings["WatchdogSec"][0].rstrip("s"))
    stop_timeout = int(settings["TimeoutStopSec"][0].rstrip("s"))
    from armd.spec import ServiceSpec

    assert stop_timeout > ServiceSpec().stop_timeout  # the parking move fits
    assert watchdog >= 1


def _rule_fields(line: str) -> list[tuple[str, str, str]]:
    return re.findall(r'([A-Z_]+(?:\{[^}]+\})?)\s*(==|!=|\+=|=|:=)\s*"([^"]*)"', line)


@dataclass
class UdevResult:
    """What the rules did to one device: its links, group, mode, tags, sysfs writes and properties."""

    symlinks: list[str] = field(default_factory=list)
    tags: list[str] = field(default_factory=list)
    assigned: dict[str, str] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)


def apply_rules(text: str, attrs: dict[str, str], env: dict[str, str]) -> UdevResult:
    """Run the rules (the subset of udev's language they use) on a tty device with these USB attributes."""
    result = UdevResult(env=dict(env, SUBSYSTEM="tty", ACTION="add"))
    skipping_to = None
    for line in (ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")):
        fields = _rule_fields(line)
        assert ", ".join(f'{key}{op}"{value}"' for key, op, value in fields) == line  # every token parsed
        if line.startswith("LABEL="):
            skipping_to = None if fields[0][2] == skipping_to else skipping_to
            continue
        if skipping_to is not None:
            continue

        def value_of(key: str) -> str:
            if key.startswith("ATTRS{"):
                return attrs.get(key[6:-1], "")
            return result.env.get(key[4:-1] if key.startswith("ENV{") else key, "")

        matches = [(key, op, v) for key, op, v in fields if op in ("==", "!=")]
        if not all(fnmatch.fnmatchcase(value_of(k), v) == (op == "==") for k, op, v in matches):
            continue
        for key, op, value in fields:
            value = re.sub(r"\$env\{(\w+)\}", lambda m: result.env.get(m.group(1), ""), value)
            if key == "GOTO":
                skipping_to = value
            elif key == "SYMLINK" and op == "+=":
                result.symlinks.append(value)
            elif key == "TAG" and op == "+=":
                result.tags.append(value)
            elif key.startswith("ENV{") and op == "=":
                result.env[key[4:-1]] = value
            elif op == "=":
                result.assigned[key] = value
    return result


ADAPTERS = {
    # name: (idVendor, idProduct, serial number, gets /dev/dynamixel, FTDI latency timer)
    "U2D2": ("0403", "6014", "FT6Z5ABC", True, True),
    "OpenRB-150": ("2f5d", "2202", "3E1A9C0D", True, False),
    "OpenCR": ("0483", "5740", "FFFFFFFEFFFF", True, False),
    "FTDI FT232R": ("0403", "6001", "A50285BI", False, True),
    "FTDI FT231X": ("0403", "6015", "DN05XYZ1", False, True),
    "CH340": ("1a86", "7523", "", False, False),
}


@pytest.mark.parametrize("name", list(ADAPTERS))
def test_the_udev_rules_give_each_adapter_its_group_links_and_latency(name: str) -> None:
    vendor, product, serial, dynamixel_link, ftdi = ADAPTERS[name]
    env = {"ID_SERIAL_SHORT": serial} if serial else {}
    done = apply_rules(RULE.read_text(), {"idVendor": vendor, "idProduct": product}, env)
    assert (done.assigned.get("GROUP"), done.assigned.get("MODE")) == ("dialout", "0660")
    assert "systemd" in done.tags and done.env["ID_MM_DEVICE_IGNORE"] == "1"
    assert ("dynamixel" in done.symlinks) == dynamixel_link
    assert done.assigned.get("ATTR{device/latency_timer}") == ("1" if ftdi else None)
    assert [link for link in done.symlinks if link.startswith("ttyDXL")] == ([f"ttyDXL-{serial}"] if serial else [])


def test_the_udev_rules_leave_other_serial_devices_alone() -> None:
    done = apply_rules(RULE.read_text(), {"idVendor": "10c4", "idProduct": "ea60"}, {"ID_SERIAL_SHORT": "0001"})
    assert (done.symlinks, done.tags, done.assigned) == ([], [], {})


@pytest.fixture
def notify_socket() -> Iterator[tuple[socket.socket, str]]:
    with tempfile.TemporaryDirectory(prefix="armd-notify-", dir="/tmp") as directory:
        path = os.path.join(directory, "notify")
        receiver = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        receiver.bind(path)
        receiver.settimeout(5.0)
        yield receiver, path
        receiver.close()


def test_sd_notify_messages_arrive_on_the_notify_socket(notify_socket: tuple[socket.socket, str]) -> None:
    receiver, path = notify_socket
    notifier = Notifier({"NOTIFY_SOCKET": path})
    notifier.ready("serving")
    assert receiver.recv(4096).decode().splitlines() == ["READY=1", "STATUS=serving"]
    notifier.stopping("parking")
    assert receiver.recv(4096).decode().splitlines() == ["STOPPING=1", "STATUS=parking"]
    notifier.close()


def test_abstract_notify_socket() -> None:
    name = f"armd-test-{os.getpid()}"
    receiver = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    receiver.bind("\0" + name)
    receiver.settimeout(5.0)
    Notifier({"NOTIFY_SOCKET": "@" + name}).ready("hello")
    assert receiver.recv(4096) == b"READY=1\nSTATUS=hello"
    receiver.close()


def test_no_notify_socket_means_silence() -> None:
    notifier = Notifier({})
    assert not notifier.enabled
    notifier.ready("nobody listens")  # must not raise


def test_watchdog_interval_is_under_half_the_period_and_only_when_asked() -> None:
    assert watchdog_interval({}) is None
    assert watchdog_interval({"WATCHDOG_USEC": "6000000"}) == pytest.approx(6.0 * WATCHDOG_FRACTION)
    assert WATCHDOG_FRACTION < 0.5
    assert watchdog_interval({"WATCHDOG_USEC": "6000000", "WATCHDOG_PID": str(os.getpid() + 1)}) is None
    assert watchdog_interval({"WATCHDOG_USEC": "6000000", "WATCHDOG_PID": str(os.getpid())}) is not None
    assert watchdog_interval({"WATCHDOG_USEC": "soon"}) is None


def test_watchdog_pings_come_from_ticks_at_most_once_per_interval(
    notify_socket: tuple[socket.socket, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    receiver, path = notify_socket
    clock = [100.0]
    monkeypatch.setattr("armd.service.systemd.time.monotonic", lambda: clock[0])
    pinger = WatchdogPinger(Notifier({"NOTIFY_SOCKET": path}), interval=1.0)
    for _ in range(3):  # three windows of 1 s, ten ticks each
        for _ in range(10):
            pinger()
            clock[0] += 0.1
    assert _drain(receiver) == [b"WATCHDOG=1"] * 3


def test_serve_tells_systemd_ready_and_pings_the_watchdog_from_the_loop(
    notify_socket: tuple[socket.socket, str],
) -> None:
    from tests.support.service_process import running_service

    receiver, path = notify_socket
    watchdog_usec = 300_000  # pings every 0.1 s
    env = {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": str(watchdog_usec)}
    with running_service("--sim", "--config", "wx250s", env=env) as service:
        receiver.settimeout(30.0)
        messages = [receiver.recv(4096).decode()]
        while not any("READY=1" in message for message in messages):
            messages.append(receiver.recv(4096).decode())
        ready = next(message for message in messages if "READY=1" in message)
        assert "STATUS=serving" in ready
        pings = 0
        while pings < 3:
            if receiver.recv(4096) == b"WATCHDOG=1":
                pings += 1
        code, log = service.terminate()
        assert code == 0, log
    assert b"STOPPING=1" in b"".join(_drain(receiver))


def _drain(receiver: socket.socket) -> list[bytes]:
    receiver.setblocking(False)
    messages = []
    while True:
        try:
            messages.append(receiver.recv(4096))
        except BlockingIOError:
            return messages


EXPOSURE_TARGET = 2.5


def _exposure(unit: Path) -> float | None:
    """`systemd-analyze security --offline` exposure of a unit file, None where this systemd cannot tell."""
    result = subprocess.run(
        ["systemd-analyze", "security", "--offline=yes", str(unit)],
        capture_output=True, text=True, timeout=VERIFY_TIMEOUT_S,
    )  # fmt: skip
    match = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", result.stdout)
    return float(match.group(1)) if match else None


@needs_systemd_analyze
def test_the_units_security_exposure_is_at_most_the_target(tmp_path: Path) -> None:
    unit = tmp_path / "armd.service"
    unit.write_text(UNIT.read_text())
    exposure = _exposure(unit)
    if exposure is None:
        pytest.skip("this systemd-analyze has no offline security analysis")
    assert exposure <= EXPOSURE_TARGET
    relaxed = tmp_path / "relaxed" / "armd.service"
    relaxed.parent.mkdir()
    closing = r"^(PrivateNetwork|SystemCallFilter|RestrictNamespaces)=.*\n"
    relaxed.write_text(re.sub(closing, "", UNIT.read_text(), flags=re.M))
    assert _exposure(relaxed) > exposure  # the measure does see what the unit closes


def _can_isolate() -> bool:
    """Whether this machine lets a process have a network namespace of its own and no new privileges."""
    tools = shutil.which("unshare") and shutil.which("setpriv")
    return bool(tools) and subprocess.run(["unshare", "--net", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _can_isolate(), reason="no unshare --net / setpriv here")
def test_the_service_works_without_a_network_and_new_privileges() -> None:
    """PrivateNetwork=yes and NoNewPrivileges=yes, as the unit sets them: the socket API and the bus still work."""
    with running_service("--sim", wrapper=["unshare", "--net", "setpriv", "--no-new-privs"]) as service:
        with service.client() as client:
            result = client.reach([0.2, 0.0, 0.1])
        assert result["reached"] and result["measured_error"] < 0.002
