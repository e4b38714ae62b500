"""Bus throughput through the real SDK against the simulator, next to the wire-limited rate.

One cycle = sync write of Goal Position + (fast) sync read of Present Position, 6 servos,
4 bytes each, Return Delay Time 0. The simulator runs in its own process; wire timing off
measures the software path alone, on emulates the bytes' time at the baud rate. The
wire-limited rate counts the exact packets of a cycle at 10 bits per byte.

    python bench/bus_bench.py [--seconds 3] [--repeat 3] [--no-hal]

Then, with wire timing off, the same cycle against ``bench/minimal_responder.py`` (canned
replies, no parsing: the pty's floor; on the simulator's CPU at its priority) next to the simulator,
measured in the same run, with the CPU time each of the two spends per cycle; and the
HAL's own cycle (read_state + write_positions, bench/hal_bench.py) with and without Indirect
Data (``--no-hal`` skips it).

Every cycle is timed. Printed: the overall rate, the rate at the median cycle time, and at the
5th-percentile cycle time (what the path does when nothing else takes the CPU: on a shared
machine other processes only ever make cycles slower). Each configuration runs ``--repeat``
times, each with a fresh simulator; the row is the run with the median overall rate, and the
range of the overall share over all runs is printed beside it, since on a virtual machine two
runs of the same code differ by a few per cent.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from cpus import HOST_CPUS, SIM_CPUS
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from armd.dynamixel.control_table import table_for
from armd.sim.process import raise_priority, start_sim_bus
from armd.spec import ArmSpec, BusSpec, JointSpec, Limits, Origin, ServoSpec

SERVOS = 6
WARM_UP_CYCLES = 20
FASTEST_PERCENTILE_OF = 20
"""statistics.quantiles(n=20)[0] is the 5th percentile."""
DATA_BYTES = 4
BITS_PER_BYTE = 10
BAUDS = (1_000_000, 4_000_000)
SYNC_WRITE_BYTES = 14 + SERVOS * (1 + DATA_BYTES)
SYNC_READ_BYTES = 14 + SERVOS
STATUS_BYTES = 11 + DATA_BYTES
FAST_REPLY_BYTES = 8 + SERVOS * (DATA_BYTES + 4)
XM = table_for("XM430-W350")
Run = TypeVar("Run")


def bench_spec(baudrate: int) -> ArmSpec:
    """Six XM430 joints on IDs 1-6 at ``baudrate``."""
    joints = tuple(
        JointSpec(f"j{i}", "revolute", Origin(), (0.0, 0.0, 1.0), Limits(-3.0, 3.0, 2.0, 4.0),
                  (ServoSpec(i, "XM430-W350"),))
        for i in range(1, SERVOS + 1)
    )
    return ArmSpec("bench", joints, rest=(0.0,) * SERVOS, bus=BusSpec("/dev/null", baudrate))


def cycle_bytes(fast: bool) -> int:
    """Bytes on the wire in one write + read cycle."""
    replies = FAST_REPLY_BYTES if fast else SERVOS * STATUS_BYTES
    return SYNC_WRITE_BYTES + SYNC_READ_BYTES + replies


def wire_limited_hz(baudrate: int, fast: bool) -> float:
    """Cycles per second the wire alone allows."""
    return baudrate / (BITS_PER_BYTE * cycle_bytes(fast))


@dataclass(frozen=True)
class Measurement:
    """Cycle rates of one configuration: overall, at the median and at the 5th-percentile cycle time.

    ``peer_cpu_us``: CPU time [µs] the process answering the host (simulator or responder) spent
    per timed cycle, all its threads.
    """

    overall: float
    median: float
    fastest: float
    failed: int
    peer_cpu_us: float = math.nan


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] process ``pid`` has used (Linux /proc; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(baudrate: int, fast: bool, wire_timing: bool, seconds: float) -> Measurement:
    """Time every write + read cycle through the SDK against the simulator for ``seconds``."""
    with start_sim_bus(bench_spec(baudrate), wire_timing=wire_timing, return_delay=0,
                       cpus=SIM_CPUS) as sim:
        return measure_device(sim.device, baudrate, fast, seconds, sim.process.pid)


def responder_start() -> None:
    """Run in the responder's process before it starts: the simulator's CPU and priority, so the two are compared alike.

    On a busy machine the priority changes where the other processes run, and so the host's share of its CPU.
    """
    if SIM_CPUS:
        os.sched_setaffinity(0, SIM_CPUS)
    raise_priority()


def measure_responder(fast: bool, seconds: float) -> Measurement:
    """Time the same cycle against the minimal responder (bench/minimal_responder.py)."""
    script = Path(__file__).with_name("minimal_responder.py")
    with subprocess.Popen([sys.executable, str(script), "fast" if fast else "sync"], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, text=True, preexec_fn=responder_start) as responder:
        assert responder.stdout is not None and responder.stdin is not None
        device = responder.stdout.readline().strip()
        try:
            return measure_device(device, BAUDS[0], fast, seconds, responder.pid)
        finally:
            responder.stdin.close()


def measure_device(device: str, baudrate: int, fast: bool, seconds: float, peer: int | None = None) -> Measurement:
    """Time every write + read cycle through the SDK on ``device`` for ``seconds`` (``peer``: the answering pid)."""
    port = PortHandler(device)
    if not (port.openPort() and port.setBaudRate(baudrate)):
        raise RuntimeError(f"cannot open {device} at {baudrate}")
    ph = PacketHandler(2.0)
    write = GroupSyncWrite(port, ph, XM["Goal Position"].address, DATA_BYTES)
    read = GroupSyncRead(port, ph, XM["Present Position"].address, DATA_BYTES)
    for dxl_id in range(1, SERVOS + 1):
        write.addParam(dxl_id, list((2048).to_bytes(DATA_BYTES, "little")))
        read.addParam(dxl_id)
    do_read = read.fastSyncRead if fast else read.txRxPacket
    for _ in range(WARM_UP_CYCLES):
        write.txPacket()
        do_read()
    durations = []
    failed = 0
    peer_cpu = cpu_seconds(peer) if peer is not None else math.nan
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        began = time.perf_counter()
        write.txPacket()
        if do_read() != COMM_SUCCESS:
            failed += 1
        durations.append(time.perf_counter() - began)
    if peer is not None:
        peer_cpu = (cpu_seconds(peer) - peer_cpu) / len(durations) * 1e6
    port.closePort()
    percentiles = statistics.quantiles(durations, n=FASTEST_PERCENTILE_OF)
    return Measurement(len(durations) / sum(durations), 1.0 / statistics.median(durations),
                       1.0 / percentiles[0], failed, peer_cpu)


def median_run(runs: list[Run], rate: Callable[[Run], float]) -> Run:
    """The run whose ``rate`` is the median of ``runs`` (the upper one of an even count)."""
    return sorted(runs, key=rate)[len(runs) // 2]


def share_range(shares: list[float]) -> str:
    """The lowest and highest of ``shares`` (fractions of the wire-limited rate), e.g. '87-90%'."""
    return f"{min(shares):.0%}-{max(shares):.0%}".replace("%-", "-")


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs per configuration")
    parser.add_argument("--no-hal", action="store_true", help="skip the HAL cycle table (bench/hal_bench.py)")
    args = parser.parse_args()
    if HOST_CPUS:
        os.sched_setaffinity(0, HOST_CPUS)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'baud':>9} {'read':>5} {'wire':>5} {'wire-limited/s':>14} {'overall/s':>10} "
          f"{'median/s':>9} {'p5/s':>6} {'overall':>8} {'range':>8} {'median':>7} {'p5':>5} {'failed':>6}")
    for baudrate in BAUDS:
        for fast in (False, True):
            limit = wire_limited_hz(baudrate, fast)
            for wire_timing in (False, True):
                runs = [measure(baudrate, fast, wire_timing, args.seconds) for _ in range(args.repeat)]
                m = median_run(runs, lambda run: run.overall)
                print(f"{baudrate:>9} {'fast' if fast else 'sync':>5} "
                      f"{'on' if wire_timing else 'off':>5} {limit:>14.0f} {m.overall:>10.0f} "
                      f"{m.median:>9.0f} {m.fastest:>6.0f} {m.overall / limit:>8.0%} "
                      f"{share_range([run.overall / limit for run in runs]):>8} "
                      f"{m.median / limit:>7.0%} {m.fastest / limit:>5.0%} {sum(r.failed for r in runs):>6}",
                      flush=True)
    print_floor(args.seconds, args.repeat)
    if not args.no_hal:
        from hal_bench import print_table

        print_table(BAUDS, args.seconds, args.repeat)


def print_floor(seconds: float, repeat: int) -> None:
    """The simulator against the minimal responder, wire timing off: the share of the pty floor it reaches."""
    print(f"{'floor':>9} {'read':>5} {'responder/s':>12} {'simulator/s':>12} {'share':>6} {'range':>8} "
          f"{'CPU/cycle responder':>20} {'simulator':>10}")
    for fast in (False, True):
        pairs = [(measure_responder(fast, seconds), measure(BAUDS[0], fast, False, seconds)) for _ in range(repeat)]
        shares = [sim.overall / floor.overall for floor, sim in pairs]
        floor, sim = median_run(pairs, lambda pair: pair[1].overall / pair[0].overall)
        print(f"{'pty':>9} {'fast' if fast else 'sync':>5} {floor.overall:>12.0f} {sim.overall:>12.0f} "
              f"{sim.overall / floor.overall:>6.0%} {share_range(shares):>8} "
              f"{floor.peer_cpu_us:>17.0f} µs {sim.peer_cpu_us:>7.0f} µs", flush=True)


if __name__ == "__main__":
    main()
