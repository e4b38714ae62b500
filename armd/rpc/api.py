"""The socket API's method table: params checked, the controller called off the event loop, errors mapped.

Each method has one handler here, named after it: it reads its params (``armd.rpc.params``), calls
the controller method of the same name with typed values, and shapes the typed result as the
contract's JSON (``armd.rpc.to_json``). One action, in its three places:

    socket method   ArmClient method      CLI verb (armd.cli.service unless named)
    reach           reach                 armd reach (--relative too; armd jog: armd.cli.jog)
    move_joints     move_joints           armd joints
    home            home                  armd home
    park            park                  armd park
    gripper         gripper               armd gripper
    play            play                  armd play (armd.cli.record)
    servo           servo                 (streamed by clients; armd jog moves by reach and joints)
    poses           poses                 armd pose list (armd.cli.poses)
    set_pose        set_pose              armd pose save
    delete_pose     delete_pose           armd pose delete
    teach           teach                 armd teach (armd.cli.teach)
    teach_stop      teach_stop            armd teach --stop
    follow          follow, follow_stop   armd follow (armd.cli.follow); only when the service can open a leader
    stop            stop                  armd stop (and Ctrl-C during a motion verb)
    state           state                 armd state; armd record
    subscribe       subscribe, states     armd state --watch; the progress bar of armd reach
    torque          torque                armd torque on|off
    clear_faults    clear_faults          armd clear
    config          config                (the joint names of the tables)
    obstacles       obstacles             armd obstacles (armd.cli.obstacles)
    set_obstacles   set_obstacles         armd obstacles set|add|clear

Planning calls (reach, move_joints, home, park, gripper, play, servo, torque, clear_faults, teach,
teach_stop, set_obstacles, follow start and stop) run on a small thread pool, so IK never blocks the event loop;
``stop``, ``state`` and ``config`` are quick and run inline, so a ``stop`` is never queued behind planning (the
server runs ``stop_now`` from the socket's data callback, before any queued work). A pending
``wait`` holds no thread: the motion's done callback settles an asyncio future.
"""

from __future__ import annotations

import asyncio
import contextlib
import contextvars
import json
import logging
import threading
from collections.abc import Awaitable, Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from typing import Any, Protocol

import numpy as np

from armd.arm import Arm
from armd.control.follow import Follower, FollowStatus, pair_joints
from armd.control.obstacle_watch import ObstacleSet, taken_names
from armd.control.recovery import Recovery
from armd.control.requests import PLAIN_REACH, REQUESTER, ReachOptions
from armd.control.results import ArmState, MotionResult
from armd.errors import BusCommandError, BusError, ConfigError, InvalidParam, MotionError
from armd.hal.interface import ServoBus
from armd.ik.target import Target
from armd.motion.recording import Recording
from armd.rpc import params as P
from armd.rpc import to_json
from armd.rpc.jsonrpc import INTERNAL_ERROR, INVALID_PARAMS, METHOD_NOT_FOUND, RPCError
from armd.spec import ArmSpec, ObstacleSpec

log = logging.getLogger(__name__)

PLANNER_THREADS = 4
LOGGED_PARAMS_CHARS = 200
LOGGED_METHODS = frozenset({
    "reach", "move_joints", "home", "park", "gripper", "play", "stop", "torque", "clear_faults", "teach",
    "teach_stop", "set_pose", "delete_pose", "set_obstacles", "follow",
})  # fmt: skip


class Session(Protocol):
    """What a method may ask of the connection it was called on."""

    peer: str  # who is calling, for the log ("uid 1000 pid 4242")

    def subscribe(self, rate_hz: float) -> None:
        """Start (or re-rate) state notifications on this connection."""


class MotionHandle(Protocol):
    """A motion the controller accepted: done later, from the loop thread."""

    def add_done_callback(self, callback: Callable[[Any], None]) -> None:
        """Call ``callback(motion)`` once it is done (at once if it already is)."""

    def wait(self, timeout: float | None = None) -> MotionResult:
        """The result once done, or the motion's error (MotionInterrupted, ...)."""


