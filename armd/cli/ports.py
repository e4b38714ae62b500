"""Finding the serial device of a servo adapter: the likely ports, and ``armd find-port``.

``find-port`` works as LeRobot users know it: unplug the adapter, plug it back in, and the device
that appeared is the adapter's. pyserial lists the devices (with their USB ids and serial numbers).
"""

from __future__ import annotations

import argparse
import glob
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

from armd.cli.common import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, add_json_option, add_verb, print_json, report_error

PORT_PATTERNS = ("/dev/ttyUSB*", "/dev/ttyACM*")
"""Where USB serial adapters appear: FTDI and CH340 as ttyUSB, the OpenRB-150 and OpenCR as ttyACM."""
REPLUG_WAIT_S = 10.0
"""How long find-port waits for the replugged adapter to appear (the kernel takes a moment) [s]."""
POLL_S = 0.1
NO_DEVICE = -32000


def candidate_ports() -> list[str]:
    """The devices matching PORT_PATTERNS, USB adapters first, each group sorted."""
    return [path for pattern in PORT_PATTERNS for path in sorted(glob.glob(pattern))]


@dataclass(frozen=True)
class SerialDevice:
    """A serial device as pyserial lists it."""

    device: str
    description: str
    serial_number: str | None
    vid: int | None
    pid: int | None

    def text(self) -> str:
        """The device with what identifies it: description, USB vendor:product, serial number."""
        details = [self.description] if self.description and self.description != "n/a" else []
        if self.vid is not None and self.pid is not None:
            details.append(f"USB {self.vid:04x}:{self.pid:04x}")
        if self.serial_number:
            details.append(f"serial {self.serial_number}")
        return f"{self.device} ({', '.join(details)})" if details else self.device


def list_devices() -> dict[str, SerialDevice]:
    """Every serial device the system has now, by device path."""
    from serial.tools.list_ports import comports

    return {
        port.device: SerialDevice(port.device, port.description, port.serial_number, port.vid, port.pid)
        for port in comports()
    }


def ask_on_stderr(prompt: str) -> str:
    """Show ``prompt`` on stderr (stdout is for the result) and read a line; EOFError when stdin has ended."""
    sys.stderr.write(prompt)
    sys.stderr.flush()
    line = sys.stdin.readline()
    if not line:
        sys.stderr.write("\n")
        raise EOFError
    return line


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the find-port verb."""
    find = add_verb(
        subparsers,
        "find-port",
        run_find_port,
        summary="find the serial device of an adapter (unplug it, replug it)",
        description="Find which serial device is the servo adapter (U2D2, OpenRB-150, ...): unplug it when "
        "asked, plug it back in, and the device that appeared is printed.",
    )
    add_json_option(find)


def run_find_port(
    args: argparse.Namespace,
    *,
    ask: Callable[[str], str] = ask_on_stderr,
    devices: Callable[[], dict[str, SerialDevice]] = list_devices,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Ask for the adapter to be unplugged and replugged; print the device that appeared."""
    try:
        ask("Unplug the servo adapter (U2D2, OpenRB-150, ...) from USB, then press Enter: ")
        before = devices()
        ask("Plug it back in, then press Enter: ")
    except EOFError:
        report_error(args, "find-port asks you to unplug and replug the adapter: run it in a terminal", NO_DEVICE)
        return EXIT_USAGE
    deadline = clock() + REPLUG_WAIT_S
    appeared = [device for path, device in devices().items() if path not in before]
    while not appeared and clock() < deadline:
        time.sleep(POLL_S)
        appeared = [device for path, device in devices().items() if path not in before]
    if not appeared:
        report_error(args, f"no new serial device appeared within {REPLUG_WAIT_S:g} s of plugging it in: "
                     "is the cable a data cable, and the adapter powered?", NO_DEVICE)
        return EXIT_FAILURE
    found = sorted(appeared, key=lambda d: d.device)
    if args.json:
        print_json({"ports": [asdict(d) for d in found]})
        return EXIT_OK
    for device in found:
        print(f"the adapter is {device.text()}")
    sys.stderr.write(f"armd: use it with `armd scan --port {found[0].device}`, or as bus.port in the config "
                     "(with the udev rule in systemd/, also /dev/ttyDXL-SERIAL)\n")
    return EXIT_OK
