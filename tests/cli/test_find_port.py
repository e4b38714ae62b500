"""`armd find-port` (unplug, replug, the device that appeared) and the terminal progress line."""

from __future__ import annotations

import argparse
import io
import json

from armd.cli.main import main
from armd.cli.ports import SerialDevice, run_find_port
from armd.cli.progress import ERASE_LINE, ProgressLine

U2D2 = SerialDevice("/dev/ttyUSB0", "USB <-> Serial Converter", "FT6Z5XYZ", 0x0403, 0x6014)
MOUSE_PORT = SerialDevice("/dev/ttyS0", "n/a", None, None, None)


class Replug:
    """The system's serial devices before and after the adapter is replugged; counts the prompts."""

    def __init__(self, after: dict[str, SerialDevice]) -> None:
        self.after = after
        self.prompts: list[str] = []

    def ask(self, prompt: str) -> str:
        self.prompts.append(prompt)
        return "\n"

    def devices(self) -> dict[str, SerialDevice]:
        """Without the adapter while it is unplugged (one prompt so far), with it afterwards."""
        return {MOUSE_PORT.device: MOUSE_PORT} if len(self.prompts) == 1 else self.after


class Clock:
    """A clock that moves one second each time it is read: waiting is bounded by reads, not time."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def find(replug: Replug, *, json_output: bool = False) -> int:
    return run_find_port(argparse.Namespace(json=json_output), ask=replug.ask, devices=replug.devices, clock=Clock())


def test_find_port_prints_the_device_that_appeared(capsys):
    replug = Replug({MOUSE_PORT.device: MOUSE_PORT, U2D2.device: U2D2})
    assert find(replug) == 0
    assert len(replug.prompts) == 2 and "Unplug" in replug.prompts[0] and "Plug it back" in replug.prompts[1]
    out, err = capsys.readouterr()
    assert out == "the adapter is /dev/ttyUSB0 (USB <-> Serial Converter, USB 0403:6014, serial FT6Z5XYZ)\n"
    assert "armd scan --port /dev/ttyUSB0" in err


def test_find_port_json_gives_the_device_and_its_ids(capsys):
    assert find(Replug({MOUSE_PORT.device: MOUSE_PORT, U2D2.device: U2D2}), json_output=True) == 0
    (port,) = json.loads(capsys.readouterr().out)["ports"]
    ids = (port["device"], port["vid"], port["pid"], port["serial_number"])
    assert ids == ("/dev/ttyUSB0", 0x0403, 0x6014, "FT6Z5XYZ")


def test_find_port_says_when_nothing_appeared(capsys):
    assert find(Replug({MOUSE_PORT.device: MOUSE_PORT})) == 1
    assert "no new serial device appeared" in capsys.readouterr().err


def test_find_port_without_a_terminal_is_a_usage_error(capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    assert main(["find-port"]) == 2
    assert "run it in a terminal" in capsys.readouterr().err


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_line_shows_the_count_the_note_and_the_time_left():
    ticks = iter([0.0, 2.0, 8.0])
    stream = Terminal()
    line = ProgressLine(4, stream=stream, clock=lambda: next(ticks))
    line.update(1, "57600 baud")
    assert stream.getvalue() == f"{ERASE_LINE}[{'#' * 6}{'.' * 18}] 1/4 57600 baud, about 6 s left"
    line.update(4, "done")
    assert stream.getvalue().endswith(f"[{'#' * 24}] 4/4 done")
    line.clear()
    assert stream.getvalue().endswith(ERASE_LINE)


def test_progress_line_draws_nothing_off_a_terminal():
    stream = io.StringIO()
    line = ProgressLine(3, stream=stream)
    line.update(1, "x")
    line.clear()
    assert stream.getvalue() == ""
