"""What the service verbs print: the progress bar of a move and the `armd state` table.

Every number the service may not know (``null`` in the state) is shown as a dash, never as 0.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any

BAR_WIDTH = 24
MM_PER_M = 1000.0


LEFT_AFTER = 0.1  # the share of a move done before its time left is estimated


class Progress:
    """The one-line progress bar on a terminal: elapsed time, the tool's remaining distance, time left.

    Time left is the elapsed time scaled by the share of the distance still to go (the move's own
    profile is not known here), shown once a tenth of the way is done.
    """

    def __init__(self, target: list[float], clock: Callable[[], float] = time.monotonic) -> None:
        self._target = target
        self._clock = clock
        self._start = clock()
        self._initial: float | None = None

    def update(self, state: dict[str, Any]) -> None:
        """Redraw the bar from a state notification."""
        position = state.get("tool_position")
        if not position:
            return
        remaining = math.dist(position, self._target)
        if self._initial is None:
            self._initial = max(remaining, 1e-9)
        done = min(max(1.0 - remaining / self._initial, 0.0), 1.0)
        filled = round(done * BAR_WIDTH)
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        elapsed = self._clock() - self._start
        left = f"  ~{elapsed * (1.0 - done) / done:4.1f} s left" if done >= LEFT_AFTER else ""
        sys.stderr.write(f"\r[{bar}] {elapsed:5.1f} s  {remaining * MM_PER_M:7.1f} mm to go{left}")
        sys.stderr.flush()

    def clear(self) -> None:
        """Erase the bar before the result is printed."""
        if self._initial is not None:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()


MISSING = "—"


def _number(value: float | None, fmt: str, width: int) -> str:
    """value formatted in a column of ``width``, or a dash when the service does not know it."""
    return f"{MISSING:>{width}}" if value is None else f"{format(value, fmt):>{width}}"


def _deg(value: float | None) -> str:
    """An angle [rad] in degrees, in an 8-wide column."""
    return _number(None if value is None else math.degrees(value), "+.2f", 8)


def _hardware_error(bits: int | None) -> str:
    """The Hardware Error Status byte as the servo reports it, or "none"."""
    return "none" if not bits else f"0x{int(bits):02x}"


def state_table(names: list[str], state: dict[str, Any]) -> str:
    """The `armd state` table: state, torque, loop rate; joints (deg) and goals; servos; faults."""
    width = max(len(n) for n in [*names, "joint"])
    lines = [
        f"state {state['state']}   torque {'on' if state.get('torque') else 'off'}   "
        f"loop {_number(state.get('loop_hz'), '.1f', 0)} Hz "
        f"(jitter {_number(state.get('loop_jitter_ms'), '.2f', 0)} ms)",
        "",
        f"{'joint':<{width}}  {'angle°':>8}  {'goal°':>8}",
    ]
    goals = state.get("q_goal") or [None] * len(names)
    for name, angle, goal in zip(names, state.get("q") or [None] * len(names), goals, strict=False):
        lines.append(f"{name:<{width}}  {_deg(angle)}  {_deg(goal)}")
    if state.get("tool_position"):
        x, y, z = state["tool_position"]
        lines.append(f"tool at  x {x:+.4f}  y {y:+.4f}  z {z:+.4f} m")
    if state.get("gripper_width") is not None:
        lines.append(f"gripper  {state['gripper_width'] * MM_PER_M:.1f} mm")
    lines += ["", f"{'servo':>5}  {'joint':<{width}}  {'temp °C':>7}  {'volt V':>6}  {'current A':>9}  hardware error"]
    for servo in state.get("servos", []):
        lines.append(
            f"{servo['id']:>5}  {servo.get('joint') or '':<{width}}  {_number(servo.get('temperature'), '.0f', 7)}  "
            f"{_number(servo.get('voltage'), '.1f', 6)}  {_number(servo.get('current'), '.3f', 9)}  "
            f"{_hardware_error(servo.get('hardware_error'))}"
        )
    faults = state.get("faults") or []
    lines += ["", _faults_heading(faults)]
    lines += [f"  {_fault_line(fault)}" for fault in faults]
    lines += _limp_lines(state.get("limp") or [])
    return "\n".join(lines)


def _limp_lines(limp: list[dict[str, Any]]) -> list[str]:
    """The servos left limp while the rest of the arm holds, each with why (none: no lines)."""
    if not limp:
        return []
    return ["", "limp while the rest holds (`armd torque on` to hold them again):"] + [
        f"  {servo.get('joint')} (servo {servo.get('servo_id')}): {servo.get('message')}" for servo in limp
    ]


def clear_report(result: dict[str, Any]) -> str:
    """What `armd clear` prints: the servos rebooted, how the arm is now, and every joint left limp and why."""
    rebooted = result.get("rebooted") or []
    lines = [f"rebooted servo(s) {', '.join(str(i) for i in rebooted)}" if rebooted else "no servo needed a reboot"]
    faults = result.get("faults") or []
    if faults:
        lines.append("faults still latched:")
        lines += [f"  {_fault_line(fault)}" for fault in faults]
    elif not result.get("torque", True):
        lines.append("faults cleared; the arm is disabled (`armd torque on`)")
    else:
        lines.append("faults cleared; the arm holds where it is")
    lines += _limp_lines(result.get("limp") or [])
    return "\n".join(lines)


def _faults_heading(faults: list[dict[str, Any]]) -> str:
    """The line above the faults: none, or what releases them (torque on for an e-stop alone)."""
    if not faults:
        return "faults: none"
    if all(fault.get("reason") == "estop" for fault in faults):  # the socket API's reason for an e-stop
        return "faults (`armd torque on` to resume):"
    return "faults (`armd clear` to reboot the servos):"


def _fault_line(fault: dict[str, Any]) -> str:
    """One fault: where (joint and servo, or the whole arm), its reason and its sentence."""
    where = "arm" if fault.get("servo_id") is None else f"{fault.get('joint')} (servo {fault.get('servo_id')})"
    return f"{where}: {fault.get('reason')}: {fault.get('message')}"
