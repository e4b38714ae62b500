"""Newline framing of a byte stream into lines of bounded length, done in the socket's data callback.

Each chunk of bytes costs a few operations in C (a search, a slice), whatever the number of lines in
it: the complete lines stay one piece of bytes until the dispatcher takes them one at a time, so a
flood of lines costs neither the event loop nor memory more than its bytes.
"""

from __future__ import annotations


class Chunk:
    """What one received chunk completed: its complete lines as one text (joined by newlines, none at the
    end; empty when none), and how many over-long lines began (each is refused once, then skipped)."""

    __slots__ = ("overlong", "text")

    def __init__(self, text: bytes, overlong: int) -> None:
        self.text = text
        self.overlong = overlong


class LineFramer:
    """Splits a byte stream into lines of at most ``max_bytes``; a longer line is reported, then skipped."""

    def __init__(self, max_bytes: int) -> None:
        self._max_bytes = max_bytes
        self._partial = b""  # the start of a line whose newline has not come yet
        self._skipping = False  # inside an over-long line: drop bytes until its newline

    def feed(self, data: bytes) -> Chunk:
        """The lines ``data`` completes."""
        end = data.rfind(b"\n")
        if end < 0:
            return self._no_newline(data)
        text = self._partial + data[:end] if self._partial else data[:end]
        self._partial = data[end + 1 :]
        if self._skipping:  # the first line is the rest of the over-long one
            self._skipping = False
            first = text.find(b"\n")
            text = b"" if first < 0 else text[first + 1 :]
        overlong = 0
        if len(text) > self._max_bytes:  # some complete line may be too long: the slow check, only then
            lines = text.split(b"\n")
            kept = [line for line in lines if len(line) <= self._max_bytes]
            overlong = len(lines) - len(kept)
            if overlong:
                text = b"\n".join(kept) if kept else b""
        if len(self._partial) > self._max_bytes:
            overlong += 1
            self._partial, self._skipping = b"", True
        return Chunk(text, overlong)

    def _no_newline(self, data: bytes) -> Chunk:
        """A chunk without a newline: it extends the line being received (or is dropped, inside a long one)."""
        if self._skipping:
            return Chunk(b"", 0)
        self._partial += data
        if len(self._partial) <= self._max_bytes:
            return Chunk(b"", 0)
        self._partial, self._skipping = b"", True
        return Chunk(b"", 1)
