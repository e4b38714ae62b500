"""The floor of the pty path: a responder that knows bus_bench's cycle and answers it with canned bytes.

It parses nothing and simulates nothing: it counts the bytes of one cycle (a sync write, then a
sync read or fast sync read of Present Position from 6 servos) and, once they are all in,
writes the reply that six servos would send, built once at start. What the simulator loses
against it is the simulator's own cost; what both lose against the wire is the pty's.

    python bench/minimal_responder.py sync|fast    # prints the pty's path, serves until stdin closes
"""

from __future__ import annotations

import os
import select
import sys
import threading
import tty

from armd.dynamixel.protocol import FastSlot, build_fast_reply, build_status

SERVOS = 6
DATA_BYTES = 4
CYCLE_IN = (14 + SERVOS * (1 + DATA_BYTES)) + (14 + SERVOS)
"""Bytes the host sends per cycle: the sync write, then the (fast) sync read instruction."""
READ_CHUNK = 4096


def canned_reply(fast: bool) -> bytes:
    """What six servos at Present Position 2048 send back to the cycle's read."""
    data = (2048).to_bytes(DATA_BYTES, "little")
    if fast:
        return build_fast_reply([FastSlot(0, dxl_id, data) for dxl_id in range(1, SERVOS + 1)])
    return b"".join(build_status(dxl_id, 0, data) for dxl_id in range(1, SERVOS + 1))


def serve(master: int, reply: bytes, stop: threading.Event) -> None:
    """Answer every complete cycle's bytes with ``reply`` until ``stop`` is set."""
    pending = 0
    while not stop.is_set():
        if not select.select([master], [], [], 0.1)[0]:
            continue
        pending += len(os.read(master, READ_CHUNK))
        while pending >= CYCLE_IN:
            pending -= CYCLE_IN
            os.write(master, reply)


def main() -> None:
    """Open the pty, print its path, serve until stdin reaches its end."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(master, canned_reply(sys.argv[1] == "fast"), stop), daemon=True)
    thread.start()
    print(os.ttyname(slave), flush=True)
    sys.stdin.read()
    stop.set()
    thread.join()


if __name__ == "__main__":
    main()
