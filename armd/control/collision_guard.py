"""The controller's collision check: every joint move and path is checked in the caller's thread before it is queued.

Checking here, not in the loop, keeps the loop's period (a check takes milliseconds, a stop must not
wait for one) and refuses a colliding motion to its caller at once, even one that does not wait.
A joint move is planned from the published setpoint at rest, as the loop plans it from a hold; a
move that preempts a running one is blended by the loop from its velocity, a path the checked one
approximates (it leaves from the same setpoint to the same goal).
"""

from __future__ import annotations

import numpy as np

from armd.arm import Arm
from armd.collision.model import CollisionModel
from armd.control.loop import Published
from armd.control.requests import GripperRequest, MoveRequest, PathRequest
from armd.motion.collision_check import check_trajectory
from armd.motion.profile import plan_joint_move


def check_request(
    arm: Arm,
    request: MoveRequest | PathRequest | GripperRequest,
    published: Published | None,
    model: CollisionModel | None = None,
) -> None:
    """Raise CollisionError when the motion a request asks for would collide (the gripper is not checked).

    ``model``: what to check against (default: the config's obstacles; the controller adds the run-time ones).
    """
    if isinstance(request, GripperRequest):
        return
    if isinstance(request, PathRequest):
        check_trajectory(arm, request.trajectory, request.motion.kind, model)
        return
    start = None if published is None else published.setpoint
    if start is None and published is not None and published.bus_state is not None:
        start = published.bus_state.positions  # disabled: the loop enables torque and holds here first
    if start is None or not np.all(np.isfinite(start)):
        return  # not known where the arm is: the loop refuses to move it anyway
    trajectory = plan_joint_move(start, request.goal, request.velocity, request.acceleration)
    check_trajectory(arm, trajectory, request.motion.kind, model)
