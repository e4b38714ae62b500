"""The nearest solution: among a redundant target's solutions the one nearest the seed, weighted."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.ik import IKInputError, solve
from armd.ik.nearest import approach, held_start, nearest, tangent_step
from armd.ik.objective import Evaluation, Objective
from armd.ik.target import make_target
from tests.support.chains import without_comfort
from tests.support.kinematic import without_collisions
from tests.support.slsqp import slsqp_nearest

SLACK = 1e-3  # [rad] armd's weighted distance may exceed SLSQP's local optimum by this much


@cache
def wx250s() -> Arm:
    # arbitrary targets, some through the table: the kinematics alone, and nearness alone (no comfort)
    return without_collisions(without_comfort(load_arm("wx250s").spec))


def weighted_distance(arm: Arm, q: np.ndarray, q_ref: np.ndarray) -> float:
    offset = q - q_ref
    return float(np.sqrt(offset @ (arm.model.distance_weights * offset)))


def position_pose(position: tuple[float, float, float]) -> np.ndarray:
    """The tool pose (4, 4) at ``position``, unrotated (a position target's pose for SLSQP's reference)."""
    pose = np.eye(4)
    pose[:3, 3] = position
    return pose


def wx250s_distances(position: tuple[float, float, float], seed: np.ndarray) -> tuple[float, float]:
    """The weighted distances from ``seed`` of armd's answer to a wx250s position and of SLSQP's local optimum."""
    arm = wx250s()
    reference = slsqp_nearest(arm, position_pose(position), "position", seed)
    result = arm.ik(position, seed=seed)
    assert result.success and reference is not None
    return weighted_distance(arm, result.q, seed), weighted_distance(arm, reference, seed)


@pytest.mark.parametrize("position", [(-0.3, 0.2, 0.1), (0.0, 0.3, 0.1)])
def test_the_forearm_stays_untwisted_for_the_readme_targets(position):
    """`armd ik -0.3 0.2 0.1` and `armd ik 0 0.3 0.1` once answered a forearm roll of 105° and 72°."""
    arm = wx250s()
    result = arm.ik(position)
    roll = arm.joint_names.index("forearm_roll")
    assert result.success
    assert abs(result.q[roll] - arm.rest[roll]) <= math.radians(1.0)


def test_the_rolls_are_the_joints_along_their_links():
    arm = wx250s()
    rolls = [name for name, weight in zip(arm.joint_names, arm.model.distance_weights, strict=True) if weight > 1.0]
    assert rolls == ["forearm_roll", "wrist_rotate"]


def test_the_answer_is_as_near_the_seed_as_slsqps_local_optimum():
    arm = wx250s()
    rng = np.random.default_rng(13)
    compared = 0
    for q in rng.uniform(arm.lower, arm.upper, size=(30, arm.dof)):
        position = arm.fk(q)[:3, 3]
        seed = np.clip(q + rng.normal(0.0, 0.6, arm.dof), arm.lower, arm.upper)
        reference = slsqp_nearest(arm, arm.fk(q), "position", seed)
        result = arm.ik(position, seed=seed)
        assert result.success
        if reference is not None:
            compared += 1
            assert weighted_distance(arm, result.q, seed) <= weighted_distance(arm, reference, seed) + SLACK
    assert compared >= 20


PANDA_SEED_SPREAD = 0.5  # [rad] the seeds' noise around the target's configuration, as in bench/ik_bench.py
PANDA_DRAWN = 300  # targets drawn in the bench's way (its generator seed 2024), of which these
PANDA_OTHER_FAMILY = (114, 144, 211, 291)  # went to another solution family than SLSQP's from the same seed
PANDA_NEARER_FROM_LM = (17, 34, 76)  # and these reach a nearer one from LM's first solution than from the approach's
PANDA_BENCH_DRAWN = 2000  # the bench's own count: of its targets, these
PANDA_UNTWISTED = (871, 902, 1014, 1088, 1781)  # reach SLSQP's optimum only from a start with the roll held


@cache
def panda() -> Arm:
    return load_arm(
        str(Path(__file__).parents[1] / "support" / "urdf" / "panda.urdf"), base="panda_link0", tip="panda_hand_tcp"
    )


def panda_targets(drawn: int) -> tuple[np.ndarray, np.ndarray]:
    """The tool poses (drawn, 4, 4) of bench/ik_bench.py's Panda nearest row with as many targets, and its seeds."""
    arm = panda()
    rng = np.random.default_rng(2024)
    q = rng.uniform(arm.lower, arm.upper, size=(drawn, arm.dof))
    seeds = np.clip(q + rng.normal(0.0, PANDA_SEED_SPREAD, q.shape), arm.lower, arm.upper)
    return arm.fk(q), seeds


