"""`armd serve` start-up: the socket appears only once the service is ready; a failed start leaves nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from armd.description.yaml_reader import bundled_dir
from tests.support.service_process import REPO, STOP_TIMEOUT_S, environment, sim_bus, wait_for


def _has_open(pid: int, device: str) -> bool:
    """Whether process ``pid`` has ``device`` open (it is inside opening the bus)."""
    try:
        descriptors = os.listdir(f"/proc/{pid}/fd")
    except FileNotFoundError:
        return False
    for fd in descriptors:
        try:
            if os.readlink(f"/proc/{pid}/fd/{fd}") == device:
                return True
        except OSError:
            continue
    return False


def test_no_socket_while_starting_and_a_failed_start_exits_with_its_cause_leaving_nothing() -> None:
    config = bundled_dir() / "wx250s.yaml"
    with sim_bus(config) as bus, tempfile.TemporaryDirectory(prefix="armd-start-", dir="/tmp") as directory:
        path = Path(directory) / "armd.sock"
        bus.process.send_signal(signal.SIGSTOP)  # the servos fall silent: start-up waits on them, then fails
        try:
            service = subprocess.Popen(
                [sys.executable, "-m", "armd", "serve", "--config", str(config), "--port", bus.device,
                 "--socket", str(path)],
                cwd=REPO, env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
            wait_for(lambda: service.poll() is not None or _has_open(service.pid, bus.device),
                     what="the service to open the bus")  # fmt: skip
            assert not path.exists(), "the socket exists while the service is still opening the bus"
            _, log = service.communicate(timeout=STOP_TIMEOUT_S)
        finally:
            bus.process.send_signal(signal.SIGCONT)
        assert service.returncode == 1, log
        assert "cannot start" in log and "no answer from servo" in log, log
        assert "Traceback" not in log
        assert list(Path(directory).iterdir()) == []  # neither the socket nor its lock file
