"""The kinematic model the solver works on: chain, limits, rest and named poses, settings, restarts.

The solver takes this model, never the ``Arm`` facade (which owns one): ``armd.ik`` sits below
``armd.arm``. A solve on a desktop arm takes a fraction of a millisecond, so the model builds its
arrays once, not from the spec on each call.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

import numpy as np

from armd.ik.closed_form import Skeleton, detect
from armd.ik.limits import JointLimits
from armd.ik.target import make_settings
from armd.kinematics.chain import Chain
from armd.kinematics.transforms import rpy_to_matrix, transform
from armd.spec import ArmSpec, IKSettings

RESTART_SEED = 20_241_212  # the random restarts' generator seed: fixed, so solves are reproducible
SPREAD_CHUNK = 64  # restart points made at once
ROLL_WEIGHT = 100.0  # a roll joint's share of the distance to q_ref: 1° of twist weighs as 10° of a bend
PARALLEL = 1e-9  # |sin| of the angle under which a joint axis runs along its link
UNREACHABLE_RESTARTS = 4  # restarts for a position beyond the chain's reach bound: no start can meet it,
UNREACHABLE_AGREEING = 3  # and attempts ending at the same closest distance that end the search (0: never)
POOL = 1024  # random configurations (``random_start``) whose tool poses are kept: the pool of the starts near a target
POOLED_STARTS = 2  # starts toward a position out of reach taken from the pool, its tool nearest the target first
POOL_TURN = 0.5  # [m/rad] what a pooled tool's turn from a full pose's rotation counts beside its distance


class KinematicModel:
    """An arm's chain, limits, rest pose, named poses, IK settings and reproducible restart poses."""

    def __init__(self, spec: ArmSpec, chain: Chain | None = None) -> None:
        self.chain = Chain(spec) if chain is None else chain
        self.dof = spec.dof
        self.lower = np.asarray(spec.lower, dtype=float)
        self.upper = np.asarray(spec.upper, dtype=float)
        self.rest = np.clip(np.array(spec.rest, dtype=float), self.lower, self.upper)
        self.joint_names = spec.joint_names
        self.comfort = comfort_limits(spec, self.chain.revolute)
        self.settings: IKSettings = make_settings(spec.ik, {})
        named = [np.array(pose, dtype=float) for pose in spec.poses.values() if len(pose) == spec.dof]
        self.named = [self.rest, *named]
        self.distance_weights = distance_weights(spec)
        self.closed_form: Skeleton | None = detect(self.chain)  # the skeleton with an analytic IK, if any
        self.base_point, self.reach = reach_bound(spec)
        self.inner_reach = inner_reach_bound(spec)
        self._limits: dict[float, JointLimits] = {}
        self._spread = np.empty((0, self.dof))
        self._pool_tools = np.empty((0, 4, 4))

    def out_of_reach(self, position: np.ndarray) -> bool:
        """Whether no configuration can put the tool at ``position``: it lies beyond ``reach`` of
        the first joint's origin, or nearer it than ``inner_reach`` (proofs, not guesses: see
        ``reach_bound`` and ``inner_reach_bound``)."""
        x, y, z = (position - self.base_point).tolist()
        distance = math.sqrt(x * x + y * y + z * z)
        return distance > self.reach or distance < self.inner_reach

    def restarts_for(self, position: np.ndarray, restarts: int) -> tuple[int, int]:
        """How many restarts a target deserves, and after how many attempts agreeing on the closest
        distance the search ends (0: never; ``armd.ik.solve.run_attempts``). A target out of reach gets
        none beyond UNREACHABLE_RESTARTS and ends at UNREACHABLE_AGREEING agreeing attempts: no start
        can meet it, and the closest pose is the stretched arm that most starts find."""
        if self.out_of_reach(position):
            return min(restarts, UNREACHABLE_RESTARTS), UNREACHABLE_AGREEING
        return restarts, 0

    def limits(self, margin: float) -> JointLimits:
        """The JointLimits with this margin band (one per margin value, built once)."""
        limits = self._limits.get(margin)
        if limits is None:
            limits = self._limits[margin] = JointLimits(self.lower, self.upper, self.chain.revolute, margin)
        return limits

    def random_start(self, index: int) -> np.ndarray:
        """The index-th random configuration within the limits: the same list on every machine.

        The list is a Halton sequence over the box of the limits, shifted (mod 1) by a fixed
        random vector: quasi-random points cover the joint space more evenly than independent
        ones, so the few targets that need many restarts find their basin sooner (on the bundled
        6-DOF arm the 99th percentile of evaluations per pose solve drops by a third). Each point
        depends on its index alone, not on how many were asked for before, or by which thread.
        """
        spread = self._spread
        if index >= len(spread):
            count = max(SPREAD_CHUNK, 2 * (index + 1))
            shift = np.random.default_rng(RESTART_SEED).random(self.dof)
            spread = self._spread = self.lower + shifted_halton(count, shift) * (self.upper - self.lower)
        return spread[index]

    def pool(self) -> np.ndarray:
        """The tool poses (POOL, 4, 4) of the first POOL random configurations (``random_start``), made once."""
        if len(self._pool_tools) != POOL:
            self.random_start(POOL - 1)  # the spread, at least POOL long
            self._pool_tools = self.chain.fk(self._spread[:POOL])
        return self._pool_tools

    def starts_toward(self, seed: np.ndarray, position: np.ndarray, restarts: int) -> Iterator[np.ndarray]:
        """The starts for a position out of reach: the seed, the POOLED_STARTS pooled configurations whose
        tool lies nearest ``position``, then ``starts``' named and random ones: 1 + restarts.

        The closest pose is the arm stretched toward the target, in whichever basin the limits leave
        for that direction (on an arm whose waist cannot turn to the target, the one leaning back
        over the base): the pooled poses already pointing there start in it, random ones seldom do.
        """
        nearest = np.argsort(np.linalg.norm(self.pool()[:, :3, 3] - position, axis=1), kind="stable")
        pooled = (self.random_start(index) for index in nearest[:POOLED_STARTS].tolist())
        others = itertools.islice(self.starts(seed, restarts), 1, None)
        return itertools.islice(itertools.chain((seed,), pooled, others), restarts + 1)

    def starts_near(
        self, seed: np.ndarray, position: np.ndarray, rotation: np.ndarray, restarts: int
    ) -> Iterator[np.ndarray]:
        """The starts for a full pose: the seed, then the pooled configurations whose tool pose lies nearest
        it (the distance plus POOL_TURN per radian of turn), nearest first, in turn with ``starts``' named
        and random ones: 1 + restarts.

        A pose the seed's attempt misses (a local minimum, a limit in the way) needs a start in another
        basin; the pooled poses already near the target start in its own, so the restarts meet it in
        fewer attempts (ranked when the first is asked). The spread ones between them keep the
        search wide where those basins' solutions all collide.
        """
        yield seed
        if restarts == 0:
            return
        tools = self.pool()
        distance = np.linalg.norm(tools[:, :3, 3] - position, axis=1)
        cosine = (np.einsum("nij,ij->n", tools[:, :3, :3], rotation) - 1.0) / 2.0
        turn = np.arccos(np.clip(cosine, -1.0, 1.0))
        ranked = (self.random_start(index) for index in np.argsort(distance + POOL_TURN * turn, kind="stable"))
        spread = itertools.islice(self.starts(seed, restarts), 1, None)
        alternating = (start for pair in zip(ranked, spread, strict=False) for start in pair)
        yield from itertools.islice(alternating, restarts)

    def starts(self, seed: np.ndarray, restarts: int) -> Iterator[np.ndarray]:
        """The seed, then the named poses (rest first) not equal to it, then random ones: 1 + restarts."""
        yield seed
        given = 0
        seen = [seed]
        for pose in self.named:
            if given == restarts:
                return
            if any(np.array_equal(pose, other) for other in seen):
                continue
            seen.append(pose)
            given += 1
            yield pose
        for index in range(restarts - given):
            yield self.random_start(index)