def panda_distances(poses: np.ndarray, seeds: np.ndarray, index: int) -> tuple[str, float, float]:
    """armd's method and the weighted distances from the seed of its answer and of SLSQP's local
    optimum, for one of ``panda_targets``' full poses."""
    arm = panda()
    pose, seed = poses[index], seeds[index]
    reference = slsqp_nearest(arm, pose, "pose", seed)
    result = arm.ik(pose[:3, 3], pose[:3, :3], seed=seed, constraints=())
    assert result.success and reference is not None
    return result.method, weighted_distance(arm, result.q, seed), weighted_distance(arm, reference, seed)


@pytest.mark.parametrize(
    ("drawn", "indices"),
    [
        # Gauss–Newton's minimum-norm steps from the seed drifted into another family of solutions
        # (weighted distances 2.5, 2.2, 2.7 and 2.9 against SLSQP's 0.9, 1.3, 1.3 and 2.1); SLSQP's step,
        # nearest q_ref among those meeting the linearised task, keeps to the seed's.
        (PANDA_DRAWN, PANDA_OTHER_FAMILY),
        # The approach landed in the basin of a farther local optimum of the distance along the
        # solutions; the slide from LM's first solution reaches SLSQP's.
        (PANDA_DRAWN, PANDA_NEARER_FROM_LM),
        # The approach's and LM's solutions both twisted panda_joint3 (a roll: weight 100) by 0.3 to
        # 1 rad, into the basins of optima 1.3 to 7.5 rad farther than SLSQP's, which leaves it within
        # 0.02 rad of the seed; LM's solution with the roll held at the seed lies in that one's basin.
        (PANDA_BENCH_DRAWN, PANDA_UNTWISTED),
    ],
)
def test_a_panda_pose_from_a_nearby_seed_is_as_near_as_slsqp_s(drawn, indices):
    poses, seeds = panda_targets(drawn)
    for index in indices:
        _, ours, slsqps = panda_distances(poses, seeds, index)
        assert ours <= slsqps + SLACK


# Of the bench's Panda targets, these the approach does not meet (LM's restarts decide); the slide
# from their solution ends where SLSQP's does, 3.3 to 4.6 rad from the seed, and the one from LM's
# solution with the roll held at the seed 0.7 to 1.8 rad nearer.
PANDA_AFTER_RESTARTS = (123, 417, 978)


def test_after_the_restarts_a_panda_pose_slides_from_the_held_start_too():
    poses, seeds = panda_targets(PANDA_BENCH_DRAWN)
    for index in PANDA_AFTER_RESTARTS:
        method, ours, slsqps = panda_distances(poses, seeds, index)
        assert method == "lm" and ours < slsqps - SLACK


def test_the_held_start_leaves_the_rolls_at_the_seed():
    """On a target whose approach twisted panda_joint3 by 1 rad, the held start meets it with the roll untouched."""
    arm = panda()
    poses, seeds = panda_targets(PANDA_BENCH_DRAWN)
    pose, seed = poses[PANDA_UNTWISTED[0]], seeds[PANDA_UNTWISTED[0]]
    objective = objective_for(arm, pose, "pose", seed)
    twisted = end_of_the_approach_slide(arm, objective)
    start = held_start(objective, arm.model.distance_weights, twisted)
    rolls = arm.model.distance_weights > 1.0
    assert abs(twisted.q[rolls] - seed[rolls]).max() > 0.5
    assert start is not None and start.converged
    assert np.array_equal(start.q[rolls], seed[rolls])


