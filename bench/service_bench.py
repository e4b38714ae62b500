"""Benchmark of the service on the simulated bus: socket and WebSocket round trips, `armd state` process time,
state-notification throughput with many subscribers (and the loop rate meanwhile), resident memory.

    python bench/service_bench.py                   # memory run of 60 s
    python bench/service_bench.py --memory-s 600    # the 10-minute run

    python bench/service_bench.py --stop            # only: stop latency under floods
    python bench/service_bench.py --silent          # only: memory with 150 clients that never read

Targets: round trip p99 <= 5 ms (WebSocket: <= 10 ms); stop to the first braking setpoint p99 <= 15 ms
under every flood; `armd state` <= 150 ms; loop rate unaffected by 100 subscribers, loop jitter by
10 web clients at 30 Hz; resident memory <= 120 MB and flat over the run, bounded while 150 clients
pipeline requests and never read, and given back after. Prints a table; asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import selectors
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from websockets.sync.client import ClientConnection, connect  # noqa: E402

from armd.client import ArmClient, ServiceUnavailable  # noqa: E402
from armd.errors import FaultLatchedError  # noqa: E402

ROUND_TRIPS = 2000
STATE_PROCESS_RUNS = 20
SUBSCRIBER_RATE_HZ = 50.0
THROUGHPUT_WINDOW_S = 5.0
MEMORY_SAMPLE_S = 10.0
MOVE_EVERY_S = 3.0
START_TIMEOUT_S = 60.0
KIB = 1024
WEB_CLIENTS = 10
WEB_RATE_HZ = 30.0
WEB_LOAD_S = 5.0
PAGE_LINE = re.compile(rb"serving the web page on http://(\S+)/")


@contextlib.contextmanager
def service(config: str) -> Iterator[tuple[subprocess.Popen[bytes], str, str]]:
    """`armd serve --sim --http` in a subprocess, on a fresh socket and port; yields (process, socket path,
    WebSocket URL) once both answer."""
    with tempfile.TemporaryDirectory(prefix="armd-bench-", dir="/tmp") as directory:
        path = os.path.join(directory, "armd.sock")
        log_path = Path(directory) / "serve.log"
        with log_path.open("wb") as log:
            process = subprocess.Popen(
                [sys.executable, "-m", "armd", "serve", "--sim", "--config", config, "--socket", path,
                 "--http", "127.0.0.1:0"],
                cwd=REPO, stderr=log, env={**os.environ, "PYTHONPATH": str(REPO)},
            )  # fmt: skip
        try:
            deadline = time.monotonic() + START_TIMEOUT_S
            while True:
                try:
                    ArmClient(path).close()
                    page = PAGE_LINE.search(log_path.read_bytes())
                    if page:
                        break
                except ServiceUnavailable:
                    pass
                if process.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("the service did not start")
                time.sleep(0.05)
            yield process, path, f"ws://{page.group(1).decode()}/rpc"
        finally:
            process.terminate()
            process.wait(START_TIMEOUT_S)


def percentile(values: list[float], fraction: float) -> float:
    """The value at a fraction of the sorted values."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


def round_trip(path: str) -> tuple[float, float]:
    """p50 and p99 [ms] of `state` through the socket."""
    times = []
    with ArmClient(path) as client:
        for _ in range(ROUND_TRIPS):
            start = time.perf_counter()
            client.state()
            times.append((time.perf_counter() - start) * 1e3)
    return percentile(times, 0.5), percentile(times, 0.99)


def web_round_trip(url: str) -> tuple[float, float]:
    """p50 and p99 [ms] of `state` through the WebSocket."""
    times = []
    request = json.dumps({"jsonrpc": "2.0", "id": 1, "method": "state"})
    with connect(url) as ws:
        for _ in range(ROUND_TRIPS):
            start = time.perf_counter()
            ws.send(request)
            ws.recv()
            times.append((time.perf_counter() - start) * 1e3)
    return percentile(times, 0.5), percentile(times, 0.99)