class ControllerAPI(Protocol):
    """The controller as the socket layer sees it (``armd.control.controller.Controller``): typed values in and out."""

    @property
    def arm(self) -> Arm:
        """The arm being controlled."""

    @property
    def stop_count(self) -> int:
        """How many stops so far; a motion command given the count at its arrival (``epoch``) is cancelled
        by any stop after it, even while it is still being planned (MotionInterrupted, -32005)."""

    def reach(self, target: Target, options: ReachOptions = PLAIN_REACH, *, epoch: int | None = None) -> MotionHandle:
        """Start a reach (IK in the caller's thread, with ``options.ik_options`` such as prefer); UnreachableError
        unless allow_closest, and for a solution outside the comfortable ranges unless allow_uncomfortable."""

    def reach_relative(
        self, frame: str, offset: Target, options: ReachOptions = PLAIN_REACH, *, epoch: int | None = None
    ) -> MotionHandle:
        """Start a reach to the tool's position plus ``offset.position`` in ``frame`` (base | tool)."""

    def move_joints(self, q: np.ndarray, *, speed: float | None = None, epoch: int | None = None) -> MotionHandle:
        """Start a joint-space move; InvalidParam("q") outside the limits."""

    def home(self, pose: str | None = None, *, speed: float | None = None, epoch: int | None = None) -> MotionHandle:
        """Start a move to the rest pose or a named one; InvalidParam("pose") for an unknown name."""

    def gripper(
        self, *, action: str | None = None, width: float | None = None, epoch: int | None = None
    ) -> MotionHandle:
        """Start a gripper motion; InvalidParam("width") outside the gripper's range."""

    def stop(self, *, estop: bool = False) -> None:
        """Stop every motion (returns at once)."""

    def torque(self, enable: bool) -> None:
        """Torque on (goal = present) or off."""

    def park(self, *, speed: float | None = None, epoch: int | None = None) -> MotionHandle:
        """Start a move to the park pose that ends with torque off; InvalidParam("pose") without one."""

    def clear_faults(self) -> Recovery | None:
        """Clear the faults, rebooting only the servos that need it (None: nothing was rebooted or checked)."""

    def play(
        self, recording: Recording, *, speed: float = 1.0, loops: int = 1, epoch: int | None = None
    ) -> MotionHandle:
        """Start playing a recording; InvalidParam("recording") for a sample outside the limits."""

    def servo(
        self,
        q: np.ndarray | None = None,
        target: Target | None = None,
        *,
        epoch: int | None = None,
        clamp: bool = False,
        allow_uncomfortable: bool = False,
    ) -> np.ndarray:
        """Queue a streamed setpoint (checked against limits and the maximum step, or clamped to them); the goal.
        A target's solution outside the comfortable ranges is refused unless ``allow_uncomfortable``."""

    def poses(self) -> dict[str, np.ndarray]:
        """The named poses the service knows."""

    def set_pose(self, name: str, q: np.ndarray | None = None) -> np.ndarray:
        """Name joint angles (None: the measured pose); InvalidParam("name") or ("q")."""

    def delete_pose(self, name: str) -> None:
        """Forget a named pose; InvalidParam("name") for an unknown one."""

    def teach(self, joints: Sequence[str] | None = None) -> tuple[str, ...]:
        """Let joints go limp for teaching by hand (None: all but the base); InvalidParam("joints")."""

    def end_teach(self) -> tuple[str, ...]:
        """Leave teach, goal = measured before torque returns; the joints that were limp."""

    def obstacles(self) -> ObstacleSet:
        """The run-time obstacles and their version."""

    def set_obstacles(self, obstacles: tuple[ObstacleSpec, ...]) -> ObstacleSet:
        """Replace the run-time obstacles: new motions are checked against them, running ones watched."""

    def state(self) -> ArmState:
        """The latest published state."""

    def add_tick_listener(self, callback: Callable[[], None]) -> None:
        """Call ``callback()`` from the loop thread after every cycle."""

    def remove_tick_listener(self, callback: Callable[[], None]) -> None:
        """No longer call ``callback`` after each cycle."""


class LeaderSource(Protocol):
    """How the service reads a leader arm's description and opens its bus (``armd.service.leader``)."""

    def load(self, text: str, source: str) -> ArmSpec:
        """The description from its YAML text (``source`` names it); ConfigError listing the problems."""

    def open(self, spec: ArmSpec, port: str) -> ServoBus:
        """The leader's bus on ``port``, opened; BusError otherwise."""


@dataclass(frozen=True)
class Call:
    """One call of a method: its JSON params, the connection it came on, and the stop count when it arrived."""

    params: Any
    session: Session
    epoch: int  # a stop after this cancels the call's motion, even while it is still waiting or planning


Handler = Callable[[Call], Awaitable[dict[str, Any]]]


