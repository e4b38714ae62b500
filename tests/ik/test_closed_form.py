"""The closed form for yaw-pitch-pitch arms with a spherical wrist: the detector, every branch, the choice."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from armd import Arm, load_arm
from armd.ik.closed_form import SphericalWrist, best_branch, detect
from armd.ik.closed_form.spherical_batch import choose
from armd.ik.objective import Objective
from armd.ik.solve import closed_form_answer, outside_comfort
from armd.ik.target import make_settings, make_target
from tests.support.chains import changed_joint, skewed_six
from tests.support.kinematic import kinematic_arm
from tests.support.urdf_arms import PANDA, UR5, UrdfChain

FK_TOLERANCE = 1e-9  # [m] and rotation-matrix entries


@cache
def wx250s() -> Arm:
    return kinematic_arm("wx250s")


def urdf_arm(chain: UrdfChain) -> Arm:
    from armd.description.urdf_reader import load_urdf

    return Arm(load_urdf(chain.path, base=chain.base, tip=chain.tip))


def test_the_bundled_wx250s_qualifies_and_the_others_do_not():
    assert wx250s().model.closed_form is not None
    assert not isinstance(load_arm("openmanipulator_x").model.closed_form, SphericalWrist)  # four joints
    assert Arm(skewed_six()).model.closed_form is None
    assert urdf_arm(UR5).model.closed_form is None  # its wrist axes do not meet
    assert urdf_arm(PANDA).model.closed_form is None  # seven joints


@pytest.mark.parametrize(
    "index, changes",
    [
        (1, {"xyz": (0.0, 1e-6, 0.03865)}),  # the shoulder 1 µm off the arm's plane
        (4, {"xyz": (0.075, 0.0, 1e-6)}),  # the wrist axes missing each other by 1 µm
        (5, {"xyz": (0.065, 1e-6, 0.0)}),
        (2, {"axis": (0.0, 1.0, 1e-6)}),  # the elbow tilted by 1 µrad: not parallel to the shoulder
        (1, {"axis": (0.0, 1.0, 1e-6)}),  # the shoulder 1 µrad off perpendicular to the yaw axis
    ],
)
def test_the_detector_rejects_near_misses(index, changes):
    near_miss = changed_joint(wx250s().spec, index, **changes)
    assert detect(Arm(near_miss).chain) is None


@pytest.mark.parametrize(
    "index, changes, elbow_sign",
    [
        (2, {"axis": (0.0, -1.0, 0.0)}, -1.0),  # the elbow turning the other way
        (1, {"rpy": (0.0, 0.0, 0.3)}, 1.0),  # the shoulder's frame turned about the yaw axis: the same skeleton
        (4, {"rpy": (0.4, 0.0, 0.0)}, 1.0),  # the wrist's middle axis turned about the forearm: still spherical
    ],
)
def test_variants_of_the_skeleton_qualify_and_their_branches_are_exact(index, changes, elbow_sign):
    arm = Arm(changed_joint(wx250s().spec, index, **changes))
    skeleton = arm.model.closed_form
    assert skeleton is not None and skeleton.elbow_sign == elbow_sign
    rng = np.random.default_rng(3)
    for pose in arm.fk(rng.uniform(arm.lower, arm.upper, size=(50, arm.dof))):
        branches = np.array(skeleton.branches(pose[:3, 3], pose[:3, :3], arm.rest))
        assert len(branches) == 8
        assert np.abs(arm.fk(branches) - pose).max() <= FK_TOLERANCE


def test_auto_answers_with_the_comfortable_branch_nearest_the_seed():
    arm = wx250s()
    skeleton = arm.model.closed_form
    weights = arm.model.distance_weights
    comfort = arm.model.comfort
    rng = np.random.default_rng(5)
    for q in rng.uniform(arm.lower, arm.upper, size=(30, arm.dof)):
        pose = arm.fk(q)
        seed = np.clip(q + rng.normal(0.0, 0.3, arm.dof), arm.lower, arm.upper)
        result = arm.ik(pose[:3, 3], pose[:3, :3], seed=seed)
        assert result.success and result.method == "closed_form"
        assert np.all(result.q >= arm.lower) and np.all(result.q <= arm.upper)
        distance = (result.q - seed) @ (weights * (result.q - seed))
        branches = [np.array(branch) for branch in skeleton.branches(pose[:3, 3], pose[:3, :3], seed)]
        within = [b for b in branches if np.all(b >= arm.lower) and np.all(b <= arm.upper)]
        comfortable = [b for b in within if np.all(b >= comfort.lower) and np.all(b <= comfort.upper)]
        assert result.comfortable == bool(comfortable)
        for branch in comfortable or within:
            assert distance <= (branch - seed) @ (weights * (branch - seed)) + 1e-12


def test_an_unreachable_pose_goes_to_the_numerical_solver():
    arm = wx250s()
    result = arm.ik([2.0, 0.0, 0.1], np.eye(3))
    assert not result.success and result.method == "lm"


@cache
def wx250s_with_collisions() -> Arm:
    return load_arm("wx250s")


def _polishing_choice(arm: Arm, target, settings, seed: np.ndarray):
    """The closed form's answer the general way (``best_branch``: an Objective, the polish, the comfortable
    ranges first), as ``closed_form_answer`` gave it before the float path."""
    model = arm.model
    objective = Objective(model.chain, target, settings, model.limits(settings.limit_margin), seed, model.comfort)
    constraints = (arm.clearance,)
    objective.constraints = constraints
    solutions = model.closed_form.solutions(target, seed.tolist())
    branch = best_branch(objective.within(model.comfort), solutions, model.distance_weights, constraints)
    if branch is None or not branch.converged:
        branch = best_branch(objective, solutions, model.distance_weights, constraints)
    return branch


@pytest.mark.parametrize("options", [{}, {"position_tolerance": 1e-13, "rotation_tolerance": 1e-12}])
def test_the_float_choice_answers_as_the_polishing_choice_does(options):
    # Raw configurations (some in contact, some only reached outside the comfortable ranges) from the
    # rest pose, random seeds, their own configuration and near it (the seed answers): the same branch
    # or seed, the same errors. With tolerances below round-off the branches need the polish.
    arm = wx250s_with_collisions()
    model = arm.model
    settings = make_settings(model.settings, options)
    rng = np.random.default_rng(6)
    q = rng.uniform(arm.lower, arm.upper, size=(60, arm.dof))
    seeds = [np.broadcast_to(arm.rest, q.shape), rng.uniform(arm.lower, arm.upper, size=q.shape), q]
    seeds.append(np.clip(q + rng.normal(0.0, 0.01, q.shape), arm.lower, arm.upper))
    kinds = {"none": 0, "seed": 0, "uncomfortable": 0}
    for pose, *starts in zip(arm.fk(q), *seeds, strict=True):
        target = make_target(pose[:3, 3], pose[:3, :3])
        for seed in starts:
            answer = closed_form_answer(model, target, settings, seed, model.limits(0.0), (arm.clearance,))
            reference = _polishing_choice(arm, target, settings, seed)
            if reference is None:
                assert answer is None
                kinds["none"] += 1
                continue
            assert answer is not None and answer.outcome["method"] == "closed_form" and answer.success
            assert np.array_equal(answer.q, reference.q)
            assert answer.position_error == reference.position_error
            assert answer.rotation_error == reference.rotation_error
            kinds["seed"] += np.array_equal(answer.q, seed)
            kinds["uncomfortable"] += bool(outside_comfort(model.comfort, answer.q).any())
    assert all(count > 0 for count in kinds.values()), kinds


def test_at_the_wrist_singularity_the_branches_meet_the_pose_with_the_seeds_forearm_roll():
    arm = wx250s()
    rng = np.random.default_rng(8)
    q = rng.uniform(arm.lower, arm.upper, size=(50, arm.dof))
    q[:, 4] = 0.0  # the wrist straight: the forearm roll and the wrist rotate turn about one axis
    seed = rng.uniform(arm.lower, arm.upper, arm.dof).tolist()
    for pose in arm.fk(q):
        branches = np.array(arm.model.closed_form.branches(pose[:3, 3], pose[:3, :3], seed))
        assert np.abs(arm.fk(branches) - pose).max() <= FK_TOLERANCE
        assert np.any(branches[:, 3] == seed[3])  # every forearm roll does: the seed's, the wrist rotate the rest


def test_the_vectorised_choice_gives_each_row_the_closed_forms_answer():
    # With the clearance and the comfortable ranges, on raw configurations: rows whose nearest branches
    # collide take several rounds; the rows left open are those with no answer in closed form.
    arm = wx250s_with_collisions()
    model = arm.model
    rng = np.random.default_rng(9)
    q = rng.uniform(arm.lower, arm.upper, size=(200, arm.dof))
    seeds = rng.uniform(arm.lower, arm.upper, size=q.shape)
    seeds[:50] = q[:50]  # on their pose: the seed answers
    poses = arm.fk(q)
    limits = model.limits(0.0)
    passes = [(model.comfort.lower, model.comfort.upper), (limits.lower, limits.upper)]
    chosen, answered, position_error, rotation_error = choose(
        model.closed_form, model.chain, model.settings, passes, model.distance_weights, poses[:, :3, 3],
        poses[:, :3, :3], seeds, (arm.clearance,),
    )  # fmt: skip
    assert 0 < answered.sum() < len(q)
    for row, pose in enumerate(poses):
        target = make_target(pose[:3, 3], pose[:3, :3])
        single = closed_form_answer(model, target, model.settings, seeds[row], limits, (arm.clearance,))
        assert answered[row] == (single is not None)
        if single is not None:
            assert np.allclose(chosen[row], single.q, atol=1e-9)
            assert position_error[row] == pytest.approx(single.position_error, abs=1e-12)
            assert rotation_error[row] == pytest.approx(single.rotation_error, abs=1e-9)


def test_a_batch_with_the_clearance_gives_each_row_what_ik_gives_it():
    arm = wx250s_with_collisions()
    rng = np.random.default_rng(10)
    q = rng.uniform(arm.lower, arm.upper, size=(200, arm.dof))
    q = q[arm.clearance.values(q) >= 0.0][:40]  # free: every row has a closed-form answer
    poses, seeds = arm.fk(q), rng.uniform(arm.lower, arm.upper, size=q.shape)
    batch = arm.ik_batch(poses[:, :3, 3], poses[:, :3, :3], seeds=seeds)
    assert batch.success.all()
    for row, pose in enumerate(poses):
        single = arm.ik(pose[:3, 3], pose[:3, :3], seed=seeds[row])
        assert single.method == "closed_form"
        assert np.allclose(batch.q[row], single.q, atol=1e-9)
