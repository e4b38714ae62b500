"""Control cycles per second through the HAL against the simulator, next to the wire-limited rate.

One cycle = ``read_state()`` + ``write_positions()`` for 6 XM430 servos, through DynamixelBus and
the real SDK, the simulator in its own process (on its own CPU when there are two) with wire
timing on, so each byte takes its time at the baud rate. The wire-limited rate counts the bytes
the HAL actually put on the wire (instructions and replies, including the periodic torque and
hardware-error status read) at 10 bits per byte, with Return Delay Time 0 as configure() sets
it. CPU is the HAL process's own time per cycle.

    python bench/hal_bench.py [--seconds 3] [--repeat 3] [--baud 1000000 ...]

Also printed by ``bench/bus_bench.py --hal``. Every cycle is timed, as in bus_bench: the overall
rate, the rate at the median cycle time and at the 5th-percentile cycle time (what the path does
when nothing else takes the CPU: on a shared machine other processes only make cycles slower),
for the run with the median overall rate out of ``--repeat``, with the range over all runs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np
from bus_bench import (
    BAUDS,
    BITS_PER_BYTE,
    FASTEST_PERCENTILE_OF,
    SERVOS,
    bench_spec,
    median_run,
    share_range,
)
from cpus import HOST_CPUS, SIM_CPUS

from armd.hal.dynamixel import DynamixelBus
from armd.sim.process import start_sim_bus

WARM_UP_CYCLES = 50
AMPLITUDE_RAD = 0.3
PERIOD_S = 2.0


class ByteCounter:
    """Counts the bytes the SDK writes to and reads from the HAL's port."""

    def __init__(self, bus: DynamixelBus) -> None:
        self.total = 0
        port = bus.link.port
        write, read = port.writePort, port.readPort

        def counted_write(packet: list[int]) -> int:
            self.total += len(packet)
            return write(packet)

        def counted_read(length: int) -> bytes:
            data = read(length)
            self.total += len(data)
            return data

        port.writePort = counted_write
        port.readPort = counted_read


def measure(baudrate: int, seconds: float, indirect: bool) -> dict[str, float]:
    """Every cycle timed for ``seconds``: overall, median and 5th-percentile rates, the wire-limited
    rate of the bytes sent, bytes and HAL CPU per cycle, cycles in which a servo failed.

    ``indirect``: the HAL reads its cycle through Indirect Data (its default) or the direct block."""
    spec = bench_spec(baudrate)
    with (start_sim_bus(spec, wire_timing=True, cpus=SIM_CPUS) as sim,
          DynamixelBus(spec, sim.device, indirect=indirect) as bus):
        bus.configure()
        bus.torque(True)
        for _ in range(WARM_UP_CYCLES):
            bus.write_positions(bus.read_state().positions)
        counter = ByteCounter(bus)
        durations: list[float] = []
        failed = 0
        cpu0 = time.process_time()
        start = time.perf_counter()
        while (began := time.perf_counter()) - start < seconds:
            failed += not bus.read_state().all_ok
            phase = 2 * math.pi * (began - start) / PERIOD_S
            bus.write_positions(np.full(SERVOS, AMPLITUDE_RAD * math.sin(phase)))
            durations.append(time.perf_counter() - began)
        cpu = time.process_time() - cpu0
        bus.torque(False)
    cycles = len(durations)
    return {
        "overall": cycles / sum(durations),
        "median": 1.0 / statistics.median(durations),
        "fastest": 1.0 / statistics.quantiles(durations, n=FASTEST_PERCENTILE_OF)[0],
        "limit": baudrate / (BITS_PER_BYTE * counter.total / cycles),
        "bytes": counter.total / cycles,
        "cpu_us": cpu / cycles * 1e6,
        "failed": failed,
        "fast": bus.fast_read,
        "indirect": bus.uses_indirect,
    }


def print_table(bauds: tuple[int, ...], seconds: float, repeat: int) -> None:
    """Two rows per baud rate, direct block and Indirect Data: the median of ``repeat`` runs each."""
    print(f"{'HAL baud':>9} {'read':>5} {'block':>8} {'bytes':>6} {'wire-limited/s':>14} {'overall/s':>10} "
          f"{'median/s':>9} {'p5/s':>6} {'overall':>8} {'range':>8} {'median':>7} {'p5':>5} {'CPU/cycle':>10} "
          f"{'failed':>6}")
    for baudrate in bauds:
        for indirect in (False, True):
            print_row(baudrate, [measure(baudrate, seconds, indirect) for _ in range(repeat)])


def print_row(baudrate: int, runs: list[dict[str, float]]) -> None:
    """One table row: the run with the median share of the wire-limited rate, and the range of shares."""
    m = median_run(runs, lambda run: run["overall"] / run["limit"])
    limit = m["limit"]
    spread = share_range([run["overall"] / run["limit"] for run in runs])
    block = "indirect" if m["indirect"] else "direct"
    print(f"{baudrate:>9} {'fast' if m['fast'] else 'sync':>5} {block:>8} {m['bytes']:>6.1f} {limit:>14.0f} "
          f"{m['overall']:>10.0f} {m['median']:>9.0f} {m['fastest']:>6.0f} {m['overall'] / limit:>8.0%} "
          f"{spread:>8} {m['median'] / limit:>7.0%} {m['fastest'] / limit:>5.0%} {m['cpu_us']:>7.0f} us "
          f"{sum(run['failed'] for run in runs):>6.0f}",
          flush=True)


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs per baud rate")
    parser.add_argument("--baud", type=int, nargs="+", default=list(BAUDS), help="baud rates")
    args = parser.parse_args()
    if HOST_CPUS:
        os.sched_setaffinity(0, HOST_CPUS)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print_table(tuple(args.baud), args.seconds, args.repeat)


if __name__ == "__main__":
    main()