class Methods:
    """Binds each socket method to the controller; ``call`` returns the result or raises RPCError."""

    def __init__(self, controller: ControllerAPI, leaders: LeaderSource | None = None) -> None:
        self.controller = controller
        self._leaders = leaders
        self._follower: Follower | None = None
        self._follow_lock = threading.Lock()  # one follow start or stop at a time
        self._planner = ThreadPoolExecutor(PLANNER_THREADS, thread_name_prefix="armd-plan")
        self._config = to_json.arm_description(controller.arm)
        self._has_gripper = controller.arm.spec.gripper is not None
        self._taken_names = taken_names(controller.arm)  # what a run-time obstacle may not be called
        # The socket API's index: method name -> its handler below (same name, with a leading underscore).
        self._table: dict[str, Handler] = {
            "reach": self._reach,
            "move_joints": self._move_joints,
            "home": self._home,
            "park": self._park,
            "stop": self._stop,
            "state": self._state,
            "torque": self._torque,
            "clear_faults": self._clear_faults,
            "subscribe": self._subscribe,
            "config": self._config_method,
            "play": self._play,
            "servo": self._servo,
            "poses": self._poses,
            "set_pose": self._set_pose,
            "delete_pose": self._delete_pose,
            "teach": self._teach,
            "teach_stop": self._teach_stop,
            "obstacles": self._obstacles,
            "set_obstacles": self._set_obstacles,
        }
        if self._has_gripper:
            self._table["gripper"] = self._gripper
        if leaders is not None:
            self._table["follow"] = self._follow

    @property
    def names(self) -> list[str]:
        """The method names this service answers, sorted (for the -32601 message)."""
        return sorted(self._table)

    def epoch(self) -> int:
        """The stop count now: what a request arriving now is stamped with (see ``ControllerAPI.stop_count``)."""
        return self.controller.stop_count

    async def call(self, method: str, params: Any, session: Session, *, epoch: int | None = None) -> Any:
        """Run one method; every failure comes out as an RPCError with the contract's code.

        ``epoch``: the stop count when the request arrived (default: now); a stop since cancels its motion.
        """
        handler = self._table.get(method)
        if handler is None:
            hint = " (this arm has no gripper)" if method == "gripper" else ""
            named = P.shown(method)
            raise RPCError(METHOD_NOT_FOUND, f"method not found: {named}{hint}; methods: {', '.join(self.names)}")
        with self._calling(method, params, session):
            return await handler(Call(params, session, self.epoch() if epoch is None else epoch))

    def stop_now(self, params: Any, session: Session) -> dict[str, Any]:
        """``stop``, synchronously: what the server runs the moment a stop arrives, before any queued work."""
        with self._calling("stop", params, session):
            return self._stopped(params)

    @contextlib.contextmanager
    def _calling(self, method: str, params: Any, session: Session) -> Iterator[None]:
        """Around one call: log it, name the caller to the controller, map every failure to an RPCError."""
        if method in LOGGED_METHODS:
            shown = json.dumps(params, separators=(",", ":"))[:LOGGED_PARAMS_CHARS]
            log.info("%s from %s: %s", method, session.peer, shown)
        asked_by = REQUESTER.set(session.peer)  # the controller's requests (and so its log) name the caller
        try:
            yield
        except RPCError as exc:
            if method in LOGGED_METHODS:
                log.info("%s refused: %s", method, P.clip(exc.message, LOGGED_PARAMS_CHARS))
            raise
        except MotionError as exc:
            log.info("%s: %s", method, P.clip(str(exc), LOGGED_PARAMS_CHARS))
            raise RPCError(exc.code, str(exc), exc.data) from None
        except InvalidParam as exc:
            raise RPCError(INVALID_PARAMS, str(exc), {"param": exc.param}) from None
        except ValueError as exc:  # a value the core could not use, without a param to blame (a solver's refusal)
            raise RPCError(INVALID_PARAMS, str(exc)) from None
        except Exception as exc:
            log.exception("internal error in %s", method)
            raise RPCError(INTERNAL_ERROR, f"internal error in {method}: {exc}") from None
        finally:
            REQUESTER.reset(asked_by)

    def close(self) -> None:
        """End following (closing the leader's bus), then release the planner threads (a call in progress finishes)."""
        if self._follower is not None:
            self._follower.end("the service is closing")
        self._planner.shutdown(wait=True)

    async def _plan(self, function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """Run a controller call on the planner pool, in the caller's context (``REQUESTER``)."""
        loop = asyncio.get_running_loop()
        context = contextvars.copy_context()
        return await loop.run_in_executor(self._planner, lambda: context.run(function, *args, **kwargs))

    def state(self) -> dict[str, Any]:
        """The ``state`` result, as the method and the state notifications send it."""
        return to_json.state(self.controller.state(), gripper=self._has_gripper)

    async def _motion(self, start: Callable[[], MotionHandle], wait: bool) -> dict[str, Any]:
        """Start a motion on the planner pool; with ``wait`` its result (or its MotionInterrupted), else at once."""
        motion = await self._plan(start)
        if not wait:
            return {"started": True}
        await _done(motion)
        return to_json.motion_result(motion.wait(0))

    async def _reach(self, call: Call) -> dict[str, Any]:
        """`reach`: the target validated at the wire; the controller solves the IK in a planner thread.

        Every motion method hands the controller the stop count at the request's arrival, so a stop
        that comes while the request waits for a planner thread or is being planned cancels it.
        """
        p = P.reach_params(call.params)
        reach = self.controller.reach if p.relative is None else partial(self.controller.reach_relative, p.relative)
        return await self._motion(partial(reach, p.target, p.options, epoch=call.epoch), p.wait)

    async def _move_joints(self, call: Call) -> dict[str, Any]:
        """`move_joints`: one angle per joint; the controller checks them against the limits."""
        p = P.move_joints_params(call.params, self.controller.arm.dof)
        start = partial(self.controller.move_joints, p.q, speed=p.speed, epoch=call.epoch)
        return await self._motion(start, p.wait)

    async def _home(self, call: Call) -> dict[str, Any]:
        """`home`: the rest pose, or a named pose."""
        p = P.home_params(call.params)
        start = partial(self.controller.home, p.pose, speed=p.speed, epoch=call.epoch)
        return await self._motion(start, p.wait)

    async def _park(self, call: Call) -> dict[str, Any]:
        """`park`: the park pose (sleep, else rest), then torque off; a stop on the way leaves it holding."""
        p = P.park_params(call.params)
        start = partial(self.controller.park, speed=p.speed, epoch=call.epoch)
        return await self._motion(start, p.wait)

    async def _play(self, call: Call) -> dict[str, Any]:
        """`play`: a recording's text, parsed and checked at the wire; approached, then followed by the loop."""
        arm = self.controller.arm
        revolute = [joint.type == "revolute" for joint in arm.spec.joints]
        p = P.play_params(call.params, arm.joint_names, revolute)
        start = partial(self.controller.play, p.recording, speed=p.speed, loops=p.loops, epoch=call.epoch)
        return await self._motion(start, p.wait)

    async def _gripper(self, call: Call) -> dict[str, Any]:
        """`gripper`: open, close, or a width [m]."""
        p = P.gripper_params(call.params)
        start = partial(self.controller.gripper, action=p.action, width=p.width, epoch=call.epoch)
        return await self._motion(start, p.wait)

    async def _stop(self, call: Call) -> dict[str, Any]:
        """`stop`: inline on the event loop, so it never queues behind planning."""
        return self._stopped(call.params)

    def _stopped(self, params: Any) -> dict[str, Any]:
        """Stop (returns at once) and say so."""
        estop = P.stop_params(params)
        self.controller.stop(estop=estop)
        return {"stopped": True, "estop": estop}

    async def _state(self, call: Call) -> dict[str, Any]:
        """`state`: the controller's published snapshot."""
        P.no_params("state", call.params)
        return self.state()

    async def _torque(self, call: Call) -> dict[str, Any]:
        """`torque`: enable or disable."""
        enable = P.torque_params(call.params)
        await self._plan(self.controller.torque, enable)
        return {"torque": enable}

    async def _clear_faults(self, call: Call) -> dict[str, Any]:
        """`clear_faults`: reboot only the servos that need it; the rest keeps holding; says what stays limp."""
        P.no_params("clear_faults", call.params)
        recovery = await self._plan(self.controller.clear_faults)
        return to_json.clear_result(recovery, self.controller.state())

    async def _servo(self, call: Call) -> dict[str, Any]:
        """`servo`: one streamed setpoint (not logged: clients send up to the loop rate); answers once queued."""
        p = P.servo_params(call.params, self.controller.arm.dof)
        servo = partial(self.controller.servo, allow_uncomfortable=p.allow_uncomfortable)
        goal = await self._plan(servo, p.q, p.target, epoch=call.epoch)
        return {"q": to_json.numbers(goal)}

    async def _poses(self, call: Call) -> dict[str, Any]:
        """`poses`: every named pose the service knows, by name [rad]."""
        P.no_params("poses", call.params)
        return {"poses": self._pose_book()}

    def _pose_book(self) -> dict[str, Any]:
        """The named poses as JSON: name -> angles."""
        return {name: to_json.numbers(q) for name, q in sorted(self.controller.poses().items())}

    async def _set_pose(self, call: Call) -> dict[str, Any]:
        """`set_pose`: name joint angles (default the measured pose) for `home`; the file is the caller's to write."""
        p = P.set_pose_params(call.params, self.controller.arm.dof)
        q = self.controller.set_pose(p.name, p.q)
        return {"name": p.name, "q": to_json.numbers(q)}

    async def _delete_pose(self, call: Call) -> dict[str, Any]:
        """`delete_pose`: forget a named pose."""
        name = P.pose_name_params("delete_pose", call.params)
        self.controller.delete_pose(name)
        return {"deleted": name}

    async def _teach(self, call: Call) -> dict[str, Any]:
        """`teach`: the named joints (default all but the base) go limp; the state says which."""
        joints = P.teach_params(call.params)
        limp = await self._plan(self.controller.teach, joints)
        return {"teaching": list(limp)}

    async def _teach_stop(self, call: Call) -> dict[str, Any]:
        """`teach_stop`: torque back on the limp joints where the hand left them."""
        P.no_params("teach_stop", call.params)
        held = await self._plan(self.controller.end_teach)
        return {"held": list(held)}

    async def _obstacles(self, call: Call) -> dict[str, Any]:
        """`obstacles`: the run-time set (what `set_obstacles` replaces), its version, the config's keep-out shapes."""
        P.no_params("obstacles", call.params)
        return self._obstacle_list(self.controller.obstacles())

    def _obstacle_list(self, current: ObstacleSet) -> dict[str, Any]:
        """The `obstacles` result of one set."""
        return to_json.obstacles(current.version, current.obstacles, self.controller.arm.spec.workspace.keep_out)

    async def _set_obstacles(self, call: Call) -> dict[str, Any]:
        """`set_obstacles`: replace the run-time set (validated at the wire by the config's own shape reader)."""
        obstacles = P.set_obstacles_params(call.params, self._taken_names)
        return self._obstacle_list(await self._plan(self.controller.set_obstacles, obstacles))

    async def _follow(self, call: Call) -> dict[str, Any]:
        """`follow`: start following a leader arm (its port and config text), stop, or the status."""
        p = P.follow_params(call.params)
        if p.action == "start":
            status = await self._plan(self._start_following, p, call.epoch)
        elif p.action == "stop":
            status = await self._plan(self._stop_following)
        else:
            status = self._follower.status() if self._follower is not None else FollowStatus(False)
        return to_json.follow_status(status)

    def _start_following(self, p: P.FollowParams, epoch: int) -> FollowStatus:
        """Open the leader's bus and start following it; refused while already following."""
        assert self._leaders is not None and p.leader_port is not None and p.leader_config is not None
        with self._follow_lock:
            current = self._follower.status() if self._follower is not None else None
            if current is not None and current.following:
                raise InvalidParam("action", f"already following the leader on {current.leader_port}; "
                                   "send follow stop first")  # fmt: skip
            try:
                spec = self._leaders.load(p.leader_config, p.leader_name)
            except ConfigError as error:
                raise InvalidParam("leader_config", "; ".join(error.problems)) from None
            pair_joints(spec, self.controller.arm.spec)
            try:
                bus = self._leaders.open(spec, p.leader_port)
            except BusError as error:
                message = f"follow: the leader's bus on {p.leader_port}: {error}"
                raise BusCommandError(message, {"bus": str(error)}) from None
            try:
                follower = Follower(self.controller, bus, spec, p.leader_port, epoch=epoch)
                follower.start()
            except BaseException:
                bus.close()
                raise
            self._follower = follower
            return follower.status()

    def _stop_following(self) -> FollowStatus:
        """End following (the arm brakes and holds); the status says how it ended."""
        with self._follow_lock:
            if self._follower is None:
                return FollowStatus(False)
            return self._follower.end("follow stop")

    async def _subscribe(self, call: Call) -> dict[str, Any]:
        """`subscribe`: state notifications on this connection at rate_hz."""
        rate = P.subscribe_params(call.params)
        call.session.subscribe(rate)
        return {"rate_hz": rate}

    async def _config_method(self, call: Call) -> dict[str, Any]:
        """`config`: the arm's description, computed once, with the poses as they are now."""
        P.no_params("config", call.params)
        return {**self._config, "poses": self._pose_book()}


async def _done(motion: MotionHandle) -> None:
    """Wait, without holding a thread, until the motion's done callback fires."""
    loop = asyncio.get_running_loop()
    future: asyncio.Future[None] = loop.create_future()

    def settle() -> None:
        """Resolve the future on the event loop (once)."""
        if not future.done():
            future.set_result(None)

    def on_done(_motion: object) -> None:
        """The motion's done callback, from the loop thread: hand over to the event loop."""
        if not loop.is_closed():
            loop.call_soon_threadsafe(settle)

    motion.add_done_callback(on_done)
    await future
