"""Test fixture: an arm's simulated bus on a pty, served by a thread, with an open DynamixelBus on it.

Usage (any test module)::

    from tests.support.sim_arm import sim_arm

    with sim_arm(spec) as arm:            # DynamixelBus opened, servos as at power-up
        state = arm.bus.read_state()      # the HAL, through the real SDK
        arm.servo(3).move_by_hand(3000)   # the simulated servo itself
        arm.inject("3:unplugged")         # faults, as `armd sim-bus --fault` spells them
        arm.advance(0.5)                  # step simulated time (the clock is stepped by default)

The clock is stepped by default, so physics only moves when a test calls ``advance``: servo
positions are then the same on every run, whatever the machine's speed. ``stepped=False``
runs the servos in real time, optionally sped up (``time_scale``), for code that runs its own
loop (a controller) and so cannot step the clock itself.

The fixture's timeouts (``TEST_TIMING``) are longer than the HAL's defaults, so that a busy test
machine is not mistaken for a missing servo; each injected communication fault costs ~50 ms
per attempt.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from armd.hal.dynamixel import DynamixelBus
from armd.hal.sdk import Timing
from armd.sim.bus import BusOptions, SimBus
from armd.sim.clock import SimClock
from armd.sim.injection import ALL, parse_fault_option
from armd.sim.load import ArmLoad
from armd.sim.power_up import build_servos
from armd.sim.servo import SimServo
from armd.sim.transport import PtyBus
from armd.spec import ArmSpec

TEST_TIMING = Timing(margin_s=0.05, retries=1, quiet_s=0.002)
"""Timeouts for tests: generous enough for a loaded machine, short enough that faults are cheap."""


@dataclass
class SimArm:
    """A running simulated arm: ``bus`` (the HAL under test), ``sim`` (the simulated bus), ``pty``."""

    bus: DynamixelBus
    sim: SimBus
    pty: PtyBus

    @property
    def device(self) -> str:
        """The pty path the HAL talks to."""
        return self.pty.device

    def servo(self, dxl_id: int) -> SimServo:
        """The simulated servo with ID ``dxl_id``."""
        return self.sim.servo(dxl_id)

    def advance(self, seconds: float) -> None:
        """Step simulated time (stepped clock only), after the sim has handled every packet sent so far.

        Sync writes get no reply, so the serving thread may not have seen one yet; a ping through
        the HAL's own link is the barrier (replies come back in order), to a servo without
        injected faults (none if every servo has one: then there is nothing to wait for).
        """
        self._barrier()
        self.sim.advance(seconds)

    def _barrier(self) -> None:
        """Return once the sim has handled every packet the HAL sent: ping a servo free of faults."""
        if not self.bus.link.is_open:
            return
        for plan in self.bus.plans:
            if not self.servo(plan.id).faults.any:
                self.bus.link.ping(plan.id)
                return

    def inject(self, fault: str) -> None:
        """Inject a fault written as on the command line: ``3:unplugged``, ``2:drop=0.5``, ``all:corrupt``."""
        self.sim.inject(parse_fault_option(fault))

    def clear(self, target: int | str = ALL) -> None:
        """Remove injected faults of one servo or of all (latched hardware errors stay)."""
        self.sim.clear_faults(target)


@contextmanager
def sim_arm(
    spec: ArmSpec,
    *,
    stepped: bool = True,
    time_scale: float = 1.0,
    open_bus: bool = True,
    timing: Timing = TEST_TIMING,
    options: BusOptions | None = None,
    wire_timing: bool = False,
    hal_spec: ArmSpec | None = None,
    load: bool = False,
    **servo_options: object,
) -> Iterator[SimArm]:
    """Serve ``spec``'s servos (as at power-up) on a pty and yield a SimArm whose bus is open.

    ``stepped`` (default) freezes simulated time between ``advance`` calls; with
    ``stepped=False`` the servos move in real time, multiplied by ``time_scale`` (a controller
    test running its own loop can use ``time_scale=5`` to finish moves five times sooner).

    ``open_bus=False`` leaves the DynamixelBus closed (to test open() itself); ``options`` are
    the simulated bus's (baud rate, fast-read gap, ...); ``servo_options`` go to every SimServo
    (e.g. ``goal_limit_policy="clamp"``). ``hal_spec`` gives the HAL another config than the
    one the servos were built from (a missing or mismatched servo). ``load`` turns on the load
    model (gravity on the links, the gripper's object: ``arm.sim.load``).
    """
    servos = build_servos(spec, **servo_options)
    clock = SimClock(scale=time_scale, stepped=stepped)
    sim = SimBus(servos, clock=clock, options=options or BusOptions(baudrate=spec.bus.baudrate))
    if load:
        sim.load = ArmLoad(spec, servos)
    with PtyBus(sim, wire_timing=wire_timing) as pty:
        bus = DynamixelBus(hal_spec or spec, pty.device, spec.bus.baudrate, timing=timing)
        if open_bus:
            bus.open()
        try:
            yield SimArm(bus, sim, pty)
        finally:
            bus.close()
        if pty.error is not None:
            raise pty.error
