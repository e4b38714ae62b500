"""How late the simulated bus answers: ping round trips through the SDK against the wire's time.

    python bench/sim_lateness.py [--pings 2000] [--baud 1000000]
    python bench/load.py --runs 1 -- python bench/sim_lateness.py     (the same, on a busy machine)

The simulator runs in its own process with wire timing on (Return Delay Time 0), as ``armd serve
--sim`` starts it. Each ping's round trip is compared with the time its 10 + 14 bytes take on the
wire; the excess is the simulator's lateness plus the host's own scheduling, so the figures are an
upper bound on how often the simulator misses. The HAL's default margin is 4 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from bus_bench import bench_spec
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from armd.sim.process import start_sim_bus

PING_BYTES = 10 + 14
BITS_PER_BYTE = 10
THRESHOLDS_MS = (0.5, 1.0, 4.0)


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pings", type=int, default=2000)
    parser.add_argument("--baud", type=int, default=1_000_000)
    args = parser.parse_args()
    wire_ms = PING_BYTES * BITS_PER_BYTE / args.baud * 1000.0
    excess: list[float] = []
    failed = 0
    with start_sim_bus(bench_spec(args.baud), wire_timing=True, return_delay=0) as sim:
        port = PortHandler(sim.device)
        if not (port.openPort() and port.setBaudRate(args.baud)):
            raise RuntimeError(f"cannot open {sim.device}")
        ph = PacketHandler(2.0)
        for _ in range(args.pings):
            start = time.perf_counter()
            ok = ph.ping(port, 1)[1] == COMM_SUCCESS
            elapsed_ms = (time.perf_counter() - start) * 1000.0
            if ok:
                excess.append(elapsed_ms - wire_ms)
            else:
                failed += 1
        port.closePort()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; {args.pings} pings at {args.baud} baud, "
          f"wire time {wire_ms:.3f} ms each")
    q = statistics.quantiles(excess, n=100)
    late = "  ".join(f"> {t:g} ms: {sum(e > t for e in excess) / len(excess):.2%}" for t in THRESHOLDS_MS)
    print(f"excess over the wire [ms]: p50 {q[49]:.3f}  p99 {q[98]:.3f}  max {max(excess):.3f}   {late}   "
          f"unanswered: {failed}")


if __name__ == "__main__":
    main()
