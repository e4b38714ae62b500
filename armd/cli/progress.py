"""A one-line progress display for long work on a terminal: a bar, a count, a note and the time left.

It draws on stderr only when stderr is a terminal and the output is not JSON, so pipes, logs and
scripts see nothing extra. The clock is injectable so that tests see fixed times.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

BAR_WIDTH = 24
ERASE_LINE = "\r\x1b[K"


class ProgressLine:
    """Redraws one line in place: ``[#####.....] 3/8 note, about 7 s left``; ``clear()`` erases it."""

    def __init__(
        self,
        total: int,
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = max(total, 1)
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._clock = clock
        self._start = clock()
        self._drawn = False

    def update(self, done: int, note: str) -> None:
        """Show ``done`` of ``total`` steps finished, with a note on what is happening."""
        if not self.enabled:
            return
        filled = round(BAR_WIDTH * min(done, self.total) / self.total)
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        self.stream.write(f"{ERASE_LINE}[{bar}] {done}/{self.total} {note}{self._time_left(done)}")
        self.stream.flush()
        self._drawn = True

    def _time_left(self, done: int) -> str:
        """``, about N s left`` from the average time per finished step; empty before the first."""
        if done <= 0 or done >= self.total:
            return ""
        per_step = (self._clock() - self._start) / done
        return f", about {per_step * (self.total - done):.0f} s left"

    def clear(self) -> None:
        """Erase the line (before the result is printed)."""
        if self._drawn:
            self.stream.write(ERASE_LINE)
            self.stream.flush()
            self._drawn = False
