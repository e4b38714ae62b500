"""IK benchmark: solve rate and time per solve for each bundled arm, method and target kind.

Targets are reachable by construction: the tool pose of seeded random collision-free
configurations within the limits (``free_configurations``: a target only colliding poses meet is
no reachable target). Each is solved from the rest pose and from a seeded random free seed. Then the batched mode
(``Arm.ik_batch``) on the same kind of targets, in solves per second.

    python bench/ik_bench.py                      # everything (a few minutes)
    python bench/ik_bench.py --n 300 --methods lm # quick
    python bench/ik_bench.py --arms panda ur5     # the URDF arms alone
    python bench/ik_bench.py --nearest-only       # the nearest solution against SLSQP alone
    python bench/ik_bench.py --closed-form-only   # the closed form (wx250s full poses) alone
    python bench/ik_bench.py --unreachable-only   # positions beyond each arm's reach alone
    python bench/ik_bench.py --oracle-only --n 10000  # every closed-form branch by FK, and lm on the same
    python bench/ik_bench.py --batch-sizes-only --n 200  # ik_batch against ik in a loop, 1 to 1000 targets
    python bench/ik_bench.py --tail-only          # full poses from the mid seed: p99 against the median

Besides the bundled configs, the arms include real arms' URDFs shipped as test fixtures
(``URDF_ARMS``: a 7-DOF Franka Panda and a 6-DOF UR5), imported with ``armd.load_arm``.

The nearest-solution table compares armd's answer with ``scipy.optimize.minimize(method="SLSQP")``
minimising the same weighted distance ‖q − q_ref‖²_w subject to the task, started at the seed:
the share of targets where armd's distance is within NEAREST_SLACK of SLSQP's (or below it). Both
see the kinematics alone: no comfortable ranges (which outrank nearness by design) and no clearance.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from armd import Arm, load_arm
from armd.description.yaml_reader import bundled_configs
from armd.ik import METHODS
from tests.support.chains import without_comfort
from tests.support.kinematic import without_collisions
from tests.support.slsqp import slsqp_nearest  # the same reference the tests hold armd to

SLOW_METHODS = ("jt", "ccd", "scipy")  # references: they get --n-slow targets
TARGET_SEED = 2024  # the targets' and the random seeds' generator seed
MS = 1e3
LM_SCALE_TARGETS = 1000  # the closed-form table's lm row, for scale, takes at most this many targets
NEAREST_SLACK = 1e-3  # [rad] armd's weighted distance may exceed SLSQP's by this much
NEAREST_ROWS = (("wx250s", "position"), ("panda", "pose"))  # the redundant targets of each arm
SEED_SPREAD = 0.5  # [rad] a nearest-row seed is the target's configuration plus this much noise
REPOSITORY = Path(__file__).resolve().parent.parent
# name → (URDF file in the repository, base link, tip link): arms people know, from their URDFs
URDF_ARMS = {
    "panda": ("tests/support/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),
    "ur5": ("tests/support/urdf/ur5.urdf", "base_link", "tool0"),
}


def load_bench_arm(name: str) -> Arm:
    """A URDF arm of ``URDF_ARMS`` by name, else a bundled config name or a YAML path."""
    if name in URDF_ARMS:
        file, base, tip = URDF_ARMS[name]
        return load_arm(str(REPOSITORY / file), base=base, tip=tip)
    return load_arm(name)


def kinds_of(arm: Arm) -> tuple[str, ...]:
    """Target kinds an arm can take in general: a full pose needs six joints."""
    return ("position", "pose", "axis") if arm.dof >= 6 else ("position", "axis")


def free_configurations(arm: Arm, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` random configurations (count, dof) within the limits, each collision-free (the arm's
    clearance ≥ 0), drawn in blocks of ``count``. An arm without collision pairs, or one whose first
    block has no free configuration at all (a pair always in contact: its geometry needs an allowed
    pair, which the bench says on stderr), gets the configurations unfiltered."""
    found = np.empty((0, arm.dof))
    while len(found) < count:
        q = rng.uniform(arm.lower, arm.upper, size=(count, arm.dof))
        if arm.clearance is not None:
            free = arm.clearance.values(q) >= 0.0
            if not free.any() and not len(found):
                pair = arm.clearance.pair(q[0])
                warning = f"# {arm.spec.name}: no free configuration in {count} draws ({pair} always in contact?)"
                print(warning, file=sys.stderr)
                return q
            q = q[free]
        found = np.vstack([found, q])
    return found[:count]


