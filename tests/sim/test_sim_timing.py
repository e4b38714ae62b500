"""When the simulated bus runs its physics: from the last tick if it is at most FRESH_S old, and after the replies."""

from __future__ import annotations

from armd.dynamixel.protocol import BROADCAST_ID, Instruction
from armd.sim.bus import FRESH_S, SimBus
from armd.sim.clock import SimClock
from armd.sim.codec import InstructionPacket
from tests.support.sim_rig import six_servos

READ_PRESENT_POSITION = InstructionPacket(1, Instruction.READ, bytes([132, 0, 4, 0]), 14)
GOAL_POSITION = 116
MOVING = 122


def stepped_bus() -> SimBus:
    """Six servos on a stepped clock whose physics is up to date at t = 0."""
    bus = SimBus(six_servos(), clock=SimClock(stepped=True))
    bus.update()
    return bus


def test_a_frame_within_fresh_s_of_the_last_tick_is_served_from_it() -> None:
    bus = stepped_bus()
    bus.clock.advance(FRESH_S / 2)  # the clock alone: no physics ran
    bus.handle(READ_PRESENT_POSITION)
    assert bus.servo(1).time == 0.0
    bus.catch_up()
    assert bus.servo(1).time == FRESH_S / 2


def test_a_frame_later_than_fresh_s_brings_the_physics_up_to_date_first() -> None:
    bus = stepped_bus()
    bus.clock.advance(2 * FRESH_S)
    bus.handle(READ_PRESENT_POSITION)
    assert bus.servo(1).time == 2 * FRESH_S


def test_a_goal_shows_in_moving_at_once_though_the_physics_has_not_run() -> None:
    bus = stepped_bus()
    servo = bus.servo(1)
    servo.set("Torque Enable", 1)
    servo.refresh()
    goal = (3000).to_bytes(4, "little")
    bus.handle(InstructionPacket(BROADCAST_ID, Instruction.SYNC_WRITE,
                                 bytes([GOAL_POSITION, 0, 4, 0, 1]) + goal, 17))
    (reply,) = bus.handle(InstructionPacket(1, Instruction.READ, bytes([MOVING, 0, 2, 0]), 14))
    moving, status = reply.data[9], reply.data[10]
    assert moving == 1 and status & 0x02  # Moving, and Moving Status's "profile ongoing"
    assert servo.time == 0.0
