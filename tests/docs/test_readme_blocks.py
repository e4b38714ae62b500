"""Every code block in README.md runs as written, against a simulated arm where it needs a service.

A block's info string says how: ``python`` runs in a fresh interpreter, ``yaml`` must pass
``armd check``, ``json`` lines are sent to the service's socket, ``sim-bus`` lines are fed to
``armd sim-bus``, ``sh`` commands run one by one and ``text`` is a diagram. Of the ``sh`` commands,
those that install into the system (``sudo``, ``pip install``, ``python3 -m venv``) or run this
very suite (``python -m pytest``) are not run here; the repository files they name must exist.
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
import socket
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from armd.errors import ArmdError
from tests.support.service_process import (
    REPO,
    START_TIMEOUT_S,
    Service,
    environment,
    running_service,
    sim_bus,
    wait_for,
)

README = REPO / "README.md"
FENCE = re.compile(r"^```(?P<info>[\w-]*)\n(?P<body>.*?)^```$", re.MULTILINE | re.DOTALL)
KINDS = {"python", "yaml", "json", "sim-bus", "sh", "text"}
NOT_RUN_HERE = ("sudo ", "pip install ", "python3 -m venv ", "python -m pytest")
SOCKET_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class Block:
    """One fenced code block of the README: its info string, text and line."""

    kind: str
    body: str
    line: int


def readme_blocks() -> list[Block]:
    """Every fenced block, in order."""
    text = README.read_text()
    return [
        Block(m["info"], m["body"], text.count("\n", 0, m.start()) + 1) for m in FENCE.finditer(text)
    ]


BLOCKS = readme_blocks()


def blocks_of(kind: str) -> list[pytest.param]:
    """The blocks of one kind, each test named after its line."""
    return [pytest.param(b, id=f"line{b.line}") for b in BLOCKS if b.kind == kind]


def commands(block: Block) -> list[str]:
    """The shell commands of a block: one per line and per ``&&``, trailing comments removed."""
    found = []
    for line in block.body.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        found += [part.strip() for part in line.split(" && ") if part.strip()]
    return found


@pytest.fixture(scope="module")
def service() -> Iterator[Service]:
    """One service on a simulated arm (the bundled default) for the blocks that talk to one."""
    with running_service("--sim") as running:
        wait_for(lambda: running.process.poll() is not None or _serves(running), what="the service's first state")
        assert running.process.poll() is None, f"the service did not start: {running.log()}"
        yield running


def _serves(service: Service) -> bool:
    """Whether the service answers ``state`` (it binds its socket before its bus is up)."""
    try:
        with service.client() as client:
            client.state()
    except ArmdError:
        return False
    return True


SERVICE_VERBS = {"state", "stop", "home", "joints", "torque", "clear", "gripper", "reach"}


def needs_service(argv: list[str]) -> bool:
    """Whether an ``armd`` command talks to a running service (``--sim`` starts its own)."""
    return argv[1] in SERVICE_VERBS and "--sim" not in argv


def run(argv: list[str], cwd: Path, service: Service | None = None) -> subprocess.CompletedProcess[str]:
    """A process as a user would run it; with a service, $ARMD_SOCKET points at it (and it must still run)."""
    extra = {}
    if service is not None:
        assert service.process.poll() is None, f"the service exited ({service.process.returncode}): {service.log()}"
        extra["ARMD_SOCKET"] = service.socket
    return subprocess.run(
        argv, cwd=cwd, env=environment(extra), capture_output=True, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip


def test_every_block_says_how_it_runs() -> None:
    assert BLOCKS and {b.kind for b in BLOCKS} <= KINDS, [(b.line, b.kind) for b in BLOCKS]


# The shell blocks come first: their `--sim` commands run before the shared service starts, so that
# no two simulated arms compete for the machine.
@pytest.mark.parametrize("block", blocks_of("sh"))
def test_shell_blocks_run(block: Block, request: pytest.FixtureRequest, tmp_path: Path) -> None:
    shutil.copy(REPO / "tests" / "support" / "urdf" / "ur5.urdf", tmp_path / "arm.urdf")  # base_link .. tool0
    for command in commands(block):
        if command.startswith(NOT_RUN_HERE):
            for word in shlex.split(command):
                if "/" in word and not word.startswith(("/", "$", "-")):
                    assert (REPO / word).exists(), f"line {block.line}: {command}: no {word} in the repository"
            continue
        argv = shlex.split(command)
        assert argv[0] == "armd", f"line {block.line}: a command this test does not know how to run: {command}"
        service = request.getfixturevalue("service") if needs_service(argv) else None
        done = run([sys.executable, "-m", "armd", *argv[1:]], tmp_path, service)
        assert done.returncode == 0, f"line {block.line}: {command}: {done.stderr}"


@pytest.mark.parametrize("block", blocks_of("python"))
def test_python_blocks_run(block: Block, request: pytest.FixtureRequest, tmp_path: Path) -> None:
    service = request.getfixturevalue("service") if "ArmClient" in block.body else None
    done = run([sys.executable, "-c", block.body], tmp_path, service)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("block", blocks_of("yaml"))
def test_yaml_blocks_are_valid_configs(block: Block, tmp_path: Path) -> None:
    (tmp_path / "arm.yaml").write_text(block.body)
    done = run([sys.executable, "-m", "armd", "check", "arm.yaml"], tmp_path)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("block", blocks_of("json"))
def test_json_blocks_get_results_from_the_socket(block: Block, service: Service) -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as connection:
        connection.settimeout(SOCKET_TIMEOUT_S)
        connection.connect(service.socket)
        reader = connection.makefile("r")
        for line in block.body.splitlines():
            connection.sendall(line.encode() + b"\n")
            reply = json.loads(reader.readline())
            assert "result" in reply, reply


@pytest.mark.parametrize("block", blocks_of("sim-bus"))
def test_sim_bus_blocks_are_accepted_by_the_simulated_bus(block: Block) -> None:
    lines = [part for line in block.body.splitlines() for part in re.split(r"\s{2,}", line.strip()) if part]
    with sim_bus(REPO / "config" / "wx250s.yaml") as bus:
        assert [bus.command(line) for line in lines] == [f"ok {line}" for line in lines]
