"""The exact distances agree with an independent library (coal) on thousands of random and special pairs."""

from __future__ import annotations

import numpy as np
import pytest

from armd.collision.distance import (
    Box,
    SegmentSet,
    box_box,
    box_halfspace,
    segment_box,
    segment_box_depths,
    segment_box_distances,
    segment_distances,
    segment_halfspace,
    segment_segment,
)
from armd.kinematics.transforms import rpy_to_matrix

coal = pytest.importorskip("coal")

TOLERANCE = 1e-9  # [m]
PAIRS = 1500  # random pairs per kind


def _rotation(rng: np.random.Generator) -> np.ndarray:
    return rpy_to_matrix(*rng.uniform(-np.pi, np.pi, 3))


def _reference(first: tuple, second: tuple) -> float:
    """coal's signed distance (GJK/EPA at a tight tolerance) of two (geometry, transform) pairs."""
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-12
    request.epa_tolerance = 1e-12
    request.enable_signed_distance = True
    return coal.distance(*first, *second, request, coal.DistanceResult())


def _coal_capsule(start: np.ndarray, end: np.ndarray, radius: float) -> tuple:
    """A capsule (or a sphere, for a zero-length segment) as coal places it: along z, centred."""
    center, direction = 0.5 * (start + end), end - start
    length = float(np.linalg.norm(direction))
    if length == 0.0:
        return coal.Sphere(radius), coal.Transform3s(np.eye(3), center)
    z = direction / length
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return coal.Capsule(radius, length), coal.Transform3s(np.column_stack([x, np.cross(z, x), z]), center)


