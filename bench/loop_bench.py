"""Control-loop benchmark on the simulated bus with wire timing at 1 Mbps, 6 servos: rate, jitter, stop latency.

The simulated bus runs in a process of its own (as in ``armd serve --sim``), so it does not compete
with the loop for the GIL; the servos are configured (``configure()``) as the service does.

Prints a table: for each requested rate, the achieved rate and the period jitter (|period − nominal|,
p50/p99/max); the highest rate sustained (achieved ≥ 98 % of nominal); and the time from a ``stop``
request to the first decelerating setpoint; and what watching a run-time obstacle adds to a period
(``ObstacleWatch.hit``, the look-ahead check of ``armd.control.obstacle_watch``), for an obstacle
far from the arm (the broad phase alone) and one beside its path (exact distances).
Run: ``python bench/loop_bench.py``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from armd import load_arm
from armd.arm import Arm
from armd.control.controller import Controller
from armd.control.obstacle_watch import ObstacleWatch
from armd.hal.dynamixel import DynamixelBus
from armd.motion.profile import full_acceleration, plan_joint_move, scaled_limits
from armd.sim.process import start_sim_bus
from armd.spec import ControllerSpec, ObstacleSpec, SphereSpec

RATES = (100, 200, 300, 400, 500, 700, 1000)
SUSTAINED = 0.98  # achieved / nominal at or above which a rate counts as sustained
MEASURE_S = 3.0  # seconds measured per rate
STOP_TRIALS = 15
WATCH_PERIODS = 300  # look-ahead checks timed per case (the periods of a 3 s move at 100 Hz)
SWING = np.array([1.0, 0.3, -0.3, 1.0, -0.6, 1.0])  # a move that keeps every joint busy [rad]


def six_servo_arm() -> Arm:
    """The WidowX 250 6DOF without shadow servos and gripper: six joints, six servos."""
    spec = load_arm("wx250s").spec
    joints = tuple(dataclasses.replace(j, servos=j.servos[:1]) for j in spec.joints)
    return Arm(dataclasses.replace(spec, joints=joints, gripper=None))


@contextlib.contextmanager
def configured_bus(arm: Arm) -> Iterator[DynamixelBus]:
    """A DynamixelBus on a simulated bus in its own process, wire-timed, configured as the service does."""
    with start_sim_bus(arm.spec, wire_timing=True) as sim, DynamixelBus(arm.spec, sim.device) as bus:
        bus.configure()
        yield bus


def beside_the_swing(arm: Arm) -> ObstacleSpec:
    """A ball 12 cm above the tool's path halfway through the swing: near enough for exact checks, never hit."""
    centre = arm.fk(arm.rest + 0.5 * SWING)[:3, 3] + np.array([0.0, 0.0, 0.12])
    return ObstacleSpec("ball", SphereSpec(center=tuple(centre), radius=0.03))


def measure_rate(arm: Arm, rate: float, watched: bool = False) -> dict:
    """Run the loop thread at ``rate`` while the arm swings; the periods between cycle ends.

    ``watched``: a run-time obstacle is set once the swing has started, so the loop watches it every period.
    """
    with configured_bus(arm) as bus:
        controller = Controller(arm, bus, ControllerSpec(rate_hz=rate))
        stamps: list[float] = []
        busy: list[float] = []
        step = controller.step

        def timed_step() -> None:
            start = time.monotonic()
            stamps.append(start)
            step()
            busy.append(time.monotonic() - start)

        controller.step = timed_step  # the loop thread calls self.step(): cycle starts are what it schedules
        controller.start()
        try:
            controller.move_joints(arm.rest + SWING, speed=0.5)
            if watched:
                controller.set_obstacles((beside_the_swing(arm),))
            time.sleep(MEASURE_S)
        finally:
            controller.close("hold")
    periods = np.diff(stamps[1:])
    jitter = np.abs(periods - 1.0 / rate) * 1000.0
    return {
        "rate": rate,
        "achieved": len(periods) / (stamps[-1] - stamps[1]),
        "cycle": float(np.percentile(busy, 50)) * 1000.0,
        "cycle99": float(np.percentile(busy, 99)) * 1000.0,
        "p50": float(np.percentile(jitter, 50)),
        "p99": float(np.percentile(jitter, 99)),
        "max": float(np.max(jitter)),
    }