def targets(arm: Arm, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Tool poses (count, 4, 4) of random collision-free configurations, and random free seeds (count, dof)."""
    q = free_configurations(arm, count, rng)
    seeds = free_configurations(arm, count, rng)
    return arm.fk(q), seeds


def target_arguments(arm: Arm, pose: np.ndarray, kind: str) -> dict:
    """``Arm.ik`` keyword arguments asking for one tool pose as a target of ``kind``."""
    if kind == "pose":
        return {"rotation": pose[:3, :3]}
    if kind == "axis":
        return {"axis": pose[:3, :3] @ arm.chain.approach}
    return {}


def bench_single(
    arm: Arm, method: str, kind: str, poses: np.ndarray, seeds: np.ndarray | None, **options: object
) -> dict:
    """Solve every target one by one (``options`` to ``Arm.ik``); rate, time percentiles [ms], mean
    iterations and restarts."""
    times, iterations, restarts, solved = [], [], [], 0
    for index, pose in enumerate(poses):
        seed = None if seeds is None else seeds[index]
        arguments = target_arguments(arm, pose, kind)
        start = time.perf_counter()
        result = arm.ik(pose[:3, 3], seed=seed, method=method, **arguments, **options)
        times.append(time.perf_counter() - start)
        iterations.append(result.iterations)
        restarts.append(result.restarts)
        solved += result.success
    times_ms = np.array(times) * MS
    return {
        "rate": solved / len(poses),
        "median": float(np.median(times_ms)),
        "p90": float(np.percentile(times_ms, 90)),
        "p99": float(np.percentile(times_ms, 99)),
        "iterations": float(np.mean(iterations)),
        "restarts": float(np.mean(restarts)),
    }


def bench_batch(arm: Arm, kind: str, poses: np.ndarray, seeds: np.ndarray | None, method: str = "auto") -> dict:
    """Solve all targets in one ``ik_batch`` call; solves per second and rate."""
    rotations = poses[:, :3, :3] if kind == "pose" else None
    gc.collect()  # the single solves before leave garbage whose collection would land in this call
    start = time.perf_counter()
    result = arm.ik_batch(poses[:, :3, 3], rotations, seeds=seeds, method=method)
    elapsed = time.perf_counter() - start
    return {
        "rate": result.solve_rate,
        "per_second": len(poses) / elapsed,
        "iterations": float(np.mean(result.iterations)),
    }


def bench_nearest(arm: Arm, kind: str, count: int, rng: np.random.Generator) -> dict:
    """armd against SLSQP on redundant targets from seeds near a solution: share within the slack, times."""
    q = free_configurations(arm, count, rng)
    seeds = np.clip(q + rng.normal(0.0, SEED_SPREAD, q.shape), arm.lower, arm.upper)
    weights = arm.model.distance_weights
    within = compared = solved = 0
    times = []
    for pose, seed in zip(arm.fk(q), seeds, strict=True):
        start = time.perf_counter()
        result = arm.ik(pose[:3, 3], seed=seed, **target_arguments(arm, pose, kind))
        times.append(time.perf_counter() - start)
        solved += result.success
        reference = slsqp_nearest(arm, pose, kind, seed)
        if reference is None or not result.success:
            continue
        compared += 1
        ours, theirs = (float(np.sqrt((x - seed) @ (weights * (x - seed)))) for x in (result.q, reference))
        within += ours <= theirs + NEAREST_SLACK
    times_ms = np.array(times) * MS
    return {
        "solved": solved / count,
        "compared": compared,
        "within": within / max(compared, 1),
        "median": float(np.median(times_ms)),
        "p99": float(np.percentile(times_ms, 99)),
    }


def load_average() -> str:
    """The machine's load averages over 1, 5 and 15 minutes (the wall-clock tables' context)."""
    return ", ".join(f"{value:.2f}" for value in os.getloadavg())


BATCH_SIZE_ROWS = (("wx250s", "pose"), ("wx250s", "position"), ("openmanipulator_x", "position"), ("panda", "pose"))
BATCH_SIZES = (1, 2, 8, 16, 100, 1000)


Run = Callable[[Arm, str, np.ndarray, np.ndarray], "list[np.ndarray] | np.ndarray"]  # the targets' q, timed


def loop_q(arm: Arm, kind: str, poses: np.ndarray, seeds: np.ndarray) -> list[np.ndarray]:
    """The targets through ``ik``, one call each: the answers' q (a list: its array is made after the clock)."""
    return [
        arm.ik(pose[:3, 3], seed=seed, constraints=(), **target_arguments(arm, pose, kind)).q
        for pose, seed in zip(poses, seeds, strict=True)
    ]


