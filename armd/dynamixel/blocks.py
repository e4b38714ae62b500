"""Register blocks: reading several registers in one transaction and decoding them.

Everything is computed from the control table (addresses, sizes, signedness), so no offset is
written by hand. ``RegisterBlock`` decodes a block in one ``struct.unpack`` (the HAL's hot path)
and packs one into a servo's memory (the simulator's Present registers), so both sides share one
layout; ``register_value`` picks one register out of a block (configuration, scan).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence

from armd.dynamixel.control_table import ControlTable

CONFIG_FIRST, CONFIG_LAST = "Model Number", "Hardware Error Status"
"""The block configure() and scan() read in one go (gaps read as zero)."""
STRUCT_CODES = {(1, False): "B", (1, True): "b", (2, False): "H", (2, True): "h", (4, False): "I", (4, True): "i"}
"""struct format code of a little-endian register by (size, signed)."""


class RegisterBlock:
    """The registers ``names`` of ``table`` in the block [start, start + size): decoded or packed in one go.

    ``packed``: the registers sit back to back from ``start`` in the order given, as a run of
    Indirect Data bytes maps them; ``targets`` then lists the address each block byte stands
    for (bytes after the registers, up to ``size``, are read but not decoded).
    """

    def __init__(self, table: ControlTable, start: int, size: int, names: Iterable[str], *,
                 packed: bool = False) -> None:
        registers = [table[name] for name in names]
        if not packed:
            registers.sort(key=lambda reg: reg.address)
        fmt, cursor = "<", start
        for reg in registers:
            at = cursor if packed else reg.address
            if at < cursor or at + reg.size > start + size:
                raise ValueError(f"{table.model}: {reg.name} does not fit in the block at {start}..{start + size}")
            fmt += "x" * (at - cursor) + STRUCT_CODES[(reg.size, reg.signed)]
            cursor = at + reg.size
        fmt += "x" * (start + size - cursor)
        self.targets = tuple(a for reg in registers for a in range(reg.address, reg.end)) if packed else ()
        self.names = tuple(reg.name for reg in registers)
        self.start = start
        self.size = size
        self._struct = struct.Struct(fmt)
        self._bounds = tuple(_bounds(reg.size, reg.signed) for reg in registers)

    def decode(self, data: bytes) -> dict[str, int]:
        """Register name → value; ValueError if ``data`` is not exactly the block."""
        if len(data) != self.size:
            raise ValueError(f"expected a block of {self.size} bytes, got {len(data)}")
        return dict(zip(self.names, self._struct.unpack(data), strict=True))

    def pack_into(self, memory: bytearray, values: Sequence[int]) -> None:
        """Store ``values`` (one per name, in address order) at the block's address, each saturated to its width.

        Gaps inside the block are written as zero, as they read.
        """
        try:  # values nearly always fit: saturate only when one does not
            self._struct.pack_into(memory, self.start, *values)
        except struct.error:
            saturated = [min(max(v, low), high) for v, (low, high) in zip(values, self._bounds, strict=True)]
            self._struct.pack_into(memory, self.start, *saturated)


def _bounds(size: int, signed: bool) -> tuple[int, int]:
    """The smallest and largest value a register of ``size`` bytes holds."""
    bits = 8 * size
    return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)


def register_value(table: ControlTable, name: str, block: bytes, block_start: int) -> int:
    """Register ``name`` decoded from ``block``, which was read from address ``block_start``."""
    reg = table[name]
    offset = reg.address - block_start
    return reg.decode(block[offset : offset + reg.size])


def block_span(table: ControlTable, first: str, last: str) -> tuple[int, int]:
    """(address, size) of the block from register ``first`` to the end of ``last``."""
    start = table[first].address
    return start, table[last].end - start