def web_load(path: str, url: str) -> tuple[float, float, float]:
    """(notifications/s received, loop jitter [ms] before, during) with WEB_CLIENTS WebSocket subscribers,
    each reading as a page does."""
    with ArmClient(path) as client:
        jitter_before = client.state()["loop_jitter_ms"]
    received = [0] * WEB_CLIENTS
    done = threading.Event()

    def drain(index: int, ws: ClientConnection) -> None:
        """Read notifications until told to stop."""
        while not done.is_set():
            with contextlib.suppress(TimeoutError):
                ws.recv(timeout=0.5)
                received[index] += 1

    with contextlib.ExitStack() as stack:
        clients = [stack.enter_context(connect(url)) for _ in range(WEB_CLIENTS)]
        for ws in clients:
            ws.send(json.dumps({"jsonrpc": "2.0", "id": 1, "method": "subscribe", "params": {"rate_hz": WEB_RATE_HZ}}))
        threads = [threading.Thread(target=drain, args=(i, ws)) for i, ws in enumerate(clients)]
        for thread in threads:
            thread.start()
        time.sleep(WEB_LOAD_S)  # a benchmark's measuring window, not a test's wait
        with ArmClient(path) as client:
            jitter_during = client.state()["loop_jitter_ms"]
        done.set()
        for thread in threads:
            thread.join()
    return sum(received) / WEB_LOAD_S, jitter_before, jitter_during


def state_process(path: str) -> tuple[float, float]:
    """Median and max wall time [ms] of the whole `armd state` process."""
    times = []
    for _ in range(STATE_PROCESS_RUNS):
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "armd", "state", "--socket", path], cwd=REPO, check=True,
            stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(REPO)},
        )  # fmt: skip
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times), max(times)


def subscribers(path: str, count: int, rate_hz: float) -> list[socket.socket]:
    """``count`` raw connections subscribed at ``rate_hz``, non-blocking."""
    sockets = []
    for _ in range(count):
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(path)
        request = {"jsonrpc": "2.0", "id": 1, "method": "subscribe", "params": {"rate_hz": rate_hz}}
        sock.sendall(json.dumps(request).encode() + b"\n")
        sock.setblocking(False)
        sockets.append(sock)
    return sockets


def throughput(path: str, count: int) -> tuple[float, float, float]:
    """(notifications/s received by all subscribers, loop Hz before, loop Hz during)."""
    with ArmClient(path) as client:
        loop_before = client.state()["loop_hz"]
    sockets = subscribers(path, count, SUBSCRIBER_RATE_HZ)
    selector = selectors.DefaultSelector()
    for sock in sockets:
        selector.register(sock, selectors.EVENT_READ)
    received = 0
    deadline = time.monotonic() + THROUGHPUT_WINDOW_S
    while (remaining := deadline - time.monotonic()) > 0:
        for key, _ in selector.select(remaining):
            received += key.fileobj.recv(1 << 20).count(b'"method":"state"')
    with ArmClient(path) as client:
        loop_during = client.state()["loop_hz"]
    for sock in sockets:
        selector.unregister(sock)
        sock.close()
    return received / THROUGHPUT_WINDOW_S, loop_before, loop_during


def rss_mib(pid: int) -> float:
    """Resident set size [MiB] of a process."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / KIB
    raise RuntimeError("no VmRSS")


def memory_run(process: subprocess.Popen[bytes], path: str, duration: float) -> tuple[list[tuple[float, float]], int]:
    """(seconds, RSS MiB) samples over ``duration`` with 10 subscribers and a move every few seconds,
    and how many faults latched (each is cleared and the run goes on)."""
    sockets = subscribers(path, 10, SUBSCRIBER_RATE_HZ)
    samples = [(0.0, rss_mib(process.pid))]
    start = time.monotonic()
    next_sample = start + MEMORY_SAMPLE_S
    with ArmClient(path) as client:
        rest = client.config()["rest"]
        other = [angle * 0.5 for angle in rest]
        poses = [other, rest]
        moves = faults = 0
        while time.monotonic() - start < duration:
            try:
                client.move_joints(poses[moves % 2], wait=False)
            except FaultLatchedError as exc:
                faults += 1
                print(f"fault latched at {time.monotonic() - start:.0f} s: {exc}", file=sys.stderr)
                client.clear_faults()
            moves += 1
            until = time.monotonic() + MOVE_EVERY_S
            while (now := time.monotonic()) < until:
                for sock in sockets:  # keep the subscribers drained, as live clients would
                    with contextlib.suppress(BlockingIOError):
                        while sock.recv(1 << 20):
                            pass
                if now >= next_sample:
                    samples.append((now - start, rss_mib(process.pid)))
                    next_sample += MEMORY_SAMPLE_S
                time.sleep(0.05)
    for sock in sockets:
        sock.close()
    samples.append((time.monotonic() - start, rss_mib(process.pid)))
    return samples, faults


# -- stop under floods ---------------------------------------------------------------------------

STOP_TRIALS = 25
STOP_MOVE_S = 0.4  # how long the arm moves before each stop [s]
FLOOD_CONNECTIONS = 150
FLOOD_PIPELINED = 3000
GOAL_TOLERANCE = 1e-6  # [rad]

FLOOD_SCRIPT = r"""
import json, socket, sys, time
path, kind, connections, pipelined = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
state = {"jsonrpc": "2.0", "method": "state"}
if kind == "batches":  # the largest batch accepted, back to back, replies read
    line = (json.dumps([state] * 64) + "\n").encode()
    with socket.socket(socket.AF_UNIX) as s:
        s.connect(path)
        s.setblocking(False)
        while True:
            try:
                s.sendall(line)
            except BlockingIOError:
                time.sleep(0.001)
            try:
                while s.recv(1 << 20):
                    pass
            except BlockingIOError:
                pass
