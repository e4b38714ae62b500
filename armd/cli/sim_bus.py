"""The ``armd sim-bus`` verb: serve an arm's simulated bus on a pty until told to stop.

Output on stdout: the device path as the first line (flushed at once), then one line per
stdin command, ``ok COMMAND`` or ``error: MESSAGE``. Stdin commands, one per line:
``fault ID KIND [VALUE]`` (or ``KIND=VALUE``), ``clear ID``, ``clear all``, and ``move ID ANGLE``
(turn the limp joint of servo ID by hand to ANGLE, rad or ``deg``, as this config calibrates it).
SIGINT and SIGTERM stop the bus and return 0; the end of stdin does not.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Iterable
from typing import TextIO

from armd.cli.common import EXIT_OK, EXIT_USAGE, add_config_option, load_config
from armd.sim.bus import SimBus
from armd.sim.hand import move_by_hand
from armd.sim.injection import KINDS, ClearCommand, FaultCommand, MoveCommand, parse_command, parse_fault_option
from armd.sim.process import make_bus, raise_priority
from armd.sim.transport import PtyBus
from armd.spec import ArmSpec

STOP_POLL_S = 0.2


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the sim-bus verb."""
    parser = subparsers.add_parser(
        "sim-bus",
        help="the simulated servo bus alone",
        description="Serve a config's simulated servos on a pty: prints the device path first, then serves "
        "until SIGINT/SIGTERM. Fault commands on stdin, one per line: 'fault 3 unplugged', "
        "'fault 2 drop 0.05', 'clear 3', 'clear all'; 'move 2 30deg' turns the limp joint of servo 2 "
        "by hand to 30 deg of this config.",
    )
    add_config_option(parser)
    add_sim_bus_arguments(parser)
    parser.set_defaults(func=run_sim_bus)


def run_sim_bus(args: argparse.Namespace) -> int:
    """Build the servos of the config and serve them until told to stop."""
    spec = load_config(args)
    if spec is None:
        return EXIT_USAGE
    sim_bus_main(spec, args.fault, args.realtime_wire)
    return EXIT_OK


def add_sim_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """The sim-bus options besides --config: --fault (repeatable) and --realtime-wire."""
    parser.add_argument(
        "--fault",
        metavar="ID:KIND[=VALUE]",
        action="append",
        default=[],
        type=_fault_argument,
        help=f"inject a fault at start (ID or 'all'; KIND one of {', '.join(KINDS)}); repeatable",
    )
    parser.add_argument(
        "--realtime-wire",
        action="store_true",
        help="emulate the time bytes take on the wire at the configured baud rate, "
             "plus each servo's return delay",
    )


def _fault_argument(text: str) -> FaultCommand:
    """argparse type for --fault."""
    try:
        return parse_fault_option(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def sim_bus_main(spec: ArmSpec, faults: Iterable[FaultCommand], realtime_wire: bool, *,
                 stdin: TextIO | None = None, stdout: TextIO | None = None) -> None:
    """Serve ``spec``'s simulated bus until SIGINT/SIGTERM."""
    stdin = sys.stdin if stdin is None else stdin
    stdout = sys.stdout if stdout is None else stdout
    bus = make_bus(spec, faults=faults)
    raise_priority()
    stopping: list[int] = []  # the signal that asked to stop; the handler takes no lock (see below)
    # A handler runs in the main thread between two of its bytecodes: setting an Event there could wait
    # forever on the lock that the interrupted Event.wait holds.
    previous = {sig: signal.signal(sig, lambda signum, _frame: stopping.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with PtyBus(bus, wire_timing=realtime_wire) as pty:
            stdout.write(pty.device + "\n")
            stdout.flush()
            reader = threading.Thread(target=_obey_commands, args=(bus, spec, stdin, stdout),
                                      name="armd-sim-bus-stdin", daemon=True)
            reader.start()
            while not stopping:
                if pty.error is not None:
                    raise pty.error
                time.sleep(STOP_POLL_S)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _obey_commands(bus: SimBus, spec: ArmSpec, stdin: TextIO, stdout: TextIO) -> None:
    """Apply stdin commands until end of input, acknowledging each on stdout."""
    for line in stdin:
        if not line.strip():
            continue
        try:
            command = parse_command(line)
            if isinstance(command, ClearCommand):
                bus.clear_faults(command.target)
            elif isinstance(command, MoveCommand):
                move_by_hand(bus, spec, command)
            else:
                bus.inject(command)
            answer = f"ok {' '.join(line.split())}"
        except (KeyError, ValueError, RuntimeError) as exc:
            answer = f"error: {exc.args[0] if exc.args else exc}"
        stdout.write(answer + "\n")
        stdout.flush()
