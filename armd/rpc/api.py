"""The socket API's method table: params checked, the Controller called off the event loop, errors mapped.

Planning calls (reach, move_joints, home, gripper, torque, clear_faults) run on a small thread pool,
so IK never blocks the event loop; ``stop``, ``state`` and ``config`` are quick and run inline, so a
``stop`` is never queued behind planning. A pending ``wait`` holds no thread: the motion's done
callback settles an asyncio future.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import re
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Protocol

from armd.errors import MotionError
from armd.rpc import params as P
from armd.rpc.jsonrpc import INTERNAL_ERROR, INVALID_PARAMS, METHOD_NOT_FOUND, RPCError

log = logging.getLogger(__name__)

PLANNER_THREADS = 4
LOGGED_PARAMS_CHARS = 200
LOGGED_METHODS = frozenset({"reach", "move_joints", "home", "gripper", "stop", "torque", "clear_faults"})
_PARAM_PREFIX = re.compile(r"^([A-Za-z_][\w\[\].]*):")


class Session(Protocol):
    """What a method may ask of the connection it was called on."""

    peer: str  # who is calling, for the log ("uid 1000 pid 4242")

    def subscribe(self, rate_hz: float) -> None:
        """Start (or re-rate) state notifications on this connection."""


Handler = Callable[[Any, Session], Awaitable[Any]]


class Methods:
    """Binds each socket method to the controller; ``call`` returns the result or raises RPCError."""

    def __init__(self, controller: Any) -> None:
        self.controller = controller
        self._planner = ThreadPoolExecutor(PLANNER_THREADS, thread_name_prefix="armd-plan")
        self._config = arm_description(controller.arm)
        self._table: dict[str, Handler] = {
            "reach": self._reach,
            "move_joints": self._move_joints,
            "home": self._home,
            "stop": self._stop,
            "state": self._state,
            "torque": self._torque,
            "clear_faults": self._clear_faults,
            "subscribe": self._subscribe,
            "config": self._config_method,
        }
        if controller.arm.spec.gripper is not None:
            self._table["gripper"] = self._gripper

    @property
    def names(self) -> list[str]:
        """The method names this service answers, sorted (for the -32601 message)."""
        return sorted(self._table)

    async def call(self, method: str, params: Any, session: Session) -> Any:
        """Run one method; every failure comes out as an RPCError with the contract's code."""
        handler = self._table.get(method)
        if handler is None:
            hint = " (this arm has no gripper)" if method == "gripper" else ""
            raise RPCError(METHOD_NOT_FOUND, f"method not found: {method!r}{hint}; methods: {', '.join(self.names)}")
        if method in LOGGED_METHODS:
            shown = json.dumps(params, separators=(",", ":"))[:LOGGED_PARAMS_CHARS]
            log.info("%s from %s: %s", method, session.peer, shown)
        try:
            return await handler(params, session)
        except RPCError as exc:
            if method in LOGGED_METHODS:
                log.info("%s refused: %s", method, exc.message)
            raise
        except MotionError as exc:
            log.info("%s: %s", method, exc)
            raise RPCError(exc.code, str(exc), exc.data) from None
        except ValueError as exc:
            match = _PARAM_PREFIX.match(str(exc))
            raise RPCError(INVALID_PARAMS, str(exc), {"param": match.group(1)} if match else None) from None
        except Exception as exc:
            log.exception("internal error in %s", method)
            raise RPCError(INTERNAL_ERROR, f"internal error in {method}: {exc}") from None

    def close(self) -> None:
        """Release the planner threads (a planning call in progress finishes first)."""
        self._planner.shutdown(wait=True)

    async def _plan(self, function: Callable[..., Any], **kwargs: Any) -> Any:
        """Run a controller call on the planner pool."""
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._planner, lambda: function(**kwargs))

    async def _motion(self, start: Callable[..., Any], kwargs: dict[str, Any], wait: bool) -> dict[str, Any]:
        """Start a motion; with ``wait`` the motion's result (or its MotionInterrupted), else at once."""
        motion = await self._plan(start, **kwargs)
        if not wait:
            return {"started": True}
        await _done(motion)
        return motion.wait(0)

    async def _reach(self, params: Any, session: Session) -> Any:
        """`reach`: rpy becomes a rotation matrix; the controller solves the IK in a planner thread."""
        kwargs, wait = P.reach_params(params)
        rpy = kwargs.pop("rpy")
        if rpy is not None:
            from armd.kinematics.transforms import rpy_to_matrix

            kwargs["rotation"] = rpy_to_matrix(*rpy)
        return await self._motion(self.controller.reach, kwargs, wait)

    async def _move_joints(self, params: Any, session: Session) -> Any:
        """`move_joints`: q must have one angle per joint; the controller checks the limits."""
        kwargs, wait = P.move_joints_params(params, self.controller.arm.dof)
        return await self._motion(self.controller.move_joints, kwargs, wait)

    async def _home(self, params: Any, session: Session) -> Any:
        """`home`: the rest pose, or a named pose."""
        kwargs, wait = P.home_params(params)
        return await self._motion(self.controller.home, kwargs, wait)

    async def _gripper(self, params: Any, session: Session) -> Any:
        """`gripper`: open, close, or a width [m]."""
        kwargs, wait = P.gripper_params(params)
        return await self._motion(self.controller.gripper, kwargs, wait)

    async def _stop(self, params: Any, session: Session) -> Any:
        """`stop`: inline on the event loop, so it never queues behind planning."""
        estop = P.stop_params(params)
        self.controller.stop(estop=estop)
        return {"stopped": True, "estop": estop}

    async def _state(self, params: Any, session: Session) -> Any:
        """`state`: the controller's published snapshot."""
        P.no_params("state", params)
        return self.controller.state()

    async def _torque(self, params: Any, session: Session) -> Any:
        """`torque`: enable or disable."""
        enable = P.torque_params(params)
        await self._plan(self.controller.torque, enable=enable)
        return {"torque": enable}

    async def _clear_faults(self, params: Any, session: Session) -> Any:
        """`clear_faults`: reboot faulted servos; the arm is left disabled (an e-stop alone: as it was)."""
        P.no_params("clear_faults", params)
        await self._plan(self.controller.clear_faults)
        return {"cleared": True}

    async def _subscribe(self, params: Any, session: Session) -> Any:
        """`subscribe`: state notifications on this connection at rate_hz."""
        rate = P.subscribe_params(params)
        session.subscribe(rate)
        return {"rate_hz": rate}

    async def _config_method(self, params: Any, session: Session) -> Any:
        """`config`: the arm's description, computed once."""
        P.no_params("config", params)
        return self._config


async def _done(motion: Any) -> None:
    """Wait, without holding a thread, until the motion's done callback fires."""
    loop = asyncio.get_running_loop()
    future: asyncio.Future[None] = loop.create_future()

    def settle() -> None:
        """Resolve the future on the event loop (once)."""
        if not future.done():
            future.set_result(None)

    def on_done(_motion: Any) -> None:
        """The motion's done callback, from the loop thread: hand over to the event loop."""
        if not loop.is_closed():
            loop.call_soon_threadsafe(settle)

    motion.add_done_callback(on_done)
    await future


def arm_description(arm: Any) -> dict[str, Any]:
    """The ``config`` result: the arm's spec as JSON (joints, limits, origins, tool, poses, gripper), plus dof."""
    description = dataclasses.asdict(arm.spec)
    description["dof"] = arm.dof
    description["joint_names"] = list(arm.joint_names)
    return description
