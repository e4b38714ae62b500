"""Closed-form IK for a yaw and three parallel pitches (4 DOF), optionally then a wrist roll (5 DOF).

The OpenMANIPULATOR-X and the PincherX/ReactorX-class arms: joint 1 turns about a vertical axis,
joints 2, 3 and 4 about parallel axes across it, and every joint origin and the tool point lie in
the plane through the yaw axis across the pitch axes; a fifth joint, if any, rolls the tool about
an axis in that plane through the tool point. With the product of exponentials the tool's rotation
is R = E₁(q1) P(φ) E₅(q5) R₀, P a rotation about the pitch axis by the tool pitch
φ = q2 + s3 q3 + s4 q4 (s: +1 where a pitch axis turns the same way as joint 2's, −1 reversed).

* The position fixes the yaw: the arm's plane must hold the tool point (facing it or reaching over
  backwards: two branches).
* In the plane (a point is x − i z, a pitch rotation a multiplication by e^{iθ}) the tool pitch
  fixes the wrist point, W = p − e^{iφ} hand, and the shoulder and elbow are a two-link arm
  reaching it (two elbow branches); q4 makes up the pitch.

So the closed form solves position + tool pitch. What each target kind asks of the pitch:

* a position: the pitch is free (a family of solutions): the branches sample it (the seed's own
  pitch and a grid, PITCH_SAMPLES), and the choice slides from the nearest to the nearest
  solution (``armd.ik.closed_form.choice``); a roll keeps the seed's angle (it moves nothing).
* a full pose: the arm takes only rotations E₁(q1) P(φ) E₅(q5) R₀ with the yaw the position fixed.
  The pitch (and roll) turning the tool closest to the target's is found in closed form (the
  trace of a product of rotations is a cos + b sin in one angle); when that meets the rotation,
  it is the solution, else the answer is the position met and the orientation as close as it goes.
* an approach axis: the tool's approach axis must be in the arm's plane (along the roll axis on
  a 5-DOF arm, whose roll then keeps the seed's angle); the pitch turns it onto the target axis,
  or as close as it goes (onto its projection into the plane).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from armd.ik.closed_form.geometry import (
    DEGENERATE,
    GEOMETRY_TOLERANCE,
    TURN,
    ArmPlane,
    Rotation,
    TwoLink,
    Vector,
    apply,
    apply_transposed,
    cross,
    dot,
    line_distance,
    parallel,
    rotation_about,
    times,
    turn_angle,
    vector,
)
from armd.ik.closed_form.solutions import Solutions
from armd.ik.target import POSE, POSITION, Target
from armd.kinematics.chain import Chain

Oriented = tuple[float, list[float], float]  # a pitch, the roll (if any) and the angle the orientation misses by

PITCH_SAMPLES = 24  # tool pitches sampled over each arc of those reaching a position, besides the seed's
SAMPLE_EDGE = 1e-3  # the seed's pitch is kept this fraction of an arc from its ends (where the elbows meet)


def closest_angle(axis: Vector, matrix: Rotation) -> float:
    """The angle θ whose rotation about ``axis`` is closest to ``matrix`` (the largest trace of Rot(θ)ᵀ M).

    tr(Rot(θ)ᵀ M) = (tr M − aᵀMa) cos θ + aᵀ vee(M − Mᵀ) sin θ + aᵀMa, largest at the atan2 of the two.
    """
    m = matrix
    along = dot(axis, apply(m, axis))
    skew = (m[7] - m[5], m[2] - m[6], m[3] - m[1])
    return math.atan2(dot(axis, skew), m[0] + m[4] + m[8] - along)


def _angle_between(a: Rotation, b: Rotation) -> float:
    """The angle of the rotation taking ``a`` to ``b`` (from the trace of aᵀ b)."""
    m = times(_transposed(a), b)
    return math.atan2(0.5 * math.hypot(m[7] - m[5], m[2] - m[6], m[3] - m[1]), 0.5 * (m[0] + m[4] + m[8] - 1.0))


def _transposed(m: Rotation) -> Rotation:
    """Mᵀ."""
    return (m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8])


@dataclass(frozen=True)
class PlanarPitches:
    """The skeleton's constants, from the chain at the zero pose (see the module doc)."""

    plane: ArmPlane  # the arm's plane at the zero pose
    shoulder: complex  # joint 2's point in the plane, x − i z from the plane's base
    links: TwoLink  # joint 2 → joint 3 → joint 4
    hand: complex  # joint 4 → the tool point
    signs: tuple[float, float]  # s3, s4: how joints 3 and 4 turn relative to joint 2
    roll: Vector | None  # the wrist roll's axis at the zero pose (5 DOF), else None
    tool_rotation: Rotation  # R₀, the tool's rotation at the zero pose
    approach: Vector  # the tool's approach axis at the zero pose, base frame

    def solutions(self, target: Target, seed: list[float]) -> Solutions | None:
        """The branches for a target (see the module doc); None where the closed form does not apply."""
        px, py, pz = target.position.tolist()
        point = (px, py, pz)
        seed_pitch = seed[1] + self.signs[0] * seed[2] + self.signs[1] * seed[3]
        roll = [seed[4]] if self.roll is not None else []
        if target.kind == POSITION:
            branches = [
                q + roll
                for q1, at in self.plane.yaws(point, seed[0])
                for pitch in self._pitches(at, seed_pitch)
                for q in self._reach(q1, at, pitch)
            ]
            return Solutions(branches, family=True)
        orient = self._pose if target.kind == POSE else self._axis if self._axis_applies() else None
        if orient is None:
            return None
        oriented = [(q1, at, *orient(target, q1, seed_pitch, roll)) for q1, at in self.plane.yaws(point, seed[0])]
        least = min(miss for *_, miss in oriented)
        branches = [
            q + turned
            for q1, at, pitch, turned, miss in oriented
            if miss <= least + GEOMETRY_TOLERANCE  # the yaw whose plane the orientation is in, or both
            for q in self._reach(q1, at, pitch)
        ]
        return Solutions(branches, closest=least > GEOMETRY_TOLERANCE)

    def _pitches(self, at: complex, seed_pitch: float) -> list[float]:
        """Tool pitches sampling those that reach ``at``: the seed's (or the nearest reaching one) and
        PITCH_SAMPLES spread over each interval of them.

        The wrist point W = T − e^{iφ} h (T: ``at`` from the shoulder) must lie in the two-link arm's
        annulus r_min ≤ |W| ≤ r_max, and |W|² = |T|² + |h|² − 2|T||h| cos(φ − arg T): so cos(φ − arg T)
        lies in an interval, and φ in up to two arcs.
        """
        target = at - self.shoulder
        upper_arm, forearm = abs(self.links.first), abs(self.links.second)
        inner, outer = abs(upper_arm - forearm), upper_arm + forearm
        product = 2.0 * abs(target) * abs(self.hand)
        base = abs(target) ** 2 + abs(self.hand) ** 2
        if product < DEGENERATE:  # the pitch does not move the wrist point: every pitch reaches, or none
            return [seed_pitch] if inner <= math.sqrt(base) <= outer else []
        low, high = (base - outer * outer) / product, (base - inner * inner) / product
        if low > 1.0 or high < -1.0:
            return []
        near, far = math.acos(min(high, 1.0)), math.acos(max(low, -1.0))  # |φ − arg T| within [near, far]
        heading = cmath.phase(target)
        arcs = [(heading + near, heading + far), (heading - far, heading - near)]
        pitches = []
        for start, end in arcs:
            width = end - start
            offset = (seed_pitch - start) % TURN  # the seed's pitch, a whole turn nearer the arc
            if offset > width:  # outside it: the nearer end
                offset = width if offset - width < TURN - offset else 0.0
            pitches.append(start + min(max(offset, SAMPLE_EDGE * width), (1.0 - SAMPLE_EDGE) * width))
            pitches.extend(start + width * (k + 0.5) / PITCH_SAMPLES for k in range(PITCH_SAMPLES))
        return pitches

    def _reach(self, q1: float, at: complex, pitch: float) -> list[list[float]]:
        """(q1, q2, q3, q4) putting the tool point at ``at`` (its coordinate in the yaw's plane) with ``pitch``."""
        s3, s4 = self.signs
        wrist = at - self.shoulder - complex(math.cos(pitch), math.sin(pitch)) * self.hand
        return [[q1, q2, q3, s4 * (pitch - q2 - s3 * q3)] for q2, q3 in self.links.solve(wrist, s3)]

    def _pose(self, target: Target, q1: float, seed_pitch: float, roll: list[float]) -> Oriented:
        """The pitch (and roll) turning the tool closest to the target's rotation at yaw q1, and the angle missed."""
        assert target.rotation is not None  # a POSE target has one
        wanted = times(tuple(target.rotation.ravel().tolist()), _transposed(self.tool_rotation))
        left = times(_transposed(rotation_about(self.plane.yaw_axis, q1)), wanted)  # P(φ) E₅(q5)
        pitch_axis = self.plane.pitch_axis
        if self.roll is None:
            pitch = closest_angle(pitch_axis, left)
            return pitch, [], _angle_between(rotation_about(pitch_axis, pitch), left)
        pitch = turn_angle(pitch_axis, self.roll, apply(left, self.roll), seed_pitch)
        rest = times(_transposed(rotation_about(pitch_axis, pitch)), left)  # E₅(q5), or close to it
        twist = closest_angle(self.roll, rest)
        return pitch, [twist], _angle_between(rotation_about(self.roll, twist), rest)

    def _axis_applies(self) -> bool:
        """Whether the approach axis turns with the pitch alone: in the plane, along the roll axis if any."""
        if self.roll is not None:
            return parallel(np.array(self.approach), np.array(self.roll))
        return abs(dot(self.approach, self.plane.pitch_axis)) <= GEOMETRY_TOLERANCE

    def _axis(self, target: Target, q1: float, seed_pitch: float, roll: list[float]) -> Oriented:
        """The pitch turning the approach axis closest to the target axis at yaw q1 (the roll: the seed's),
        and the angle missed."""
        assert target.axis is not None  # an AXIS target has one
        wanted = apply_transposed(rotation_about(self.plane.yaw_axis, q1), vector(target.axis))
        pitch = turn_angle(self.plane.pitch_axis, self.approach, wanted, seed_pitch)
        turned = apply(rotation_about(self.plane.pitch_axis, pitch), self.approach)
        return pitch, roll, math.atan2(math.hypot(*cross(turned, wanted)), dot(turned, wanted))