elif kind == "huge-batch":  # 20,000 notifications in one line, over and over (refused whole)
    line = (json.dumps([state] * 20000) + "\n").encode()
    with socket.socket(socket.AF_UNIX) as s:
        s.connect(path)
        while True:
            s.sendall(line)
            s.recv(1 << 16)
else:  # many connections pipelining requests and never reading a reply
    request = b"".join(
        (json.dumps({**state, "id": i}) + "\n").encode() for i in range(pipelined)
    )
    sockets = []
    for _ in range(connections):
        s = socket.socket(socket.AF_UNIX)
        s.connect(path)
        s.setblocking(False)
        sockets.append([s, request])
    while True:
        for entry in sockets:
            s, rest = entry
            if rest:
                try:
                    entry[1] = rest[s.send(rest):]
                except (BlockingIOError, BrokenPipeError, ConnectionResetError):
                    pass
        time.sleep(0.01)
"""

FLOODS = {
    "no flood": None,
    "batches of 64 `state` back to back": ("batches", 1, 0),
    "20,000-entry batches (refused)": ("huge-batch", 1, 0),
    f"{FLOOD_CONNECTIONS} connections x {FLOOD_PIPELINED} pipelined, unread": (
        "pipeline", FLOOD_CONNECTIONS, FLOOD_PIPELINED,
    ),
}  # fmt: skip


class TimedWrites:
    """The bus, with the time of its latest joint-goal write (the moment a setpoint left for the servos)."""

    def __init__(self, bus: Any) -> None:
        self._bus = bus
        self.last = math.nan

    def write_positions(self, q: Any) -> Any:
        sent = self._bus.write_positions(q)
        self.last = time.monotonic()
        return sent

    def __getattr__(self, name: str) -> Any:
        return getattr(self._bus, name)


class BrakeWatch:
    """A tick listener on the controller that notices, in the loop thread, the first braking setpoint.

    The cycle that takes a stop plans the brake, writes its first (decelerating) setpoint and then
    publishes the brake's end as the goal: the first cycle after ``expect`` whose goal is no longer
    the move's target is the one that told the servos to brake, and its write is the last one
    before it ended (such a cycle writes before it reads the bus). The bench's thread waits on an
    event meanwhile, so watching takes no time from the service's threads.
    """

    def __init__(self, controller: Any, writes: TimedWrites) -> None:
        self._controller = controller
        self._writes = writes
        self._target: list[float] | None = None
        self._braked: float | None = None
        self._seen = threading.Event()
        controller.add_tick_listener(self._tick)

    def expect(self, target: list[float]) -> None:
        """From now on, watch for the first cycle whose goal is no longer ``target``."""
        self._braked = None
        self._seen.clear()
        self._target = target

    def _tick(self) -> None:
        """After each cycle (loop thread): the braking write's time, once the goal has left the target."""
        target = self._target
        if target is None:
            return
        goal = self._controller.state().q_goal
        if goal is not None and abs(goal[0] - target[0]) > GOAL_TOLERANCE:
            self._braked = self._writes.last
            self._target = None
            self._seen.set()

    def braked(self, timeout: float) -> float | None:
        """When the first braking setpoint was written (None: none within ``timeout``)."""
        return self._braked if self._seen.wait(timeout) else None


