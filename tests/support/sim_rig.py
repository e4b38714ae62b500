"""Shared set-up for the simulator tests: arm specs, a stepped bus on a pty, an SDK port on it."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from dynamixel_sdk import PacketHandler, PortHandler

from armd.dynamixel.control_table import table_for
from armd.sim.bus import BusOptions, SimBus
from armd.sim.clock import SimClock
from armd.sim.servo import SimServo
from armd.sim.transport import PtyBus
from armd.spec import ArmSpec, BusSpec, GripperSpec, JointSpec, Limits, Origin, ServoSpec

PATIENCE_MS = 400.0
"""Added to every SDK packet timeout in tests: ten times the SDK's own ~36 ms, so that a simulator
thread or process starved by a busy machine is not taken for a silent servo."""
BAUD = 1_000_000
BAUD_REGISTER_1M = 3
SIX_IDS = (1, 2, 3, 4, 5, 6)
XM = table_for("XM430-W350")
"""The control table of the rigs' default servo, and below the addresses the bus tests use most."""
GOAL = XM["Goal Position"].address
PRESENT = XM["Present Position"].address
TORQUE = XM["Torque Enable"].address


class PatientPortHandler(PortHandler):
    """The SDK's PortHandler with ``PATIENCE_MS`` more time for every reply (tests on a busy machine)."""

    def setPacketTimeout(self, packet_length: int) -> None:
        """The SDK's timeout for ``packet_length`` reply bytes, plus the test's patience."""
        super().setPacketTimeout(packet_length)
        self.packet_timeout += PATIENCE_MS


@dataclass
class Rig:
    """A running simulated bus and an SDK port opened on it."""

    bus: SimBus
    pty: PtyBus
    port: PortHandler
    ph: PacketHandler

    def servo(self, dxl_id: int) -> SimServo:
        """The simulated servo with ID ``dxl_id``."""
        return self.bus.servo(dxl_id)


def six_servos(model: str = "XM430-W350") -> list[SimServo]:
    """Six servos with IDs 1-6 at 1 Mbps, otherwise at factory defaults."""
    servos = [SimServo(model, i) for i in SIX_IDS]
    for servo in servos:
        servo.set("Baud Rate", BAUD_REGISTER_1M)
    return servos


@contextmanager
def rig(servos: list[SimServo] | None = None, *, options: BusOptions | None = None,
        wire_timing: bool = False) -> Iterator[Rig]:
    """A stepped-clock bus serving ``servos`` (default: six XM430) and an SDK port open at the bus's baud rate."""
    bus = SimBus(servos if servos is not None else six_servos(), clock=SimClock(stepped=True),
                 options=options or BusOptions(baudrate=BAUD))
    with PtyBus(bus, wire_timing=wire_timing) as pty:
        port = PatientPortHandler(pty.device)
        assert port.openPort()
        assert port.setBaudRate(bus.options.baudrate)
        try:
            yield Rig(bus, pty, port, PacketHandler(2.0))
        finally:
            port.closePort()
        assert pty.error is None


def servo_spec(dxl_id: int, model: str = "XM430-W350", **kw: object) -> ServoSpec:
    """A ServoSpec with the given id and model."""
    return ServoSpec(id=dxl_id, model=model, **kw)  # type: ignore[arg-type]


def joint(name: str, *servos: ServoSpec) -> JointSpec:
    """A revolute z joint with ±2 rad limits driven by ``servos``."""
    return JointSpec(name, "revolute", Origin(), (0.0, 0.0, 1.0),
                     Limits(-2.0, 2.0, 2.0, 4.0), tuple(servos))


def widowx_like_spec() -> ArmSpec:
    """Four joints; the shoulder has a reversed shadow (id 3 follows 2); a gripper on id 5."""
    return ArmSpec(
        name="test-arm",
        joints=(
            joint("waist", servo_spec(1)),
            joint("shoulder", servo_spec(2), servo_spec(3, direction=-1, follows=2)),
            joint("elbow", servo_spec(4, "XL430-W250", offset=0.1)),
            joint("wrist", servo_spec(6, "XL330-M288")),
        ),
        rest=(0.0, -0.5, 1.0, 0.25),
        gripper=GripperSpec(servo_spec(5, "XL330-M288"), open_angle=0.5, closed_angle=-0.5,
                            open_width=0.03, closed_width=0.0),
        bus=BusSpec(port="/dev/null", baudrate=BAUD),
    )


def six_joint_spec(baudrate: int = BAUD) -> ArmSpec:
    """Six XM430 joints on IDs 1-6, rest pose all zero."""
    return ArmSpec(
        name="six",
        joints=tuple(joint(f"j{i}", servo_spec(i)) for i in SIX_IDS),
        rest=(0.0,) * 6,
        bus=BusSpec(port="/dev/null", baudrate=baudrate),
    )
