"""The service verbs of the CLI against a fake controller: output, --json, exit codes, Ctrl-C, start-up imports."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from armd.cli.main import main
from armd.cli.render import MISSING, Progress, clear_report, state_table
from armd.client import ArmClient, InvalidParams, MethodNotFound, ServiceUnavailable
from armd.errors import FaultLatchedError, MotionInterrupted, UnreachableError
from armd.spec import PlaneSpec
from tests.support.chains import planar_two_link
from tests.support.fake_controller import FakeController, serving
from tests.support.service_process import wait_for

REPO = Path(__file__).resolve().parents[2]
PROCESS_TIMEOUT_S = 60.0


@pytest.fixture
def fake() -> FakeController:
    return FakeController(planar_two_link())


@pytest.fixture
def socket_path(fake: FakeController) -> Iterator[str]:
    with serving(fake) as path:
        yield str(path)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_service_verbs_import_neither_numpy_nor_scipy() -> None:
    probe = (
        "import sys, armd.cli.main, armd.cli.service, armd.client\n"
        "armd.cli.main.build_parser('state')\n"
        "print(sorted(m for m in ('numpy', 'scipy') if m in sys.modules))"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=PROCESS_TIMEOUT_S, check=True
    )
    assert result.stdout.strip() == "[]"


def test_no_service_is_one_sentence_naming_the_socket(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    missing = tmp_path / "nobody.sock"
    code, out, err = run(capsys, "state", "--socket", str(missing))
    assert code == 1 and out == ""
    assert str(missing) in err and "armd serve" in err and err.count(". ") == 0
    code, out, _ = run(capsys, "stop", "--socket", str(missing), "--json")
    error = json.loads(out)["error"]
    assert code == 1 and set(error) == {"code", "message", "data"} and error["data"] == {"tried": [str(missing)]}


def test_default_socket_paths_are_named_when_none_exists(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ARMD_SOCKET", raising=False)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.setattr("armd.rpc.socket_paths.SYSTEM_SOCKET", tmp_path / "system" / "armd.sock")
    code, _, err = run(capsys, "state")
    assert code == 1 and f"{tmp_path}/system/armd.sock or {tmp_path}/armd.sock" in err


def test_reach_prints_joints_and_measured_error(capsys: pytest.CaptureFixture[str], socket_path: str) -> None:
    code, out, _ = run(capsys, "reach", "0.3", "0.1", "0", "--socket", socket_path)
    assert code == 0
    assert "shoulder" in out and "elbow" in out and "+5.730 deg" in out  # 0.1 rad
    assert "error 0.20 mm" in out


def test_reach_json_is_the_result(capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController) -> None:
    code, out, _ = run(capsys, "reach", "0.3", "0.1", "0", "--point-down", "--speed", "0.5", "--json", "--socket",
                       socket_path)  # fmt: skip
    assert code == 0 and json.loads(out)["reached"] is True
    _, kwargs = fake.calls[-1]
    assert kwargs["axis"] == [0.0, 0.0, -1.0] and kwargs["speed"] == 0.5


def test_unreachable_exits_3_saying_nothing_moved(capsys: pytest.CaptureFixture[str], socket_path: str) -> None:
    code, out, err = run(capsys, "reach", "0.9", "0", "0", "--socket", socket_path)
    assert code == 3 and "100.0 mm" in err and "nothing moved" in err
    code, out, _ = run(capsys, "reach", "0.9", "0", "0", "--socket", socket_path, "--json")
    error = json.loads(out)["error"]
    assert code == 3 and error["code"] == -32001 and error["data"]["closest_distance"] == pytest.approx(0.1)


def test_closest_exits_4(capsys: pytest.CaptureFixture[str], socket_path: str) -> None:
    code, out, _ = run(capsys, "reach", "0.9", "0", "0", "--closest", "--socket", socket_path)
    assert code == 4 and "closest pose" in out


def test_bad_params_exit_2_and_faults_exit_1(
    capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController
) -> None:
    code, _, err = run(capsys, "joints", "0", "0", "0", "--socket", socket_path)
    assert code == 2 and "q:" in err
    code, _, err = run(capsys, "joints", "0", "200", "--deg", "--socket", socket_path)
    assert code == 2 and "elbow" in err
    fake.fault = [{"joint": "elbow", "servo_id": 2, "reason": "missing", "message": "servo 2 did not answer"}]
    code, out, _ = run(capsys, "home", "--socket", socket_path, "--json")
    assert code == 1 and json.loads(out)["error"]["code"] == -32002
    code, out, _ = run(capsys, "clear", "--socket", socket_path)
    assert code == 0 and "cleared" in out


def test_simple_verbs(capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController) -> None:
    assert run(capsys, "torque", "off", "--yes", "--socket", socket_path)[:2] == (0, "torque off\n")
    assert run(capsys, "stop", "--estop", "--socket", socket_path)[0] == 0
    assert run(capsys, "joints", "0.1", "0.2", "--socket", socket_path)[0] == 0
    assert run(capsys, "home", "--socket", socket_path, "--no-wait")[0] == 0
    code, _, err = run(capsys, "gripper", "open", "--socket", socket_path)
    assert code == 2 and "no gripper" in err
    assert [name for name, _ in fake.calls] == ["torque", "stop", "move_joints", "home"]
    assert fake.calls[1][1] == {"estop": True}


class Terminal:
    """A stdin that is a terminal and answers one line."""

    def __init__(self, answer: str) -> None:
        self._answer = answer

    def isatty(self) -> bool:
        return True

    def readline(self) -> str:
        return self._answer + "\n"


def test_torque_off_without_a_terminal_needs_yes_and_drops_nothing(
    capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController
) -> None:
    code, _, err = run(capsys, "torque", "off", "--socket", socket_path)
    assert code == 2 and "--yes" in err and "armd park" in err
    assert fake.calls == []


@pytest.mark.parametrize(("answer", "sent"), [("y", True), ("n", False), ("", False)])
def test_torque_off_on_a_terminal_asks_first(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, socket_path: str, fake: FakeController,
    answer: str, sent: bool,
) -> None:  # fmt: skip
    monkeypatch.setattr(sys, "stdin", Terminal(answer))
    code, _, err = run(capsys, "torque", "off", "--socket", socket_path)
    assert "drops the arm" in err and "[y/N]" in err
    assert (code == 0) == sent
    assert fake.calls == ([("torque", {"enable": False})] if sent else [])


def test_park_moves_to_the_park_pose_then_says_torque_is_off(
    capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController
) -> None:
    code, out, _ = run(capsys, "park", "--speed", "0.5", "--socket", socket_path)
    assert code == 0 and "parked; torque off" in out
    assert fake.calls == [("park", {"speed": 0.5})]


def test_clear_report_says_what_was_rebooted_and_which_joint_is_limp_and_why() -> None:
    result = {
        "cleared": True, "rebooted": [7], "restored": [], "faults": [], "state": "holding", "torque": True,
        "limp": [{"joint": "wrist_angle", "servo_id": 7, "message": "it cannot hold: outside its range"}],
    }  # fmt: skip
    report = clear_report(result)
    assert "rebooted servo(s) 7" in report and "holds where it is" in report
    assert "wrist_angle (servo 7): it cannot hold: outside its range" in report and "`armd torque on`" in report
    table = state_table(["wrist_angle"], {"state": "holding", "q": [0.1], "torque": True, "limp": result["limp"]})
    assert "limp while the rest holds" in table and "wrist_angle (servo 7): it cannot hold" in table


def test_state_table(capsys: pytest.CaptureFixture[str], socket_path: str) -> None:
    code, out, _ = run(capsys, "state", "--socket", socket_path)
    assert code == 0
    assert "state holding" in out and "loop 100.0 Hz" in out and "faults: none" in out
    code, out, _ = run(capsys, "state", "--socket", socket_path, "--json")
    assert json.loads(out)["state"] == "holding"


def test_state_table_shows_servos_and_faults() -> None:
    state = {
        "state": "fault", "q": [0.0, math.pi / 2], "q_goal": [0.0, None], "tool_position": [0.1, 0.0, 0.2],
        "torque": True, "faults": [{"joint": "elbow", "servo_id": 2, "reason": "missing", "message": "no reply"}],
        "servos": [{"id": 2, "temperature": 41.0, "voltage": 12.1, "current": None, "hardware_error": 0}],
        "loop_hz": 99.5, "loop_jitter_ms": 0.3,
    }  # fmt: skip
    table = state_table(["shoulder", "elbow"], state)
    assert "+90.00" in table and "41" in table and "12.1" in table
    assert "elbow (servo 2): missing: no reply" in table
    assert "`armd clear`" in table


def test_state_table_shows_a_missing_servos_nulls_as_dashes() -> None:
    """A servo that did not answer leaves null in q, the tool position and its readings (the API table says so)."""
    state = {
        "state": "fault", "q": [0.1, None], "q_goal": [0.1, 0.2], "tool_position": None, "torque": True,
        "faults": [{"joint": "elbow", "servo_id": 2, "reason": "missing", "message": "no reply"}],
        "servos": [{"id": 2, "temperature": None, "voltage": None, "current": None, "hardware_error": None}],
        "loop_hz": 99.5, "loop_jitter_ms": 0.3,
    }  # fmt: skip
    table = state_table(["shoulder", "elbow"], state)
    assert "None" not in table and "nan" not in table
    elbow = next(line for line in table.splitlines() if line.startswith("elbow"))
    assert MISSING in elbow


def test_state_table_shows_an_estop_as_the_arms_fault_released_by_torque_on() -> None:
    state = {
        "state": "fault", "q": [0.0, 0.0], "q_goal": [0.0, 0.0], "tool_position": [0.1, 0.0, 0.2], "torque": True,
        "faults": [{"joint": None, "servo_id": None, "reason": "estop", "message": "emergency stop"}],
        "servos": [], "loop_hz": 100.0, "loop_jitter_ms": 0.1,
    }  # fmt: skip
    table = state_table(["shoulder", "elbow"], state)
    assert "arm: estop: emergency stop" in table and "None" not in table
    assert "`armd torque on` to resume" in table


def test_progress_bar_shows_elapsed_remaining_and_time_left(capsys: pytest.CaptureFixture[str]) -> None:
    now = [10.0]
    progress = Progress([0.0, 0.0, 0.1], clock=lambda: now[0])
    progress.update({"tool_position": [0.0, 0.0, 0.3]})
    now[0] = 13.0  # a quarter of the way in 3 s: 9 s to go
    progress.update({"tool_position": [0.0, 0.0, 0.25]})
    progress.clear()
    first, second = capsys.readouterr().err.split("\r")[1:3]
    assert "200.0 mm to go" in first and "left" not in first
    assert "150.0 mm to go" in second and "######" in second and "~ 9.0 s left" in second


def test_client_raises_one_class_per_code(socket_path: str, fake: FakeController) -> None:
    with ArmClient(socket_path) as client:
        with pytest.raises(UnreachableError) as unreachable:
            client.reach([0.9, 0, 0])
        assert unreachable.value.data["closest_distance"] == pytest.approx(0.1)
        with pytest.raises(InvalidParams) as invalid:
            client.move_joints([0.0, 9.0])
        assert invalid.value.data == {"param": "q"}
        with pytest.raises(MethodNotFound):
            client.gripper("open")
        fake.fault = [{"joint": "elbow", "servo_id": 2, "reason": "missing", "message": "gone"}]
        with pytest.raises(FaultLatchedError):
            client.home()
        fake.fault = None
        fake.hold = True
        assert client.reach([0.2, 0, 0], wait=False) == {"started": True}
        client.stop()
    with pytest.raises(ServiceUnavailable):
        ArmClient(socket_path + ".missing")


def test_client_threads_share_a_connection(socket_path: str, fake: FakeController) -> None:
    import threading

    fake.hold = True
    with ArmClient(socket_path) as client:
        outcome: list[BaseException] = []

        def reach() -> None:
            try:
                client.reach([0.3, 0, 0])
            except MotionInterrupted as exc:
                outcome.append(exc)

        thread = threading.Thread(target=reach)
        thread.start()
        wait_for(lambda: fake.pending)
        assert client.state()["moving"] is True  # answered while the reach is pending on this connection
        client.stop()
        thread.join(PROCESS_TIMEOUT_S)
        assert outcome and outcome[0].data == {"reason": "stop"}


def test_subscribed_states_arrive(socket_path: str) -> None:
    with ArmClient(socket_path) as client:
        client.subscribe(50)
        states = client.states(timeout=PROCESS_TIMEOUT_S)
        assert [next(states)["state"] for _ in range(3)] == ["holding"] * 3


def test_the_processes_the_tests_interrupt_take_ctrl_c() -> None:
    # Started from a shell without job control (a background CI step), the suite and its children had
    # SIGINT ignored, and every Ctrl-C test hung until its timeout (tests/conftest.py restores it).
    child = subprocess.run(
        [sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert child.stdout.strip() == "True"


def test_ctrl_c_during_reach_sends_stop_and_exits_130(socket_path: str, fake: FakeController) -> None:
    fake.hold = True
    process = subprocess.Popen(
        [sys.executable, "-m", "armd", "reach", "0.3", "0.1", "0", "--socket", socket_path],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )  # fmt: skip
    wait_for(lambda: fake.pending)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=PROCESS_TIMEOUT_S)
    assert process.returncode == 130, err
    assert ("stop", {"estop": False}) in fake.calls and "sent stop" in err


def test_reach_sends_the_choices(capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController) -> None:
    code, _, _ = run(
        capsys, "reach", "0.3", "0.1", "0", "--allow-uncomfortable", "--plane", "0", "2", "0", "0", "0", "0",
        "--prefer", "known", "--socket", socket_path,
    )  # fmt: skip
    assert code == 0
    _, kwargs = fake.calls[-1]
    assert kwargs["allow_uncomfortable"] is True
    assert kwargs["ik_options"] == {"prefer": "known", "plane": PlaneSpec((0.0, 1.0, 0.0), (0.0, 0.0, 0.0))}


def test_an_uncomfortable_refusal_keeps_its_reason(
    capsys: pytest.CaptureFixture[str], socket_path: str, fake: FakeController, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(*_args: Any, **_kwargs: Any) -> None:
        data = {"uncomfortable": [{"joint": "elbow", "value": 2.5, "comfort": [-1.0, 1.0]}], "closest_distance": 0.0}
        raise UnreachableError("reach: the target needs elbow at 2.5 rad, outside the comfortable range", data)

    monkeypatch.setattr(fake, "reach", refuse)
    code, _, err = run(capsys, "reach", "0.3", "0.1", "0", "--socket", socket_path)
    assert code == 3
    assert "elbow at 2.5 rad, outside the comfortable range" in err and "out of reach" not in err
