"""Verbs that talk to the service: reach, joints, home, park, stop, state, torque, clear, gripper; and serve.

Importing this module imports neither numpy nor scipy (the client is standard library only), so
these verbs start fast; ``serve`` and ``reach --sim`` import the service's modules when they run.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from armd.cli.common import (
    EXIT_CLOSEST,
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
    INVALID_PARAMS,
    add_config_option,
    add_service_verb,
    add_verb,
    finite_float,
    print_json,
    report_error,
    urdf_config_message,
)
from armd.cli.offline import add_orientation_options, add_position_arguments, joint_table, target_of
from armd.cli.render import MM_PER_M, Progress, clear_report, state_table
from armd.client import ArmClient, RequestError, ServiceUnavailable
from armd.errors import ArmdError, ConfigError, MotionError, UnreachableError

INTERNAL_ERROR = -32603
SERVICE_ERROR = -32000  # the --json code for failures outside the protocol (no service, bus error)
PROGRESS_HZ = 10.0
WATCH_HZ = 4.0

# Each verb's one-line summary (its --help); the socket method it calls is named in its run_ function.
SUMMARIES = {
    "reach": "move the tool to a point (through the service, or --sim)",
    "joints": "move to joint angles",
    "home": "move to the rest pose or a named pose",
    "stop": "stop any motion now",
    "state": "joints, servos, faults and loop rate",
    "torque": "enable or disable servo torque (off drops the arm: asks first)",
    "park": "move to the sleep (or rest) pose, then turn torque off",
    "clear": "clear latched faults (reboots only the servos that need it; the arm keeps holding)",
    "gripper": "open or close the gripper, or set its width",
    "serve": "run the service",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the service verbs."""
    reach = _verb(subparsers, "reach", run_reach)
    add_position_arguments(reach)
    add_orientation_options(reach)
    _add_motion_options(reach)
    reach.add_argument("--linear", action="store_true", help="move the tool along a straight line")
    reach.add_argument("--closest", action="store_true", help="if out of reach, go to the closest pose (exit 4)")
    reach.add_argument("--relative", action="store_true", help="X Y Z is an offset from the tool's position [m]")
    reach.add_argument("--frame", choices=("base", "tool"), default="base",
                       help="the axes of a --relative offset: the base's (default) or the tool's")
    reach.add_argument("--sim", action="store_true", help="run a private service on a simulated arm, then exit")
    reach.add_argument("--sim-fast", action="store_true", help="as --sim, the simulated bus without wire timing")
    add_config_option(reach)

    joints = _verb(subparsers, "joints", run_joints)
    joints.add_argument("q", nargs="+", type=finite_float, metavar="Q", help="joint angles [rad, or with --deg]")
    joints.add_argument("--deg", action="store_true", help="angles are in degrees")
    _add_motion_options(joints)

    home = _verb(subparsers, "home", run_home)
    home.add_argument("pose", nargs="?", metavar="NAME", help="a pose named in the config (default: rest)")
    _add_motion_options(home)

    stop = _verb(subparsers, "stop", run_stop)
    stop.add_argument("--estop", action="store_true",
                      help="emergency stop: hold where it is at once, refuse motion until `armd torque on`")

    state = _verb(subparsers, "state", run_state)
    state.add_argument("--watch", action="store_true", help="refresh until Ctrl-C")

    torque = _verb(subparsers, "torque", run_torque)
    torque.add_argument("enable", choices=("on", "off"), help="off drops an unsupported arm (no brakes)")
    torque.add_argument("--yes", action="store_true",
                        help="turn torque off without asking (needed when stdin is not a terminal)")

    park = _verb(subparsers, "park", run_park)
    _add_motion_options(park)

    _verb(subparsers, "clear", run_clear)

    gripper = _verb(subparsers, "gripper", run_gripper)
    gripper.add_argument("action", metavar="open|close|WIDTH", help="open, close, or a width [m]")
    gripper.add_argument("--no-wait", action="store_true", help="return once the motion has started")

    serve = add_verb(subparsers, "serve", run_serve, summary=SUMMARIES["serve"],
                     description="Run the armd service (foreground).")
    source = serve.add_mutually_exclusive_group()
    source.add_argument("--sim", action="store_true",
                        help="serve a simulated arm (a simulated bus process, bytes taking their wire time)")
    source.add_argument("--sim-fast", action="store_true", help="as --sim, but the bus answers at once (tests)")
    source.add_argument("--port", metavar="DEVICE", help="serial device, overriding the config's bus.port")
    serve.add_argument("--socket", metavar="PATH", help="socket path (default: $ARMD_SOCKET, $RUNTIME_DIRECTORY, ...)")
    serve.add_argument("--http", metavar="[HOST:]PORT",
                       help="also serve the web page and its WebSocket API (host default 127.0.0.1; "
                            "a non-loopback host needs `armd http-token` first)")
    add_config_option(serve)


