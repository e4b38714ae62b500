"""`armd jog` on a pseudo-terminal against `armd serve --sim`: rotation keys turn the tool; the pose is shown."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
from collections.abc import Iterator

import numpy as np
import pytest

from armd.kinematics.transforms import rpy_to_matrix
from tests.support.service_process import REPO, START_TIMEOUT_S, Service, environment, running_service, wait_for

TURN = math.radians(10.0)


@pytest.fixture(scope="module")
def service() -> Iterator[Service]:
    with running_service("--sim", "--config", "wx250s") as running:
        yield running


class Terminal:
    """``armd jog`` with a pty as its terminal: keys written to the master side, the screen read from it."""

    def __init__(self, service: Service, *options: str) -> None:
        self.master, slave = os.openpty()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "armd", "jog", *options, "--socket", service.socket],
            stdin=slave, stdout=slave, stderr=slave, cwd=REPO, env=environment(), close_fds=True,
        )  # fmt: skip
        os.close(slave)
        self.screen = b""
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while True:
            try:
                chunk = os.read(self.master, 4096)
            except OSError:  # the jog exited: the pty's other side is closed
                return
            if not chunk:
                return
            self.screen += chunk

    def press(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def close(self) -> int:
        code = self.process.wait(timeout=START_TIMEOUT_S)
        os.close(self.master)
        return code


def pose(service: Service) -> tuple[np.ndarray, np.ndarray, bool]:
    """The tool's position, rotation matrix, and whether the arm is moving."""
    with service.client() as client:
        state = client.state()
    return np.array(state["tool_position"]), rpy_to_matrix(*state["tool_rpy"]), bool(state["moving"])


def settled_at(service: Service, rotation: np.ndarray) -> bool:
    """Whether the arm stands still with the tool turned to ``rotation`` (within 0.5 deg)."""
    _, now, moving = pose(service)
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rotation.T @ now) - 1.0) / 2.0)))
    return not moving and angle < math.radians(0.5)


def test_rotation_keys_on_a_terminal_turn_the_tool_about_the_base_and_the_tool_axes(service: Service) -> None:
    terminal = Terminal(service, "--speed", "1", "--turn-step", "10deg")
    try:
        wait_for(lambda: b"a/A b/B c/C rotate" in terminal.screen, what="the key help")
        position, rotation, _ = pose(service)
        terminal.press("c")  # yaw: about the base's z axis, through the tool point
        yawed = rpy_to_matrix(0.0, 0.0, TURN) @ rotation
        wait_for(lambda: settled_at(service, yawed), what="the tool to turn about the base z axis")
        np.testing.assert_allclose(pose(service)[0], position, atol=0.002)
        terminal.press("t")
        terminal.press("a")  # roll: about the tool's own x axis
        rolled = yawed @ rpy_to_matrix(TURN, 0.0, 0.0)
        wait_for(lambda: settled_at(service, rolled), what="the tool to turn about its own x axis")
        np.testing.assert_allclose(pose(service)[0], position, atol=0.002)
        terminal.press(">")  # speed (already 1: stays at the top) and the pose on screen
        wait_for(lambda: b"speed 1.00 | tool axes" in terminal.screen, what="the status line")
        terminal.press("<]")  # half the speed, twice the steps
        wait_for(lambda: b"turn 20.0 deg | speed 0.50" in terminal.screen, what="the new speed and steps")
        terminal.press("q")
        assert terminal.close() == 0, terminal.screen.decode(errors="replace")
    finally:
        if terminal.process.poll() is None:
            terminal.process.kill()
    screen = terminal.screen.decode(errors="replace")
    assert "rpy " in screen and "turn 10.0 deg" in screen
