"""Setting up a new servo (``armd setup-servo``): give it its id and baud rate, one servo at a time.

Every new X-series servo is id 1 at 57600 baud, so servos are set up alone on the bus, or at
least one at a time. Two servos must never end up sharing an id (their replies would collide on
every read), so a lost packet is never taken for a free id: the new id is probed with several
pings and a broadcast ping, any answer or garbled reply refuses it, and after the write the
servo must answer cleanly at its new id and no longer at its old one.
"""

from __future__ import annotations

from dataclasses import dataclass

from armd.dynamixel.control_table import baud_register_value, model_name, table_for
from armd.errors import BusError
from armd.hal.bus_errors import BusFault, ServoTimeout
from armd.hal.sdk import SdkLink, Timing

FACTORY_ID = 1
FACTORY_BAUDRATE = 57_600
FREE_ID_PINGS = 10  # pings that must all time out before an id counts as free (a lost reply is not "free")


@dataclass(frozen=True)
class SetupResult:
    """What setup-servo did: the servo's model and its id and baud rate before and after."""

    model: str
    old_id: int
    new_id: int
    old_baudrate: int
    new_baudrate: int


def setup_servo(
    port: str,
    servo_id: int = FACTORY_ID,
    *,
    new_id: int | None = None,
    new_baudrate: int | None = None,
    baudrate: int = FACTORY_BAUDRATE,
    timing: Timing | None = None,
) -> SetupResult:
    """Find servo ``servo_id`` at ``baudrate`` on ``port``, then set its id and/or baud rate.

    Refused (BusError, nothing written) when the servo does not answer, its torque is on
    (EEPROM is locked and turning torque off could drop an arm), or ``new_id`` already answers.
    """
    link = SdkLink(port, baudrate, timing)
    link.open()
    try:
        return _setup(link, servo_id, new_id, new_baudrate, baudrate)
    finally:
        link.close()


def _setup(link: SdkLink, servo_id: int, new_id: int | None, new_baudrate: int | None, baudrate: int) -> SetupResult:
    """``setup_servo`` on an open link."""
    try:
        number = link.ping(servo_id)
    except BusFault as exc:
        raise BusError(
            f"no servo with id {servo_id} answers at {baudrate} baud on {link.port_name} ({exc}); "
            f"try `armd scan --port {link.port_name} --all-bauds`"
        ) from exc
    model = model_name(number)
    table = table_for(model)
    torque = table["Torque Enable"]
    if torque.decode(link.read(servo_id, torque.address, torque.size, "reading Torque Enable").data):
        raise BusError(f"servo {servo_id} has torque on; turn it off first (its id and baud rate are locked)")
    target_id = servo_id if new_id is None else new_id
    if new_id is not None and new_id != servo_id:
        if not 0 <= new_id <= table["ID"].maximum:
            raise BusError(f"id {new_id} is not valid: choose 0..{table['ID'].maximum}")
        _refuse_if_answering(link, new_id)
        reg = table["ID"]
        link.write(servo_id, reg.address, reg.encode(new_id), f"writing ID = {new_id}")
    final_baud = baudrate if new_baudrate is None else new_baudrate
    if final_baud != baudrate:
        value = baud_register_value(final_baud)
        reg = table["Baud Rate"]
        if not reg.accepts(value):
            raise BusError(f"{model} does not support {final_baud} baud")
        link.write(target_id, reg.address, reg.encode(value), f"writing Baud Rate = {value} ({final_baud} baud)")
        link.set_baudrate(final_baud)
    _verify_moved(link, servo_id, target_id, final_baud)
    return SetupResult(model, servo_id, target_id, baudrate, final_baud)


def _refuse_if_answering(link: SdkLink, dxl_id: int) -> None:
    """BusError unless ``dxl_id`` is certainly free: every one of several pings times out and no broadcast lists it."""
    for _ in range(FREE_ID_PINGS):
        try:
            number = link.ping(dxl_id, retries=0)
        except ServoTimeout:
            continue
        except BusFault as exc:
            raise BusError(f"id {dxl_id}: a garbled reply came back ({exc}); refusing, since it may be taken") from exc
        raise BusError(f"id {dxl_id} is already taken on the bus (a model {number} answers there); choose another id")
    if dxl_id in link.broadcast_ping():
        raise BusError(f"id {dxl_id} is already taken on the bus (it answers a broadcast ping); choose another id")


def _verify_moved(link: SdkLink, old_id: int, new_id: int, baudrate: int) -> None:
    """BusError unless the servo answers cleanly at ``new_id`` and a broadcast no longer lists ``old_id``."""
    try:
        link.ping(new_id)
    except BusFault as exc:
        raise BusError(f"servo {new_id} does not answer cleanly at {baudrate} baud after the change ({exc})") from exc
    if new_id != old_id:
        found = link.broadcast_ping()
        if old_id in found or new_id not in found:
            raise BusError(
                f"after the change a broadcast ping finds ids {sorted(found)}: expected {new_id} and not {old_id}; "
                f"check the bus with `armd scan --port {link.port_name}`"
            )

