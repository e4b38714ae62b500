"""``armd jog``: keys move the tool along x/y/z, rotate it, or move one joint; steps and speed change by keys.

Rotations: ``a``/``b``/``c`` turn the tool about x/y/z (roll, pitch, yaw; the A/B/C rotary axes
of machine tools), capitals the other way, about the base's axes through the tool point, or about
the tool's own axes after ``t``; the tool point stays where it is. The line under the keys shows
the pose (position and roll/pitch/yaw), the joints, the steps, the speed and the axes.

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

SUMMARY = ("move or rotate the tool, or one joint, with keys (x/X y/Y z/Z, a/A b/B c/C, 1-9 then +/-, ] [ steps, "
           "> < speed, t frame, space stop, q quit)")
TOOL_KEYS = {"x": (0, 1.0), "X": (0, -1.0), "y": (1, 1.0), "Y": (1, -1.0), "z": (2, 1.0), "Z": (2, -1.0)}
ROTATION_KEYS = {"a": (0, 1.0), "A": (0, -1.0), "b": (1, 1.0), "B": (1, -1.0), "c": (2, 1.0), "C": (2, -1.0)}
HELP = ("keys: x/X y/Y z/Z move the tool +/-; a/A b/B c/C rotate it about x/y/z (roll/pitch/yaw) +/-; "
        "1-9 choose a joint, +/- move it; ] [ double/halve the steps; > < double/halve the speed; "
        "t base/tool axes; space stops; q quits")
MIN_SPEED = 1.0 / 32.0
"""The slowest speed ``<`` goes down to (a fraction of the configured limits)."""


class Jog:
    """The jog state: step sizes, the chosen joint and the frame; one method per key."""

    def __init__(self, client: ArmClient, steps: tuple[float, float, float], speed: float | None, wait: bool) -> None:
        config = client.config()
        self.client = client
        self.names: list[str] = config["joint_names"]
        self.limits = [(j["limits"]["lower"], j["limits"]["upper"]) for j in config["joints"]]
        self.step, self.joint_step, self.rotation_step = steps
        self.speed: float = speed if speed is not None else config["controller"]["speed"]
        self.wait = wait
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
            elif key in ROTATION_KEYS:
                self._rotate(*ROTATION_KEYS[key])
            elif key.isdigit() and 1 <= int(key) <= len(self.names):
                self.joint = int(key) - 1
            elif key in "+-":
                self._move_joint(1.0 if key == "+" else -1.0)
            elif key in "[]":
                scale = 2.0 if key == "]" else 0.5
                self.step, self.joint_step = self.step * scale, self.joint_step * scale
                self.rotation_step *= scale
            elif key in "<>":
                self.speed = min(max(self.speed * (2.0 if key == ">" else 0.5), MIN_SPEED), 1.0)
            elif key == "t":
                self.frame = "tool" if self.frame == "base" else "base"
            elif key == " ":
                self.client.stop()
        except MotionError as error:  # an unreachable point, a fault: say so and keep jogging
            self.message = str(error)
        return True

    def _rotate(self, axis: int, sign: float) -> None:
        """Turn the tool by one rotation step about ``axis`` of the base (through the tool point) or of the tool."""
        rpy = self.client.state().get("tool_rpy")
        if not rpy or any(value is None for value in rpy):
            self.message = "no measured tool orientation to turn from"
            return
        now = rpy_matrix(*rpy)
        turn = about(axis, sign * self.rotation_step)
        rotation = product(turn, now) if self.frame == "base" else product(now, turn)
        self.client.reach([0.0, 0.0, 0.0], rotation=rotation, relative="base", speed=self.speed, wait=self.wait)

    def _move_joint(self, sign: float) -> None:
        """The chosen joint by one joint step, kept inside its limits."""
        q = list(self.client.state()["q"])
        low, high = self.limits[self.joint]
        q[self.joint] = min(max(q[self.joint] + sign * self.joint_step, low), high)
        self.client.move_joints(q, speed=self.speed, wait=self.wait)

    def status(self) -> str:
        """One line: the tool pose, the joints (deg), the steps, the speed, the frame and the chosen joint."""
        state = self.client.state()
        tool = state.get("tool_position") or [math.nan] * 3
        rpy = [math.degrees(a) if a is not None else math.nan for a in state.get("tool_rpy") or [None] * 3]
        joints = " ".join(f"{'*' if i == self.joint else ''}{n} {math.degrees(a or 0.0):+.1f}"
                          for i, (n, a) in enumerate(zip(self.names, state.get("q") or [], strict=False)))
        line = (f"tool x {tool[0]:+.3f} y {tool[1]:+.3f} z {tool[2]:+.3f} m "
                f"rpy {rpy[0]:+.1f} {rpy[1]:+.1f} {rpy[2]:+.1f} deg | {joints} | "
                f"step {self.step * 1000:.1f} mm {math.degrees(self.joint_step):.1f} deg "
                f"turn {math.degrees(self.rotation_step):.1f} deg | speed {self.speed:.2f} | {self.frame} axes")
        return f"{line} | {self.message}" if self.message else line


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the jog verb."""
    jog = add_service_verb(subparsers, "jog", SUMMARY, run_jog)
    jog.add_argument("--step", type=finite_float, default=0.01, metavar="M", help="tool step [m] (default 0.01)")
    jog.add_argument("--joint-step", type=finite_float, default=math.radians(5.0), metavar="RAD",
                     help="joint step [rad, or with a deg suffix] (default 5deg)")
    jog.add_argument("--turn-step", type=finite_float, default=math.radians(5.0), metavar="RAD",
                     help="tool rotation step [rad, or with a deg suffix] (default 5deg)")
    jog.add_argument("--speed", type=finite_float, metavar="S",
                     help="fraction of the configured limits, (0, 1] (default: the config's; > < change it)")


def run_jog(args: argparse.Namespace) -> int:
    """Read keys until q, end of input or Ctrl-C (which sends stop)."""

    def jog(client: ArmClient) -> int:
        """The key loop."""
        interactive = sys.stdin.isatty()
        state = Jog(client, (args.step, args.joint_step, args.turn_step), args.speed, wait=not interactive)
        out = sys.stderr if interactive else sys.stdout
        with _keys(sys.stdin) as keys:  # keys first, help after: a key typed once the help shows is never lost
            out.write(HELP + "\n")
            out.flush()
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
        tty.setcbreak(stream.fileno(), termios.TCSANOW)  # not the default TCSAFLUSH, which drops keys typed early
        yield iter(lambda: stream.read(1), "")
    finally:
        termios.tcsetattr(stream.fileno(), termios.TCSADRAIN, saved)


Matrix = list[list[float]]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Matrix:
    """R = Rz(yaw) · Ry(pitch) · Rx(roll), as URDF writes orientations (pure Python: jog loads no NumPy)."""
    return product(about(2, yaw), product(about(1, pitch), about(0, roll)))


def about(axis: int, angle: float) -> Matrix:
    """The rotation by ``angle`` [rad] about base axis ``axis`` (0 x, 1 y, 2 z)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    rotation = [[1.0 if r == k else 0.0 for k in range(3)] for r in range(3)]
    rotation[i][i], rotation[i][j], rotation[j][i], rotation[j][j] = c, -s, s, c
    return rotation


def product(a: Matrix, b: Matrix) -> Matrix:
    """The matrix product a · b of two 3×3 matrices."""
    return [[sum(a[r][k] * b[k][c] for k in range(3)) for c in range(3)] for r in range(3)]
