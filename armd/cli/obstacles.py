"""``armd obstacles [set FILE|- | add TYPE ... | clear]``: the service's run-time obstacles, listed and replaced.

Run-time obstacles are keep-out shapes in the base frame that the service adds to the config's own
(``workspace.keep_out``) until it stops: the box of an object put on the table. Every new motion
is checked against them, and a running one brakes before it would touch one. They are written as
the config writes a keep-out shape; the service checks them (with the config's own reader) and
names the entry and the field of a wrong one. ``set`` reads a JSON or YAML list of them (or the
object ``armd obstacles --json`` prints); ``add`` appends one to the service's set (another client's
change made in between is overwritten: the set is replaced whole).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from armd.cli.common import (
    EXIT_OK,
    EXIT_USAGE,
    INVALID_PARAMS,
    add_service_verb,
    finite_float,
    print_json,
    report_error,
)
from armd.cli.service import _guarded
from armd.client import ArmClient

SUMMARY = "list the service's run-time obstacles, or replace (set FILE), extend (add) or clear them"
SHAPE_TYPES = ("box", "sphere", "capsule")
SHAPE_OPTIONS = {  # option -> the shape field it writes (the service says which a shape type takes)
    "center": "center", "size": "size", "rpy": "rpy", "start": "from", "end": "to",
}  # fmt: skip


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the obstacles verb and its actions (none: list)."""
    verb = add_service_verb(subparsers, "obstacles", SUMMARY, run_list)
    actions = verb.add_subparsers(dest="action", metavar="ACTION")
    set_action = add_service_verb(actions, "set", "replace the run-time obstacles by those of a file", run_set)
    set_action.add_argument("file", metavar="FILE|-", help="a JSON or YAML list of shapes (- reads stdin)")
    add = add_service_verb(actions, "add", "add one shape to the run-time obstacles", run_add)
    add.add_argument("type", choices=SHAPE_TYPES, help="the shape: box (center, size, rpy), sphere (center, "
                     "radius) or capsule (--from, --to, radius)")  # fmt: skip
    add.add_argument("--name", help="its name in collision reports (default: obstacle[INDEX])")
    add.add_argument("--center", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), help="centre [m], base frame")
    add.add_argument("--size", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), help="a box's edges [m]")
    add.add_argument("--rpy", nargs=3, type=finite_float, metavar=("R", "P", "Y"), help="a box's turn [rad, or deg]")
    add.add_argument("--from", dest="start", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                     help="a capsule's first end [m]")  # fmt: skip
    add.add_argument("--to", dest="end", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                     help="a capsule's other end [m]")  # fmt: skip
    add.add_argument("--radius", type=finite_float, metavar="R", help="a sphere's or capsule's radius [m]")
    add_service_verb(actions, "clear", "remove every run-time obstacle (the config's stay)", run_clear)


def run_list(args: argparse.Namespace) -> int:
    """Print the run-time obstacles and the config's keep-out shapes."""
    return _guarded(args, lambda client: _show(args, client.obstacles()), stops=False)


def run_set(args: argparse.Namespace) -> int:
    """Replace the run-time obstacles by the file's."""
    try:
        obstacles = _read(args.file)
    except (OSError, ValueError) as error:
        report_error(args, f"obstacles set: {args.file}: {error}", INVALID_PARAMS, {"file": args.file})
        return EXIT_USAGE
    return _replace(args, lambda client: obstacles)


def run_add(args: argparse.Namespace) -> int:
    """Append one shape to the service's run-time obstacles."""
    shape: dict[str, Any] = {"type": args.type}
    if args.name is not None:
        shape["name"] = args.name
    shape.update({field: getattr(args, option) for option, field in SHAPE_OPTIONS.items() if getattr(args, option)})
    if args.radius is not None:
        shape["radius"] = args.radius
    return _replace(args, lambda client: [*client.obstacles()["obstacles"], shape])


def run_clear(args: argparse.Namespace) -> int:
    """Remove every run-time obstacle."""
    return _replace(args, lambda client: [])


def _replace(args: argparse.Namespace, new_set: Any) -> int:
    """Send ``new_set(client)`` as the run-time obstacles, then print the listing the service answers."""

    def send(client: ArmClient) -> int:
        """Replace and show."""
        obstacles = new_set(client)
        try:
            result = client.set_obstacles(obstacles)
        except (ValueError, TypeError) as error:  # NaN or infinity (JSON has none), or a YAML date
            report_error(args, f"obstacles: not a shape the service can be sent: {error}", INVALID_PARAMS)
            return EXIT_USAGE
        return _show(args, result)

    return _guarded(args, send, stops=False)


def _read(path: str) -> list[Any]:
    """The shapes of a JSON or YAML file (``-``: stdin): a list, or an object with an ``obstacles`` list."""
    import yaml  # only here: the listing starts without it

    text = sys.stdin.read() if path == "-" else Path(path).read_text(encoding="utf-8")
    try:
        value = json.loads(text)
    except ValueError:
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"neither JSON nor YAML: {error}") from None
    if isinstance(value, dict) and "obstacles" in value:
        value = value["obstacles"]
    if not isinstance(value, list):
        raise ValueError("expected a list of shapes (or an object with an 'obstacles' list)")
    return value


def _show(args: argparse.Namespace, result: dict[str, Any]) -> int:
    """The obstacles result as JSON, or a line per shape: the run-time set, then the config's."""
    if args.json:
        print_json(result)
        return EXIT_OK
    print(f"run-time obstacles (version {result['version']}):")
    for shape in result["obstacles"] or [None]:
        print(f"  {_shape_line(shape)}")
    print("config keep-out shapes (workspace.keep_out, fixed):")
    for shape in result["keep_out"] or [None]:
        print(f"  {_shape_line(shape)}")
    return EXIT_OK


def _shape_line(shape: dict[str, Any] | None) -> str:
    """One shape: its name, type and fields [m, rad]."""
    if shape is None:
        return "none"
    fields = "  ".join(
        f"{key} {' '.join(f'{v:g}' for v in value) if isinstance(value, list) else f'{value:g}'}"
        for key, value in shape.items()
        if key not in ("name", "type")
    )
    return f"{shape['name']}: {shape['type']}  {fields}"
