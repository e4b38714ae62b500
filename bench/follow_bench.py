"""Follow benchmark: latency from a leader reading to the follower's sync write, over two simulated buses.

A Koch v1.1 leader (six XL330-M077) and follower (XL430-W250 and XL330-M288) each on a simulated bus
in a process of its own, wire-timed at 1 Mbps; the follower's controller runs its loop thread and
``armd.control.follow.Follower`` follows the leader while the bench turns the leader's pan
joint by hand in a slow sweep. For each setpoint: the leader reading's time stamp, the time the
setpoint was queued (after ``servo``'s limit, step and collision checks), and the first sync write of
the first cycle that starts after it (a conservative bound: the cycle may have taken it earlier).

Rows: the bundled follower, and the same without collision shapes (what the collision check of each
setpoint costs). The target is p99 ≤ 1.5 control periods. Run: ``python bench/follow_bench.py``.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from armd import load_arm
from armd.arm import Arm
from armd.control.controller import Controller
from armd.control.follow import Follower
from armd.dynamixel.units import joint_to_ticks
from armd.hal.dynamixel import DynamixelBus
from armd.hal.interface import BusState
from armd.sim.process import SimBusProcess, start_sim_bus
from armd.spec import ArmSpec, CollisionSpec, ControllerSpec

RATES = (50.0, 100.0)
MEASURE_S = 6.0  # seconds measured per row
SWEEP_HZ = 0.3  # the leader's sweep frequency
SWEEP_RAD = 0.4  # its amplitude at the pan joint [rad]
HAND_HZ = 20.0  # how often the bench turns the leader
TARGET_PERIODS = 1.5


def without_collision(arm: Arm) -> Arm:
    """The arm with no collision shapes (so no setpoint is collision-checked)."""
    return Arm(dataclasses.replace(arm.spec, collision=CollisionSpec()))


def sweep(leader: SimBusProcess, spec: ArmSpec, stop: threading.Event) -> None:
    """Turn the leader's pan joint by hand in a sine until ``stop``."""
    start = time.monotonic()
    servo = spec.joints[0].servos[0]
    while not stop.wait(1.0 / HAND_HZ):
        angle = SWEEP_RAD * math.sin(2 * math.pi * SWEEP_HZ * (time.monotonic() - start))
        leader.move_by_hand(servo.id, joint_to_ticks(angle, servo))


def measure(arm: Arm, leader_spec: ArmSpec, rate: float) -> dict:
    """Follow for MEASURE_S at ``rate``; the latencies [s] and the servo() call times [s] of every setpoint."""
    with (start_sim_bus(leader_spec, wire_timing=True) as leader_sim,
          start_sim_bus(arm.spec, wire_timing=True) as follower_sim,
          DynamixelBus(arm.spec, follower_sim.device) as bus):  # fmt: skip
        bus.configure()
        controller = Controller(arm, bus, ControllerSpec(rate_hz=rate))
        cycles: list[float] = []
        writes: list[float] = []
        setpoints: list[tuple[float, float]] = []
        step, write = controller.step, bus.write_positions

        def timed_step() -> None:
            cycles.append(time.monotonic())
            step()

        def timed_write(q: np.ndarray) -> np.ndarray:
            sent = write(q)
            writes.append(time.monotonic())
            return sent

        def queued(state: BusState) -> None:
            setpoints.append((state.timestamp, time.monotonic()))

        controller.step = timed_step  # type: ignore[method-assign]
        bus.write_positions = timed_write  # type: ignore[method-assign]
        controller.start()
        leader_bus = DynamixelBus(leader_spec, leader_sim.device)
        leader_bus.open()
        follower = Follower(controller, leader_bus, leader_spec, leader_sim.device, on_setpoint=queued)
        stop = threading.Event()
        hand = threading.Thread(target=sweep, args=(leader_sim, leader_spec, stop), daemon=True)
        try:
            follower.start()
            hand.start()
            time.sleep(MEASURE_S)
        finally:
            stop.set()
            hand.join()
            status = follower.end("bench over")
            controller.close("hold")
    latencies, calls = [], []
    for read, queued_at in setpoints:
        c = bisect.bisect_left(cycles, queued_at)
        if c == len(cycles):
            continue
        w = bisect.bisect_left(writes, cycles[c])
        if w < len(writes):
            latencies.append(writes[w] - read)
            calls.append(queued_at - read)
    loop_hz = (len(cycles) - 1) / (cycles[-1] - cycles[0]) if len(cycles) > 1 else 0.0
    return {"latency": np.array(latencies), "calls": np.array(calls), "status": status, "loop_hz": loop_hz}


def main() -> None:
    """Measure each row and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=list(RATES), help="loop rates [Hz]")
    args = parser.parse_args()
    follower = load_arm("koch_follower")
    leader = load_arm("koch_leader").spec
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {MEASURE_S:g} s per row")
    print(f"{'follower':<22} {'rate':>5} {'loop':>5} {'setpoints':>9} {'read→queued p50/p99':>20} "
          f"{'read→write p50/p99/max':>23} {'p99/period':>10}  target ≤ {TARGET_PERIODS}")  # fmt: skip
    for name, arm in (("koch_follower", follower), ("without collision", without_collision(follower))):
        for rate in args.rates:
            result = measure(arm, leader, rate)
            lat, calls = result["latency"] * 1000, result["calls"] * 1000
            if not len(lat):
                print(f"{name:<22} {rate:5.0f}  no setpoint measured ({result['status'].ended})")
                continue
            p99 = float(np.percentile(lat, 99))
            periods = p99 * rate / 1000
            print(f"{name:<22} {rate:5.0f} {result['loop_hz']:5.0f} {len(lat):9d} "
                  f"{np.percentile(calls, 50):8.1f} /{np.percentile(calls, 99):6.1f} ms "
                  f"{np.percentile(lat, 50):7.1f} /{p99:6.1f} /{lat.max():6.1f} ms {periods:10.2f}  "
                  f"{'ok' if periods <= TARGET_PERIODS else 'over'}")  # fmt: skip


if __name__ == "__main__":
    main()
