"""The HAL's per-cycle state through Indirect Data: torque, hardware error and feedback in one contiguous block.

Direct addresses cannot give that: Torque Enable and Hardware Error Status (64, 70) lie 52
bytes before the Present registers, so the direct path reads the Present block every cycle and
the status block in a separate read when an alert appears or every few cycles. Mapped through
Indirect Address 1.. (RAM, written once at start-up), one group read of Indirect Data carries
them all, 17 bytes instead of 25.

The last mapped byte is a sentinel: the low byte of Indirect Address 1 itself, which reads back
the first target's address while the mapping holds. A servo that rebooted or lost power has its
Indirect Addresses back at their defaults (each Indirect Data byte stands for itself, reading
0), so the sentinel no longer matches and the HAL maps that servo again before trusting the data.
"""

from __future__ import annotations

from dataclasses import dataclass

from armd.dynamixel.blocks import RegisterBlock
from armd.dynamixel.control_table import ControlTable, indirect_address_name, indirect_data_name

FIRST_ENTRY = 1
ADDRESS_BYTES = 2
"""Each Indirect Address register is 2 bytes."""
SENTINEL_MASK = 0xFF


def state_items(effort: str) -> tuple[str, ...]:
    """The registers the cycle reads, in block order; ``effort`` is Present Current or Present Load."""
    return ("Torque Enable", "Hardware Error Status", "Moving", effort, "Present Velocity", "Present Position",
            "Present Input Voltage", "Present Temperature")


@dataclass(frozen=True)
class IndirectState:
    """One model's mapping of the cycle's registers onto Indirect Data 1.. (plus the sentinel byte)."""

    block: RegisterBlock
    sentinel_target: int

    @property
    def address(self) -> int:
        """Where the block is read: Indirect Data 1."""
        return self.block.start

    @property
    def size(self) -> int:
        """Bytes read per servo per cycle."""
        return self.block.size

    @property
    def first_address(self) -> int:
        """The address of Indirect Address 1, where ``mapping`` is written."""
        return self.sentinel_target

    def mapping(self) -> bytes:
        """The values of Indirect Address 1..n: every target byte, then the sentinel's."""
        targets = (*self.block.targets, self.sentinel_target)
        return b"".join(t.to_bytes(ADDRESS_BYTES, "little") for t in targets)

    def decode(self, data: bytes) -> dict[str, int] | None:
        """Register values of one servo's block; None when the sentinel shows the mapping was lost."""
        if data[-1] != self.block.targets[0] & SENTINEL_MASK:
            return None
        return self.block.decode(data)


def indirect_state(table: ControlTable, effort: str) -> IndirectState | None:
    """The mapping for ``table``'s model, or None when it has too few Indirect Data bytes."""
    items = state_items(effort)
    count = sum(table[name].size for name in items) + 1  # the sentinel
    last = table.get(indirect_data_name(count))
    start = table[indirect_data_name(FIRST_ENTRY)].address
    if last is None or last.address != start + count - 1:  # too few, or not one contiguous run
        return None
    block = RegisterBlock(table, start, count, items, packed=True)
    return IndirectState(block, table[indirect_address_name(FIRST_ENTRY)].address)