def stop_latencies(arm: Arm, rate: float) -> list[float]:
    """For each trial: time from stop() to the first setpoint sent with a smaller speed than the one before."""
    latencies = []
    with configured_bus(arm) as bus:
        sent: list[tuple[float, np.ndarray]] = []
        write = bus.write_positions
        lock = threading.Lock()

        def record(q: np.ndarray) -> np.ndarray:
            result = write(q)
            with lock:
                sent.append((time.monotonic(), np.array(result)))
            return result

        bus.write_positions = record
        controller = Controller(arm, bus, ControllerSpec(rate_hz=rate))
        controller.start()
        try:
            for trial in range(STOP_TRIALS):
                goal = arm.rest + (SWING if trial % 2 == 0 else -SWING) * 0.8
                controller.move_joints(goal, speed=1.0)
                time.sleep(0.3 + 0.013 * trial)  # at speed, stopped at varying phases of the period
                with lock:
                    del sent[:-2]  # keep the last two steps before the request: their speed is the reference
                asked = time.monotonic()
                controller.stop()
                time.sleep(0.1)
                with lock:
                    samples = list(sent)
                latencies.append(first_deceleration(samples, asked))
                time.sleep(0.6)
        finally:
            controller.close("hold")
    return latencies


def first_deceleration(samples: list[tuple[float, np.ndarray]], asked: float) -> float:
    """Seconds from ``asked`` to the first sent setpoint whose step is shorter than the previous step."""
    for (_, a), (_, b), (t, c) in zip(samples, samples[1:], samples[2:], strict=False):
        if t > asked and np.linalg.norm(c - b) < np.linalg.norm(b - a) - 1e-12:
            return t - asked
    return float("nan")


def watch_costs(arm: Arm, rate: float) -> dict[str, np.ndarray]:
    """CPU time [µs] of each period's look-ahead check along the swing, per case: obstacle far, beside the path."""
    velocity, acceleration = scaled_limits(arm, 1.0)
    swing = plan_joint_move(arm.rest, arm.rest + SWING, velocity, acceleration)
    far = ObstacleSpec("ball", SphereSpec(center=(-1.0, -1.0, 0.1), radius=0.03))
    cases = {"far (broad phase)": far, "beside the path": beside_the_swing(arm)}
    costs = {}
    for name, obstacle in cases.items():
        watch = ObstacleWatch(arm, (obstacle,), 1)
        times = []
        for t in np.linspace(0.0, swing.duration, WATCH_PERIODS):
            setpoint = swing.sample(t)[0]
            start = time.process_time()
            watch.hit(setpoint, swing, t + 2.0 / rate, full_acceleration(arm))
            times.append(time.process_time() - start)
        costs[name] = np.array(times) * 1e6
    return costs


def main() -> None:
    """Measure and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="*", default=RATES)
    args = parser.parse_args()
    arm = six_servo_arm()
    print(f"simulated bus, wire timing at {arm.spec.bus.baudrate} baud, {arm.dof} servos, {MEASURE_S:.0f} s per rate")
    print("jitter: |period − nominal| between cycle starts; cycle: time spent in one step()")
    heading = ("rate Hz", "achieved", "jitter p50 ms", "p99 ms", "max ms", "cycle p50 ms", "p99 ms")
    widths = (8, 9, 14, 7, 7, 13, 7)
    print(" ".join(f"{h:>{w}}" for h, w in zip(heading, widths, strict=True)))
    sustained = None
    for rate in args.rates:
        row = measure_rate(arm, rate)
        ok = row["achieved"] >= SUSTAINED * rate
        sustained = rate if ok else sustained
        print(f"{rate:8.0f} {row['achieved']:9.1f} {row['p50']:14.3f} {row['p99']:7.3f} {row['max']:7.3f}"
              f" {row['cycle']:13.3f} {row['cycle99']:7.3f}{'' if ok else '   (not sustained)'}")
    print(f"highest rate sustained: {sustained} Hz")
    row = measure_rate(arm, 100.0, watched=True)
    print(f"100 Hz with a run-time obstacle beside the swing (watched every period): cycle p50 {row['cycle']:.3f} ms,"
          f" p99 {row['cycle99']:.3f} ms; jitter p99 {row['p99']:.3f} ms")
    latencies = np.array(stop_latencies(arm, 100.0)) * 1000.0
    print(f"stop → first decelerating setpoint at 100 Hz, {STOP_TRIALS} trials: "
          f"p50 {np.nanpercentile(latencies, 50):.1f} ms, max {np.nanmax(latencies):.1f} ms (period 10 ms)")
    print(f"run-time obstacle watch, CPU time added to a period ({WATCH_PERIODS} periods along the swing):")
    for name, cost in watch_costs(arm, 100.0).items():
        print(f"  {name:24} p50 {np.percentile(cost, 50):8.0f} µs  p99 {np.percentile(cost, 99):8.0f} µs")


if __name__ == "__main__":
    main()
