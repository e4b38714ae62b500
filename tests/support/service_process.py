"""Test harness: the real service (`armd serve`) and the simulated bus (`armd sim-bus`) as subprocesses.

Waiting is always for a condition (the socket answers, a line arrives), with a generous deadline,
never a fixed sleep, so the tests do not depend on the machine's speed.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from armd.client import ArmClient, ServiceUnavailable

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 30.0
POLL_S = 0.02


PR_SET_PDEATHSIG = 1  # prctl(2): the signal the calling process gets when its parent dies


def die_with_parent() -> None:
    """In a child before exec: be sent SIGTERM when the test process dies, so a killed test run leaves
    no service or simulated bus running (a service stops on SIGTERM as under systemd)."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def environment(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The subprocess environment: this worktree first on the path, no inherited socket or config."""
    env = {k: v for k, v in os.environ.items() if k not in ("ARMD_SOCKET", "ARMD_CONFIG", "NOTIFY_SOCKET")}
    env["PYTHONPATH"] = str(REPO)
    env.update(extra or {})
    return env


def wait_for(condition: Callable[[], object], timeout: float = START_TIMEOUT_S, what: str = "condition") -> None:
    """Poll until ``condition()`` is true (something another process will do), failing after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(POLL_S)


@dataclass
class Service:
    """A running `armd serve`: its process, its socket, and its stderr log once it has exited."""

    process: subprocess.Popen[str]
    socket: str
    log_path: Path

    def log(self) -> str:
        """What the service has logged so far (stderr goes to a file: a pipe nobody reads could fill up)."""
        return self.log_path.read_text()

    def client(self) -> ArmClient:
        """A new client of this service."""
        return ArmClient(self.socket)

    def cli(self, *argv: str) -> subprocess.CompletedProcess[str]:
        """Run `armd VERB ... --socket` against this service."""
        return subprocess.run(
            [sys.executable, "-m", "armd", *argv, "--socket", self.socket],
            cwd=REPO, env=environment(), capture_output=True, text=True, timeout=START_TIMEOUT_S,
        )  # fmt: skip

    def clear_left_faults(self) -> None:
        """Clear a fault latched before now (a bus timeout on a busy machine), so the next test starts clean."""
        with self.client() as client:
            if client.state()["faults"]:
                client.clear_faults()

    def terminate(self) -> tuple[int, str]:
        """SIGTERM; (exit code, everything it logged)."""
        self.process.terminate()
        self.process.wait(timeout=STOP_TIMEOUT_S)
        return self.process.returncode, self.log()


def _answers(path: str) -> bool:
    """Whether a service answers on the socket."""
    try:
        ArmClient(path).close()
    except ServiceUnavailable:
        return False
    return True


@contextlib.contextmanager
def running_service(
    *args: str, env: dict[str, str] | None = None, wrapper: Sequence[str] = ()
) -> Iterator[Service]:
    """`armd serve ARGS --socket <fresh path>` (run by ``wrapper``, e.g. ``unshare``), once it answers; killed after."""
    with tempfile.TemporaryDirectory(prefix="armd-e2e-", dir="/tmp") as directory:
        path = os.path.join(directory, "armd.sock")
        log_path = Path(directory) / "serve.log"
        with log_path.open("w") as log:
            process = subprocess.Popen(
                [*wrapper, sys.executable, "-m", "armd", "serve", *args, "--socket", path],
                cwd=REPO, env=environment(env), stdout=subprocess.DEVNULL, stderr=log, text=True,
                preexec_fn=die_with_parent,
            )  # fmt: skip
        service = Service(process, path, log_path)
        try:
            wait_for(lambda: process.poll() is not None or _answers(path), what="the service to answer")
            if process.poll() is not None:
                raise AssertionError(f"armd serve exited with {process.returncode}: {service.log()}")
            yield service
        finally:
            if process.poll() is None:
                process.kill()
            process.wait(timeout=STOP_TIMEOUT_S)


@dataclass
class SimBus:
    """A running simulated bus process: its pty device; ``command`` sends a fault/clear line and waits for the ack."""

    process: subprocess.Popen[str]
    device: str

    def command(self, line: str) -> str:
        """Send one stdin command to the simulated bus; its acknowledgement line."""
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()
        return self.process.stdout.readline().strip()


@contextlib.contextmanager
def sim_bus(config_path: Path) -> Iterator[SimBus]:
    """The simulated bus of a config in its own process (`armd sim-bus`)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "sim-bus", "--config", str(config_path)],
        cwd=REPO, env=environment(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=die_with_parent,
    )  # fmt: skip
    try:
        assert process.stdout is not None
        device = process.stdout.readline().strip()
        assert device.startswith("/dev/"), f"sim bus did not start: {device!r}"
        yield SimBus(process, device)
    finally:
        process.terminate()
        process.communicate(timeout=STOP_TIMEOUT_S)
