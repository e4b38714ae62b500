"""``armd pose save|list|delete``: named poses, in the config file (comments kept, diff shown) and in the service.

The service keeps its poses in memory (``set_pose``, ``delete_pose``, ``poses``); the config file
is this command's to edit, with the rights of whoever runs it (the service itself may not write
``/etc``). ``save`` writes the measured pose into the file the service was started from (or
``--config F``), re-reads the new file as a config (nothing is written if it would not load),
and then tells the service the pose as the file now holds it, so ``armd home NAME`` works at once
and after a restart alike.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from armd.cli.common import EXIT_OK, EXIT_USAGE, INVALID_PARAMS, add_json_option, print_json, report_error
from armd.cli.service import _guarded
from armd.client import ArmClient
from armd.errors import ConfigError

SUMMARY = "save the measured pose under a name (into the config, diff shown), list or delete poses"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the pose verb and its actions."""
    pose = subparsers.add_parser("pose", help=SUMMARY, description=SUMMARY[0].upper() + SUMMARY[1:] + ".")
    actions = pose.add_subparsers(dest="action", metavar="ACTION", required=True)
    save = _action(actions, "save", "save the measured pose as NAME in the config and the service", run_save)
    save.add_argument("name", metavar="NAME")
    _action(actions, "list", "the named poses the service knows (deg)", run_list)
    delete = _action(actions, "delete", "delete pose NAME from the config and the service", run_delete)
    delete.add_argument("name", metavar="NAME")


def _action(
    actions: argparse._SubParsersAction, name: str, summary: str, run: Any
) -> argparse.ArgumentParser:
    """One pose action, with --socket, --json and (to edit another file than the service's) --config."""
    parser = actions.add_parser(name, help=summary, description=summary[0].upper() + summary[1:] + ".")
    parser.add_argument("--socket", metavar="PATH", help="service socket (default: $ARMD_SOCKET, /run/armd/armd.sock)")
    if name != "list":
        parser.add_argument("--config", metavar="F", help="the config file to edit (default: the service's)")
    add_json_option(parser)
    parser.set_defaults(func=run)
    return parser


def run_list(args: argparse.Namespace) -> int:
    """Print the poses the service knows, one a line, in degrees."""

    def show(client: ArmClient) -> int:
        """Ask and print."""
        poses = client.poses()
        if args.json:
            print_json(poses)
            return EXIT_OK
        names = client.config()["joint_names"]
        if not poses["poses"]:
            print("no named poses (save one with `armd pose save NAME`)")
        for name, q in poses["poses"].items():
            print(f"{name}: " + "  ".join(f"{j} {math.degrees(a):+.2f}" for j, a in zip(names, q, strict=True)))
        return EXIT_OK

    return _guarded(args, show, stops=False)


def run_save(args: argparse.Namespace) -> int:
    """Write the measured pose into the config file, show the diff, then tell the service."""
    from armd.description.pose_edit import pose_flow, with_pose
    from armd.spec import check_pose_name

    try:
        check_pose_name(args.name)
    except ValueError as error:
        report_error(args, str(error), INVALID_PARAMS, {"param": "name"})
        return EXIT_USAGE

    def save(client: ArmClient) -> int:
        """Measure, edit the file, then set the pose in the service as the file holds it."""
        config = client.config()
        q = client.state()["q"]
        if q is None or any(value is None for value in q):
            report_error(args, "pose save: the service has no measured position of every joint", INVALID_PARAMS)
            return EXIT_USAGE
        revolute = [joint["type"] == "revolute" for joint in config["joints"]]
        flow = pose_flow(config["joint_names"], q, revolute)
        return _edit(args, client, lambda text, source: with_pose(text, source, args.name, flow), store=True)

    return _guarded(args, save, stops=False)


def run_delete(args: argparse.Namespace) -> int:
    """Delete the pose from the config file, show the diff, then from the service."""
    from armd.description.pose_edit import without_pose

    return _guarded(
        args, lambda client: _edit(args, client, lambda t, s: without_pose(t, s, args.name), store=False), stops=False
    )


def _edit(args: argparse.Namespace, client: ArmClient, change: Any, *, store: bool) -> int:
    """Apply ``change`` to the config's text, check the result loads, write it, print the diff, update the service."""
    from armd.description.pose_edit import unified_diff

    path = _config_file(args, client)
    if path is None:
        return EXIT_USAGE
    try:
        old = path.read_text(encoding="utf-8")
        new = change(old, str(path))
        spec = _write_checked(path, new)
    except (OSError, ValueError, ConfigError) as error:
        report_error(args, f"pose {args.action}: {path}: {error}", INVALID_PARAMS)
        return EXIT_USAGE
    diff = unified_diff(old, new, str(path))
    if store:
        result = client.set_pose(args.name, list(spec.poses[args.name]))
    else:
        result = client.delete_pose(args.name) if args.name in client.poses()["poses"] else {"deleted": args.name}
    if args.json:
        print_json({**result, "file": str(path), "diff": diff})
    else:
        sys.stdout.write(diff)
        done = f"saved pose {args.name} to {path}; `armd home {args.name}` goes there" if store else (
            f"deleted pose {args.name} from {path} and the service")
        print(done)
    return EXIT_OK


def _config_file(args: argparse.Namespace, client: ArmClient) -> Path | None:
    """The file to edit: --config, else the service's own; a bundled config is refused (it belongs to armd)."""
    from armd.description.locate import bundled_dir

    source = args.config or client.config().get("source")
    if not source or source.startswith("<"):
        report_error(args, "the service's config is not a file; give the file to edit with --config", INVALID_PARAMS)
        return None
    path = Path(source).resolve()
    if path.parent == bundled_dir().resolve():
        report_error(
            args, f"{path} is a bundled config; copy it (e.g. to /etc/armd/arm.yaml), serve that, then save poses",
            INVALID_PARAMS,
        )  # fmt: skip
        return None
    return path


def _write_checked(path: Path, text: str) -> Any:
    """Replace ``path`` by ``text`` (same mode) only if the text loads as a config; the new spec."""
    from armd.description.yaml_reader import load_spec

    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".yaml", dir=path.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.chmod(temporary, path.stat().st_mode & 0o7777)
        spec = load_spec(temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return spec
