"""URDF verbs: ``urdf2yaml`` (a URDF chain → a commented armd config) and ``yaml2urdf`` (an armd config → URDF)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from armd.cli.common import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, INVALID_PARAMS, add_verb, report_error


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the urdf2yaml and yaml2urdf verbs."""
    to_yaml = add_verb(
        subparsers,
        "urdf2yaml",
        run_urdf2yaml,
        summary="turn a URDF chain into an armd config",
        description="Write a commented armd YAML config of the chain from --base to --tip of a URDF file. "
        "The servo mapping is left for you to fill in (marked TODO servo), unless --servo-ids gives it.",
    )
    to_yaml.add_argument("urdf", metavar="URDF", help="a URDF file (run xacro first on a .xacro)")
    to_yaml.add_argument("--base", required=True, metavar="B", help="the link the arm is mounted on")
    to_yaml.add_argument("--tip", required=True, metavar="T", help="the tool link (any link below the last joint)")
    to_yaml.add_argument("-o", "--output", metavar="FILE", help="write here instead of to stdout")
    to_yaml.add_argument(
        "--servo-ids", nargs="+", type=int, metavar="ID", help="one bus id per joint, in chain order (offsets 0)"
    )
    to_yaml.add_argument("--servo-model", metavar="M", help="model of those servos (default: XM430-W350)")

    to_urdf = add_verb(
        subparsers,
        "yaml2urdf",
        run_yaml2urdf,
        summary="turn an armd config into a URDF",
        description="Write a URDF of an armd arm (links, joints, limits, cylinders) for URDF viewers.",
    )
    to_urdf.add_argument("config", metavar="CONFIG", help="an armd config: a path or a bundled name")
    to_urdf.add_argument("-o", "--output", metavar="FILE", help="write here instead of to stdout")


def run_urdf2yaml(args: argparse.Namespace) -> int:
    """Convert, print the import's notes on stderr, and write the YAML."""
    from armd.description.urdf_reader import read_urdf
    from armd.description.urdf_to_yaml import import_to_yaml
    from armd.description.yaml_writer import DEFAULT_SERVO_MODEL
    from armd.errors import ConfigError

    try:
        imported = read_urdf(args.urdf, base=args.base, tip=args.tip)
        model = args.servo_model or DEFAULT_SERVO_MODEL
        text = import_to_yaml(imported, servo_ids=args.servo_ids, servo_model=model)
    except (ConfigError, ValueError) as error:
        report_error(args, str(error), INVALID_PARAMS)
        return EXIT_USAGE
    for note in imported.notes:
        sys.stderr.write(f"armd: note: {note}\n")
    for warning in imported.contacts.warnings():
        sys.stderr.write(f"armd: warning: {warning}\n")
    if args.servo_ids is None:
        sys.stderr.write("armd: note: servo mapping left for you: fill in each 'TODO servo' line\n")
    return _write(args, text)


def run_yaml2urdf(args: argparse.Namespace) -> int:
    """Load and validate the config, then write its URDF."""
    from armd.description.urdf_writer import spec_to_urdf
    from armd.description.yaml_reader import load_spec, resolve_config
    from armd.errors import ConfigError

    try:
        spec = load_spec(resolve_config(args.config))
    except ConfigError as error:
        report_error(args, str(error), INVALID_PARAMS)
        return EXIT_USAGE
    return _write(args, spec_to_urdf(spec))


def _write(args: argparse.Namespace, text: str) -> int:
    """The text to --output, or to stdout; a file that cannot be written is a runtime failure."""
    if args.output is None:
        sys.stdout.write(text)
        sys.stdout.flush()
        return EXIT_OK
    try:
        Path(args.output).write_text(text, encoding="utf-8")
    except OSError as error:
        report_error(args, f"cannot write {args.output}: {error.strerror or error}", INVALID_PARAMS)
        return EXIT_FAILURE
    sys.stderr.write(f"armd: wrote {args.output}\n")
    return EXIT_OK
