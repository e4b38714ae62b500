"""Newline framing in the socket's data callback: lines across chunks, over-long lines refused once and skipped."""

from __future__ import annotations

from armd.rpc.framing import LineFramer


def lines_of(framer: LineFramer, *chunks: bytes) -> tuple[list[bytes], int]:
    """Every complete line the chunks give, and how many over-long lines began."""
    lines: list[bytes] = []
    overlong = 0
    for data in chunks:
        chunk = framer.feed(data)
        overlong += chunk.overlong
        if chunk.text:
            lines += chunk.text.split(b"\n")
    return lines, overlong


def test_lines_split_across_chunks_are_joined() -> None:
    assert lines_of(LineFramer(100), b'{"a"', b": 1}\n{", b'"b": 2}\n\n{"c"') == ([b'{"a": 1}', b'{"b": 2}', b""], 0)


def test_a_line_of_the_limit_passes_and_a_longer_one_is_refused_once_and_skipped() -> None:
    framer = LineFramer(10)
    assert lines_of(framer, b"x" * 10 + b"\n") == ([b"x" * 10], 0)
    assert lines_of(framer, b"y" * 11 + b"\nafter\n") == ([b"after"], 1)


def test_an_endless_line_is_refused_at_the_limit_and_dropped_until_its_newline() -> None:
    framer = LineFramer(10)
    assert lines_of(framer, b"[" * 8, b"[" * 8, b"[" * 100) == ([], 1)
    assert lines_of(framer, b"[[[\nnext\n") == ([b"next"], 0)
