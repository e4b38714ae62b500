"""``armd calibrate``: find each joint's servo offset, direction and limits by moving the limp arm by hand.

An offline verb, like ``setup-servo``: it opens the bus itself (``--port``, default the config's),
so the service must not be running on it. Calibration needs what the service does not give and
should not: raw ticks in no calibration at all, EEPROM writes (Homing Offset and Drive Mode are
cleared so that the config holds the only calibration), and an arm limp for minutes; and the
service's joint space, limits and collision checks are all built on the calibration being
replaced, so it is restarted on the new config afterwards in any case.

The steps: torque off; the arm put in the reference pose (drawn and described; the config's rest
pose, which an arm can be laid into repeatably, unless ``--pose`` names another, or ``zero``);
every servo read; then per joint a move by hand in its positive direction (its ``direction``)
and a sweep to each end of its travel (its limits, ``--margin`` inside); offsets from the
reference readings; the poses checked against the new limits; the config diff shown, and written
on confirmation with its comments kept. Every question is a line on stdout starting with
``? [STEP]``, answered by a line read from stdin, or from ``--answers FILE``: a script can drive it.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from armd.cli.common import (
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_USAGE,
    INVALID_PARAMS,
    add_config_option,
    add_json_option,
    add_verb,
    finite_float,
    load_config,
    print_json,
    report_error,
)

if TYPE_CHECKING:
    from armd.hal.calibration import JointCalibration
    from armd.hal.calibration_link import CalibrationLink
    from armd.spec import ArmSpec

SUMMARY = "calibrate the servos' offsets, directions and the joint limits by moving the limp arm by hand"
ATTEMPTS = 3
"""How many times a step is asked again when its answer cannot be used (no move, the wrong joint)."""
BUS_FAILURE = -32000
REFUSED = -32010


class Aborted(Exception):
    """The user (or the script) ended the calibration: nothing was written."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the calibrate verb."""
    parser = add_verb(subparsers, "calibrate", run_calibrate, summary=SUMMARY, description=(
        SUMMARY[0].upper() + SUMMARY[1:] + ". Opens the bus itself: stop the service first. Questions are "
        "lines starting with '? [STEP]' on stdout, answered by lines on stdin (or --answers FILE); the "
        "config's diff is shown and written only when the last answer is 'y'."))
    add_config_option(parser)
    parser.add_argument("--port", metavar="P", help="serial device (default: the config's bus port)")
    parser.add_argument("--baud", type=int, metavar="B", help="baud rate (default: the config's)")
    parser.add_argument("--pose", metavar="NAME",
                        help="the reference pose: rest (the default when the config has one), zero, or a named pose")
    parser.add_argument("--margin", type=finite_float, default=math.radians(2.0), metavar="RAD",
                        help="how far inside each swept end the limit goes [rad, or with a deg suffix] (default 2deg)")
    parser.add_argument("--answers", metavar="FILE", help="read the answers from FILE instead of stdin")
    add_json_option(parser)


def run_calibrate(args: argparse.Namespace) -> int:
    """Walk through the calibration; exit 0 written (or declined), 1 bus failure or refused, 2 usage."""
    from armd.description.locate import bundled_dir

    spec = load_config(args)
    if spec is None:
        return EXIT_USAGE
    path = Path(spec.source).resolve()
    if path.parent == bundled_dir().resolve():
        report_error(args, f"{path} is a bundled config; copy it (e.g. to /etc/armd/arm.yaml) and calibrate "
                     "that with --config", INVALID_PARAMS)
        return EXIT_USAGE
    reference = _reference_pose(args, spec)
    if reference is None:
        return EXIT_USAGE
    if not args.margin >= 0.0:
        report_error(args, f"--margin: must not be negative, got {args.margin:g}", INVALID_PARAMS)
        return EXIT_USAGE
    try:
        answers: TextIO = open(args.answers, encoding="utf-8") if args.answers else sys.stdin  # noqa: SIM115
    except OSError as error:
        report_error(args, f"--answers: {error}", INVALID_PARAMS)
        return EXIT_USAGE
    with answers:
        session = Session(args, spec, path, reference, answers, sys.stderr if args.json else sys.stdout)
        return session.run()


