"""One configuration on floats (SingleLayout): its broad phase keeps the exhaustive least distance and pair."""

from __future__ import annotations

import numpy as np
import pytest

from armd.collision.broad_phase import broad_phase, turner
from armd.collision.distance import Box, box_box, segment_box_distances
from armd.collision.model import CollisionModel
from armd.collision.single import SingleLayout, box_faces_bound, segment_box_distance
from armd.description.locate import resolve_config
from armd.description.yaml_reader import load_spec
from armd.spec import BoxSpec, ObstacleSpec, Origin

ARMS = ("wx250s", "openmanipulator_x", "koch_follower")
CRATE = ObstacleSpec("crate", BoxSpec(size=(0.1, 0.2, 0.1), origin=Origin(xyz=(0.25, 0.0, 0.05))))


def _model(name: str) -> CollisionModel:
    """The bundled arm's model with a crate in its reach (segment–box pairs against an obstacle too)."""
    return CollisionModel(load_spec(resolve_config(name))).with_obstacles((CRATE,))


def _configurations(model: CollisionModel, rng: np.random.Generator) -> np.ndarray:
    """600 uniform draws and 150 near contact: bisected between a free and a colliding draw to 0.1 mm."""
    spec = model.spec
    q = rng.uniform(spec.lower, spec.upper, (600, spec.dof))
    value = model.distances(q).min(axis=1) - model.margin
    free, hit = q[value > 0.0], q[value < 0.0]
    low, high = free[:150], hit[:150]
    for _ in range(40):
        middle = 0.5 * (low + high)
        inside = model.distances(middle).min(axis=1) - model.margin < 0.0
        high = np.where(inside[:, None], middle, high)
        low = np.where(inside[:, None], low, middle)
    return np.vstack([q, low])


def _single(model: CollisionModel) -> SingleLayout:
    """The model's shapes for one configuration on floats (the base frame is the chain's at any q)."""
    return SingleLayout(model.layout, model.chain.unrolled.frame_entries([0.0] * model.spec.dof)[0])


def _exhaustive(model: CollisionModel, q: np.ndarray) -> np.ndarray:
    """Every column's exact signed distance (columns, N): the batched kernels with no threshold."""
    layout = model.layout
    return layout.distances(layout.world(model.chain.unrolled.frames(q)), np.inf)


@pytest.mark.parametrize("name", ARMS)
def test_the_broad_phase_keeps_the_least_distance_and_its_pair(name: str) -> None:
    model = _model(name)
    single = _single(model)
    q = _configurations(model, np.random.default_rng(11))
    exact = _exhaustive(model, q)
    near, answered = 0, 0
    for n, row in enumerate(q):
        found = single.clearance(model.chain.unrolled.frame_entries(row.tolist()))
        if found is None:
            continue  # a core inside a box: the batched kernels answer (checked through the model below)
        answered += 1
        value, column = found
        assert value == pytest.approx(exact[:, n].min(), abs=1e-12)
        assert column == int(np.argmin(exact[:, n]))
        near += abs(value - model.margin) < 1e-3
    assert answered > 0.7 * len(q) and near >= 100


@pytest.mark.parametrize("name", ARMS)
def test_one_by_one_clearance_equals_the_batch_for_every_configuration(name: str) -> None:
    model = _model(name)
    q = _configurations(model, np.random.default_rng(12))[::7]
    batch = model.clearance(q)
    for n, row in enumerate(q):
        one = model.clearance(row[None])  # the floats, or the batched kernels where a core is inside a box
        assert one.value[0] == pytest.approx(batch.value[n], abs=1e-12)
        assert one.pair[0] == batch.pair[n]


@pytest.mark.parametrize("name", ARMS)
def test_distances_are_exact_up_to_the_cutoff_and_lower_bounds_above_it(name: str) -> None:
    model = _model(name)
    single = _single(model)
    q = _configurations(model, np.random.default_rng(13))[::5]
    exact = _exhaustive(model, q)
    cutoff = 0.03
    for n, row in enumerate(q):
        found = single.distances(model.chain.unrolled.frame_entries(row.tolist()), cutoff)
        if found is None:
            continue
        value, truth = np.array(found), exact[:, n]
        close = truth <= cutoff
        np.testing.assert_allclose(value[close], truth[close], atol=1e-12)
        assert np.all(value[~close] > cutoff) and np.all(value <= truth + 1e-12)


