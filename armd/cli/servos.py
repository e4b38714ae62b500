"""Servo tools that talk to the bus directly (no service): ``scan`` and ``setup-servo``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from armd.cli.common import EXIT_FAILURE, EXIT_OK, add_json_option, add_verb, print_json, report_error
from armd.cli.ports import PORT_PATTERNS, candidate_ports
from armd.cli.progress import ProgressLine

DEFAULT_SCAN_BAUDRATE = 1_000_000
FACTORY_BAUDRATE = 57_600
"""A new servo's baud rate (armd.hal.provision.FACTORY_BAUDRATE; not imported here, so that the
CLI starts without loading the SDK)."""
BUS_FAILURE = -32000


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the scan and setup-servo verbs."""
    scan = add_verb(
        subparsers,
        "scan",
        run_scan,
        summary="list every servo that answers on a port",
        description="Ping every id on the port and show each servo's model, firmware, torque, position, "
        "homing offset, drive mode and hardware error. Nothing is written.",
    )
    likely = " and ".join(PORT_PATTERNS)
    scan.add_argument("--port", metavar="P", help=f"serial device, e.g. /dev/ttyUSB0 (default: try every {likely})")
    rates = scan.add_mutually_exclusive_group()
    rates.add_argument("--baud", type=int, metavar="B", help=f"baud rate (default {DEFAULT_SCAN_BAUDRATE})")
    rates.add_argument("--all-bauds", action="store_true", help="try every Dynamixel baud rate (slow)")
    add_json_option(scan)

    setup = add_verb(
        subparsers,
        "setup-servo",
        run_setup_servo,
        summary="give a new servo its id and baud rate",
        description="Set up one servo: a new servo is id 1 at 57600 baud. Refuses an id already on the bus "
        "and a servo with torque on.",
    )
    setup.add_argument("--port", required=True, metavar="P", help="serial device")
    setup.add_argument("--id", required=True, type=int, metavar="ID", help="the servo's id now (new servos: 1)")
    setup.add_argument("--new-id", type=int, metavar="N", help="the id to give it")
    setup.add_argument("--baud", type=int, metavar="B", help="the baud rate to give it, e.g. 1000000")
    setup.add_argument(
        "--from-baud",
        type=int,
        default=FACTORY_BAUDRATE,
        metavar="F",
        help=f"the baud rate it answers at now (default {FACTORY_BAUDRATE})",
    )
    add_json_option(setup)


def run_scan(args: argparse.Namespace) -> int:
    """Print every servo found on the port (or on every likely port), one line each."""
    from armd.hal.scan import ALL_BAUDRATES

    rates = ALL_BAUDRATES if args.all_bauds else (args.baud or DEFAULT_SCAN_BAUDRATE,)
    ports = [args.port] if args.port else candidate_ports()
    if not ports:
        report_error(args, f"no --port given and no {' or '.join(PORT_PATTERNS)} exists: plug the adapter in, "
                     "or find its device with `armd find-port`", BUS_FAILURE)
        return EXIT_FAILURE
    if not args.port and not args.json:
        sys.stderr.write(f"armd: no --port given: trying {', '.join(ports)}\n")
    found = _scan_ports(args, ports, rates)
    if found is None:
        return EXIT_FAILURE
    if args.json:
        print_json({"ports": ports, "servos": [{**_entry_json(e), "port": port} for port, e in found]})
        return EXIT_OK
    if not found:
        sys.stderr.write(f"armd: {_nobody_answered(args, ports, rates)}\n")
        return EXIT_FAILURE
    print(f"{'id':>3}  {'model':<11} {'fw':>3} {'baud':>8}  torque {'position':>8} {'homing':>7} drive  hw error"
          + ("  port" if not args.port else ""))
    for port, e in found:
        model = e.model or f"#{e.model_number}"
        print(
            f"{e.id:>3}  {model:<11} {e.firmware:>3} {e.baudrate:>8}  {'on ' if e.torque else 'off':<6} "
            f"{e.position_ticks:>8} {e.homing_offset:>7} 0x{e.drive_mode:02X}   {_hardware_text(e.hardware_error)}"
            + (f"  {port}" if not args.port else "")
        )
    return EXIT_OK


def _scan_ports(args: argparse.Namespace, ports: list[str], rates: tuple[int, ...]) -> list[tuple[str, Any]] | None:
    """(port, ScanEntry) for every servo found, with progress on a terminal; None after a port error
    on the one port asked for (a likely port that cannot be opened is only reported)."""
    from armd.errors import BusError
    from armd.hal.scan import scan_port

    progress = ScanProgress(len(ports) * len(rates), enabled=False if args.json else None)
    found: list[tuple[str, Any]] = []
    for port in ports:
        progress.port, progress.found_before = port, len(found)
        try:
            found += [(port, entry) for entry in scan_port(port, rates, on_rate=progress)]
        except BusError as exc:
            progress.line.clear()
            if args.port:
                report_error(args, str(exc), BUS_FAILURE)
                return None
            sys.stderr.write(f"armd: {port}: {exc}\n")
    progress.line.clear()
    return found


class ScanProgress:
    """The scan's progress line on a terminal: baud rates tried (over every port) and servos found."""

    def __init__(self, steps: int, enabled: bool | None) -> None:
        self.line = ProgressLine(steps, enabled=enabled)
        self.tried = 0
        self.port = ""
        self.found_before = 0

    def __call__(self, rate: int, entries: list[Any]) -> None:
        """One more rate tried on ``port`` (scan_port's ``on_rate``)."""
        self.tried += 1
        found = self.found_before + len(entries)
        self.line.update(self.tried, f"{self.port} at {rate} baud: {found} servo(s) found")


def _nobody_answered(args: argparse.Namespace, ports: list[str], rates: tuple[int, ...]) -> str:
    """The message for an empty scan; at one baud rate it suggests --all-bauds (servos may be at another)."""
    message = f"no servo answered on {', '.join(ports)} at {', '.join(str(r) for r in rates)} baud"
    if args.all_bauds:
        return message
    port = f" --port {args.port}" if args.port else ""
    return f"{message}; if the servos are set to another baud rate, try `armd scan{port} --all-bauds` (every rate)"


def _hardware_text(bits: int) -> str:
    """Hardware Error Status for the scan table: "none" or the bits and their meaning."""
    from armd.hal.bus_errors import describe_hardware_error

    return "none" if bits == 0 else f"0x{bits:02X} {describe_hardware_error(bits)}"


def _entry_json(entry: Any) -> dict[str, Any]:
    """A ScanEntry as a JSON-ready dict."""
    from dataclasses import asdict

    return asdict(entry)


def run_setup_servo(args: argparse.Namespace) -> int:
    """Set the servo's id and/or baud rate; print what changed."""
    from armd.errors import BusError
    from armd.hal.provision import setup_servo

    try:
        result = setup_servo(
            args.port, args.id, new_id=args.new_id, new_baudrate=args.baud, baudrate=args.from_baud
        )
    except (BusError, ValueError) as exc:
        report_error(args, str(exc), BUS_FAILURE)
        return EXIT_FAILURE
    if args.json:
        print_json({"model": result.model, "id": result.new_id, "baudrate": result.new_baudrate})
    else:
        print(
            f"{result.model}: id {result.old_id} -> {result.new_id}, "
            f"baud {result.old_baudrate} -> {result.new_baudrate}"
        )
    return EXIT_OK
