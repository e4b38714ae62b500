"""Run-time obstacles: the set every new motion is checked against, and the loop's per-period look-ahead.

``set_obstacles`` replaces the run-time set (``ObstacleSet``, one version per call). A motion queued
after that is checked before it starts against the config's obstacles and the run-time ones
together (``full``), as every motion is (``armd.control.collision_guard``). A motion already
running, or queued, when the set changed was checked against an older set, so the loop watches it
each period (``ObstacleWatch.hit``) against the run-time obstacles alone, and only the moving bodies
(links and tool): the self-collision pairs, the floor and the config's obstacles were checked
already, and leaving them out keeps the per-period cost small. A broad phase first compares each
moving shape's bounding sphere with each obstacle's: away from every obstacle, a period costs one
batched FK of the look-ahead poses; only poses near one get exact distances.

Look-ahead: a stop is a normal decelerating stop (``plan_stop``: every joint brakes at once, keeping
their velocity ratios, so the arm stops along a straight joint-space segment). To stop *before*
contact, each period checks where the arm would go if it only started braking next period: the
path from the setpoint to the next period's setpoint (as far as a late cycle may advance it), then
that setpoint's braking segment, sampled
so that no shape point moves more than ``RESOLUTION`` between samples (at most ``MAX_SAMPLES``).
When that path comes closer than the margin, the loop brakes now, from this period's setpoint,
whose braking path the previous period found free. A motion that starts inside a new obstacle's
margin (the obstacle was set around the arm) is stopped only if the look-ahead goes deeper than
where it is, so it may move out, as ``armd.motion.collision_check`` allows for any motion.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from armd.arm import Arm
from armd.collision.model import BOUNDS, FLOOR, CollisionModel
from armd.motion.collision_check import RESOLUTION, collision_model
from armd.motion.profile import Trajectory, plan_stop
from armd.spec import BoxSpec, CapsuleSpec, ObstacleSpec, Shape

MAX_SAMPLES = 48  # look-ahead samples per period at most (a fast arm's braking path, at RESOLUTION apart)
DEEPER = 1e-9  # [m] a look-ahead this much below the current clearance counts as going deeper


@dataclass(frozen=True)
class Hit:
    """The look-ahead met a run-time obstacle: the pair, the pose in contact, its clearance [m]."""

    pair: tuple[str, str]
    q: np.ndarray
    clearance: float


class ObstacleWatch:
    """The moving bodies against one version of the run-time obstacles, checked along a look-ahead path."""

    def __init__(self, arm: Arm, obstacles: tuple[ObstacleSpec, ...], version: int) -> None:
        self.version = version
        spec = arm.spec
        arm_bodies = (spec.base, *spec.joint_names, spec.tool.name)
        among_arm = [(a, b) for i, a in enumerate(arm_bodies) for b in arm_bodies[i + 1 :]]
        environment = [(body, name) for body in arm_bodies for name in (FLOOR, BOUNDS)]
        alone = replace(spec.collision, allow=(*spec.collision.allow, *among_arm, *environment))
        self.model = CollisionModel(replace(spec, collision=alone), obstacles)
        self._travel = self.model.travel_bounds()  # R_j: a shape point moves at most Σ R_j |Δq_j| [m]
        moving = (*spec.joint_names, spec.tool.name)  # body k rides on chain frame k + 1
        shapes = [
            (k + 1, bounding_sphere(shape))
            for k, name in enumerate(moving)
            for shape in spec.collision.shapes.get(name, ())
        ]
        self._frames = np.array([frame for frame, _ in shapes], dtype=int)
        self._local = np.array([centre for _, (centre, _) in shapes]).reshape(-1, 3)
        self._radii = np.array([radius for _, (_, radius) in shapes])
        spheres = [bounding_sphere(o.shape) for o in obstacles]
        self._centres = np.array([c for c, _ in spheres]).reshape(-1, 3)
        self._reach = np.array([r for _, r in spheres]) + self.model.margin

    def _near(self, poses: np.ndarray) -> np.ndarray:
        """Which poses (M,) bring a moving shape's bounding sphere within the margin of an obstacle's (broad phase)."""
        frames = self.model.chain.joint_frames(poses)[:, self._frames]
        centres = np.einsum("msij,sj->msi", frames[..., :3, :3], self._local) + frames[..., :3, 3]
        apart = np.linalg.norm(centres[:, :, None, :] - self._centres[None, None], axis=-1)
        return np.any(apart <= self._radii[None, :, None] + self._reach[None, None, :], axis=(1, 2))

    def hit(
        self, setpoint: np.ndarray, trajectory: Trajectory, ahead: float, acceleration: np.ndarray
    ) -> Hit | None:
        """Whether the look-ahead path (see the module doc) comes closer than the margin to a run-time obstacle.

        ``ahead``: the time along ``trajectory`` of the next period's setpoint [s]; ``acceleration``:
        the limits a stop brakes with.
        """
        if not self.model.pairs:
            return None
        following, velocity = trajectory.sample(min(ahead, trajectory.duration))
        brake_end = plan_stop(following, velocity, acceleration).goal
        corners = np.array([setpoint, following, brake_end])
        lengths = np.abs(np.diff(corners, axis=0)) @ self._travel
        count = int(min(np.ceil(lengths.sum() / RESOLUTION), MAX_SAMPLES)) + 1
        along = np.linspace(0.0, float(lengths.sum()), count)
        distance = np.concatenate([[0.0], np.cumsum(lengths)])
        poses = np.array([np.interp(along, distance, corners[:, j]) for j in range(corners.shape[1])]).T
        near = np.flatnonzero(self._near(poses))
        if not near.size:
            return None  # the usual case: nothing near, only the chain's frames were computed
        clearance = self.model.clearance(np.vstack([setpoint, poses[near]]))
        now, path = clearance.value[0], clearance.value[1:]
        inside = np.flatnonzero((path < 0.0) & (path < now - DEEPER))
        if not inside.size:
            return None
        first = int(inside[0])
        return Hit(self.model.pairs[int(clearance.pair[first + 1])], poses[near[first]], float(path[first]))


def bounding_sphere(shape: Shape) -> tuple[np.ndarray, float]:
    """A sphere (centre [m], radius [m]) holding a shape, in the shape's own frame."""
    if isinstance(shape, BoxSpec):
        return np.asarray(shape.origin.xyz, float), 0.5 * float(np.linalg.norm(shape.size))
    if isinstance(shape, CapsuleSpec):
        start, end = np.asarray(shape.start, float), np.asarray(shape.end, float)
        return 0.5 * (start + end), 0.5 * float(np.linalg.norm(end - start)) + shape.radius
    return np.asarray(shape.center, float), shape.radius


