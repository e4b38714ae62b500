"""The dispatcher starts a bounded number of queued requests per pass of the event loop, connections in turn."""

from __future__ import annotations

import asyncio

from armd.rpc.dispatch import START_PER_TURN, Dispatcher, Lane


def test_each_pass_of_the_event_loop_starts_a_bounded_number_of_jobs_round_robin() -> None:
    started: list[str] = []
    passes: list[int] = []

    async def scenario() -> None:
        dispatcher = Dispatcher()
        lanes = {name: Lane(lambda job: asyncio.get_running_loop().create_task(job())) for name in "ab"}

        def job(name: str):
            async def run() -> None:
                started.append(name)

            return run

        for _ in range(10 * START_PER_TURN):
            dispatcher.submit(lanes["a"], job("a"))  # a flood on one connection ...
        dispatcher.submit(lanes["b"], job("b"))  # ... and one request on another
        runner = asyncio.create_task(dispatcher.run())
        while len(started) < 10 * START_PER_TURN + 1:
            before = len(started)
            await asyncio.sleep(0)  # one pass of the event loop: what else may run in it is bounded
            passes.append(len(started) - before)
        runner.cancel()

    asyncio.run(scenario())
    assert max(passes) <= START_PER_TURN
    assert started.index("b") < START_PER_TURN  # the other connection's turn comes in the first round
