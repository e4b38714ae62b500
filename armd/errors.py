"""The exception hierarchy: one root, one subclass per kind of failure the user must tell apart.

Also the one did-you-mean helper, for every message that names an unknown key, value or param.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

SUGGESTION_CUTOFF = 0.6
"""difflib similarity above which a misspelt name gets a suggestion."""


def suggestion(word: str, candidates: Iterable[str]) -> str:
    """A ``(did you mean 'x'?)`` hint for a misspelt name, or the list of valid names."""
    options = sorted(candidates)
    close = difflib.get_close_matches(word, options, n=1, cutoff=SUGGESTION_CUTOFF)
    if close:
        return f" (did you mean '{close[0]}'?)"
    if options:
        return f" (expected one of: {', '.join(options)})"
    return ""


class ArmdError(Exception):
    """Root of every error armd raises on purpose."""


class ConfigError(ArmdError):
    """An arm description that cannot be used; carries every problem found, each with its place.

    Each problem is a line of the form ``file:line:column: path.to.field: what is wrong``.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class InvalidParam(ArmdError, ValueError):
    """An argument refused before anything moved; ``param`` names it (the socket's -32602 ``data.param``)."""

    def __init__(self, param: str, message: str) -> None:
        self.param = param
        super().__init__(f"{param}: {message}")


class BusError(ArmdError):
    """A failure talking to servos: timeout, corrupt reply, servo error or hardware alert."""


class MotionError(ArmdError):
    """A motion request refused or cut short; ``code`` and ``data`` are its JSON-RPC error code and data."""

    code: int = -32000

    def __init__(self, message: str, data: dict | None = None) -> None:
        self.data = dict(data or {})
        super().__init__(message)


class UnreachableError(MotionError):
    """The target cannot be reached within tolerance; nothing moved. data: closest_distance [m], q [rad]."""

    code = -32001


class FaultLatchedError(MotionError):
    """A fault is latched; motion is refused until ``clear_faults``. data: faults."""

    code = -32002


class TorqueOffError(MotionError):
    """Torque is off and the config forbids enabling it implicitly."""

    code = -32003


class BusCommandError(MotionError):
    """A command the servo bus could not carry out (port gone, servo silent, torque refused); the message says
    what and why, and the service goes on (it reconnects once the port is back)."""

    code = -32006


class MotionInterrupted(MotionError):
    """The motion was interrupted. data: reason (stop | preempted | fault)."""

    code = -32005


class CollisionError(MotionError):
    """The motion would collide; nothing moved. data: pair [body, body or obstacle], time [s], q [rad], clearance."""

    code = -32004
