"""Run a simulated bus in a process of its own and control it from the parent.

The SDK busy-polls its serial port, so a simulator in the same interpreter would fight it for
the GIL; the service's ``--sim`` mode and the benchmarks start the bus this way instead::

    with start_sim_bus(spec, wire_timing=True) as sim:
        port = PortHandler(sim.device)
        sim.inject(parse_fault_option("3:unplugged"))
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from types import TracebackType

import armd
from armd.sim.bus import BusOptions, SimBus
from armd.sim.clock import SimClock
from armd.sim.injection import ALL, ClearCommand, FaultCommand
from armd.sim.load import ArmLoad
from armd.sim.power_up import build_servos
from armd.sim.transport import PtyBus
from armd.spec import ArmSpec

START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0
HEALTH_CHECK_S = 0.5
"""How often the child checks that its serving thread is still alive."""
SIM_NICENESS = -10
"""The simulator's scheduling priority where the system allows it: ahead of the host's processes
(niceness 0), as a real servo's firmware never waits for its host's CPU."""


def raise_priority() -> bool:
    """Give this process niceness ``SIM_NICENESS`` if allowed (root or CAP_SYS_NICE); whether it did."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, min(SIM_NICENESS, os.getpriority(os.PRIO_PROCESS, 0)))
    except OSError:
        return False
    return True


def make_bus(spec: ArmSpec, *, faults: Iterable[FaultCommand] = (), time_scale: float = 1.0,
             stepped: bool = False, options: BusOptions | None = None,
             return_delay: int | None = None) -> SimBus:
    """A SimBus with ``spec``'s servos at power-up, the given faults already injected.

    ``return_delay`` (register units of 2 µs) overrides the factory Return Delay Time, for
    benchmarks that model a configured bus.
    """
    servos = build_servos(spec)
    if return_delay is not None:
        for servo in servos:
            servo.set("Return Delay Time", return_delay)
    bus_options = options or BusOptions(baudrate=spec.bus.baudrate)
    bus = SimBus(servos, clock=SimClock(scale=time_scale, stepped=stepped), options=bus_options)
    bus.load = ArmLoad(spec, servos)
    for command in faults:
        bus.inject(command)
    return bus


@dataclass(frozen=True)
class HandMove:
    """Turn a limp servo by hand to Present Position ``ticks`` (see ``SimServo.move_by_hand``)."""

    dxl_id: int
    ticks: int


Command = FaultCommand | ClearCommand | HandMove
"""What the parent can ask of the child."""


class SimBusProcess:
    """Handle on a simulated bus serving a pty from a child process."""

    def __init__(self, process: subprocess.Popen[bytes], connection: Connection,
                 device: str) -> None:
        self.process = process
        self.device = device
        self._connection = connection

    def inject(self, command: FaultCommand) -> None:
        """Switch a fault on in the running bus; returns once it is in effect."""
        self._request(command)

    def clear(self, target: int | str = ALL) -> None:
        """Remove injected faults of one servo or of all."""
        self._request(ClearCommand(target))

    def move_by_hand(self, dxl_id: int, ticks: int) -> None:
        """Turn limp servo ``dxl_id`` to Present Position ``ticks``; RuntimeError if torque is on."""
        self._request(HandMove(dxl_id, ticks))

    def stop(self) -> None:
        """Stop the bus and wait for the child to exit (killing it if it hangs)."""
        if self.process.poll() is None:
            with contextlib.suppress(OSError):
                self._connection.send(None)
            try:
                self.process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._connection.close()

    def __enter__(self) -> SimBusProcess:
        """The handle itself; ``stop`` runs on leaving the block."""
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Stop the bus."""
        self.stop()

    def _request(self, command: Command) -> None:
        """Send a command and raise the child's error, if any."""
        try:
            self._connection.send(command)
            error = self._connection.recv()
        except (EOFError, OSError):
            raise RuntimeError(
                f"the simulated bus process has exited (code {self.process.poll()})") from None
        if error is not None:
            kind, message = error
            raise (RuntimeError if kind == "state" else ValueError)(message)


def start_sim_bus(spec: ArmSpec, *, wire_timing: bool = False,
                  faults: Iterable[FaultCommand] = (), time_scale: float = 1.0,
                  options: BusOptions | None = None,
                  return_delay: int | None = None,
                  cpus: set[int] | None = None) -> SimBusProcess:
    """Start ``spec``'s simulated bus in a new process; returns once its pty is ready.

    ``cpus`` pins the child to those CPUs (benchmarks keep it off the busy-polling SDK's CPU).

    The child is a fresh interpreter (``python -m armd.sim.process``), so this works from any
    program, with or without an ``if __name__ == "__main__"`` guard.
    """
    parent, child = socket.socketpair()
    env = dict(os.environ)
    package_root = str(Path(armd.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
    with child:
        process = subprocess.Popen(
            [sys.executable, "-m", "armd.sim.process", str(child.fileno())],
            pass_fds=(child.fileno(),),
            env=env,
        )
    connection = Connection(parent.detach())
    connection.send((spec, wire_timing, tuple(faults), time_scale, options, return_delay, cpus))
    if not connection.poll(START_TIMEOUT_S):
        process.kill()
        process.wait()
        raise RuntimeError("the simulated bus process did not start")
    try:
        device = connection.recv()
    except EOFError:
        process.wait()
        raise RuntimeError(
            f"the simulated bus process died (exit code {process.returncode})") from None
    return SimBusProcess(process, connection, device)


def _serve_in_child(connection: Connection) -> None:
    """Child process body: serve the pty and obey commands until told to stop or orphaned."""
    spec, wire_timing, faults, time_scale, options, return_delay, cpus = connection.recv()
    if cpus:
        os.sched_setaffinity(0, cpus)
    raise_priority()
    bus = make_bus(spec, faults=faults, time_scale=time_scale, options=options,
                   return_delay=return_delay)
    with PtyBus(bus, wire_timing=wire_timing) as pty:
        connection.send(pty.device)
        while True:
            if not connection.poll(HEALTH_CHECK_S):
                if pty.error is not None:
                    raise SystemExit(f"armd simulated bus failed: {pty.error!r}")
                continue
            try:
                command = connection.recv()
            except EOFError:
                return
            if command is None:
                return
            connection.send(_run_command(bus, command))


def _run_command(bus: SimBus, command: Command) -> tuple[str, str] | None:
    """Apply a command; return (kind, message) of its error, or None."""
    try:
        with bus.lock:
            if isinstance(command, ClearCommand):
                bus.clear_faults(command.target)
            elif isinstance(command, HandMove):
                bus.servo(command.dxl_id).move_by_hand(command.ticks)
            else:
                bus.inject(command)
    except (KeyError, ValueError) as exc:
        return "value", str(exc.args[0] if exc.args else exc)
    except RuntimeError as exc:
        return "state", str(exc)
    return None


if __name__ == "__main__":
    # Run the module's importable copy: the parent pickles armd.sim.process classes, not __main__'s.
    from armd.sim import process

    process._serve_in_child(Connection(int(sys.argv[1])))