def _coal_box(center: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> tuple:
    return coal.Box(*(2.0 * half)), coal.Transform3s(rotation, center)


def _special_segments(rng: np.random.Generator) -> list[tuple[np.ndarray, ...]]:
    """Parallel (apart, overlapping, collinear), touching, crossing and zero-length segment pairs."""
    cases = []
    for _ in range(100):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        normal = np.cross(direction, rng.normal(size=3))
        normal /= np.linalg.norm(normal)
        a = rng.uniform(-0.1, 0.1, 3)
        length = rng.uniform(0.01, 0.2)
        gap = rng.choice([0.0, rng.uniform(0.0, 0.1)])
        shift = rng.uniform(-0.3, 0.3)
        cases.append((a, a + length * direction, a + gap * normal + shift * direction,
                      a + gap * normal + (shift + rng.uniform(0.0, 0.2)) * direction))
        point = a + rng.uniform(0, 1) * length * direction
        cases.append((a, a + length * direction, point, point))  # a sphere centred on the segment
        cases.append((point, point, point + gap * normal, point + gap * normal))  # two spheres
        cases.append((a, a + length * direction, point - 0.05 * normal, point + 0.05 * normal))  # crossing
    return cases


def test_capsule_pairs_agree_with_coal() -> None:
    rng = np.random.default_rng(12)
    cases = [tuple(rng.uniform(-0.2, 0.2, (4, 3))) for _ in range(PAIRS)] + _special_segments(rng)
    for p1, q1, p2, q2 in cases:
        r1, r2 = rng.uniform(0.005, 0.08, 2)
        ours = float(segment_segment(p1, q1, p2, q2).distance) - r1 - r2
        reference = _reference(_coal_capsule(p1, q1, r1), _coal_capsule(p2, q2, r2))
        assert ours == pytest.approx(reference, abs=TOLERANCE), (p1, q1, p2, q2, r1, r2)


def test_touching_parallel_capsules_have_zero_distance() -> None:
    ours = segment_segment(np.zeros(3), np.array([0.2, 0, 0]), np.array([0.1, 0.05, 0]), np.array([0.4, 0.05, 0]))
    assert float(ours.distance) - 0.02 - 0.03 == pytest.approx(0.0, abs=1e-15)


def test_capsule_box_pairs_agree_with_coal() -> None:
    rng = np.random.default_rng(13)
    for index in range(PAIRS):
        a, b = rng.uniform(-0.2, 0.2, (2, 3))
        if index % 10 == 0:
            b = a.copy()  # a sphere
        radius = rng.uniform(0.005, 0.08)
        center, rotation, half = rng.uniform(-0.2, 0.2, 3), _rotation(rng), rng.uniform(0.01, 0.15, 3)
        if index % 7 == 0:
            rotation = np.eye(3)  # a segment parallel to the box's axes: degenerate SAT axes
            b = a + np.array([rng.uniform(0.01, 0.2), 0.0, 0.0])
        ours = float(segment_box(a, b, Box(center, rotation, half)).distance) - radius
        reference = _reference(_coal_capsule(a, b, radius), _coal_box(center, rotation, half))
        assert ours == pytest.approx(reference, abs=TOLERANCE), (a, b, radius, center, rotation, half)


def test_box_pairs_agree_with_coal() -> None:
    rng = np.random.default_rng(14)
    for index in range(PAIRS // 2):
        first = (rng.uniform(-0.2, 0.2, 3), _rotation(rng), rng.uniform(0.01, 0.15, 3))
        second = (rng.uniform(-0.2, 0.2, 3), _rotation(rng) if index % 5 else first[1], rng.uniform(0.01, 0.15, 3))
        ours = float(box_box(Box(*first), Box(*second)).distance)
        assert ours == pytest.approx(_reference(_coal_box(*first), _coal_box(*second)), abs=TOLERANCE)


def test_batched_kernels_equal_one_at_a_time() -> None:
    rng = np.random.default_rng(15)
    a, b = rng.uniform(-0.2, 0.2, (2, 50, 3))
    centers, halves = rng.uniform(-0.2, 0.2, (50, 3)), rng.uniform(0.01, 0.1, (50, 3))
    rotations = np.array([_rotation(rng) for _ in range(50)])
    batch = segment_box(a, b, Box(centers, rotations, halves)).distance
    single = [float(segment_box(a[i], b[i], Box(centers[i], rotations[i], halves[i])).distance) for i in range(50)]
    np.testing.assert_allclose(batch, single, atol=0.0)


def test_half_space_distances_are_heights_of_the_lowest_point() -> None:
    up, floor = np.array([0.0, 0.0, 1.0]), np.array(0.1)
    contact = segment_halfspace(np.array([0.0, 0.0, 0.3]), np.array([0.1, 0.0, 0.05]), up, floor)
    assert float(contact.distance) == pytest.approx(-0.05)
    np.testing.assert_allclose(contact.point_b, [0.1, 0.0, 0.1])
    box = Box(np.array([0.0, 0.0, 0.5]), rpy_to_matrix(0.0, np.pi / 4, 0.0), np.array([0.1, 0.1, 0.1]))
    assert float(box_halfspace(box, up, floor).distance) == pytest.approx(0.4 - 0.1 * np.sqrt(2.0))


def test_the_batched_capsule_kernel_agrees_with_coal() -> None:
    rng = np.random.default_rng(16)
    cases = [tuple(rng.uniform(-0.2, 0.2, (4, 3))) for _ in range(PAIRS // 3)] + _special_segments(rng)
    p1, q1, p2, q2 = (np.array(points).T for points in zip(*cases, strict=True))  # coordinates first: (3, M)
    d1, d2 = q1 - p1, q2 - p2
    lengths = SegmentSet.of(np.einsum("im,im->m", d1, d1), np.einsum("im,im->m", d2, d2))
    ours = segment_distances(p1, d1, p2, d2, lengths)
    contiguous = [np.ascontiguousarray(x) for x in (p1, d1, p2, d2)]  # as gathered (einsum's order follows the layout)
    overwritten = segment_distances(*(x.copy() for x in contiguous), lengths, scratch=True)
    np.testing.assert_array_equal(overwritten, segment_distances(*contiguous, lengths))  # the same arithmetic in place
    radii = rng.uniform(0.005, 0.08, (len(cases), 2))
    for index, (a, b, c, d) in enumerate(cases):
        reference = _reference(_coal_capsule(a, b, radii[index, 0]), _coal_capsule(c, d, radii[index, 1]))
        assert ours[index] - radii[index].sum() == pytest.approx(reference, abs=TOLERANCE), (a, b, c, d)


def test_the_batched_capsule_box_kernel_agrees_with_coal_where_apart() -> None:
    rng = np.random.default_rng(17)
    count = PAIRS // 3
    a, b = rng.uniform(-0.3, 0.3, (2, count, 3))
    b[::10] = a[::10]  # spheres
    centers, halves = rng.uniform(-0.1, 0.1, (count, 3)), rng.uniform(0.01, 0.1, (count, 3))
    rotations = np.array([_rotation(rng) for _ in range(count)])
    rotations[::7] = np.eye(3)  # segments parallel to the box's faces: still coordinates, no kink
    b[::7] = a[::7] + np.array([0.1, 0.0, 0.0])
    x0 = np.einsum("mji,mj->im", rotations, a - centers)  # in each box's frame, coordinates first
    v = np.einsum("mji,mj->im", rotations, b - a)
    ours = segment_box_distances(x0, v, halves.T)
    checked = 0
    for index in range(count):
        radius = 0.01
        reference = _reference(
            _coal_capsule(a[index], b[index], radius), _coal_box(centers[index], rotations[index], halves[index])
        )
        if reference > 0.0:  # apart: the kernel's range (where the cores meet, segment_box gives the depth)
            assert ours[index] - radius == pytest.approx(reference, abs=TOLERANCE), index
            checked += 1
        else:
            assert ours[index] <= radius + TOLERANCE
    assert checked >= count // 2


def test_segment_box_depths_in_the_box_frame_equal_segment_box_where_they_overlap() -> None:
    rng = np.random.default_rng(21)
    overlapping = 0
    for k in range(3000):
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        centre, half = rng.normal(size=3) * 0.1, rng.uniform(0.05, 0.3, 3)
        a = centre + rng.normal(size=3) * 0.2
        b = a if k % 5 == 0 else a + rng.normal(size=3) * 0.3  # points too
        exact = segment_box(a, b, Box(centre, rotation, half)).distance
        x0, v = rotation.T @ (a - centre), rotation.T @ (b - a)
        depth = segment_box_depths(x0[:, None], v[:, None], half[:, None])[0]
        if depth >= 0.0:
            overlapping += 1
            assert -depth == pytest.approx(exact, abs=1e-12)
        else:
            assert exact > 0.0  # an axis separates them
    assert overlapping > 300