def comfort_limits(spec: ArmSpec, revolute: np.ndarray) -> JointLimits | None:
    """The joints' comfortable ranges as limits (the full limits where a joint declares none),
    or None when no joint declares one."""
    if all(joint.comfort is None for joint in spec.joints):
        return None
    lower = np.array([j.limits.lower if j.comfort is None else j.comfort.lower for j in spec.joints], dtype=float)
    upper = np.array([j.limits.upper if j.comfort is None else j.comfort.upper for j in spec.joints], dtype=float)
    return JointLimits(lower, upper, revolute, 0.0)


def reach_bound(spec: ArmSpec) -> tuple[np.ndarray, float]:
    """The first joint's origin (base frame) and a bound on the tool's distance from it.

    Every link beyond the first joint's origin adds at most its own length (its offset, plus a
    prismatic joint's longest travel) to that distance, whatever the joint values: the triangle
    inequality. The bound is reached by a straight arm, so it is tight for the usual chains.
    """
    base = transform(spec.base_origin.xyz, spec.base_origin.rpy)
    first = spec.joints[0].origin
    point = base[:3, :3].dot(np.asarray(first.xyz, dtype=float)) + base[:3, 3]
    reach = float(np.linalg.norm(spec.tool.origin.xyz))
    for joint in spec.joints[1:]:
        reach += float(np.linalg.norm(joint.origin.xyz))
    for joint in spec.joints:
        if joint.type != "revolute":
            reach += max(abs(joint.limits.lower), abs(joint.limits.upper))
    return point, reach


