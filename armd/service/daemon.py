"""``armd serve``: config → socket claim → bus → controller → server; sd_notify; signals; the exit policy.

The socket path is claimed (its lock) before the bus is opened, so a second ``armd serve`` on the
same socket is refused before it can disturb the servos; the socket itself appears only once the
service is ready, so a client never connects to one still starting, and a failed start leaves none.
SIGTERM or SIGINT: ``STOPPING=1``, stop accepting clients, then ``Controller.close(exit_policy)``
stops motion and holds or parks within the stop timeout; exit 0. Logs go to stderr (journald under
systemd), one line per event.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import logging
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from armd.arm import Arm, load_arm
from armd.errors import ArmdError, ConfigError
from armd.hal.interface import ServoBus
from armd.rpc.api import Methods
from armd.rpc.server import Server, ServerThread, SocketClaim, SocketInUseError
from armd.rpc.socket_paths import SocketPathError, service_socket
from armd.rpc.websocket import WebAddressError, WebPlan, WebServer, plan_web
from armd.service.exit_codes import EXIT_FAILURE, EXIT_OK, EXIT_USAGE
from armd.service.leader import LeaderBuses
from armd.service.systemd import Notifier, WatchdogPinger, watchdog_interval

if TYPE_CHECKING:  # imported when the service starts (SciPy comes with it)
    from armd.control.controller import Controller

log = logging.getLogger("armd")

LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"
REPLY_GRACE_S = 1.0  # on shutdown, how long interrupted waits get to receive their reply
# How long a thread may hold the GIL while another wants it (Python's default is 5 ms). The control
# loop gives the GIL up at every bus read and write and needs it back at once: a busy event loop
# delays each cycle, and so a stop, by one switch per syscall. Under a client sending 64-entry
# batches back to back, the loop's bus reads took 14-73 ms at 0.5 ms and 4-8 ms at 0.1 ms
# (bench/service_bench.py --stop, README).
SWITCH_INTERVAL_S = 0.0001


def configure_logging(level: int = logging.INFO) -> None:
    """One line per event on stderr; journald adds the time stamps."""
    logging.basicConfig(stream=sys.stderr, level=level, format=LOG_FORMAT, force=True)


def import_controller() -> None:
    """Import the controller (and SciPy under it): the service's slowest import."""
    importlib.import_module("armd.control.controller")


@contextlib.contextmanager
def open_bus(
    arm: Arm, *, sim: bool, port: str | None, meanwhile: Callable[[], None] = import_controller,
    sim_fast: bool = False,
) -> Iterator[ServoBus]:
    """The opened ServoBus: on ``port`` (or the config's), or on a simulated bus in its own process.

    The simulated bus takes the wire's time (bytes at the baud rate, Return Delay Time), so loop
    rates and timeouts that work on it work on a real bus; ``sim_fast`` answers at once instead.

    ``meanwhile`` runs while the simulated bus's process starts (it only waits), and always before the
    bus is opened: the SDK's reads are timing-sensitive, so nothing may compete with them for the GIL.
    """
    from armd.hal.dynamixel import DynamixelBus

    with contextlib.ExitStack() as stack:
        if sim:
            from armd.sim.process import start_sim_bus

            with ThreadPoolExecutor(1, thread_name_prefix="armd-sim-start") as pool:
                starting = pool.submit(start_sim_bus, arm.spec, wire_timing=not sim_fast)
                try:
                    meanwhile()
                finally:
                    simulated = stack.enter_context(starting.result())
            port = simulated.device
            log.info("simulated bus for %s on %s", arm.spec.name, port)
        else:
            meanwhile()
        bus = DynamixelBus(arm.spec, port=port)
        bus.open()
        for warning in bus.warnings:
            log.warning("%s", warning)
        yield bus


def start_controller(arm: Arm, bus: ServoBus) -> Controller:
    """The controller on an opened bus, its loop started (it never moves on start); the GIL switches
    often enough for the loop thread to keep its period whatever the event loop is doing."""
    from armd.control.controller import Controller

    sys.setswitchinterval(SWITCH_INTERVAL_S)
    controller = Controller(arm, bus, arm.spec.controller)
    controller.start()
    return controller


def serve(
    *, config: str | None, sim: bool, port: str | None, socket: str | None, sim_fast: bool = False,
    http: str | None = None,
) -> int:
    """Run the service until SIGTERM/SIGINT; returns the exit code."""
    configure_logging()
    notifier = Notifier()
    try:
        arm = load_arm(config)
        path = service_socket(socket, arm.spec.service.socket)
        web = plan_web(http, arm.spec.service.http)
    except (ConfigError, SocketPathError, WebAddressError) as exc:
        log.error("%s", exc)
        return EXIT_USAGE
    try:
        claim = SocketClaim(path)
    except (SocketInUseError, OSError) as exc:
        log.error("cannot serve on %s: %s", path, exc)
        return EXIT_FAILURE
    try:
        with open_bus(arm, sim=sim or sim_fast, port=port, sim_fast=sim_fast) as bus:
            controller = start_controller(arm, bus)
            interval = watchdog_interval()
            if interval is not None and notifier.enabled:
                controller.add_tick_listener(WatchdogPinger(notifier, interval))
                log.info("systemd watchdog: pinging every %.2f s from the control loop", interval)
            return asyncio.run(_run(arm, controller, claim, notifier, web))
    except (ArmdError, OSError, RuntimeError, ValueError) as exc:
        log.error("cannot start: %s", exc)
        return EXIT_FAILURE
    finally:
        claim.release()  # whatever ended it: no socket or lock file is left behind
        notifier.close()


async def _run(arm: Arm, controller: Controller, claim: SocketClaim, notifier: Notifier, web: WebPlan | None) -> int:
    """Serve until a stop signal, then shut down in order."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    methods = Methods(controller, LeaderBuses())
    server = Server(methods, claim.path)
    policy = arm.spec.service.exit_policy
    web_server = WebServer(server, web) if web is not None else None
    try:
        await server.start(claim)
        if web_server is not None:
            await web_server.start()
        status = f"serving {arm.spec.name} ({arm.dof} joints) on {claim.path}"
        notifier.ready(status)
        log.info("%s", status)
        await stop.wait()
        notifier.stopping(f"stopping: {policy}")
        log.info("stopping: stop motion, then %s", policy)
        controller.stop()
        await server.finish_pending(REPLY_GRACE_S)
    finally:
        if web_server is not None:
            await web_server.close()
        await server.close()
        await loop.run_in_executor(None, lambda: controller.close(policy, arm.spec.service.stop_timeout))
        methods.close()
    log.info("stopped")
    return EXIT_OK


@contextlib.contextmanager
def local_sim_service(config: str | None, *, sim_fast: bool = False) -> Iterator[Path]:
    """A private service on a simulated bus, in this process, on a socket in a fresh temporary directory.

    What ``armd reach --sim`` runs: it never touches a running service or its socket.
    """
    configure_logging(logging.WARNING)
    arm = load_arm(config)
    with (tempfile.TemporaryDirectory(prefix="armd-sim-") as directory,
          open_bus(arm, sim=True, port=None, sim_fast=sim_fast) as bus):
        controller = start_controller(arm, bus)
        methods = Methods(controller, LeaderBuses())
        path = Path(directory) / "armd.sock"
        try:
            with ServerThread(methods, path):
                yield path
        finally:
            controller.close("hold", arm.spec.service.stop_timeout)
            methods.close()