def recover(client: ArmClient, attempts: int = 20) -> None:
    """Clear faults and hold again (a servo that timed out on a loaded machine answers again soon)."""
    for _ in range(attempts):
        try:
            client.clear_faults()
            client.torque(True)
            return
        except FaultLatchedError:
            time.sleep(0.5)
    raise RuntimeError("the simulated arm did not come back from its faults")


def stop_latencies(watch: BrakeWatch, path: str, arm: Any, trials: int) -> list[float]:
    """Stop latency [ms] of ``trials`` stops, each sent while joint 0 moves at full speed."""
    latencies = []
    with ArmClient(path) as client:
        for trial in range(trials):
            far = list(arm.rest)
            far[0] = arm.upper[0] * 0.8 if trial % 2 == 0 else arm.lower[0] * 0.8
            try:
                client.move_joints(far, speed=1.0, wait=False)
            except FaultLatchedError:  # a simulated servo overheated or timed out: clear, skip this trial
                recover(client)
                continue
            time.sleep(STOP_MOVE_S)
            watch.expect(far)
            sent = time.monotonic()
            client.stop()
            braked = watch.braked(timeout=2.0)
            faulted = bool(client.state()["faults"])  # a fault, not the stop, ended this move: not a stop's time
            if braked is not None and not faulted:
                latencies.append((braked - sent) * 1000.0)
            while client.state()["moving"]:
                time.sleep(0.02)
            if faulted:  # the waist overheats after about 60 full-speed moves (the simulator's thermal model)
                recover(client)
    return latencies


def stop_under_floods(config: str, trials: int) -> list[tuple[str, str, str]]:
    """Rows: stop → first decelerating setpoint, p50 / p99 / max, with no flood and under each flood."""
    from armd.arm import load_arm
    from armd.rpc.api import Methods
    from armd.rpc.server import ServerThread
    from armd.service.daemon import open_bus, start_controller

    arm = load_arm(config)
    rows = []
    with tempfile.TemporaryDirectory(prefix="armd-bench-", dir="/tmp") as directory, open_bus(
        arm, sim=True, port=None
    ) as bus:
        writes = TimedWrites(bus)
        controller = start_controller(arm, writes)
        watch = BrakeWatch(controller, writes)
        methods = Methods(controller)
        path = os.path.join(directory, "armd.sock")
        try:
            with ServerThread(methods, path):
                ArmClient(path).torque(True)
                for name, flood in FLOODS.items():
                    flooder = None
                    if flood is not None:
                        kind, connections, pipelined = flood
                        flooder = subprocess.Popen(
                            [sys.executable, "-c", FLOOD_SCRIPT, path, kind, str(connections), str(pipelined)],
                            stderr=subprocess.DEVNULL,
                        )
                        time.sleep(1.0)  # let the flood build up
                    try:
                        latencies = stop_latencies(watch, path, arm, trials)
                    finally:
                        if flooder is not None:
                            flooder.kill()
                            flooder.wait()
                    p50, p99 = percentile(latencies, 0.5), percentile(latencies, 0.99)
                    value = f"{p50:.1f} / {p99:.1f} / {max(latencies):.1f} ms ({len(latencies)})"
                    rows.append((f"stop -> braking setpoint p50/p99/max, {name}", value, "p99 <= 15 ms"))
        finally:
            controller.close("hold", arm.spec.service.stop_timeout)
            methods.close()
    return rows


SILENT_FLOOD_S = 15.0  # how long the silent clients flood [s]
SILENT_AFTER_S = 5.0  # how long after they are gone memory is measured [s]
RSS_SAMPLE_S = 0.25


