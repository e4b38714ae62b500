"""Servo tools that talk to the bus directly (no service): ``scan`` and ``setup-servo``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from armd.cli.common import EXIT_FAILURE, EXIT_OK, add_json_option, print_json, report_error

DEFAULT_SCAN_BAUDRATE = 1_000_000
FACTORY_BAUDRATE = 57_600
"""A new servo's baud rate (armd.hal.provision.FACTORY_BAUDRATE; not imported here, so that the
CLI starts without loading the SDK)."""
BUS_FAILURE = -32000


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the scan and setup-servo verbs."""
    scan = subparsers.add_parser(
        "scan",
        help="list every servo that answers on a port",
        description="Ping every id on the port and show each servo's model, firmware, torque, position, "
        "homing offset, drive mode and hardware error. Nothing is written.",
    )
    scan.add_argument("--port", required=True, metavar="P", help="serial device, e.g. /dev/ttyUSB0")
    rates = scan.add_mutually_exclusive_group()
    rates.add_argument("--baud", type=int, metavar="B", help=f"baud rate (default {DEFAULT_SCAN_BAUDRATE})")
    rates.add_argument("--all-bauds", action="store_true", help="try every Dynamixel baud rate (slow)")
    add_json_option(scan)
    scan.set_defaults(func=run_scan)

    setup = subparsers.add_parser(
        "setup-servo",
        help="give a new servo its id and baud rate",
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
    setup.set_defaults(func=run_setup_servo)


def run_scan(args: argparse.Namespace) -> int:
    """Print every servo found on the port, one line each."""
    from armd.errors import BusError
    from armd.hal.scan import ALL_BAUDRATES, scan_port

    rates = ALL_BAUDRATES if args.all_bauds else (args.baud or DEFAULT_SCAN_BAUDRATE,)
    try:
        entries = scan_port(args.port, rates)
    except BusError as exc:
        report_error(args, str(exc), BUS_FAILURE)
        return EXIT_FAILURE
    if args.json:
        print_json({"servos": [_entry_json(e) for e in entries]})
        return EXIT_OK
    if not entries:
        sys.stderr.write(f"armd: no servo answered on {args.port} at {', '.join(str(r) for r in rates)} baud\n")
        return EXIT_FAILURE
    print(f"{'id':>3}  {'model':<11} {'fw':>3} {'baud':>8}  torque {'position':>8} {'homing':>7} drive  hw error")
    for e in entries:
        model = e.model or f"#{e.model_number}"
        print(
            f"{e.id:>3}  {model:<11} {e.firmware:>3} {e.baudrate:>8}  {'on ' if e.torque else 'off':<6} "
            f"{e.position_ticks:>8} {e.homing_offset:>7} 0x{e.drive_mode:02X}   {_hardware_text(e.hardware_error)}"
        )
    return EXIT_OK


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
