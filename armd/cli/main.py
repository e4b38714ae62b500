"""The ``armd`` command: a table of verbs, each defined in the one ``armd.cli`` module that owns it.

Only the module of the verb being run is imported, so verbs that just talk to the service start
without importing numpy or scipy.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

from armd import __version__
from armd.cli.common import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_USAGE

# verb -> (module that defines it, one-line summary)
VERBS: dict[str, tuple[str, str]] = {
    "fk": ("armd.cli.offline", "tool pose of joint angles (no motion)"),
    "ik": ("armd.cli.offline", "joint angles that reach a point (no motion)"),
    "check": ("armd.cli.offline", "validate a config and summarise the arm"),
    "reach": ("armd.cli.service", "move the tool to a point (through the service, or --sim)"),
    "joints": ("armd.cli.service", "move to joint angles"),
    "home": ("armd.cli.service", "move to the rest pose or a named pose"),
    "stop": ("armd.cli.service", "stop any motion now"),
    "state": ("armd.cli.service", "joints, servos, faults and loop rate"),
    "torque": ("armd.cli.service", "enable or disable servo torque"),
    "park": ("armd.cli.service", "move to the sleep (or rest) pose, then turn torque off"),
    "clear": ("armd.cli.service", "clear latched faults (reboots only the servos that need it; the arm keeps holding)"),
    "gripper": ("armd.cli.service", "open or close the gripper, or set its width"),
    "serve": ("armd.cli.service", "run the service"),
    "http-token": ("armd.cli.web", "print the web API's token (creating it in the state directory if there is none)"),
    "sim-bus": ("armd.cli.sim_bus", "the simulated servo bus alone, on a pty (prints its device path)"),
    "scan": ("armd.cli.servos", "list every servo that answers on a port"),
    "setup-servo": ("armd.cli.servos", "give a new servo its id and baud rate"),
    "find-port": ("armd.cli.ports", "find the serial device of an adapter (unplug it, replug it)"),
    "urdf2yaml": ("armd.cli.urdf", "a URDF chain as a commented armd config"),
    "yaml2urdf": ("armd.cli.urdf", "an armd config as a URDF, for URDF viewers"),
}


NEGATIVE_VALUE = re.compile(r"^-(\d+\.?\d*|\.\d+)(e[-+]?\d+)?\s*(deg)?$", re.IGNORECASE)
"""A negative number, possibly with an exponent or a ``deg`` suffix (``-20deg``, ``-1e-3``): a value, not an option."""


class ArmdParser(argparse.ArgumentParser):
    """argparse taking ``-20deg`` and ``-1e-3`` for values (argparse alone knows only ``-20`` and ``-.5``).

    Its subcommand parsers are of this class too (argparse makes them with the parent's class).
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = NEGATIVE_VALUE


def build_parser(verb: str | None) -> argparse.ArgumentParser:
    """The parser with the given verb's subcommand registered (all verbs only for --help)."""
    parser = ArmdParser(
        prog="armd",
        description="Control daemon and tools for Dynamixel robot arms.",
        epilog="Run `armd VERB --help` for a verb's options.",
    )
    parser.add_argument("--version", action="version", version=f"armd {__version__}")
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB")
    modules = {VERBS[verb][0]} if verb in VERBS else {module for module, _ in VERBS.values()}
    for module in sorted(modules):
        importlib.import_module(module).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    argv = sys.argv[1:] if argv is None else argv
    verb = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(verb)
    args = parser.parse_args(argv)
    if args.verb is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        code = int(args.func(args))
        sys.stdout.flush()
        return code
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return _reader_gone()


def _reader_gone() -> int:
    """The reader of stdout went away (``armd state | head -1``): stop quietly, exit 1.

    stdout is pointed at /dev/null so that the interpreter's last flush of what is still buffered
    does not fail a second time at exit.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
