"""Offline verbs, no service and no motion: ``fk``, ``ik`` and ``check``."""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING, Any

from armd.cli.common import (
    EXIT_OK,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
    INVALID_PARAMS,
    add_config_option,
    add_json_option,
    add_verb,
    finite_float,
    load_config,
    print_json,
    report_config_error,
    report_error,
)

if TYPE_CHECKING:
    from armd.spec import ArmSpec

UNREACHABLE = -32001


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the fk, ik and check verbs."""
    fk = add_verb(
        subparsers, "fk", run_fk, summary="tool pose of joint angles",
        description="Print the tool pose of joint angles.",
    )
    fk.add_argument("q", nargs="+", type=finite_float, metavar="Q", help="joint angles [rad, or with --deg]")
    fk.add_argument("--deg", action="store_true", help="angles are in degrees")
    add_config_option(fk)
    add_json_option(fk)

    ik = add_verb(
        subparsers, "ik", run_ik, summary="joint angles that reach a point",
        description="Solve the IK for a target; nothing moves.",
    )
    add_position_arguments(ik)
    add_orientation_options(ik)
    ik.add_argument("--seed", nargs="+", type=finite_float, metavar="Q", help="start from these joint angles [rad]")
    ik.add_argument(
        "--method",
        default="auto",
        choices=("auto", "lm", "jt", "ccd", "scipy"),
        help="solver (default auto: the closed form for a full pose on an arm that has one, else lm)",
    )
    add_config_option(ik)
    add_json_option(ik)

    check = add_verb(
        subparsers, "check", run_check, summary="validate a config", description="Validate a config and summarise it."
    )
    check.add_argument(
        "config_path", nargs="?", metavar="CONFIG", help="a path or a bundled name (default: as --config)"
    )
    add_config_option(check)


def add_position_arguments(parser: argparse.ArgumentParser) -> None:
    """The X Y Z positionals of a target [m] (shared with `reach`); ``target_of`` reads them back."""
    for coordinate in "xyz":
        parser.add_argument(coordinate, type=finite_float, metavar=coordinate.upper(), help=f"tool {coordinate} [m]")


def target_of(args: argparse.Namespace) -> list[float]:
    """The target position [m] given by ``add_position_arguments``."""
    return [args.x, args.y, args.z]


def add_orientation_options(parser: argparse.ArgumentParser) -> None:
    """The mutually exclusive --rpy / --axis / --point-down target options (shared with `reach`)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--rpy", nargs=3, type=finite_float, metavar=("R", "P", "Y"), help="tool orientation [rad]")
    group.add_argument("--axis", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), help="approach direction")
    group.add_argument("--point-down", action="store_true", help="approach axis straight down, (0, 0, -1)")


def run_fk(args: argparse.Namespace) -> int:
    """Print the tool pose for the given joint angles."""
    import numpy as np

    from armd.arm import Arm
    from armd.kinematics.transforms import matrix_to_rpy

    spec = load_config(args)
    if spec is None:
        return EXIT_USAGE
    arm = Arm(spec)
    q = np.radians(args.q) if args.deg else np.array(args.q)
    if q.shape != (arm.dof,):
        report_error(args, f"{arm.spec.name} has {arm.dof} joints, got {q.size} angles", INVALID_PARAMS)
        return EXIT_USAGE
    pose = arm.fk(q)
    rpy = matrix_to_rpy(pose[:3, :3])
    outside = outside_limits(spec, q)
    if args.json:
        print_json(
            {
                "position": pose[:3, 3].tolist(),
                "rotation": pose[:3, :3].tolist(),
                "rpy": list(rpy),
                "outside_limits": outside,
            }
        )
    else:
        for joint in outside:
            sys.stderr.write(f"armd: warning: {limit_text(spec, joint)}; the pose is computed anyway\n")
        x, y, z = pose[:3, 3]
        print(f"position  x {x:+.4f}  y {y:+.4f}  z {z:+.4f}  m")
        print("rpy       " + "  ".join(f"{math.degrees(a):+.2f}" for a in rpy) + "  deg")
    return EXIT_OK


