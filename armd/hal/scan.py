"""Finding servos on a port (``armd scan``): every id that answers, at one or several baud rates.

For each servo found: model, firmware, torque, present position, and the calibration another
tool may have left in it (Homing Offset, Drive Mode), so an arm set up elsewhere is not
silently broken. Nothing is written.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from dynamixel_sdk import PortHandler

from armd.dynamixel.blocks import CONFIG_FIRST, CONFIG_LAST, block_span, register_value
from armd.dynamixel.control_table import BAUD_RATES, model_name, table_for
from armd.hal.bus_errors import BusFault
from armd.hal.interface import ScanEntry
from armd.hal.sdk import SdkLink, Timing


def scan_link(link: SdkLink) -> list[ScanEntry]:
    """ScanEntry for every servo that answers a broadcast ping on ``link`` at its current baud rate."""
    entries = []
    for dxl_id, (number, firmware) in sorted(link.broadcast_ping().items()):
        try:
            name = model_name(number)
        except KeyError:
            entries.append(ScanEntry(dxl_id, number, None, firmware, link.baudrate, False, 0, 0, 0, 0))
            continue
        table = table_for(name)
        address, size = block_span(table, CONFIG_FIRST, CONFIG_LAST)
        try:
            block = link.read(dxl_id, address, size, "reading its configuration").data
            present = table["Present Position"]
            ticks = present.decode(link.read(dxl_id, present.address, present.size, "reading its position").data)
        except BusFault as fault:
            entries.append(ScanEntry(dxl_id, number, name, firmware, link.baudrate, False, 0, 0, 0, 0,
                                     {"error": str(fault)}))
            continue
        entries.append(
            ScanEntry(
                id=dxl_id,
                model_number=number,
                model=name,
                firmware=firmware,
                baudrate=link.baudrate,
                torque=bool(register_value(table, "Torque Enable", block, address)),
                position_ticks=ticks,
                homing_offset=register_value(table, "Homing Offset", block, address),
                drive_mode=register_value(table, "Drive Mode", block, address),
                hardware_error=register_value(table, "Hardware Error Status", block, address),
                extra={
                    "operating_mode": register_value(table, "Operating Mode", block, address),
                    "secondary_id": register_value(table, "Secondary ID", block, address),
                    "return_delay": register_value(table, "Return Delay Time", block, address),
                },
            )
        )
    return entries


def scan_port(
    port: str,
    baudrates: Iterable[int],
    timing: Timing | None = None,
    on_rate: Callable[[int, list[ScanEntry]], None] | None = None,
) -> list[ScanEntry]:
    """Scan ``port`` at each of ``baudrates`` (armd scan); the port is opened exclusively and released.

    ``on_rate(rate, found so far)`` is called after each rate (for a progress display).
    """
    rates = tuple(baudrates)
    link = SdkLink(port, rates[0], timing)
    entries: list[ScanEntry] = []
    try:
        for rate in rates:
            link.set_baudrate(rate)
            entries += scan_link(link)
            if on_rate is not None:
                on_rate(rate, entries)
    finally:
        link.close()
    return entries


ALL_BAUDRATES = tuple(rate for rate in BAUD_RATES.values() if PortHandler("").getCFlagBaud(rate) > 0)
"""The Dynamixel X baud rates the SDK can open (``armd scan --all-bauds``; it refuses 4.5 Mbps)."""
