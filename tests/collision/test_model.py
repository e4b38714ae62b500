"""The collision model of the bundled arms: checked pairs, clearance, its gradient, the workspace."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from armd.collision.layout import CAPSULES, SEGMENT_BOX, SEGMENT_PLANE
from armd.collision.model import FLOOR, CollisionModel
from armd.description.yaml_reader import load_spec
from armd.spec import BoxSpec, ObstacleSpec, Origin, WorkspaceSpec

BUNDLED = ("wx250s", "openmanipulator_x")


def _spec(name: str):
    from armd.description.locate import resolve_config

    return load_spec(resolve_config(name))


@pytest.mark.parametrize("name", BUNDLED)
def test_rest_and_named_poses_of_the_bundled_arms_are_free(name: str) -> None:
    spec = _spec(name)
    model = CollisionModel(spec)
    poses = np.array([spec.rest, *spec.poses.values()])
    assert np.all(model.clearance(poses).value >= 0.0)


def test_neighbours_and_allowed_pairs_are_not_checked_the_others_are() -> None:
    spec = _spec("wx250s")
    pairs = set(CollisionModel(spec).pairs)
    assert ("waist", "shoulder") not in pairs and ("shoulder", "elbow") not in pairs
    assert ("shoulder", "forearm_roll") not in pairs  # allowed in the config
    assert ("shoulder", "wrist_angle") in pairs and ("base_link", "elbow") in pairs
    assert ("ee_gripper_link", FLOOR) in pairs and ("base_link", FLOOR) not in pairs


def test_a_pose_through_the_table_collides_with_the_floor() -> None:
    spec = _spec("wx250s")
    model = CollisionModel(spec)
    clearance = model.clearance(np.array([[0.0, 1.9, 0.0, 0.0, 0.0, 0.0]]))
    assert clearance.value[0] < 0.0
    assert model.pairs[clearance.pair[0]][1] == FLOOR


def test_batch_clearance_is_the_least_pair_distance_minus_the_margin() -> None:
    spec = _spec("wx250s")
    model = CollisionModel(spec)
    rng = np.random.default_rng(3)
    q = rng.uniform(spec.lower, spec.upper, (200, spec.dof))
    distances = model.distances(q)
    clearance = model.clearance(q)
    np.testing.assert_allclose(clearance.value, distances.min(axis=1) - spec.collision.margin, atol=1e-15)
    np.testing.assert_array_equal(clearance.pair, distances.argmin(axis=1))
    one_by_one = [model.clearance(q[i : i + 1]).value[0] for i in range(0, 200, 20)]
    np.testing.assert_allclose(one_by_one, clearance.value[::20], atol=0.0)


@pytest.mark.parametrize("name", BUNDLED)
def test_gradient_matches_finite_differences(name: str) -> None:
    spec = _spec(name)
    model = CollisionModel(spec).with_obstacles(
        (ObstacleSpec("crate", BoxSpec(size=(0.1, 0.2, 0.1), origin=Origin(xyz=(0.25, 0.0, 0.05)))),)
    )
    rng = np.random.default_rng(4)
    checked = 0
    step = 1e-7
    for q in rng.uniform(spec.lower, spec.upper, (60, spec.dof)):
        value, gradient, pair = model.clearance_gradient(q)
        shifted = q + step * np.eye(spec.dof)
        values = model.clearance(np.vstack([shifted, q - step * np.eye(spec.dof)])).value
        pairs = model.clearance(shifted).pair
        if np.any(pairs != pair[0]):
            continue  # the closest pair changes within the step: d(q) has a kink here
        numeric = (values[: spec.dof] - values[spec.dof :]) / (2 * step)
        if value[0] + spec.collision.margin > 0.0:
            np.testing.assert_allclose(gradient[0], numeric, atol=1e-6)
            checked += 1
        elif np.linalg.norm(numeric) > 1e-6:  # overlapping: the separating axis is held fixed, so only near
            assert gradient[0] @ numeric > 0.9 * np.linalg.norm(gradient[0]) * np.linalg.norm(numeric)
    assert checked >= 25


def test_keep_out_obstacles_and_bounds_are_checked() -> None:
    spec = _spec("openmanipulator_x")
    model = CollisionModel(spec)
    init = np.array([spec.poses["init"]])
    assert model.clearance(init).value[0] > 0.0
    tool = np.array([0.286, 0.0, 0.205])  # the tool point at the init pose
    crate = ObstacleSpec("crate", BoxSpec(size=(0.05, 0.05, 0.05), origin=Origin(xyz=tuple(tool))))
    blocked = model.with_obstacles((crate,))
    clearance = blocked.clearance(init)
    assert clearance.value[0] < 0.0 and blocked.pairs[clearance.pair[0]] == ("end_effector_link", "crate")
    boxed = dataclasses.replace(spec, workspace=WorkspaceSpec(bounds=((-0.3, -0.3, -0.01), (0.25, 0.3, 0.5))))
    bounded = CollisionModel(boxed)
    clearance = bounded.clearance(init)
    assert clearance.value[0] < 0.0 and bounded.pairs[clearance.pair[0]][1] == "bounds"


def test_travel_bounds_cover_the_fastest_shape_point() -> None:
    spec = _spec("wx250s")
    model = CollisionModel(spec)
    bounds = model.travel_bounds()
    rng = np.random.default_rng(5)
    for q in rng.uniform(spec.lower, spec.upper, (50, spec.dof)):
        for joint in range(spec.dof):
            points = []
            for sign in (0.0, 1e-6):
                frames = model.chain.joint_frames((q + sign * np.eye(spec.dof)[joint])[None])[0]
                tool = frames[1 + spec.dof]
                points.append(tool[:3, :3] @ np.array([0.005, 0.04, 0.012]) + tool[:3, 3])
            assert np.linalg.norm(points[1] - points[0]) / 1e-6 <= bounds[joint] + 1e-6


def test_a_core_deep_inside_a_box_gets_its_depth_in_a_batch_and_alone() -> None:
    spec = _spec("openmanipulator_x")
    model = CollisionModel(spec)
    q = np.array([  # seeded draws whose capsule core lies 9 to 22 mm inside the base's box
        [-0.6788742808103172, 0.4492301020569256, 0.9152782557187482, 1.7606739802412175],
        [-2.026741262683613, 1.0589211523139639, 0.9215557852459044, 1.256795045134232],
        [0.099653279607546, -0.5364587574818649, 0.9519135481288243, 1.8524788087876989],
    ])  # fmt: skip
    layout = model.layout
    world = layout.world(model.chain.unrolled.frames(q))
    columns = np.tile(np.arange(layout.columns), len(q))
    rows = np.repeat(np.arange(len(q)), layout.columns)
    exact = layout.exact(world, columns, rows).distance.reshape(len(q), -1).min(axis=1) - spec.collision.margin
    assert np.all(exact < -spec.collision.margin - 0.025)
    np.testing.assert_allclose(model.clearance(q).value, exact, atol=1e-12)
    np.testing.assert_allclose(model.clearance(np.repeat(q, 10, axis=0)).value[::10], exact, atol=1e-12)
    np.testing.assert_allclose([model.clearance(row[None]).value[0] for row in q], exact, atol=1e-12)
    # A few configurations go one by one; these fall back to the batched kernels, whose arrays are reused:
    # each row keeps its own distances.
    np.testing.assert_array_equal(model.distances(q), np.vstack([model.distances(np.repeat(row[None], 10, 0))[:1]
                                                                 for row in q]))  # fmt: skip


@pytest.mark.parametrize("name", (*BUNDLED, "koch_follower"))
def test_batched_distances_are_each_columns_exact_contact(name: str) -> None:
    # The broad phase's flat entries and the segment-box gathers against the contact kernels, column by column.
    crate = ObstacleSpec("crate", BoxSpec(size=(0.1, 0.2, 0.1), origin=Origin(xyz=(0.25, 0.0, 0.05))))
    model = CollisionModel(_spec(name)).with_obstacles((crate,))
    spec, layout = model.spec, model.layout
    q = np.random.default_rng(21).uniform(spec.lower, spec.upper, (300, spec.dof))
    world = layout.world(model.chain.unrolled.frames(q))
    columns, rows = np.tile(np.arange(layout.columns), len(q)), np.repeat(np.arange(len(q)), layout.columns)
    contact = layout.exact(world, columns, rows).distance.reshape(len(q), -1).T
    np.testing.assert_allclose(layout.distances(world, np.inf), contact, atol=1e-9)
    assert {CAPSULES, SEGMENT_BOX, SEGMENT_PLANE} <= set(layout.kind.tolist())  # the crate adds capsule-box pairs


def test_a_batch_does_not_depend_on_the_batches_before_it() -> None:
    spec = _spec("wx250s")
    model = CollisionModel(spec)  # its arrays are reused from call to call
    rng = np.random.default_rng(22)
    for count, cutoff in ((20, None), (3000, None), (9, 0.05), (2500, 0.02), (40, None)):
        q = rng.uniform(spec.lower, spec.upper, (count, spec.dof))
        fresh = CollisionModel(spec)
        found, expected = model.clearance(q), fresh.clearance(q)
        np.testing.assert_array_equal(found.value, expected.value)
        np.testing.assert_array_equal(found.pair, expected.pair)
        if cutoff is not None:
            np.testing.assert_array_equal(model.distances(q, cutoff), fresh.distances(q, cutoff))


def test_a_configuration_with_nan_in_a_batch_is_never_free() -> None:
    spec = _spec("wx250s")
    model = CollisionModel(spec)
    q = np.random.default_rng(23).uniform(spec.lower, spec.upper, (20, spec.dof))
    q[[3, 11], [1, 4]] = np.nan
    clearance, layout = model.clearance(q), model.layout
    assert not np.any(clearance.value[[3, 11]] >= 0.0)
    exhaustive = layout.distances(layout.world(model.chain.unrolled.frames(q)), np.inf)
    np.testing.assert_array_equal(clearance.pair, layout.owner[np.argmin(exhaustive, axis=0)])  # NaN rows too
    np.testing.assert_array_equal(np.isnan(clearance.value), np.isnan(exhaustive).any(axis=0))


def test_each_thread_has_its_own_batch_buffers() -> None:
    model = CollisionModel(_spec("wx250s"))
    found: list = []
    worker = threading.Thread(target=lambda: found.append(model._batch_buffers()))
    worker.start()
    worker.join()
    assert found[0] is not model._batch_buffers() and model._batch_buffers() is model._batch_buffers()
