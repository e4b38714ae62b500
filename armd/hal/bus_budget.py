"""What a baud rate allows: the bytes of one control cycle of the HAL and the loop rates the wire can carry.

One cycle is what ``DynamixelBus`` sends every control period: one Sync Write of Goal Position to
the joints' primaries, and one Fast Sync Read of the cycle's block (Indirect Data when every
servo maps it alike, else the direct Present block) from every servo, each slot paying Return
Delay Time (0 once configured). The figure is the wire's alone, at 10 bits per byte: a USB
adapter adds its latency timer to every read (1 ms when set to 1), the host its scheduling.
"""

from __future__ import annotations

from armd.dynamixel.protocol import fast_reply_length
from armd.hal.dynamixel import cycle_read_size
from armd.hal.sdk import BITS_PER_BYTE, PACKET_PREFIX_SIZE
from armd.hal.servo_setup import PRIMARY, build_plans
from armd.spec import ArmSpec

INSTRUCTION_OVERHEAD = PACKET_PREFIX_SIZE + 1 + 2 + 4
"""Prefix, INST, CRC and the address/length pair of a sync instruction."""
GOAL_BYTES = 4


def cycle_bytes(spec: ArmSpec) -> int:
    """Bytes on the wire in one control cycle of ``spec``'s arm."""
    plans = build_plans(spec)
    primaries = sum(1 for p in plans if p.role == PRIMARY)
    block = cycle_read_size(plans)
    sync_write = INSTRUCTION_OVERHEAD + primaries * (1 + GOAL_BYTES)
    read_instruction = INSTRUCTION_OVERHEAD + len(plans)
    reply = PACKET_PREFIX_SIZE + fast_reply_length([block] * len(plans))
    return sync_write + read_instruction + reply


def max_loop_hz(spec: ArmSpec, baudrate: int) -> float:
    """The highest control rate [Hz] the wire carries at ``baudrate``."""
    return baudrate / (BITS_PER_BYTE * cycle_bytes(spec))
