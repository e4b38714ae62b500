"""Collision benchmark: clearance of one configuration, of a batch, the check of a 2 s joint move, and
collision-aware IK.

    python bench/collision_bench.py                    # the bundled arms, every figure
    python bench/collision_bench.py --n 2000 --ik 200  # a smaller batch, fewer IK targets

Configurations are seeded uniform draws within the limits; the joint move goes from the rest pose
to a seeded free goal at the speed that makes it last about 2 s. The IK targets are the tool
positions of seeded random collision-free configurations of the wx250s, solved from the rest pose
with the arm's clearance constraint (the default) and without it (``constraints=()``).
Each time is given as wall time and, in brackets, the process's CPU time (which a busy machine
inflates less). Targets from the collision issue: one configuration ≤ 40 µs median (6-DOF arm
with gripper), ≥ 500,000 configurations/s batched, ≤ 5 ms for checking a 2 s move; collision-aware
IK ≥ 99.9 % solved with a median ≤ 1.5 × the unconstrained solve's.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from armd import load_arm
from armd.collision.model import CollisionModel
from armd.errors import CollisionError
from armd.motion.collision_check import check_trajectory
from armd.motion.profile import plan_joint_move, scaled_limits

SEED = 2026
SINGLE_REPEATS = 300  # configurations timed one at a time (the median of each one's 3 calls, then of all)
MOVE_SECONDS = 2.0  # the checked move's target duration [s]
MOVE_REPEATS = 5


def _median_seconds(function, repeats: int) -> tuple[float, float]:
    """Median wall time and median CPU time of ``repeats`` calls [s]."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return float(np.median(wall)), float(np.median(cpu))


def _two_second_move(arm, model: CollisionModel, rng: np.random.Generator):
    """A free joint move from rest to a seeded goal, slowed to last about MOVE_SECONDS."""
    for goal in rng.uniform(arm.lower, arm.upper, (200, arm.dof)) * 0.6:
        if model.clearance(goal[None]).value[0] < 0.005:
            continue
        for speed in np.linspace(1.0, 0.1, 10):
            velocity, acceleration = scaled_limits(arm, float(speed))
            trajectory = plan_joint_move(arm.rest, goal, velocity, acceleration)
            if trajectory.duration >= MOVE_SECONDS:
                try:
                    check_trajectory(arm, trajectory, "bench")
                except CollisionError:
                    break
                return trajectory
    raise RuntimeError("no free 2 s move found")


def _collision_table(count: int) -> None:
    """The clearance and motion-check figures of the bundled arms."""
    print("| arm | pairs | one configuration (median) | batched configurations/s | 2 s move check (median) |")
    print("| --- | --- | --- | --- | --- |")
    for name in ("wx250s", "openmanipulator_x"):
        arm = load_arm(name)
        model = CollisionModel(arm.spec)
        rng = np.random.default_rng(SEED)
        batch = rng.uniform(arm.lower, arm.upper, (count, arm.dof))
        model.clearance(batch[:1])
        singles = [
            _median_seconds(lambda one=batch[i : i + 1], model=model: model.clearance(one), 3)
            for i in range(SINGLE_REPEATS)
        ]
        single, single_cpu = np.median(np.array(singles), axis=0)
        batched, batched_cpu = _median_seconds(lambda batch=batch, model=model: model.clearance(batch), 3)
        trajectory = _two_second_move(arm, model, rng)
        check = partial(check_trajectory, arm, trajectory, "bench")
        move, move_cpu = _median_seconds(check, MOVE_REPEATS)
        print(
            f"| {name} ({arm.dof} DOF) | {len(model.pairs)} | {single * 1e6:,.0f} µs ({single_cpu * 1e6:,.0f}) | "
            f"{count / batched:,.0f} ({count / batched_cpu:,.0f}) | "
            f"{move * 1e3:.1f} ms ({move_cpu * 1e3:.1f}; {trajectory.duration:.2f} s move) |"
        )


def _free_targets(arm, count: int) -> np.ndarray:
    """Tool positions of seeded random configurations whose clearance is at least zero."""
    rng = np.random.default_rng(SEED + 1)
    q = rng.uniform(arm.lower, arm.upper, (8 * count, arm.dof))
    free = q[arm.clearance.values(q) >= 0.0][:count]
    return arm.fk(free)[:, :3, 3]


def _ik_table(count: int) -> None:
    """Collision-aware IK against the plain solve on the same collision-free reachable targets (wx250s)."""
    arm = load_arm("wx250s")
    targets = _free_targets(arm, count)
    print(f"\n| wx250s IK, {len(targets)} free targets | solved | median | median CPU |")
    print("| --- | --- | --- | --- |")
    medians = {}
    for label, constraints in (("plain (constraints=())", ()), ("collision-aware (default)", None)):
        wall, cpu, solved = [], [], 0
        for position in targets:
            start, start_cpu = time.perf_counter(), time.process_time()
            found = arm.ik(position, constraints=constraints)
            wall.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
            solved += found.success
        medians[label] = float(np.median(cpu))
        print(
            f"| {label} | {100.0 * solved / len(targets):.2f} % | {np.median(wall) * 1e6:,.0f} µs | "
            f"{np.median(cpu) * 1e6:,.0f} µs |"
        )
    ratio = medians["collision-aware (default)"] / medians["plain (constraints=())"]
    print(f"\ncollision-aware / plain median CPU time: {ratio:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=10_000, help="configurations in the batch")
    parser.add_argument("--ik", type=int, default=2_000, help="IK targets (0: no IK table)")
    args = parser.parse_args()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    _collision_table(args.n)
    if args.ik:
        _ik_table(args.ik)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