def inner_reach_bound(spec: ArmSpec) -> float:
    """A bound the tool's distance from the first joint's origin never falls under (0 for most arms).

    With revolute joints only, the links from one joint's origin to the next (and to the tool) keep
    their lengths l_i whatever the joint values, so the distance is at least the longest link less
    all the others: max(0, 2 max l_i − Σ l_i) (the triangle inequality). A prismatic joint changes
    a length: then 0, no bound.
    """
    if any(joint.type != "revolute" for joint in spec.joints):
        return 0.0
    lengths = [float(np.linalg.norm(joint.origin.xyz)) for joint in spec.joints[1:]]
    lengths.append(float(np.linalg.norm(spec.tool.origin.xyz)))
    return max(0.0, 2.0 * max(lengths) - sum(lengths))


def roll_joints(spec: ArmSpec) -> np.ndarray:
    """Which joints are rolls: revolute, after the first, the axis running along the link leading to it.

    A roll twists everything beyond it about the arm's own length (a forearm or wrist roll);
    the first joint is the base's yaw, which aims the arm.
    """
    rolls = np.zeros(spec.dof, dtype=bool)
    for index, joint in enumerate(spec.joints):
        link = np.asarray(joint.origin.xyz, dtype=float)
        length = float(np.linalg.norm(link))
        if index == 0 or joint.type != "revolute" or length == 0.0:
            continue
        axis = rpy_to_matrix(*joint.origin.rpy) @ np.asarray(joint.axis, dtype=float)
        rolls[index] = np.linalg.norm(np.cross(axis / np.linalg.norm(axis), link / length)) < PARALLEL
    return rolls


def distance_weights(spec: ArmSpec) -> np.ndarray:
    """The weights w of the distance to q_ref, ‖q − q_ref‖²_w = Σ w_i (q_i − q_ref,i)², that the
    nearest solution minimises: 1 for each joint, ROLL_WEIGHT for the rolls (``roll_joints``).

    A person reaches with the base, shoulder and elbow and keeps the forearm untwisted; an
    unweighted distance would rather twist a forearm by 40° than turn the waist by 12°.
    """
    return np.where(roll_joints(spec), ROLL_WEIGHT, 1.0)


def _primes(count: int) -> list[int]:
    """The first ``count`` primes."""
    primes: list[int] = []
    candidate = 2
    while len(primes) < count:
        if all(candidate % p for p in primes):
            primes.append(candidate)
        candidate += 1
    return primes


def shifted_halton(count: int, shift: np.ndarray) -> np.ndarray:
    """Points 1..count of the Halton sequence in [0, 1)^d (base: the d-th prime), plus ``shift`` mod 1.

    Point i has in dimension j the radical inverse of i in the j-th prime base: the digits of i
    mirrored about the decimal point, which fills [0, 1) ever more finely and evenly.
    """
    points = np.zeros((count, shift.size))
    for dimension, base in enumerate(_primes(shift.size)):
        remaining = np.arange(1, count + 1)
        scale = 1.0
        while remaining.any():
            scale /= base
            points[:, dimension] += scale * (remaining % base)
            remaining //= base
    return (points + shift) % 1.0