def batch_q(arm: Arm, kind: str, poses: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The targets through one ``ik_batch`` call: the answers' q (N, dof)."""
    return arm.ik_batch(poses[:, :3, 3], poses[:, :3, :3] if kind == "pose" else None, seeds=seeds, constraints=()).q


def print_batch_sizes(repeats: int, solves: int) -> None:
    """``ik_batch`` against ``ik`` in a loop on the same targets from random seeds, at each of BATCH_SIZES:
    solves per second of each (the best of ``repeats`` runs over at least ``solves`` targets), their ratio,
    and the noise: the larger spread of either's runs, (best − worst) / best. The two take turns on each
    chunk of N targets, which goes first alternating, so that a change of load weighs on both alike. The
    kinematics alone (no clearance), so that the rows time the batch's own work and stay short."""
    print(f"\n## ik_batch against ik in a loop (method auto, random seeds, no clearance), solves/s, best of {repeats}"
          f" (load average {load_average()})")  # fmt: skip
    print(f"{'arm':<18} {'target':<9} {'N':>6} {'ik loop':>9} {'ik_batch':>9} {'batch/loop':>10} {'spread':>7}"
          f" {'same q':>7}")  # fmt: skip
    for name, kind in BATCH_SIZE_ROWS:
        arm = load_bench_arm(name)
        for size in BATCH_SIZES:
            calls = max(1, solves // size)
            poses, seeds = targets(arm, size * calls, np.random.default_rng(TARGET_SEED))
            chunks = [(poses[i : i + size], seeds[i : i + size]) for i in range(0, size * calls, size)]
            runs: list[tuple[str, Run]] = [("loop", loop_q), ("batch", batch_q)]
            rates: dict[str, list[float]] = {"loop": [], "batch": []}
            same = True
            for _ in range(repeats):
                spent = {"loop": 0.0, "batch": 0.0}
                gc.collect()
                for block, block_seeds in chunks:
                    answers: dict[str, list[np.ndarray] | np.ndarray] = {}
                    for key, run in runs:
                        start = time.perf_counter()
                        answers[key] = run(arm, kind, block, block_seeds)
                        spent[key] += time.perf_counter() - start
                    runs.reverse()  # the other goes first next time
                    same &= bool(np.allclose(answers["batch"], answers["loop"], atol=1e-9))
                for key, seconds in spent.items():
                    rates[key].append(size * calls / seconds)
            loop_best, batch_best = max(rates["loop"]), max(rates["batch"])
            spread = max(1.0 - min(values) / max(values) for values in rates.values())
            print(
                f"{name:<18} {kind:<9} {size:>6} {loop_best:>9.0f} {batch_best:>9.0f} {batch_best / loop_best:>10.3f}"
                f" {spread:>7.1%} {'yes' if same else 'no':>7}",
                flush=True,
            )


def print_closed_form(count: int) -> None:
    """The closed-form table: wx250s full poses through ``method="auto"`` (all 8 branches, the choice,
    the FK check), and two parts every such solve contains: the branches alone, from the rest pose,
    and the clearance check of the answer (one configuration, nothing remembered); the same targets
    through lm for scale."""
    arm = load_bench_arm("wx250s")
    skeleton = arm.model.closed_form
    poses, _ = targets(arm, count, np.random.default_rng(TARGET_SEED))
    clearance = arm.clearance
    assert clearance is not None  # the bundled wx250s has collision pairs
    answers = [arm.ik(pose[:3, 3], pose[:3, :3]).q[None] for pose in poses]
    print(f"\n## closed form, wx250s full pose, {count} targets from rest (µs; load average {load_average()})")
    print(f"{'what':<32} {'solved':>8} {'median':>9} {'p99':>9}")
    rows = {
        "auto (closed form)": lambda index, pose: arm.ik(pose[:3, 3], pose[:3, :3]),
        "branches only": lambda index, pose: skeleton.branches(pose[:3, 3], pose[:3, :3], arm.rest),
        "clearance of the answer": lambda index, pose: clearance.model.clearance(answers[index]),
        "lm": lambda index, pose: arm.ik(pose[:3, 3], pose[:3, :3], method="lm"),
    }
    for name, call in rows.items():
        times, solved = [], 0
        row_poses = poses[:LM_SCALE_TARGETS] if name == "lm" else poses
        for index, pose in enumerate(row_poses):
            start = time.perf_counter()
            answer = call(index, pose)
            times.append(time.perf_counter() - start)
            solved += bool(getattr(answer, "success", True))
        micro = np.array(times) * 1e6
        label, rate = f"{name} ({len(row_poses)})", solved / len(row_poses) * 100
        print(f"{label:<32} {rate:>7.2f}% {np.median(micro):>9.1f} {np.percentile(micro, 99):>9.1f}")
    for start, seeds in (("rest", None), ("random", targets(arm, count, np.random.default_rng(TARGET_SEED))[1])):
        row = bench_batch(arm, "pose", poses, seeds)
        print(f"ik_batch, from {start}: {row['per_second']:,.0f} solves/s, {row['rate'] * 100:.2f}% solved")


ORACLE_ROWS = (("wx250s", "pose"), ("openmanipulator_x", "pose"), ("openmanipulator_x", "position"))


def print_oracle(count: int) -> None:
    """The closed forms as an oracle: on ``count`` reachable targets per row, the largest FK error of
    any branch, and how often ``lm`` solves a target the closed form has a branch within the limits for:
    on the kinematics alone (the oracle: the closed form's branches know no collisions), and with the
    arm's clearance (the targets are the tool poses of collision-free configurations), next to ``auto``."""
    from armd.ik.closed_form.choice import ranked
    from armd.ik.objective import Objective
    from armd.ik.target import make_target

    print(f"\n## closed form as an oracle, {count} reachable targets per row, from rest")
    print(f"{'arm':<18} {'target':<9} {'branches':>9} {'max FK error':>13} {'in limits':>10} {'lm solved':>10} "
          f"{'with clearance: lm':>19} {'auto':>6}")
    for name, kind in ORACLE_ROWS:
        arm = load_bench_arm(name)
        poses, _ = targets(arm, count, np.random.default_rng(TARGET_SEED))
        branches, worst, exists, solved, solved_clear, auto_clear = 0, 0.0, 0, 0, 0, 0
        for pose in poses:
            target = make_target(pose[:3, 3], pose[:3, :3] if kind == "pose" else None)
            solutions = arm.model.closed_form.solutions(target, arm.rest.tolist())
            found = np.array(solutions.branches).reshape(-1, arm.dof)
            reached = arm.fk(found)
            error = reached - pose if kind == "pose" else reached[:, :3, 3] - pose[:3, 3]
            branches += len(found)
            worst = max(worst, float(np.abs(error).max(initial=0.0)))
            objective = Objective(arm.chain, target, arm.model.settings, arm.model.limits(0.0), arm.rest)
            if ranked(solutions, objective, arm.model.distance_weights):
                exists += 1
                solved += arm.ik(pose[:3, 3], target.rotation, method="lm", constraints=()).success
                solved_clear += arm.ik(pose[:3, 3], target.rotation, method="lm").success
                auto_clear += arm.ik(pose[:3, 3], target.rotation).success
        print(f"{name:<18} {kind:<9} {branches:>9} {worst:>13.2e} {exists:>10} {solved:>10} {solved_clear:>19} "
              f"{auto_clear:>6}", flush=True)


def print_unreachable(names: list[str], count: int, kinds: Sequence[str] = ("position", "pose")) -> None:
    """Positions 5 % to 100 % beyond each arm's reach bound, in random directions, from rest, alone or
    with the tool rotation of a random configuration (``pose``): time per solve [ms], then the full
    search for the closest-approach check: 50 restarts from the named and random starts alone (no pooled
    starts, no early end on agreeing attempts); "within 1 mm" compares the position errors."""
    import armd.ik.model as model_module

    print(f"\n## out of reach: {count} targets per arm beyond its reach bound, from rest (ms; cpu: process time)")
    print(
        f"{'arm':<18} {'target':<9} {'restarts':<8} {'median':>8} {'p99':>8} {'cpu med':>8} {'cpu p99':>8} "
        f"{'within 1 mm of 50 restarts':>27}"
    )
    names_of = ("UNREACHABLE_RESTARTS", "UNREACHABLE_AGREEING", "POOLED_STARTS")
    early = tuple(getattr(model_module, name) for name in names_of)
    for name in names:
        arm = load_bench_arm(name)
        rng = np.random.default_rng(TARGET_SEED)
        directions = rng.normal(size=(count, 3))
        directions /= np.linalg.norm(directions, axis=1)[:, None]
        points = arm.model.base_point + directions * arm.model.reach * rng.uniform(1.05, 2.0, size=(count, 1))
        rotations = arm.fk(rng.uniform(arm.lower, arm.upper, size=(count, arm.dof)))[:, :3, :3]
        for kind in kinds:
            rows = {}
            for values in (early, (arm.model.settings.restarts, 0, 0)):  # early, then the full search
                for constant, value in zip(names_of, values, strict=True):
                    setattr(model_module, constant, value)
                times, cpu, errors = [], [], []
                for point, rotation in zip(points, rotations, strict=True):
                    start, start_cpu = time.perf_counter(), time.process_time()
                    errors.append(arm.ik(point, rotation if kind == "pose" else None).position_error)
                    times.append(time.perf_counter() - start)
                    cpu.append(time.process_time() - start_cpu)
                rows[values[0]] = (np.array(times) * MS, np.array(cpu) * MS, np.array(errors))
            for constant, value in zip(names_of, early, strict=True):
                setattr(model_module, constant, value)
            (early_times, _, early_errors), (_, _, full) = rows.values()
            within = float(np.mean(early_errors <= full + 1e-3)) * 100
            for restarts, (times_ms, cpu_ms, _) in rows.items():
                print(
                    f"{arm.spec.name:<18} {kind:<9} {restarts:<8} {np.median(times_ms):>8.2f} "
                    f"{np.percentile(times_ms, 99):>8.2f} {np.median(cpu_ms):>8.2f} {np.percentile(cpu_ms, 99):>8.2f} "
                    f"{(f'{within:.1f} %' if times_ms is early_times else ''):>27}",
                    flush=True,
                )


TAIL_ROWS = ("panda", "ur5")  # a 7-DOF arm and a 6-DOF industrial one, from their URDFs
TAIL_RATIO = 6.0  # the target: p99 at most this many medians (TRAC-IK's on the same kind of rows)


def print_tail(count: int) -> None:
    """The numerical solver's tail: full poses from the middle of the limits (the peers' usual seed),
    the kinematics alone (no clearance: the peers have none), p99 against the median."""
    print(f"\n## tail: full poses from the mid seed, kinematics only, {count} targets (ms)")
    print(f"# target: p99 at most {TAIL_RATIO:g} medians")
    print(f"{'arm':<10} {'solved':>8} {'median':>8} {'p90':>8} {'p99':>8} {'p99/med':>8} {'iters':>6} {'restarts':>8}")
    for name in TAIL_ROWS:
        arm = load_bench_arm(name)
        poses, _ = targets(arm, count, np.random.default_rng(TARGET_SEED))
        mid = np.tile((arm.lower + arm.upper) / 2.0, (count, 1))
        arm.ik(poses[0][:3, 3], poses[0][:3, :3], constraints=())  # warm up
        row = bench_single(arm, "auto", "pose", poses, mid, constraints=())
        print(
            f"{name:<10} {row['rate'] * 100:>7.2f}% {row['median']:>8.3f} {row['p90']:>8.3f} {row['p99']:>8.3f} "
            f"{row['p99'] / row['median']:>8.1f} {row['iterations']:>6.1f} {row['restarts']:>8.2f}",
            flush=True,
        )


def print_nearest(count: int) -> None:
    """The nearest-solution table: armd against SLSQP on each of NEAREST_ROWS."""
    print(f"\n## nearest solution against SLSQP (seed = target's q + N(0, {SEED_SPREAD}) rad)")
    print(f"{'arm':<10} {'target':<9} {'N':>6} {'solved':>8} {'compared':>8} {'within':>8} {'median':>8} {'p99':>8}")
    for name, kind in NEAREST_ROWS:
        arm = without_collisions(without_comfort(load_bench_arm(name).spec))  # nearness alone, as SLSQP's
        row = bench_nearest(arm, kind, count, np.random.default_rng(TARGET_SEED))
        print(
            f"{name:<10} {kind:<9} {count:>6} {row['solved'] * 100:>7.2f}% {row['compared']:>8} "
            f"{row['within'] * 100:>7.2f}% {row['median']:>8.3f} {row['p99']:>8.3f}",
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    """Parse the flags, run the selected benchmarks, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="targets per row for lm (default 2000)")
    parser.add_argument("--n-slow", type=int, default=200, help="targets per row for jt, ccd, scipy (default 200)")
    parser.add_argument("--batch-n", type=int, default=10000, help="targets for the batched mode (default 10000)")
    parser.add_argument(
        "--arms", nargs="+", default=None, help=f"bundled names, paths or {', '.join(URDF_ARMS)} (default: all)"
    )
    parser.add_argument("--methods", nargs="+", default=["auto", *METHODS], choices=["auto", *METHODS])
    parser.add_argument(
        "--kinds", nargs="+", default=["position", "pose", "axis"], choices=["position", "pose", "axis"]
    )
    parser.add_argument("--no-batch", action="store_true", help="skip the batched mode")
    parser.add_argument("--nearest-n", type=int, default=2000, help="targets per nearest-solution row (default 2000)")
    parser.add_argument("--nearest-only", action="store_true", help="only the nearest solution against SLSQP")
    parser.add_argument("--closed-form-only", action="store_true", help="only the closed-form table")
    parser.add_argument("--unreachable-only", action="store_true", help="only the out-of-reach table")
    parser.add_argument("--oracle-only", action="store_true", help="only the closed forms against FK and lm")
    parser.add_argument("--batch-sizes-only", action="store_true", help="only ik_batch against an ik loop by size")
    parser.add_argument("--tail-only", action="store_true", help="only the tail rows (full poses from the mid seed)")
    args = parser.parse_args(argv)

    print(
        f"# armd IK benchmark: python {platform.python_version()}, numpy {np.__version__}, "
        f"{os.cpu_count()} CPUs, {platform.machine()}"
    )
    print(f"# command: python bench/ik_bench.py {' '.join(argv if argv is not None else sys.argv[1:])}")
    print("# thresholds: the arm's IK settings (default 1e-4 m, 1e-3 rad); times per solve in ms")
    if args.nearest_only:
        print_nearest(args.nearest_n)
        return 0
    if args.closed_form_only:
        print_closed_form(args.n)
        return 0
    if args.batch_sizes_only:
        print_batch_sizes(3, args.n)
        return 0
    if args.tail_only:
        print_tail(args.n)
        return 0
    if args.oracle_only:
        print_oracle(args.n)
        return 0
    if args.unreachable_only:
        print_unreachable(args.arms or [*bundled_configs(), *URDF_ARMS], args.n)
        return 0
    for name in args.arms or [*bundled_configs(), *URDF_ARMS]:
        arm = load_bench_arm(name)
        kinds = [kind for kind in kinds_of(arm) if kind in args.kinds]
        print(f"\n## {arm.spec.name} ({arm.dof} DOF)")
        print(
            f"{'method':<7} {'target':<9} {'start':<7} {'N':>6} {'solved':>8} {'median':>8} {'p90':>8} {'p99':>8} "
            f"{'iters':>6} {'restarts':>8}"
        )
        for method in args.methods:
            count = args.n_slow if method in SLOW_METHODS else args.n
            for kind in kinds:
                poses, seeds = targets(arm, count, np.random.default_rng(TARGET_SEED))
                arm.ik(poses[0][:3, 3], method=method, **target_arguments(arm, poses[0], kind))  # warm up
                for start, start_seeds in (("rest", None), ("random", seeds)):
                    row = bench_single(arm, method, kind, poses, start_seeds)
                    print(
                        f"{method:<7} {kind:<9} {start:<7} {count:>6} {row['rate'] * 100:>7.2f}% {row['median']:>8.3f} "
                        f"{row['p90']:>8.3f} {row['p99']:>8.3f} {row['iterations']:>6.1f} {row['restarts']:>8.2f}",
                        flush=True,
                    )
        if args.no_batch:
            continue
        print(f"\nbatched (ik_batch), {args.batch_n} targets per call")
        print(f"{'method':<7} {'target':<9} {'start':<7} {'solved':>8} {'solves/s':>9} {'iters':>6}")
        for method in ("auto", "lm"):
            for kind in [k for k in kinds if k != "axis"]:
                poses, seeds = targets(arm, args.batch_n, np.random.default_rng(TARGET_SEED))
                bench_batch(arm, kind, poses[:16], None, method)  # warm up
                for start, start_seeds in (("rest", None), ("random", seeds)):
                    row = bench_batch(arm, kind, poses, start_seeds, method)
                    print(
                        f"{method:<7} {kind:<9} {start:<7} {row['rate'] * 100:>7.2f}% {row['per_second']:>9.0f} "
                        f"{row['iterations']:>6.1f}",
                        flush=True,
                    )
    if args.arms is None:
        print_closed_form(args.n)
        print_batch_sizes(3, 1000)
        print_tail(args.n)
        print_unreachable([*bundled_configs(), *URDF_ARMS], args.n)
        print_nearest(args.nearest_n)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