def _reference_pose(args: argparse.Namespace, spec: ArmSpec) -> tuple[str, tuple[float, ...]] | None:
    """(name, q) of the reference pose; None after reporting an unknown name."""
    name = args.pose or ("rest" if spec.rest else "zero")
    if name == "zero":
        return name, (0.0,) * spec.dof
    if name == "rest" and spec.rest:
        return name, tuple(spec.rest)
    if name in spec.poses:
        return name, tuple(spec.poses[name])
    known = ", ".join(["zero", *(["rest"] if spec.rest else []), *spec.poses])
    report_error(args, f"--pose: no pose {name!r} in {spec.source} (poses: {known})", INVALID_PARAMS)
    return None


class Session:
    """One calibration: the questions, the readings and the result."""

    def __init__(self, args: argparse.Namespace, spec: ArmSpec, path: Path, reference: tuple[str, tuple[float, ...]],
                 answers: TextIO, out: TextIO) -> None:
        self.args, self.spec, self.path = args, spec, path
        self.pose_name, self.q_ref = reference
        self.answers, self.out = answers, out

    def say(self, text: str = "") -> None:
        """A line for the user."""
        self.out.write(text + "\n")
        self.out.flush()

    def ask(self, step: str, question: str) -> str:
        """Ask; the answer line, stripped; Aborted at the end of the answers or on 'q'."""
        self.say(f"? [{step}] {question}")
        line = self.answers.readline()
        if not line:
            raise Aborted(f"no answer to [{step}] (end of input)")
        if line.strip().lower() in ("q", "quit"):
            raise Aborted(f"quit at [{step}]")
        return line.strip()

    def run(self) -> int:
        """The whole walk-through, with its errors reported."""
        from armd.errors import BusError, ConfigError
        from armd.hal.calibration import CalibrationRefused

        try:
            return self._run()
        except Aborted as stop:
            report_error(self.args, f"calibration stopped, nothing written: {stop}", REFUSED)
        except CalibrationRefused as refused:
            report_error(self.args, "calibration refused, nothing written:\n  " + "\n  ".join(refused.problems),
                         REFUSED, {"problems": refused.problems})
        except BusError as error:
            report_error(self.args, f"calibration stopped, nothing written: {error}", BUS_FAILURE)
        except (ConfigError, OSError) as error:
            report_error(self.args, f"{self.path}: {error}", INVALID_PARAMS)
            return EXIT_USAGE
        return EXIT_FAILURE

    def _run(self) -> int:
        """The steps; raises what ``run`` reports."""
        from armd.hal.calibration import calibrated_spec
        from armd.hal.calibration_link import CalibrationLink

        servos = [servo for joint in self.spec.joints for servo in joint.servos]
        port = self.args.port or self.spec.bus.port
        with CalibrationLink(port, self.args.baud or self.spec.bus.baudrate, servos) as link:
            link.check_models()
            self.ask("torque-off", "Torque goes off on every joint servo now: hold the arm, it will fall. "
                     "Press Enter when you hold it.")
            link.release()
            found = link.clear_servo_calibration()
            for servo in found:
                reverse = ", Drive Mode reverse bit" if servo.reversed else ""
                self.say(f"servo {servo.id}: cleared what another tool left in it (Homing Offset "
                         f"{servo.homing_offset}{reverse}); the config now holds its calibration")
            written = False
            try:
                reference = self._reference(link)
                results = [self._joint(link, index, reference) for index in range(self.spec.dof)]
                for result in results:
                    for note in result.notes:
                        self.say(f"{result.joint.name}: {note}")
                written = self._write(calibrated_spec(self.spec, results), results)
            finally:
                if found and not written:  # the old config was calibrated with them: leave the servos as found
                    link.restore(found)
                    self.say("put back the Homing Offset and Drive Mode found in servo(s) "
                             + ", ".join(str(servo.id) for servo in found))
        return EXIT_OK

    def _reference(self, link: CalibrationLink) -> dict[int, int]:
        """Show the reference pose, wait for the arm to be in it, and read every servo."""
        from armd.cli.pose_drawing import described, side_view

        self.say(f"Reference pose: {self.pose_name!r}, seen from the arm's right side (# base, 1-9 joints, T tool):")
        for line in side_view(self.spec, self.q_ref):
            self.say("    " + line)
        for line in described(self.spec, self.q_ref):
            self.say("  " + line)
        self.ask("reference", f"Put the arm in the {self.pose_name} pose as exactly as you can, then press Enter.")
        return link.read_ticks()

    def _joint(self, link: CalibrationLink, index: int, reference: dict[int, int]) -> JointCalibration:
        """One joint's direction move and sweep (or 'keep' for its configured limits), then its calibration."""
        from armd.cli.pose_drawing import positive_words
        from armd.hal.calibration import calibrate_joint

        joint = self.spec.joints[index]
        words = positive_words(self.spec, self.q_ref, index)
        move = self._must_move(link, index, f"direction {joint.name}",
                               f"Move {joint.name} (joint {index + 1}) by hand in its positive direction, "
                               f"about 20 deg: {words}. Then press Enter.")
        first = self._moved(link, index, f"end-1 {joint.name}",
                            f"Move {joint.name} slowly to one end of its travel and hold it there, then press Enter "
                            "(or answer 'keep' to keep its configured limits, for a joint with no end stop).",
                            may_keep=True)
        if first is None:
            return calibrate_joint(joint, self.q_ref[index], reference, move, None, self.args.margin)
        second = self._must_move(link, index, f"end-2 {joint.name}",
                                 f"Move {joint.name} slowly to the other end of its travel, then press Enter.")
        return calibrate_joint(joint, self.q_ref[index], reference, move, (first[1], second[1]), self.args.margin)

    def _must_move(self, link: CalibrationLink, index: int, step: str,
                   question: str) -> tuple[dict[int, int], dict[int, int]]:
        """``_moved`` where 'keep' is no answer."""
        readings = self._moved(link, index, step, question)
        assert readings is not None, "only may_keep gives None"
        return readings

    def _moved(self, link: CalibrationLink, index: int, step: str, question: str, *,
               may_keep: bool = False) -> tuple[dict[int, int], dict[int, int]] | None:
        """(before, after) readings around a move of joint ``index``, asked again if another joint moved or none
        did; None for the answer 'keep' where ``may_keep``."""
        from armd.hal.calibration import moved_servo

        joint = self.spec.joints[index].name
        for _attempt in range(ATTEMPTS):
            before = link.read_ticks()
            answer = self.ask(step, question)
            if may_keep and answer.lower() == "keep":
                return None
            after = link.read_ticks()
            moved = moved_servo(self.spec.joints, before, after)
            if moved is not None and moved[0] == joint:
                return before, after
            self.say(f"{joint} did not move enough to tell; try again" if moved is None
                     else f"{moved[0]} moved ({moved[1]} ticks), not {joint}; try again")
        raise Aborted(f"[{step}]: {joint} was not seen moving after {ATTEMPTS} tries")

    def _write(self, new_spec: ArmSpec, results: list[JointCalibration]) -> bool:
        """Show the diff; write it on a 'y'; print the result with --json; whether it was written."""
        from armd.cli.poses import _write_checked
        from armd.description.calibration_edit import with_calibration
        from armd.description.pose_edit import unified_diff

        old = self.path.read_text(encoding="utf-8")
        new = with_calibration(old, str(self.path), new_spec)
        diff = unified_diff(old, new, str(self.path))
        self.out.write(diff or "the config already holds this calibration\n")
        written = False
        if diff and self.ask("write", f"Write these changes to {self.path}? [y/N]").lower() in ("y", "yes"):
            _write_checked(self.path, new)
            written = True
            self.say(f"wrote {self.path}; restart the service on it (`armd serve --config {self.path}`) to use it")
        elif diff:
            self.say("not written")
        if self.args.json:
            print_json({"file": str(self.path), "written": written, "diff": diff, "reference_pose": self.pose_name,
                        "joints": [_joint_json(result) for result in results]})
        return written


def _joint_json(result: JointCalibration) -> dict[str, Any]:
    """A joint's calibration for --json: limits [rad] and each servo's id, offset [rad] and direction."""
    joint = result.joint
    return {"name": joint.name, "lower": joint.limits.lower, "upper": joint.limits.upper,
            "servos": [{"id": s.id, "offset": s.offset, "direction": s.direction} for s in joint.servos],
            "notes": list(result.notes)}