def detect_planar(chain: Chain) -> PlanarPitches | None:
    """The chain as a yaw and three parallel pitches (and a wrist roll through the tool point), or None
    when it is not exactly one (all revolute, axes and offsets to GEOMETRY_TOLERANCE)."""
    if chain.dof not in (4, 5) or not chain.revolute.all():
        return None
    zero = chain.pose(np.zeros((1, chain.dof)))
    axes, origins, tool = zero.joint_axes[0], zero.joint_origins[0], zero.position[0]
    plane = ArmPlane.of(origins[0], axes[0], axes[1])
    if plane is None or not (parallel(axes[1], axes[2]) and parallel(axes[1], axes[3])):
        return None
    if not all(plane.holds(point) for point in (*origins[1:], tool)):
        return None
    roll = None
    if chain.dof == 5:
        across = abs(float(axes[4].dot(axes[1]))) > GEOMETRY_TOLERANCE  # the roll axis leaves the plane
        if across or line_distance(tool, origins[4], axes[4]) > GEOMETRY_TOLERANCE:
            return None
        roll = vector(axes[4])
    rotation = zero.rotation[0]
    return PlanarPitches(
        plane=plane,
        shoulder=plane.coordinate(origins[1] - origins[0]),
        links=TwoLink.of(plane.coordinate(origins[2] - origins[1]), plane.coordinate(origins[3] - origins[2])),
        hand=plane.coordinate(tool - origins[3]),
        signs=(1.0 if float(axes[2].dot(axes[1])) > 0.0 else -1.0, 1.0 if float(axes[3].dot(axes[1])) > 0.0 else -1.0),
        roll=roll,
        tool_rotation=tuple(rotation.ravel().tolist()),
        approach=vector(rotation.dot(chain.approach)),
    )