# Targets of bench/ik_bench.py's nearest table (wx250s, position; 400 drawn) whose approach lands in
# the basin of a farther local optimum than SLSQP's; the slide from LM's first solution reaches it.
WX250S_NEARER_FROM_LM = (
    ((-0.2349967129262635, 0.18018752921062103, 0.4391883883176268),
     (-1.083400040926081, -1.278033342415426, 0.4991442031924155, -2.595902670074852, -0.568464943593787,
      -0.6101949672133393)),
    ((-0.21597915278225244, 0.10104388875559381, -0.23117782517253466),
     (2.5732476352846216, 1.6908732987991828, -1.6559798076208332, 0.6782027964127844, 1.6181938647215306,
      2.924911141755597)),
    ((-0.44233015584600227, 0.026000347026340884, -0.012238294092665622),
     (-2.69370126588704, 0.7077800724318846, -1.19447873000682, 3.139847324337799, -1.7448322767284443,
      0.2031436026788055)),
)  # fmt: skip


@pytest.mark.parametrize(("position", "seed"), WX250S_NEARER_FROM_LM)
def test_a_wx250s_position_reaches_the_nearer_optimum_lm_s_solution_leads_to(position, seed):
    ours, slsqps = wx250s_distances(position, np.array(seed))
    assert ours <= slsqps + SLACK


GRADIENT_AT_THE_END = 1e-6  # [rad] the projected gradient's norm (scaled) where the slide ends: a local optimum


def objective_for(arm: Arm, pose: np.ndarray, kind: str, seed: np.ndarray) -> Objective:
    """The solve's objective for ``pose`` as a target of ``kind`` from ``seed`` (q_ref)."""
    model = arm.model
    settings = model.settings
    target = make_target(pose[:3, 3], pose[:3, :3] if kind == "pose" else None, None)
    return Objective(model.chain, target, settings, model.limits(settings.limit_margin), seed)


def end_of_the_approach_slide(arm: Arm, objective: Objective) -> Evaluation:
    """Where ``nearest`` ends, slid from the approach's solution (the first of the solve's starts)."""
    found, _ = approach(objective, np.sqrt(arm.model.distance_weights))
    assert found is not None
    end = nearest(objective, found, arm.model.distance_weights)
    assert end.converged
    return end


def projected_gradient(arm: Arm, objective: Objective, end: Evaluation) -> float:
    """The projected gradient's norm (scaled) at ``end``: zero at a local optimum of the distance."""
    scale = np.sqrt(arm.model.distance_weights)
    return float(np.linalg.norm(scale * tangent_step(objective, end, scale).step))


def slide_from_the_approach(arm: Arm, pose: np.ndarray, kind: str, seed: np.ndarray) -> float:
    """The projected gradient's norm where ``nearest`` ends, slid from the approach's solution from ``seed``."""
    objective = objective_for(arm, pose, kind, seed)
    return projected_gradient(arm, objective, end_of_the_approach_slide(arm, objective))


@pytest.mark.parametrize(
    ("position", "seed"),
    [
        # The waist 0.001 rad from its limit: each tangent step pushed it out, was clipped back onto the
        # limit (far off the tangent plane) and missed the task: the slide stopped at once, ‖g‖ 5.0.
        ((-0.14429047318113813, -0.06036959613055512, 0.4007049655703575),
         (-2.6572715123147477, -1.1294715713743924, 1.6057029118347832, 0.9251873744660418, 0.7738818126479504,
          -2.0773455603268873)),
        # The solutions curve: the tangent step overshot, halvings gained little, and the gain test
        # stopped the slide at ‖g‖ 1.1, 0.03 rad farther than SLSQP's optimum.
        ((0.08074871875344439, -0.07046587556690467, 0.08022392673645064),
         (1.8420157863898399, -1.1510903033210804, 1.6057029118347832, 1.952069162715612, -1.0296382757973601,
          3.139847324337799)),
    ],
)  # fmt: skip
def test_the_wx250s_slide_ends_where_the_projected_gradient_vanishes(position, seed):
    assert slide_from_the_approach(wx250s(), position_pose(position), "position", np.array(seed)) <= GRADIENT_AT_THE_END


