"""The process exit codes of the service and of every CLI verb (the README lists them)."""

from __future__ import annotations

EXIT_OK = 0
EXIT_FAILURE = 1  # runtime failure: fault, interrupted move, no service, bus error
EXIT_USAGE = 2  # usage or config error
EXIT_UNREACHABLE = 3  # target unreachable, nothing moved
EXIT_CLOSEST = 4  # moved to the closest reachable pose (only with --closest)
EXIT_INTERRUPTED = 130  # interrupted by Ctrl-C (which first sends stop)