def _verb(
    subparsers: argparse._SubParsersAction, name: str, run: Callable[[argparse.Namespace], int]
) -> argparse.ArgumentParser:
    """A verb that talks to the service (its summary from SUMMARIES); --socket and --json come with it."""
    return add_service_verb(subparsers, name, SUMMARIES[name], run)


def _add_motion_options(parser: argparse.ArgumentParser) -> None:
    """--speed and --no-wait, shared by the motion verbs."""
    parser.add_argument("--speed", type=finite_float, metavar="S", help="fraction of the configured limits, [0.01, 1]")
    parser.add_argument("--no-wait", action="store_true", help="return once the motion has started")


# -- running a verb against the service --------------------------------------------------------


def _guarded(args: argparse.Namespace, action: Callable[[ArmClient], int], *, stops: bool) -> int:
    """Connect, run ``action``, and turn every failure into its message and exit code.

    With ``stops``, Ctrl-C sends ``stop`` (on a fresh connection) before exiting 130.
    """
    socket_path = args.socket
    try:
        with ArmClient(args.socket) as client:
            socket_path = str(client.path)
            try:
                return action(client)
            except KeyboardInterrupt:
                if stops:
                    _stop_after_interrupt(socket_path)
                return EXIT_INTERRUPTED
    except ServiceUnavailable as exc:
        report_error(args, str(exc), SERVICE_ERROR, {"tried": exc.tried})
        return EXIT_FAILURE
    except UnreachableError as exc:
        distance = exc.data.get("closest_distance")
        message = str(exc)
        if isinstance(distance, (int, float)) and exc.data.get("reason") is None:
            message = (
                f"out of reach: the closest pose found is {distance * MM_PER_M:.1f} mm from the target; nothing moved"
            )
        report_error(args, message, exc.code, exc.data)
        return EXIT_UNREACHABLE
    except MotionError as exc:
        report_error(args, str(exc), exc.code, exc.data)
        return EXIT_FAILURE
    except RequestError as exc:
        report_error(args, str(exc), exc.code, exc.data)
        return EXIT_FAILURE if exc.code == INTERNAL_ERROR else EXIT_USAGE


def _stop_after_interrupt(socket_path: str) -> None:
    """Ctrl-C: stop the arm through a new connection (the interrupted one may be mid-read)."""
    try:
        with ArmClient(socket_path) as client:
            client.stop()
        sys.stderr.write("\narmd: interrupted: sent stop\n")
    except ArmdError as exc:
        sys.stderr.write(f"\narmd: interrupted, and sending stop failed: {exc}\n")


def _started(args: argparse.Namespace, result: dict[str, Any]) -> int:
    """What --no-wait prints."""
    if args.json:
        print_json(result)
    else:
        print("moving (not waiting for the motion to finish)")
    return EXIT_OK


def run_reach(args: argparse.Namespace) -> int:
    """Reach a point through the running service, or (``--sim``) through a private simulated one."""
    if args.sim or args.sim_fast:
        from armd.service.daemon import local_sim_service

        try:
            with local_sim_service(args.config, sim_fast=args.sim_fast) as socket_path:
                args.socket = str(socket_path)
                return _guarded(args, lambda client: _reach(args, client), stops=True)
        except ConfigError as exc:
            report_error(args, str(exc), INVALID_PARAMS)
            return EXIT_USAGE
        except ArmdError as exc:
            report_error(args, str(exc), SERVICE_ERROR)
            return EXIT_FAILURE
    return _guarded(args, lambda client: _reach(args, client), stops=True)