def test_the_panda_slide_ends_where_the_projected_gradient_vanishes():
    """The solutions curve: the tangent step overshot and the slide stopped on the gain test at ‖g‖ 0.01."""
    poses, seeds = panda_targets(400)
    assert slide_from_the_approach(panda(), poses[123], "pose", seeds[123]) <= GRADIENT_AT_THE_END


# Targets of bench/ik_bench.py's nearest table (wx250s, position) whose nearest solution has the waist
# on its lower limit: (position, seed). The waist's range is a full turn, so it "wraps"; the slide,
# which clips and never wraps, did not hold it there, and its steps pushed the waist out of the
# limit, were clipped back, and stalled 0.003 to 0.015 rad short of SLSQP's optimum. (Its slide also
# compared distances at points merely within the tolerance, which can seem nearer than the optimum.)
WAIST_ON_ITS_LIMIT = (
    ((-0.09934443962070966, 0.1208996549509754, 0.4004410347368255),
     (-2.291380592807515, -0.8900522583915415, 0.21397759457506849, -0.37518778560571, 0.9837401943681398,
      1.5661951788356197)),
    ((-0.0586390200443328, 0.07739833238565821, 0.09983049792894542),
     (-3.139847324337799, -1.2126988639088123, 1.5769760008678002, -0.05151541793344916, 1.3630203664623128,
      -1.0554416733102512)),
    ((-0.11524887476157222, 0.06735656146330907, 0.2697013901690686),
     (-2.9515007639085113, -1.8849555921538759, 1.5192494023075658, 3.020034924130721, -1.0843080783821084,
      2.7319066687979054)),
)  # fmt: skip


@pytest.mark.parametrize(("position", "seed"), WAIST_ON_ITS_LIMIT)
def test_a_wrapping_joint_on_its_limit_is_held_while_sliding_to_the_nearest(position, seed):
    """The slide from the approach's solution (the solve's other starts may find a nearer optimum elsewhere)."""
    arm, pose = wx250s(), position_pose(position)
    end = end_of_the_approach_slide(arm, objective_for(arm, pose, "position", np.array(seed)))
    reference = slsqp_nearest(arm, pose, "position", np.array(seed))
    assert reference is not None
    assert end.q[0] <= arm.lower[0] + 1e-3  # on its limit, as SLSQP's
    assert weighted_distance(arm, end.q, np.array(seed)) <= weighted_distance(arm, reference, np.array(seed)) + SLACK


class KeepWaistBelow:
    """A caller's inequality: waist ≤ bound (as a clearance would be: value ≥ 0 where allowed)."""

    def __init__(self, bound: float) -> None:
        self.bound = bound

    def value(self, q: np.ndarray) -> float:
        return self.bound - float(q[0])

    def gradient(self, q: np.ndarray) -> np.ndarray:
        gradient = np.zeros(q.size)
        gradient[0] = -1.0
        return gradient


def test_a_caller_constraint_is_kept_while_sliding_to_the_nearest():
    """Unconstrained the waist ends at 146°; held below 140°, the slide stops at that bound."""
    arm = wx250s()
    free = arm.ik((-0.3, 0.2, 0.1))
    bound = math.radians(140.0)
    held = solve(arm.model, (-0.3, 0.2, 0.1), constraints=[KeepWaistBelow(bound)])
    assert free.q[0] > bound
    assert held.success and held.q[0] <= bound + 1e-12
    assert weighted_distance(arm, held.q, arm.rest) >= weighted_distance(arm, free.q, arm.rest)


def test_bad_input_is_a_typed_error_naming_the_argument():
    with pytest.raises(IKInputError) as raised:
        wx250s().ik((0.2, 0.0), seed=None)
    assert raised.value.argument == "position" and isinstance(raised.value, ValueError)
    with pytest.raises(IKInputError) as raised:
        wx250s().ik_batch(np.zeros((2, 3)), seeds=np.zeros((2, 5)))
    assert raised.value.argument == "seeds"
