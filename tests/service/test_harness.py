"""The test harness's own promise: a test run that is killed leaves no service or simulated bus behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

from tests.support.service_process import REPO, environment, wait_for

SPAWNER = textwrap.dedent(
    """
    import os, subprocess, sys
    from tests.support.service_process import die_with_parent
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"], preexec_fn=die_with_parent)
    print(child.pid, flush=True)
    sys.stdin.readline()  # until the test kills us
    """
)


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (not gone, not a zombie waiting to be reaped)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_child_started_by_the_harness_ends_when_the_test_process_is_killed() -> None:
    spawner = subprocess.Popen(
        [sys.executable, "-c", SPAWNER], cwd=REPO, env=environment(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    assert spawner.stdout is not None
    child = int(spawner.stdout.readline())
    assert _alive(child)
    spawner.kill()  # as a test run killed with SIGKILL: no cleanup runs in it
    spawner.wait()
    try:
        wait_for(lambda: not _alive(child), timeout=30.0, what="the orphaned child to end")
    finally:
        if _alive(child):
            os.kill(child, signal.SIGKILL)