def _reach(args: argparse.Namespace, client: ArmClient) -> int:
    """The reach itself: progress on a terminal, then the joints, the measured pose and the exit code."""
    target = target_of(args)
    axis = (0.0, 0.0, -1.0) if args.point_down else args.axis
    wait = not args.no_wait
    relative = args.frame if args.relative else None
    progress = Progress(target) if wait and not relative and not args.json and sys.stderr.isatty() else None
    if progress is not None:
        client.subscribe(PROGRESS_HZ, progress.update)
    try:
        result = client.reach(
            target, rpy=args.rpy, axis=axis, speed=args.speed, linear=args.linear,
            allow_closest=args.closest, wait=wait, relative=relative,
        )  # fmt: skip
    finally:
        if progress is not None:
            progress.clear()
    if not wait:
        return _started(args, result)
    if args.json:
        print_json(result)
    else:
        names = client.config()["joint_names"]
        print(joint_table(tuple(names), result["q"]))
        measured = result.get("measured_position")
        if measured is not None:
            x, y, z = measured
            print(f"tool at  x {x:+.4f}  y {y:+.4f}  z {z:+.4f} m; error {result['measured_error'] * MM_PER_M:.2f} mm")
        if not result.get("reached", True):
            print(f"target out of reach: moved to the closest pose, {result['position_error'] * MM_PER_M:.1f} mm off")
    return EXIT_OK if result.get("reached", True) else EXIT_CLOSEST


def _motion_result(args: argparse.Namespace, client: ArmClient, result: dict[str, Any], wait: bool) -> int:
    """Print a finished motion's result (joints in degrees when it has them)."""
    if not wait:
        return _started(args, result)
    if args.json:
        print_json(result)
    elif "q" in result:
        print(joint_table(tuple(client.config()["joint_names"]), result["q"]))
    elif result.get("measured_width") is not None:
        held = " (holding an object)" if result.get("holding") else ""
        print(f"gripper at {result['measured_width'] * MM_PER_M:.1f} mm{held}")
    else:
        print("done")
    return EXIT_OK


def run_joints(args: argparse.Namespace) -> int:
    """Move to joint angles."""
    q = [math.radians(a) for a in args.q] if args.deg else list(args.q)

    def move(client: ArmClient) -> int:
        """Send the motion and print its result."""
        result = client.move_joints(q, speed=args.speed, wait=not args.no_wait)
        return _motion_result(args, client, result, not args.no_wait)

    return _guarded(args, move, stops=True)


def run_home(args: argparse.Namespace) -> int:
    """Move to the rest pose or a named pose."""

    def move(client: ArmClient) -> int:
        """Send the motion and print its result."""
        result = client.home(args.pose, speed=args.speed, wait=not args.no_wait)
        return _motion_result(args, client, result, not args.no_wait)

    return _guarded(args, move, stops=True)


def run_gripper(args: argparse.Namespace) -> int:
    """Open, close, or set the gripper's width."""
    if args.action in ("open", "close"):
        action, width = args.action, None
    else:
        try:
            action, width = None, finite_float(args.action)
        except argparse.ArgumentTypeError:
            report_error(args, f"gripper: expected open, close or a width [m], got {args.action!r}", INVALID_PARAMS)
            return EXIT_USAGE

    def move(client: ArmClient) -> int:
        """Send the motion and print its result."""
        result = client.gripper(action, width=width, wait=not args.no_wait)
        return _motion_result(args, client, result, not args.no_wait)

    return _guarded(args, move, stops=True)


def _simple(args: argparse.Namespace, call: Callable[[ArmClient], dict[str, Any]], message: str) -> int:
    """A verb with a one-line outcome."""

    def run(client: ArmClient) -> int:
        """Send the call and print its outcome."""
        result = call(client)
        if args.json:
            print_json(result)
        else:
            print(message)
        return EXIT_OK

    return _guarded(args, run, stops=False)


def run_stop(args: argparse.Namespace) -> int:
    """Stop any motion."""
    message = "emergency stop, latched: `armd torque on` to resume" if args.estop else "stopped"
    return _simple(args, lambda c: c.stop(estop=args.estop), message)


