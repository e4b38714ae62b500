"""An in-memory ServoBus for controller logic tests: servos reach their goals at once unless told otherwise.

It records every call, clamps goals to the joint limits as the real bus does, and injects faults:
silent servos, hardware error bits, temperature, voltage, a stuck joint, a failing read.
"""

from __future__ import annotations

import numpy as np

from armd.errors import BusError
from armd.hal.interface import BusState, ConfigureReport, ServoReading
from armd.spec import ArmSpec

NOMINAL_TEMPERATURE = 35.0  # [°C]
NOMINAL_VOLTAGE = 12.0  # [V]; inside XM430 and XL430 rated ranges


class FakeClock:
    """A clock tests advance by hand."""

    def __init__(self, start: float = 100.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


class FakeBus:
    """Servos that follow their goals exactly, with switches for every fault the controller checks."""

    def __init__(self, spec: ArmSpec, positions: np.ndarray | None = None, *, torque: bool = False) -> None:
        self.spec = spec
        self.positions = np.array(spec.rest if positions is None else positions, dtype=float)
        self.gripper_angle = 0.0 if spec.gripper is not None else None
        self.gripper_block: float | None = None  # closing stops here (an object between the fingers)
        self.torque_on = torque
        self.writes: list[np.ndarray] = []
        self.gripper_writes: list[float] = []
        self.calls: list[tuple] = []
        self.traffic: list[str] = []  # "read" and "write" (of joint goals), in order: what each cycle did first
        self.silent: set[int] = set()
        self.hardware_error: dict[int, int] = {}
        self.temperature: dict[int, float] = {}
        self.voltage: dict[int, float] = {}
        self.stuck: set[int] = set()  # joint indices that no longer follow their goal
        self.limp: set[int] = set()  # joint indices torqued off by relax() (moved by hand: set positions)
        self.read_fails = False
        self.closed = False

    def _servos(self) -> list[tuple[int, str, int | None]]:
        """(servo id, joint name, joint index or None for the gripper) of every servo."""
        servos = [(s.id, j.name, i) for i, j in enumerate(self.spec.joints) for s in j.servos]
        if self.spec.gripper is not None:
            servos.append((self.spec.gripper.servo.id, "gripper", None))
        return servos

    def open(self) -> None:
        self.calls.append(("open",))

    def close(self) -> None:
        self.closed = True
        self.calls.append(("close",))

    def read_state(self) -> BusState:
        self.traffic.append("read")
        if self.read_fails:
            raise BusError("port: read timed out")
        readings = []
        positions = self.positions.copy()
        for servo_id, joint, index in self._servos():
            if servo_id in self.silent:
                silence = f"servo {servo_id} did not answer while reading (timed out)"
                readings.append(ServoReading(servo_id, joint, ok=False, error=silence, silent=True))
                if index is not None and self.spec.joints[index].servos[0].id == servo_id:
                    positions[index] = np.nan
                continue
            position = self.gripper_angle if index is None else self.positions[index]
            readings.append(
                ServoReading(
                    servo_id,
                    joint,
                    ok=True,
                    position=position,
                    velocity=0.0,
                    temperature=self.temperature.get(servo_id, NOMINAL_TEMPERATURE),
                    voltage=self.voltage.get(servo_id, NOMINAL_VOLTAGE),
                    hardware_error=self.hardware_error.get(servo_id, 0),
                    torque=self.torque_on and index not in self.limp,
                )
            )
        gripper = None
        if self.spec.gripper is not None and self.spec.gripper.servo.id not in self.silent:
            gripper = self.gripper_angle
        return BusState(positions, np.zeros_like(positions), tuple(readings), gripper)

    def write_positions(self, q: np.ndarray) -> np.ndarray:
        assert self.torque_on, "a goal was written with torque off"
        sent = np.clip(q, self.spec.lower, self.spec.upper)
        self.traffic.append("write")
        self.writes.append(sent.copy())
        for i in range(len(sent)):
            if i not in self.stuck and i not in self.limp:
                self.positions[i] = sent[i]
        return sent

    def write_gripper(self, angle: float) -> float:
        self.gripper_writes.append(angle)
        gripper = self.spec.gripper
        closing = (angle - self.gripper_angle) * (gripper.closed_angle - gripper.open_angle) > 0
        if self.gripper_block is not None and closing:
            low, high = sorted((self.gripper_angle, angle))
            angle = min(max(self.gripper_block, low), high)
        self.gripper_angle = angle
        return self.gripper_writes[-1]

    def torque(self, on: bool, ids: list[int] | None = None) -> None:
        self.calls.append(("torque", on) if ids is None else ("torque", on, tuple(ids)))
        if ids is None:
            self.torque_on = on
            self.limp.clear()
        else:
            self.limp.difference_update(i for i, joint in enumerate(self.spec.joints) if joint.servos[0].id in ids)

    def relax(self, joints: list[int]) -> None:
        self.calls.append(("relax", tuple(joints)))
        self.limp.update(joints)

    def reboot(self, ids: list[int]) -> None:
        self.calls.append(("reboot", tuple(ids)))
        for servo_id in ids:
            self.hardware_error.pop(servo_id, None)

    def configure(self, ids: list[int] | None = None) -> ConfigureReport:
        self.calls.append(("configure",) if ids is None else ("configure", tuple(ids)))
        return ConfigureReport()

    def scan(self) -> list:
        return []
