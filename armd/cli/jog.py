"""``armd jog``: keys move the tool along x/y/z or one joint, with step sizes changed by keys; the pose is shown.

On a terminal the keys act at once (the terminal is put in cbreak mode and restored), each motion
blending into the one before; from a pipe or a file (a script, a test) every character is a key
and each motion is waited for, so a script's result does not depend on timing. Built on ``reach``
with ``relative`` and on ``move_joints``, like any client could be.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Iterator
from typing import TextIO

from armd.cli.common import EXIT_OK, add_service_verb, finite_float
from armd.cli.service import _guarded
from armd.client import ArmClient
from armd.errors import MotionError

SUMMARY = "move the tool or one joint with keys (x/X y/Y z/Z, 1-9 then +/-, [ ] step, t frame, space stop, q quit)"
TOOL_KEYS = {"x": (0, 1.0), "X": (0, -1.0), "y": (1, 1.0), "Y": (1, -1.0), "z": (2, 1.0), "Z": (2, -1.0)}
HELP = ("keys: x/X y/Y z/Z move the tool +/-; 1-9 choose a joint, +/- move it; ] [ double/halve the steps; "
        "t base/tool axes; space stops; q quits")


class Jog:
    """The jog state: step sizes, the chosen joint and the frame; one method per key."""

    def __init__(self, client: ArmClient, step: float, joint_step: float, speed: float | None, wait: bool) -> None:
        config = client.config()
        self.client = client
        self.names: list[str] = config["joint_names"]
        self.limits = [(j["limits"]["lower"], j["limits"]["upper"]) for j in config["joints"]]
        self.step, self.joint_step, self.speed, self.wait = step, joint_step, speed, wait
        self.joint = 0
        self.frame = "base"
        self.message = ""

    def key(self, key: str) -> bool:
        """Act on one key; False to quit."""
        self.message = ""
        if key == "q":
            return False
        try:
            if key in TOOL_KEYS:
                axis, sign = TOOL_KEYS[key]
                offset = [0.0, 0.0, 0.0]
                offset[axis] = sign * self.step
                self.client.reach(offset, relative=self.frame, speed=self.speed, wait=self.wait)
            elif key.isdigit() and 1 <= int(key) <= len(self.names):
                self.joint = int(key) - 1
            elif key in "+-":
                self._move_joint(1.0 if key == "+" else -1.0)
            elif key in "[]":
                scale = 2.0 if key == "]" else 0.5
                self.step, self.joint_step = self.step * scale, self.joint_step * scale
            elif key == "t":
                self.frame = "tool" if self.frame == "base" else "base"
            elif key == " ":
                self.client.stop()
        except MotionError as error:  # an unreachable point, a fault: say so and keep jogging
            self.message = str(error)
        return True

    def _move_joint(self, sign: float) -> None:
        """The chosen joint by one joint step, kept inside its limits."""
        q = list(self.client.state()["q"])
        low, high = self.limits[self.joint]
        q[self.joint] = min(max(q[self.joint] + sign * self.joint_step, low), high)
        self.client.move_joints(q, speed=self.speed, wait=self.wait)

    def status(self) -> str:
        """One line: the tool position, the joints (deg), the steps, the frame and the chosen joint."""
        state = self.client.state()
        tool = state.get("tool_position") or [math.nan] * 3
        joints = " ".join(f"{'*' if i == self.joint else ''}{n} {math.degrees(a or 0.0):+.1f}"
                          for i, (n, a) in enumerate(zip(self.names, state.get("q") or [], strict=False)))
        line = (f"tool x {tool[0]:+.3f} y {tool[1]:+.3f} z {tool[2]:+.3f} m | {joints} | "
                f"step {self.step * 1000:.1f} mm {math.degrees(self.joint_step):.1f} deg | {self.frame} axes")
        return f"{line} | {self.message}" if self.message else line


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the jog verb."""
    jog = add_service_verb(subparsers, "jog", SUMMARY, run_jog)
    jog.add_argument("--step", type=finite_float, default=0.01, metavar="M", help="tool step [m] (default 0.01)")
    jog.add_argument("--joint-step", type=finite_float, default=math.radians(5.0), metavar="RAD",
                     help="joint step [rad, or with a deg suffix] (default 5deg)")
    jog.add_argument("--speed", type=finite_float, metavar="S", help="fraction of the configured limits, (0, 1]")


def run_jog(args: argparse.Namespace) -> int:
    """Read keys until q, end of input or Ctrl-C (which sends stop)."""

    def jog(client: ArmClient) -> int:
        """The key loop."""
        interactive = sys.stdin.isatty()
        state = Jog(client, args.step, args.joint_step, args.speed, wait=not interactive)
        out = sys.stderr if interactive else sys.stdout
        out.write(HELP + "\n")
        with _keys(sys.stdin) as keys:
            for key in keys:
                if key == "\n":
                    continue
                if not state.key(key):
                    break
                out.write(("\r\x1b[K" if interactive else "") + state.status() + ("" if interactive else "\n"))
                out.flush()
        out.write("\n" if interactive else "")
        return EXIT_OK

    return _guarded(args, jog, stops=True)


@contextlib.contextmanager
def _keys(stream: TextIO) -> Iterator[Iterator[str]]:
    """The keys typed: one character at a time, the terminal in cbreak mode (restored after) when it is one."""
    if not stream.isatty():
        yield iter(lambda: stream.read(1), "")
        return
    import termios
    import tty

    saved = termios.tcgetattr(stream.fileno())
    try:
        tty.setcbreak(stream.fileno())
        yield iter(lambda: stream.read(1), "")
    finally:
        termios.tcsetattr(stream.fileno(), termios.TCSADRAIN, saved)
