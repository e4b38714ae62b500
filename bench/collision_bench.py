"""Collision benchmark: clearance of one configuration, of a batch, and the check of a 2 s joint move.

    python bench/collision_bench.py            # the bundled arms, every figure
    python bench/collision_bench.py --n 2000   # a smaller batch

Configurations are seeded uniform draws within the limits; the joint move goes from the rest pose
to a seeded free goal at the speed that makes it last about 2 s. Targets from the collision issue:
one configuration ≤ 40 µs median (6-DOF arm with gripper), ≥ 500,000 configurations/s batched,
≤ 5 ms for checking a 2 s move.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from armd import load_arm
from armd.collision.model import CollisionModel
from armd.errors import CollisionError
from armd.motion.collision_check import check_trajectory
from armd.motion.profile import plan_joint_move, scaled_limits

SEED = 2026
SINGLE_REPEATS = 300  # single-configuration calls timed for the median
MOVE_SECONDS = 2.0  # the checked move's target duration [s]
MOVE_REPEATS = 5


def _median_seconds(function, repeats: int) -> float:
    """Median wall time of ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=10_000, help="configurations in the batch")
    args = parser.parse_args()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    print("| arm | pairs | one configuration (median) | batched configurations/s | 2 s move check (median) |")
    print("| --- | --- | --- | --- | --- |")
    for name in ("wx250s", "openmanipulator_x"):
        arm = load_arm(name)
        model = CollisionModel(arm.spec)
        rng = np.random.default_rng(SEED)
        batch = rng.uniform(arm.lower, arm.upper, (args.n, arm.dof))
        one = batch[:1]
        model.clearance(one)
        single = _median_seconds(lambda one=one, model=model: model.clearance(one), SINGLE_REPEATS)
        batched = _median_seconds(lambda batch=batch, model=model: model.clearance(batch), 3)
        trajectory = _two_second_move(arm, model, rng)
        move = _median_seconds(lambda arm=arm, path=trajectory: check_trajectory(arm, path, "bench"), MOVE_REPEATS)
        print(
            f"| {name} ({arm.dof} DOF) | {len(model.pairs)} | {single * 1e6:,.0f} µs | "
            f"{args.n / batched:,.0f} | {move * 1e3:.1f} ms ({trajectory.duration:.2f} s move) |"
        )


if __name__ == "__main__":
    main()
