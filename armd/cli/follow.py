"""``armd follow``: a leader arm on a second port drives the service's arm until Ctrl-C, a stop, or the leader is lost.

Built on the socket method ``follow`` only, so any client can do the same; the service opens the
leader's port and follows it (``armd.control.follow`` says why it is not this process). With
``--sim`` the leader is a simulated bus served from this process (its servos stay where they were
put; tests and ``armd sim-bus`` turn them by hand).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time
from collections.abc import Iterator
from typing import Any

from armd.cli.common import (
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_USAGE,
    add_service_verb,
    ctrl_c_noted,
    print_json,
    report_config_error,
)
from armd.cli.service import _guarded
from armd.client import ArmClient

WATCH_HZ = 10.0
SUMMARY = "a leader arm on a second port drives the arm (torque off on the leader); Ctrl-C holds it"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the follow verb."""
    follow = add_service_verb(subparsers, "follow", SUMMARY, run_follow)
    follow.add_argument("--leader-port", metavar="P", help="the leader arm's serial port (e.g. /dev/ttyACM1)")
    follow.add_argument("--leader-config", metavar="C",
                        help="the leader arm's config: a path or a bundled name (e.g. koch_leader)")
    follow.add_argument("--sim", action="store_true",
                        help="a simulated leader (its config's servos on a pty served from this process)")
    follow.add_argument("--no-wait", action="store_true", help="return once following has started")
    follow.add_argument("--stop", action="store_true", help="end following: the arm brakes and holds")
    follow.add_argument("--status", action="store_true", help="whether the service follows a leader, and counts")


def run_follow(args: argparse.Namespace) -> int:
    """Start following and watch until it ends (Ctrl-C ends it); or ``--stop`` / ``--status``."""
    if args.stop or args.status:
        if args.leader_port or args.leader_config or args.sim:
            sys.stderr.write("armd: follow --stop and --status take no leader options\n")
            return EXIT_USAGE
        return _guarded(args, lambda client: _report(args, client.follow_stop() if args.stop
                                                     else client.follow_status()), stops=False)  # fmt: skip
    if not args.leader_config or bool(args.leader_port) == bool(args.sim):
        sys.stderr.write("armd: follow needs --leader-config C and one of --leader-port P and --sim\n")
        return EXIT_USAGE
    leader = _leader_config(args)
    if leader is None:
        return EXIT_USAGE
    name, text = leader
    with _leader_port(args, text, name) as port:
        return _guarded(args, lambda client: _follow(args, client, port, text, name), stops=False)


def _leader_config(args: argparse.Namespace) -> tuple[str, str] | None:
    """The leader config's file name and text, checked here first (None after reporting its problems)."""
    from armd.description.yaml_reader import load_spec, resolve_config
    from armd.errors import ConfigError

    try:
        path = resolve_config(args.leader_config)
        load_spec(path)
    except ConfigError as error:
        report_config_error(args, error)
        return None
    return path.name, path.read_text(encoding="utf-8")


@contextlib.contextmanager
def _leader_port(args: argparse.Namespace, text: str, name: str) -> Iterator[str]:
    """The leader's port: ``--leader-port``, or a simulated leader's pty for as long as the block runs."""
    if not args.sim:
        yield args.leader_port
        return
    from armd.description.yaml_reader import load_spec_text
    from armd.sim.process import start_sim_bus

    with start_sim_bus(load_spec_text(text, name), wire_timing=True) as simulated:
        if not args.json:
            print(f"simulated leader on {simulated.device}")
        yield simulated.device


def _follow(args: argparse.Namespace, client: ArmClient, port: str, text: str, name: str) -> int:
    """Start following, then show the counts until following ends; Ctrl-C ends it (on a fresh connection)."""
    if args.no_wait:
        return _report(args, client.follow(port, text, leader_name=name))
    with ctrl_c_noted() as interrupted:  # the arm may be following before the answer is here
        started = client.follow(port, text, leader_name=name)
    if not args.json:
        print(f"following the leader on {port} ({', '.join(started['joints'])}); Ctrl-C holds the arm")
    live = sys.stderr.isatty() and not args.json
    status = started
    try:
        while status["following"] and not interrupted:
            time.sleep(1.0 / WATCH_HZ)
            status = client.follow_status()
            if live:
                sys.stderr.write(f"\r\x1b[K{status['setpoints']} setpoints, {status['clamped']} clamped")
                sys.stderr.flush()
    except KeyboardInterrupt:
        interrupted.append(signal.SIGINT)
    if interrupted:
        with ArmClient(str(client.path)) as fresh:  # the interrupted connection may be mid-read
            status = fresh.follow_stop()
    if live:
        sys.stderr.write("\r\x1b[K")
    return _report(args, status)


def _report(args: argparse.Namespace, status: dict[str, Any]) -> int:
    """Print the status (one JSON object with --json); exit 1 when following ended but not by a stop (leader lost)."""
    if args.json:
        print_json(status)
    elif status["following"]:
        print(f"following the leader on {status['leader_port']}: {status['setpoints']} setpoints, "
              f"{status['clamped']} clamped to the limits or the maximum step")  # fmt: skip
    elif status["ended"]:
        print(f"not following: {status['ended']} (after {status['setpoints']} setpoints); the arm holds")
    else:
        print("not following")
    return EXIT_FAILURE if status["ended"] and not status["stopped"] else EXIT_OK