def silent_clients_memory(process: subprocess.Popen[bytes], path: str) -> tuple[str, str, str]:
    """A row: the service's RSS before, at its peak while FLOOD_CONNECTIONS clients pipeline FLOOD_PIPELINED
    requests each and never read a reply, SILENT_AFTER_S after they are gone, and the same again for a
    second flood (memory the first one left to the allocator is reused, not added to)."""
    figures = [rss_mib(process.pid)]
    for _ in range(2):
        flooder = subprocess.Popen(
            [sys.executable, "-c", FLOOD_SCRIPT, path, "pipeline", str(FLOOD_CONNECTIONS), str(FLOOD_PIPELINED)],
            stderr=subprocess.DEVNULL,
        )
        peak = figures[-1]
        try:
            until = time.monotonic() + SILENT_FLOOD_S
            while time.monotonic() < until:
                peak = max(peak, rss_mib(process.pid))
                time.sleep(RSS_SAMPLE_S)
        finally:
            flooder.kill()
            flooder.wait()
        time.sleep(SILENT_AFTER_S)  # a benchmark's measuring window, not a test's wait
        with ArmClient(path) as client:
            client.state()  # the service still answers
        figures += [peak, rss_mib(process.pid)]
    return (f"RSS before / peak / after {FLOOD_CONNECTIONS} clients x {FLOOD_PIPELINED} unread, twice",
            " / ".join(f"{value:.0f}" for value in figures) + " MiB", "bounded")  # fmt: skip


def main() -> int:
    """Run every measurement and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="wx250s", help="bundled name or path (default wx250s)")
    parser.add_argument("--memory-s", type=float, default=60.0, help="length of the memory run [s] (issue: 600)")
    parser.add_argument("--stop", action="store_true", help="only the stop latency under floods")
    parser.add_argument("--stop-trials", type=int, default=STOP_TRIALS, help="stops per flood")
    parser.add_argument("--silent", action="store_true", help="only the memory with clients that never read")
    args = parser.parse_args()
    if args.stop:
        print_table(stop_under_floods(args.config, args.stop_trials))
        return 0
    if args.silent:
        with service(args.config) as (process, path, _url):
            print_table([silent_clients_memory(process, path)])
        return 0
    with service(args.config) as (process, path, url):
        startup_rss = rss_mib(process.pid)
        p50, p99 = round_trip(path)
        web_p50, web_p99 = web_round_trip(url)
        web_rate, jitter_before, jitter_during = web_load(path, url)
        state_median, state_max = state_process(path)
        rows = [
            ("socket round trip `state` p50", f"{p50:.2f} ms", ""),
            ("socket round trip `state` p99", f"{p99:.2f} ms", "<= 5 ms"),
            ("WebSocket round trip `state` p50", f"{web_p50:.2f} ms", ""),
            ("WebSocket round trip `state` p99", f"{web_p99:.2f} ms", "<= 10 ms"),
            (f"notifications/s, {WEB_CLIENTS} WebSocket clients at {WEB_RATE_HZ:g} Hz", f"{web_rate:.0f}",
             f"ideal {WEB_CLIENTS * WEB_RATE_HZ:.0f}"),
            (f"loop jitter before / with {WEB_CLIENTS} WebSocket clients",
             f"{jitter_before:.2f} / {jitter_during:.2f} ms", "same"),
            ("`armd state` process, median", f"{state_median:.0f} ms", "<= 150 ms"),
            ("`armd state` process, max", f"{state_max:.0f} ms", ""),
        ]
        for count in (10, 100):
            rate, before, during = throughput(path, count)
            rows.append((f"notifications/s, {count} subscribers at {SUBSCRIBER_RATE_HZ:g} Hz", f"{rate:.0f}",
                         f"ideal {count * SUBSCRIBER_RATE_HZ:.0f}"))  # fmt: skip
            rows.append((f"loop rate before / with {count} subscribers", f"{before:.1f} / {during:.1f} Hz", "same"))
        rows.append(("resident memory after start-up", f"{startup_rss:.1f} MiB", "<= 120 MB"))
        samples, faults = memory_run(process, path, args.memory_s)
        rss = [value for _, value in samples]
        rows.append((f"resident memory over {args.memory_s:.0f} s: first / last / max",
                     f"{rss[0]:.1f} / {rss[-1]:.1f} / {max(rss):.1f} MiB", "flat"))  # fmt: skip
        rows.append(("faults latched during the memory run (cleared)", f"{faults}", "0"))
        rows.append(silent_clients_memory(process, path))
    rows += stop_under_floods(args.config, args.stop_trials)
    print_table(rows)
    return 0


def print_table(rows: list[tuple[str, str, str]]) -> None:
    """The measures as an aligned table."""
    width = max(len(name) for name, _, _ in rows)
    print(f"{'measure':<{width}}  {'value':>24}  target")
    for name, value, target in rows:
        print(f"{name:<{width}}  {value:>24}  {target}")


if __name__ == "__main__":
    sys.exit(main())
