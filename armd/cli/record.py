"""``armd record`` and ``armd play``: measured joint positions to a file, and a file played back through the service.

``record`` subscribes to the state and writes one row per servo reading (format 1 of
``armd.motion.recording``, CSV; the gripper angle as the last column on an arm with one); ``play``
sends the file's text to the ``play`` method, which checks it, approaches the first sample with a
joint move and follows the recording within the joint limits, the gripper following its column.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from armd.cli.common import (
    EXIT_OK,
    EXIT_USAGE,
    INVALID_PARAMS,
    add_service_verb,
    finite_float,
    print_json,
    report_error,
)
from armd.cli.service import _guarded
from armd.client import ArmClient

DEFAULT_RATE_HZ = 50.0
MAX_RATE_HZ = 100.0  # the fastest the service sends state notifications
MAX_REQUEST_BYTES = 1 << 20  # the service reads at most one MiB per request line
PROGRESS_HZ = 10.0
RECORD_SUMMARY = "record the measured joint positions (and gripper) to a CSV file until Ctrl-C or --duration"
PLAY_SUMMARY = "play a recording: a joint move to its first sample, then the recording (and gripper) within the limits"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the record and play verbs."""
    record = add_service_verb(subparsers, "record", RECORD_SUMMARY, run_record)
    record.add_argument("file", metavar="FILE", help="the recording to write (CSV, format 1)")
    record.add_argument("--rate", type=finite_float, default=DEFAULT_RATE_HZ, metavar="HZ",
                        help=f"samples per second, (0, {MAX_RATE_HZ:g}] (default {DEFAULT_RATE_HZ:g})")
    record.add_argument("--duration", type=finite_float, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    record.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    play = add_service_verb(subparsers, "play", PLAY_SUMMARY, run_play)
    play.add_argument("file", metavar="FILE", help="a recording made by `armd record`")
    play.add_argument("--speed", type=finite_float, metavar="F", help="1 = as recorded (default), 0.5 = half speed")
    play.add_argument("--loop", type=int, metavar="N", help="play it N times (default 1)")
    play.add_argument("--no-wait", action="store_true", help="return once the motion has started")


def run_record(args: argparse.Namespace) -> int:
    """Record until Ctrl-C or the duration; the file is complete whichever ends it."""
    path = Path(args.file)
    if not 0.0 < args.rate <= MAX_RATE_HZ:
        report_error(args, f"--rate: must be in (0, {MAX_RATE_HZ:g}] Hz, got {args.rate:g}", INVALID_PARAMS)
        return EXIT_USAGE
    if args.duration is not None and args.duration <= 0.0:
        report_error(args, f"--duration: must be > 0 s, got {args.duration:g}", INVALID_PARAMS)
        return EXIT_USAGE
    if path.exists() and not args.force:
        report_error(args, f"{path} exists; give --force to overwrite it", INVALID_PARAMS)
        return EXIT_USAGE

    def record(client: ArmClient) -> int:
        """Subscribe and write a row per new servo reading."""
        config = client.config()
        revolute = [joint["type"] == "revolute" for joint in config["joints"]]
        try:
            stream = path.open("w", encoding="utf-8")
        except OSError as error:
            report_error(args, f"cannot write {path}: {error}", INVALID_PARAMS)
            return EXIT_USAGE
        with stream:
            samples, length = _record(args, client, stream, config["joint_names"], revolute,
                                      gripper=config.get("gripper") is not None)
        if args.json:
            print_json({"file": str(path), "samples": samples, "duration": length})
        else:
            print(f"recorded {samples} samples over {length:.2f} s to {path}")
        return EXIT_OK

    return _guarded(args, record, stops=False)


def _record(
    args: argparse.Namespace, client: ArmClient, stream: TextIO, names: list[str], revolute: list[bool],
    *, gripper: bool,
) -> tuple[int, float]:
    """Write the states as they come (a reading once, a reading with an unknown joint or gripper never);
    (samples, seconds). ``gripper``: the arm has one, recorded as the last column."""
    from armd.motion.recording import RecordingWriter

    writer = RecordingWriter(stream, names, revolute, gripper=gripper)
    live = sys.stderr.isatty() and not args.json
    start: float | None = None
    last = -float("inf")
    client.subscribe(args.rate)
    try:
        for state in client.states():
            reading, q, angle = state.get("time"), state.get("q"), state.get("gripper_angle")
            if reading is None or reading <= last or not q or any(value is None for value in q):
                continue
            if gripper and angle is None:
                continue
            start = reading if start is None else start
            if args.duration is not None and reading - start > args.duration:
                break
            writer.write(reading - start, q, angle if gripper else None)
            last = reading
            if live:
                sys.stderr.write(f"\rrecording: {writer.samples} samples, {reading - start:6.1f} s  (Ctrl-C ends it)")
                sys.stderr.flush()
    except KeyboardInterrupt:
        pass
    if live:
        sys.stderr.write("\r\x1b[K")
    return writer.samples, 0.0 if start is None else last - start


def run_play(args: argparse.Namespace) -> int:
    """Send the recording to the service and wait for the playback (progress on a terminal)."""
    path = Path(args.file)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        report_error(args, f"cannot read {path}: {error}", INVALID_PARAMS)
        return EXIT_USAGE
    if len(text.encode()) > MAX_REQUEST_BYTES * 0.95:
        report_error(args, f"{path} is too long for one request (over 1 MiB); split it or record at a lower --rate",
                     INVALID_PARAMS)
        return EXIT_USAGE

    def play(client: ArmClient) -> int:
        """Play, showing the time elapsed while it runs."""
        wait = not args.no_wait
        live = wait and sys.stderr.isatty() and not args.json
        started = time.monotonic()
        if live:
            client.subscribe(PROGRESS_HZ, lambda state: _progress(path, started, state))
        try:
            result = client.play(text, speed=args.speed, loop=args.loop, wait=wait)
        finally:
            if live:
                sys.stderr.write("\r\x1b[K")
        if args.json:
            print_json(result)
        elif not wait:
            print("playing (not waiting for the motion to finish)")
        else:
            _print_played(path, result)
        return EXIT_OK

    return _guarded(args, play, stops=True)


def _progress(path: Path, started: float, state: dict[str, Any]) -> None:
    """One progress line: the time elapsed and the state."""
    sys.stderr.write(f"\rplaying {path.name}: {time.monotonic() - started:6.1f} s  ({state.get('state')})")
    sys.stderr.flush()


def _print_played(path: Path, result: dict[str, Any]) -> None:
    """What a finished playback says, and whether the limits slowed it."""
    loops = result["loops"]
    print(f"played {path} {loops} time{'s' if loops != 1 else ''} in {result['duration']:.2f} s")
    if result["slowed"] > 1.0 + 1e-6:
        print(f"the recording moves faster than the joint limits allow: played {result['slowed']:.2f}x slower")
