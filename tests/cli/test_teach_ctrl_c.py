"""`armd teach`: a Ctrl-C however early ends teach holding, even one that comes before the service's answer."""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any, ClassVar

import pytest

from armd.cli.main import main

JOINTS = ["shoulder", "elbow"]


class ClientInterruptedWhileTeachStarts:
    """A client of a service that is teaching already when Ctrl-C comes, before teach's answer is read."""

    calls: ClassVar[list[str]] = []

    def __init__(self, socket: str | None = None, **_: Any) -> None:
        self.path = Path(socket or "/run/armd/armd.sock")

    def __enter__(self) -> ClientInterruptedWhileTeachStarts:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def teach(self, joints: list[str] | None) -> dict[str, Any]:
        self.calls.append("teach")
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the answer is on its way
        return {"teaching": JOINTS}

    def config(self) -> dict[str, Any]:
        return {"joint_names": ["waist", *JOINTS]}

    def subscribe(self, rate: float) -> None:
        self.calls.append("subscribe")

    def states(self) -> Any:
        while True:  # teaching until ended: only the Ctrl-C ends the watch
            yield {"teaching": JOINTS, "q": [0.0, 0.1, 0.2]}

    def teach_stop(self) -> dict[str, Any]:
        self.calls.append("teach_stop")
        return {"held": JOINTS}


def test_a_ctrl_c_before_teachs_answer_still_ends_teach_holding(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # Under load the service was teaching (what a test waits for) while the CLI still waited for the
    # answer: the Ctrl-C then exited 130 and left the arm limp.
    ClientInterruptedWhileTeachStarts.calls = []
    monkeypatch.setattr("armd.cli.service.ArmClient", ClientInterruptedWhileTeachStarts)
    monkeypatch.setattr("armd.cli.teach.ArmClient", ClientInterruptedWhileTeachStarts)
    assert main(["teach", "--socket", "/tmp/armd-test.sock"]) == 0
    assert ClientInterruptedWhileTeachStarts.calls == ["teach", "teach_stop"]
    assert "holding: shoulder, elbow" in capsys.readouterr().out