def outside_limits(spec: ArmSpec, q: Any) -> list[dict[str, Any]]:
    """The joints of ``q`` outside their limits: name, value and range [rad or m] (``fk --json``)."""
    return [
        {"joint": joint.name, "value": float(value), "lower": joint.limits.lower, "upper": joint.limits.upper}
        for joint, value in zip(spec.joints, q, strict=True)
        if not joint.limits.lower <= value <= joint.limits.upper
    ]


def limit_text(spec: ArmSpec, entry: dict[str, Any]) -> str:
    """One ``outside_limits`` entry for people, in radians and degrees (metres for a prismatic joint)."""
    from armd.spec import joint_range_text, joint_value_text

    joint_type = next(j.type for j in spec.joints if j.name == entry["joint"])
    value = joint_value_text(entry["value"], joint_type)
    limits = joint_range_text(entry["lower"], entry["upper"], joint_type)
    return f"{entry['joint']} at {value} is outside its limits {limits}"


def run_ik(args: argparse.Namespace) -> int:
    """Solve and print the joint angles; exit 3 when the target is out of reach."""
    from armd.arm import Arm
    from armd.kinematics.transforms import rpy_to_matrix

    spec = load_config(args)
    if spec is None:
        return EXIT_USAGE
    arm = Arm(spec)
    rotation = rpy_to_matrix(*args.rpy) if args.rpy else None
    axis = (0.0, 0.0, -1.0) if args.point_down else args.axis
    try:
        result = arm.ik(target_of(args), rotation, axis=axis, seed=args.seed, method=args.method)
    except ValueError as exc:
        report_error(args, str(exc), INVALID_PARAMS)
        return EXIT_USAGE
    if args.json:
        print_json(
            {
                "q": result.q.tolist(),
                "success": bool(result.success),
                "position_error": float(result.position_error),
                "rotation_error": float(result.rotation_error),
                "iterations": int(result.iterations),
                "timed_out": bool(result.timed_out),
                "reason": result.reason,
                "pair": None if result.pair is None else list(result.pair),
            }
        )
    else:
        print(joint_table(arm.joint_names, result.q))
        verdict = "reached" if result.success else "UNREACHABLE: closest pose found"
        print(
            f"{verdict}: position error {result.position_error * 1000:.3f} mm, "
            f"rotation error {math.degrees(result.rotation_error):.3f} deg, {result.iterations} iterations"
        )
        if result.reason is not None:
            blocked = "" if result.pair is None else f": {result.pair[0]} with {result.pair[1]}"
            print(f"every pose that reaches the target collides{blocked}; this is the closest one clear of it")
        if result.timed_out:
            print(f"timed out: the solve was cut short by ik.time_limit ({arm.spec.ik.time_limit:g} s)")
    return EXIT_OK if result.success else EXIT_UNREACHABLE


def joint_table(names: tuple[str, ...], q: Any) -> str:
    """Joint names and angles in degrees, one per line."""
    width = max(len(n) for n in names)
    return "\n".join(f"{name:<{width}}  {math.degrees(a):+9.3f} deg" for name, a in zip(names, q, strict=True))


def run_check(args: argparse.Namespace) -> int:
    """Print the summary of a valid config, or every problem found (exit 2), the service's own checks included."""
    from armd.cli.check import colliding_poses, collision_summary, summarize
    from armd.collision.model import CollisionModel
    from armd.errors import ConfigError
    from armd.hal.servo_setup import range_problems

    if args.config_path is not None and args.config is not None:
        report_error(args, "check: give the config as CONFIG or as --config, not both", INVALID_PARAMS)
        return EXIT_USAGE
    args.config = args.config_path or args.config
    spec = load_config(args)
    if spec is None:
        return EXIT_USAGE
    problems = range_problems(spec)
    if problems:
        report_config_error(args, ConfigError(problems))
        return EXIT_USAGE
    print(summarize(spec))
    model = CollisionModel(spec)
    print(collision_summary(spec, model))
    problems = colliding_poses(spec, model)
    for problem in problems:
        print(problem, file=sys.stderr)
    return EXIT_USAGE if problems else EXIT_OK