@dataclass(frozen=True)
class ObstacleSet:
    """One version of the run-time obstacles, with what checks against them."""

    version: int
    obstacles: tuple[ObstacleSpec, ...]
    full: CollisionModel  # the config's obstacles and these: every new motion is checked against it
    watch: ObstacleWatch | None  # the loop's per-period check (None: no run-time obstacle)


def obstacle_set(arm: Arm, obstacles: tuple[ObstacleSpec, ...], version: int) -> ObstacleSet:
    """The set ``obstacles`` as version ``version`` (the collision models are built here, in the caller's thread)."""
    configured = collision_model(arm)
    if not obstacles:
        return ObstacleSet(version, (), configured, None)
    full = configured.with_obstacles((*arm.spec.workspace.keep_out, *obstacles))
    return ObstacleSet(version, obstacles, full, ObstacleWatch(arm, obstacles, version))


def taken_names(arm: Arm) -> frozenset[str]:
    """Names a run-time obstacle may not take: the arm's bodies, the config's obstacles, the floor and the bounds
    (collision pairs are reported, and allowed, by name)."""
    spec = arm.spec
    return frozenset({
        spec.base, *spec.joint_names, spec.tool.name, *(o.name for o in spec.workspace.keep_out), FLOOR, BOUNDS,
    })  # fmt: skip
