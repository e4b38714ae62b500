"""What every verb shares: the --config and --json options, printing results and errors, the exit codes."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import signal
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

from armd.service.exit_codes import (  # noqa: F401  (every verb takes its exit codes from here)
    EXIT_CLOSEST,
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
)

if TYPE_CHECKING:
    from pathlib import Path

    from armd.errors import ConfigError
    from armd.spec import ArmSpec

INVALID_PARAMS = -32602


def add_config_option(parser: argparse.ArgumentParser) -> None:
    """--config: a path or a bundled name; else $ARMD_CONFIG, /etc/armd/arm.yaml, the bundled default."""
    parser.add_argument(
        "--config",
        metavar="F",
        help="arm config: a path or a bundled name (default: $ARMD_CONFIG, /etc/armd/arm.yaml, the bundled 6-DOF arm)",
    )


def add_json_option(parser: argparse.ArgumentParser) -> None:
    """--json: one JSON object on stdout instead of the human output."""
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def print_json(value: Any) -> None:
    """One compact JSON object on stdout, flushed (scripts read it at once)."""
    sys.stdout.write(json.dumps(value) + "\n")
    sys.stdout.flush()


def report_error(args: argparse.Namespace, message: str, code: int, data: Any = None) -> None:
    """The contract's error object on stdout with --json; otherwise the message on stderr."""
    if getattr(args, "json", False):
        print_json({"error": {"code": code, "message": message, "data": data}})
    else:
        sys.stderr.write(f"armd: {message}\n")


def finite_float(text: str) -> float:
    """argparse type: a finite number; an angle may carry a ``deg`` suffix (``-90deg``)."""
    stripped = text.strip().lower()
    scale = 1.0
    if stripped.endswith("deg"):
        stripped, scale = stripped[:-3].strip(), math.pi / 180.0
    try:
        value = float(stripped)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value * scale


def load_config(args: argparse.Namespace) -> ArmSpec | None:
    """The spec that ``args.config`` names (or the resolution chain), or None after reporting every problem."""
    from armd.description.yaml_reader import load_spec, resolve_config
    from armd.errors import ConfigError

    try:
        path = resolve_config(args.config)
        if path.suffix.lower() == ".urdf":
            report_error(args, urdf_config_message(path), INVALID_PARAMS, {"path": str(path)})
            return None
        return load_spec(path)
    except ConfigError as exc:
        report_config_error(args, exc)
        return None


def add_verb(
    subparsers: argparse._SubParsersAction,
    name: str,
    run: Callable[[argparse.Namespace], int],
    *,
    summary: str,
    description: str,
) -> argparse.ArgumentParser:
    """A verb's parser: ``summary`` in the verb list, ``description`` atop its --help, ``run`` what it runs."""
    parser = subparsers.add_parser(name, help=summary, description=description)
    parser.set_defaults(func=run)
    return parser


def add_service_verb(
    subparsers: argparse._SubParsersAction, name: str, summary: str, run: Callable[[argparse.Namespace], int]
) -> argparse.ArgumentParser:
    """A verb that talks to the service: its summary as help and description, with --socket and --json."""
    parser = add_verb(subparsers, name, run, summary=summary, description=summary[0].upper() + summary[1:] + ".")
    parser.add_argument("--socket", metavar="PATH", help="service socket (default: $ARMD_SOCKET, /run/armd/armd.sock)")
    add_json_option(parser)
    return parser


def report_config_error(args: argparse.Namespace, error: ConfigError) -> None:
    """Every problem of a config, one per line, and how many (exit 2 follows)."""
    message = f"{error}\n{len(error.problems)} problem(s) found."
    report_error(args, message, INVALID_PARAMS, {"problems": error.problems})


def urdf_config_message(path: Path) -> str:
    """What to do with a URDF given where an armd config is expected: convert it, or load it from Python."""
    return (
        f"{path} is a URDF, not an armd config: convert it with "
        f"`armd urdf2yaml {path} --base BASE_LINK --tip TIP_LINK -o arm.yaml` (then add the servos), "
        f"or load it from Python with armd.load_arm({str(path)!r}, base=..., tip=...)"
    )


@contextlib.contextmanager
def ctrl_c_noted() -> Iterator[list[int]]:
    """Inside the block a Ctrl-C is noted in the yielded list instead of raised: a request that starts
    something the CLI ends on Ctrl-C (teach, follow) gets its answer, so a Ctrl-C that came while
    the service had started it already still ends it."""
    noted: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: noted.append(signum))
    try:
        yield noted
    finally:
        signal.signal(signal.SIGINT, previous)
