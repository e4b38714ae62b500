"""`armd teach` and `armd follow`: a Ctrl-C however early ends what they started, even one that comes
before the service's answer (when the service has started already)."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any, ClassVar

import pytest

from armd.cli.main import main

JOINTS = ["shoulder", "elbow"]


class ClientInterruptedWhileStarting:
    """A client of a service that is teaching (or following) already when Ctrl-C comes, before the
    answer to the request that started it is read."""

    calls: ClassVar[list[str]] = []

    def __init__(self, socket: str | None = None, **_: Any) -> None:
        self.path = Path(socket or "/run/armd/armd.sock")

    def __enter__(self) -> ClientInterruptedWhileStarting:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def _started(self, what: str) -> None:
        self.calls.append(what)
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the answer is on its way

    def teach(self, joints: list[str] | None) -> dict[str, Any]:
        self._started("teach")
        return {"teaching": JOINTS}

    def follow(self, port: str, text: str, leader_name: str) -> dict[str, Any]:
        self._started("follow")
        return self.follow_status()

    def config(self) -> dict[str, Any]:
        return {"joint_names": ["waist", *JOINTS]}

    def subscribe(self, rate: float) -> None:
        self.calls.append("subscribe")

    def states(self) -> Any:
        while True:  # teaching until ended: only the Ctrl-C ends the watch
            yield {"teaching": JOINTS, "q": [0.0, 0.1, 0.2]}

    def follow_status(self) -> dict[str, Any]:
        return {"following": True, "leader_port": "/dev/ttyACM1", "joints": JOINTS, "setpoints": 0, "clamped": 0,
                "ended": None, "stopped": False}  # fmt: skip

    def teach_stop(self) -> dict[str, Any]:
        self.calls.append("teach_stop")
        return {"held": JOINTS}

    def follow_stop(self) -> dict[str, Any]:
        self.calls.append("follow_stop")
        return {**self.follow_status(), "following": False, "ended": "stop", "stopped": True}


@pytest.fixture
def interrupted_client(monkeypatch: pytest.MonkeyPatch) -> type[ClientInterruptedWhileStarting]:
    """The CLI's clients are ClientInterruptedWhileStarting, its call log empty."""
    ClientInterruptedWhileStarting.calls = []
    for module in ("armd.cli.service", "armd.cli.teach", "armd.cli.follow"):
        monkeypatch.setattr(f"{module}.ArmClient", ClientInterruptedWhileStarting)
    return ClientInterruptedWhileStarting


def test_a_ctrl_c_before_teachs_answer_still_ends_teach_holding(
    interrupted_client: type[ClientInterruptedWhileStarting], capsys: pytest.CaptureFixture[str]
) -> None:
    # Under load the service was teaching (what a test waits for) while the CLI still waited for the
    # answer: the Ctrl-C then exited 130 and left the arm limp.
    assert main(["teach", "--socket", "/tmp/armd-test.sock"]) == 0
    assert interrupted_client.calls == ["teach", "teach_stop"]
    assert "holding: shoulder, elbow" in capsys.readouterr().out


def test_a_ctrl_c_before_follows_answer_still_ends_following(
    interrupted_client: type[ClientInterruptedWhileStarting], capsys: pytest.CaptureFixture[str]
) -> None:
    # The same window in `armd follow` left the arm following its leader after the CLI had exited.
    argv = ["follow", "--leader-config", "koch_leader", "--leader-port", "/dev/ttyACM1", "--socket", "/tmp/a.sock"]
    assert main(argv) == 0
    assert interrupted_client.calls == ["follow", "follow_stop"]
    assert "not following: stop" in capsys.readouterr().out