def test_segment_box_distance_on_floats_equals_the_batched_kernel() -> None:
    rng = np.random.default_rng(14)
    for k in range(1000):
        x0, v, half = rng.normal(size=3) * 0.6, rng.normal(size=3), rng.uniform(0.1, 1.0, 3)
        if k % 3 == 0:
            v[k % 9 // 3] = 0.0  # a coordinate the segment does not change
        batched = segment_box_distances(x0[:, None], v[:, None], half[:, None])[0]
        assert segment_box_distance(tuple(x0), tuple(v), tuple(half)) == pytest.approx(batched, abs=1e-12)


def _box(rng: np.random.Generator) -> Box:
    """A random box: centre, rotation (its axes as columns), half edges."""
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Box(rng.normal(size=3) * 0.3, rotation, rng.uniform(0.02, 0.2, 3))


def test_the_face_gap_of_two_boxes_never_exceeds_their_distance() -> None:
    rng = np.random.default_rng(15)
    tight = 0
    for _ in range(500):
        a, b = _box(rng), _box(rng)
        axes_a = [tuple(a.rotation[:, m] * a.half[m]) for m in range(3)]
        axes_b = [tuple(b.rotation[:, m] * b.half[m]) for m in range(3)]
        bound = box_faces_bound(tuple(a.center), axes_a, tuple(a.half), tuple(b.center), axes_b, tuple(b.half))
        exact = float(box_box(a, b).distance)
        assert bound <= exact + 1e-12
        tight += exact > 0.0 and bound > 0.5 * exact
    assert tight > 100  # the bound is a useful one, not -inf


def test_a_configuration_with_nan_is_never_free() -> None:
    model = _model("wx250s")
    for q in (np.full((1, 6), np.nan), np.array([[0.0, np.nan, 0.0, 0.0, 0.0, 0.0]])):
        assert not model.clearance(q).value[0] >= 0.0
        assert not np.all(model.distances(q) >= model.margin)


def test_a_nan_in_any_joint_is_never_free() -> None:
    # A NaN in a late joint leaves the shapes before it finite: the least of those is no clearance.
    model = _model("wx250s")
    for joint in range(6):
        q = np.zeros((1, 6))
        q[0, joint] = np.nan
        assert not model.clearance(q).value[0] >= 0.0, joint
        assert np.isnan(model.clearance(np.repeat(q, 9, axis=0)).value).all(), joint


def test_an_infinite_joint_is_never_free_and_raises_nothing() -> None:
    model = _model("wx250s")
    q = np.array([[np.inf, 0.0, 0.0, 0.0, 0.0, 0.0]])
    with np.errstate(invalid="ignore"):
        assert not model.clearance(q).value[0] >= 0.0
        assert not np.all(model.distances(q) >= model.margin)
        assert not model.clearance_gradient(q)[0][0] >= 0.0


def test_the_written_out_broad_phase_places_the_points_bounds_and_directions_of_its_tables() -> None:
    # Zero, unit and negative local coordinates and normal components, a negative offset, a fixed midpoint.
    rng = np.random.default_rng(16)
    rotations = [np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(3)]
    frames = [tuple(np.hstack([r, rng.normal(size=(3, 1))]).ravel().tolist()) for r in rotations]
    points = [(1, (0.0, 0.0, 0.02)), (2, (1.0, -0.3, 0.0)), (None, (0.5, -0.25, 0.125)), (1, (0.0, 0.0, 0.0))]
    points.append((2, (0.1, 0.2, 0.3)))
    pairs = [(0, 1, 0.05), (2, 4, 0.0), (3, 0, 0.2)]
    planes = [(1, (0.0, 0.0, 1.0), 0.03), (3, (0.0, -1.0, 0.0), -0.05), (2, (0.6, 0.0, 0.8), 0.0)]
    middles, bounds = broad_phase(points, pairs, planes)(frames)
    frame = [np.array(f).reshape(3, 4) for f in frames]
    expected = [np.array(p) if k is None else frame[k][:, :3] @ p + frame[k][:, 3] for k, p in points]
    np.testing.assert_allclose(middles, expected, atol=1e-15)
    expected_bounds = [np.linalg.norm(expected[a] - expected[b]) - reach for a, b, reach in pairs]
    expected_bounds += [np.dot(normal, expected[slot]) - floor for slot, normal, floor in planes]
    np.testing.assert_allclose(bounds, expected_bounds, atol=1e-15)
    for k, direction in ((1, (0.0, 0.06, 0.0)), (2, (0.04, 0.0, -0.2)), (0, (1.0, 0.0, 0.0)), (2, (0.1, 0.2, 0.3))):
        np.testing.assert_allclose(turner(k, direction)(frames), frame[k][:, :3] @ direction, atol=1e-15)