def run_torque(args: argparse.Namespace) -> int:
    """Torque on, or off once confirmed: off drops a holding arm (Dynamixels have no brakes).

    On a terminal it asks; without one (a script, a pipe) it refuses unless ``--yes`` says the
    caller means it, since nobody would see a question, and a dropped arm is the one thing
    `torque off` must never do by accident. An arm already limp is not asked about.
    """
    if args.enable == "on":
        return _simple(args, lambda c: c.torque(True), "torque on")

    def run(client: ArmClient) -> int:
        """Confirm if the arm holds, then turn torque off."""
        if not args.yes and client.state()["torque"] and not _confirmed_drop(args):
            return EXIT_USAGE if not sys.stdin.isatty() else EXIT_FAILURE
        result = client.torque(False)
        if args.json:
            print_json(result)
        else:
            print("torque off")
        return EXIT_OK

    return _guarded(args, run, stops=False)


DROP_WARNING = "torque off drops the arm where it is (Dynamixels have no brakes); `armd park` sets it down first"


def _confirmed_drop(args: argparse.Namespace) -> bool:
    """Ask on the terminal whether to drop the arm; without a terminal, refuse and say how to confirm."""
    if not sys.stdin.isatty():
        report_error(args, f"{DROP_WARNING}; not a terminal, so not asking: pass --yes to confirm", INVALID_PARAMS)
        return False
    sys.stderr.write(f"{DROP_WARNING}.\nTurn torque off now? [y/N] ")
    sys.stderr.flush()
    try:
        answer = sys.stdin.readline().strip().lower()
    except KeyboardInterrupt:
        answer = ""
    if answer in ("y", "yes"):
        return True
    sys.stderr.write("torque left on\n")
    return False


def run_park(args: argparse.Namespace) -> int:
    """Move to the park pose (sleep, else rest), then torque off; Ctrl-C stops it holding."""

    def move(client: ArmClient) -> int:
        """Send the park and print where the arm rests."""
        result = client.park(speed=args.speed, wait=not args.no_wait)
        if not args.no_wait and not args.json:
            print(joint_table(tuple(client.config()["joint_names"]), result["q"]))
            print("parked; torque off")
            return EXIT_OK
        return _motion_result(args, client, result, not args.no_wait)

    return _guarded(args, move, stops=True)


def run_clear(args: argparse.Namespace) -> int:
    """Clear latched faults; say what was rebooted, whether the arm holds, and which joint is limp and why."""

    def run(client: ArmClient) -> int:
        """Clear, then report what state that left (exit 1 while a fault stays latched or a servo limp)."""
        result = client.clear_faults()
        if args.json:
            print_json(result)
        else:
            print(clear_report(result))
        return EXIT_OK if result.get("cleared", True) and not result.get("limp") else EXIT_FAILURE

    return _guarded(args, run, stops=False)


def run_state(args: argparse.Namespace) -> int:
    """Print the state table once, or refresh it with --watch until Ctrl-C (which then exits 0)."""

    def show(client: ArmClient) -> int:
        """Print the table once, or on every notification with --watch."""
        if args.json and not args.watch:
            print_json(client.state())
            return EXIT_OK
        names = client.config()["joint_names"]
        if not args.watch:
            print(state_table(names, client.state()))
            return EXIT_OK
        clear = "\x1b[H\x1b[J" if sys.stdout.isatty() else ""
        client.subscribe(WATCH_HZ)
        try:
            for state in client.states():
                if args.json:
                    print_json(state)
                else:
                    sys.stdout.write(clear + state_table(names, state) + "\n")
                    sys.stdout.flush()
        except KeyboardInterrupt:
            return EXIT_OK
        return EXIT_OK

    return _guarded(args, show, stops=False)


def run_serve(args: argparse.Namespace) -> int:
    """The long-running service (see armd.service.daemon); a URDF config is refused with the way to convert it."""
    from armd.service.daemon import serve

    if args.config is not None and args.config.lower().endswith(".urdf"):
        report_error(args, urdf_config_message(Path(args.config)), INVALID_PARAMS, {"path": args.config})
        return EXIT_USAGE
    return serve(
        config=args.config, sim=args.sim, port=args.port, socket=args.socket, sim_fast=args.sim_fast, http=args.http
    )
