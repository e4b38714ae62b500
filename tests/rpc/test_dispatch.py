"""The dispatcher takes a bounded number of steps per pass of the event loop, connections in turn."""

from __future__ import annotations

import asyncio

from armd.rpc.dispatch import STEPS_PER_TURN, Dispatcher


class CountingLane:
    """A lane with ``work`` steps to take, recording each in ``taken``."""

    def __init__(self, name: str, work: int, taken: list[str]) -> None:
        self.name = name
        self.work = work
        self.taken = taken

    def has_work(self) -> bool:
        return self.work > 0

    def step(self) -> None:
        self.work -= 1
        self.taken.append(self.name)


def test_each_pass_of_the_event_loop_takes_a_bounded_number_of_steps_round_robin() -> None:
    taken: list[str] = []
    passes: list[int] = []

    async def scenario() -> None:
        dispatcher = Dispatcher()
        flood = CountingLane("a", 10 * STEPS_PER_TURN, taken)  # a flood on one connection ...
        other = CountingLane("b", 1, taken)  # ... and one request on another
        dispatcher.submit(flood)
        dispatcher.submit(flood)  # submitted twice: still one turn per round
        dispatcher.submit(other)
        runner = asyncio.create_task(dispatcher.run())
        while len(taken) < 10 * STEPS_PER_TURN + 1:
            before = len(taken)
            await asyncio.sleep(0)  # one pass of the event loop: what else may run in it is bounded
            passes.append(len(taken) - before)
        runner.cancel()

    asyncio.run(scenario())
    assert max(passes) <= STEPS_PER_TURN
    assert taken[:2] == ["a", "b"]  # the other connection's turn comes in the first round


def test_a_lane_that_fails_is_logged_and_the_others_are_served() -> None:
    taken: list[str] = []

    class Broken(CountingLane):
        def step(self) -> None:
            self.work -= 1
            raise RuntimeError("a bug")

    async def scenario() -> None:
        dispatcher = Dispatcher()
        dispatcher.submit(Broken("x", 1, taken))
        dispatcher.submit(CountingLane("b", 1, taken))
        runner = asyncio.create_task(dispatcher.run())
        for _ in range(3):
            await asyncio.sleep(0)
        runner.cancel()

    asyncio.run(scenario())
    assert taken == ["b"]
