"""``armd teach``: joints go limp to be moved by hand, their angles shown live; Ctrl-C holds them where they are.

Built on the socket methods ``teach`` and ``teach_stop`` only, so any client can do the same. Like
the other service verbs it imports neither NumPy nor SciPy.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from armd.cli.common import EXIT_OK, add_service_verb, ctrl_c_noted, print_json
from armd.cli.service import _guarded
from armd.client import ArmClient

WATCH_HZ = 10.0
SUMMARY = "let joints go limp to move the arm by hand (default all but the base); Ctrl-C holds them"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the teach verb."""
    teach = add_service_verb(subparsers, "teach", SUMMARY, run_teach)
    teach.add_argument("--joints", nargs="+", metavar="J", help="the joints to make limp (default: all but the base)")
    teach.add_argument("--stop", action="store_true", help="leave teach: torque back on where each joint was left")
    teach.add_argument("--no-wait", action="store_true", help="return once the joints are limp (end with --stop)")


def run_teach(args: argparse.Namespace) -> int:
    """Enter teach and watch until Ctrl-C (or until another client ends it), then hold; or ``--stop``."""
    if args.stop:
        return _guarded(args, lambda client: _finish(args, {}, client.teach_stop()), stops=False)
    return _guarded(args, lambda client: _teach(args, client), stops=False)


def _teach(args: argparse.Namespace, client: ArmClient) -> int:
    """The joints limp, then their angles on a terminal until Ctrl-C, then teach_stop on a fresh connection."""
    if args.no_wait:
        started = client.teach(args.joints)
        if args.json:
            print_json(started)
        else:
            print(f"teaching: {', '.join(started['teaching'])} limp; `armd teach --stop` holds them")
        return EXIT_OK
    with ctrl_c_noted() as interrupted:  # the service may be teaching before its answer is here
        started = client.teach(args.joints)
    live = sys.stderr.isatty() and not args.json
    try:  # from here on a Ctrl-C holds the joints, however early it comes
        if not args.json:
            print(f"teaching: {', '.join(started['teaching'])} limp; move the arm by hand, Ctrl-C to hold it there")
        if not interrupted and _watch_until_ended_elsewhere(client, live):
            return _finish(args, started, {"held": [], "ended": "elsewhere"})
    except KeyboardInterrupt:
        pass
    if live:
        sys.stderr.write("\r\x1b[K")
    with ArmClient(str(client.path)) as fresh:  # the interrupted connection may be mid-read
        return _finish(args, started, fresh.teach_stop())


def _watch_until_ended_elsewhere(client: ArmClient, live: bool) -> bool:
    """Show the measured angles until teach ends elsewhere (True) or the state stream ends (False)."""
    names = client.config()["joint_names"]
    client.subscribe(WATCH_HZ)
    for state in client.states():
        if not state.get("teaching"):
            return True
        if live:
            sys.stderr.write("\r\x1b[K" + _angles(names, state))
            sys.stderr.flush()
    return False


def _angles(names: list[str], state: dict[str, Any]) -> str:
    """The joints' measured angles on one line, in degrees."""
    q = state.get("q") or [None] * len(names)
    return "  ".join(f"{n} {'—' if a is None else f'{math.degrees(a):+.1f}'}" for n, a in zip(names, q, strict=False))


def _finish(args: argparse.Namespace, started: dict[str, Any], ended: dict[str, Any]) -> int:
    """Print how teach ended: which joints hold again (as one JSON object with --json)."""
    if args.json:
        print_json({**started, **ended})
    elif ended.get("ended") == "elsewhere":
        print("teach was ended by another client")
    elif ended["held"]:
        print(f"holding: {', '.join(ended['held'])} (where the hand left them)")
    else:
        print("not teaching")
    return EXIT_OK
