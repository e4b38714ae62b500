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

# verb -> the module that defines it (and owns its help text)
VERBS: dict[str, str] = {
    "fk": "armd.cli.offline",
    "ik": "armd.cli.offline",
    "check": "armd.cli.offline",
    "reach": "armd.cli.service",
    "joints": "armd.cli.service",
    "home": "armd.cli.service",
    "stop": "armd.cli.service",
    "state": "armd.cli.service",
    "torque": "armd.cli.service",
    "park": "armd.cli.service",
    "clear": "armd.cli.service",
    "gripper": "armd.cli.service",
    "serve": "armd.cli.service",
    "teach": "armd.cli.teach",
    "follow": "armd.cli.follow",
    "pose": "armd.cli.poses",
    "obstacles": "armd.cli.obstacles",
    "jog": "armd.cli.jog",
    "record": "armd.cli.record",
    "play": "armd.cli.record",
    "http-token": "armd.cli.web",
    "sim-bus": "armd.cli.sim_bus",
    "scan": "armd.cli.servos",
    "setup-servo": "armd.cli.servos",
    "find-port": "armd.cli.ports",
    "urdf2yaml": "armd.cli.urdf",
    "yaml2urdf": "armd.cli.urdf",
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
    modules = {VERBS[verb]} if verb in VERBS else set(VERBS.values())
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
