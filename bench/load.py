"""Run a command several times while busy loops load the CPUs: the busy-machine check of the suite.

    python bench/load.py [--loops 6] [--runs 3] [--log PREFIX] [-- COMMAND ...]   (default: python -m pytest -q)

Starts ``--loops`` processes that spin on the CPU (six on a two-core machine makes a load average
near 8, what shared machines here show), then runs the command ``--runs`` times in a row, and
prints one row per run: its exit code, how long it took, the 1-minute load average at its end and
the last line of its output (pytest's summary). With ``--log``, each run's whole output goes to
PREFIX.N (the tracebacks of what failed). Exits 0 only if every run did. The loops stop when the
script ends, however it ends.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

DEFAULT_COMMAND = (sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider")


def spin() -> None:
    """Use a CPU until killed."""
    while True:
        pass


def run_under_load(command: Sequence[str], loops: int, runs: int, log: str | None = None) -> int:
    """Run ``command`` ``runs`` times with ``loops`` busy processes; print the table; 0 if all passed.

    ``log``: a prefix; run N's whole output is written to ``{log}.N``."""
    spinners = [multiprocessing.Process(target=spin, daemon=True) for _ in range(loops)]
    for spinner in spinners:
        spinner.start()
    failures = 0
    try:
        time.sleep(1.0)  # let the load average start climbing before the first run
        print(f"{loops} busy loops on {os.cpu_count()} CPUs; command: {' '.join(command)}", flush=True)
        print(f"{'run':>3} {'exit':>4} {'seconds':>8} {'load':>5}  summary", flush=True)
        for run in range(1, runs + 1):
            start = time.monotonic()
            result = subprocess.run(command, capture_output=True, text=True)
            seconds = time.monotonic() - start
            lines = (result.stdout + result.stderr).strip().splitlines()
            if log is not None:
                Path(f"{log}.{run}").write_text(result.stdout + result.stderr)
            summary = lines[-1] if lines else ""
            print(f"{run:>3} {result.returncode:>4} {seconds:>8.1f} {os.getloadavg()[0]:>5.1f}  {summary}", flush=True)
            if result.returncode != 0:
                failures += 1
                print("\n".join(line for line in lines if line.startswith(("FAILED", "ERROR"))), flush=True)
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.join()
    return 0 if failures == 0 else 1


def main() -> int:
    """Parse the options and run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", type=int, default=6, help="busy processes (default 6)")
    parser.add_argument("--runs", type=int, default=3, help="runs of the command (default 3)")
    parser.add_argument("--log", metavar="PREFIX", help="write run N's whole output to PREFIX.N")
    parser.add_argument("command", nargs="*", help="the command (after --); default: the test suite")
    args = parser.parse_args()
    return run_under_load(args.command or DEFAULT_COMMAND, args.loops, args.runs, args.log)


if __name__ == "__main__":
    sys.exit(main())
