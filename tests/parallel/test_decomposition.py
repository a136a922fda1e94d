"""Sub-domains, owners and ghosts (fragdem.parallel.decomposition): plain NumPy, no MPI."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fragdem.parallel.decomposition import (bisection_boxes, ghost_ranks, owner_of,
                                            regular_sample)

coordinates = st.floats(-1.0, 1.0, allow_nan=False, width=64)
point_sets = arrays(np.float64, st.tuples(st.integers(0, 60), st.just(3)), elements=coordinates)


@given(points=point_sets, ranks=st.integers(1, 7), probes=point_sets)
@settings(max_examples=150, deadline=None)
def test_boxes_tile_space(points, ranks, probes):
    """Every position, the cut points and any other, has exactly one owner."""
    boxes = bisection_boxes(points, ranks)
    assert boxes.shape == (ranks, 2, 3)
    for sample in (points, probes):
        inside = np.stack([np.all((sample >= box[0]) & (sample < box[1]), axis=1)
                           for box in boxes], axis=1)
        assert np.all(inside.sum(axis=1) == 1)
        assert np.array_equal(owner_of(sample, boxes), np.argmax(inside, axis=1))


def test_bisection_balances_the_counts():
    rng = np.random.default_rng(3)
    points = rng.uniform(0.0, 1.0, (1000, 3)) * [4.0, 1.0, 1.0]   # x the longest
    for ranks in (2, 3, 4, 5):
        owners = owner_of(points, bisection_boxes(points, ranks))
        counts = np.bincount(owners, minlength=ranks)
        assert counts.max() - counts.min() <= 1, counts
    boxes = bisection_boxes(points, 2)
    assert np.isfinite(boxes[0, 1, 0]) and np.all(np.isinf(boxes[:, :, 1:]))   # cut normal to x


@given(points=point_sets, ranks=st.integers(1, 7), probes=point_sets,
       size=st.floats(0.01, 0.5))
@settings(max_examples=100, deadline=None)
def test_boxes_cut_along_the_sort_cells_tile_space(points, ranks, probes, size):
    """With the grid of the spatial sort, the boxes still tile space."""
    boxes = bisection_boxes(points, ranks, (np.full(3, -1.0), size))
    for sample in (points, probes):
        inside = np.stack([np.all((sample >= box[0]) & (sample < box[1]), axis=1)
                           for box in boxes], axis=1)
        assert np.all(inside.sum(axis=1) == 1)


def test_cuts_lie_on_the_faces_of_the_sort_cells_where_the_counts_allow():
    """Each cut moves to the nearest face of the sort's cells (a rank's rows, in the sort's
    order, are whole cells), normal to the axis of the most cells, while the counts stay
    within 2 % of the points of the ratio; then a rank's ghosts are one stretch of rows."""
    from fragdem.parallel.decomposition import SNAP_TOLERANCE
    rng = np.random.default_rng(11)
    points = rng.uniform(0.0, 1.0, (4000, 3)) * [1.0, 1.0, 0.2]
    low, size = np.zeros(3), 0.025
    # the sort's order: cells, the axis with the most cells slowest (x and y tie: x)
    cells = np.floor((points - low) / size).astype(np.int64)
    counts = cells.max(axis=0) + 1
    assert counts[0] == counts[1]
    flat = (cells[:, 0] * counts[1] + cells[:, 1]) * counts[2] + cells[:, 2]
    points = points[np.argsort(flat, kind="stable")]
    for ranks in (2, 3, 4):
        boxes = bisection_boxes(points, ranks, (low, size))
        share = np.bincount(owner_of(points, boxes), minlength=ranks) / points.shape[0]
        assert np.all(np.abs(share - 1.0 / ranks) <= 2 * SNAP_TOLERANCE), share
        faces = boxes[np.isfinite(boxes)] / size
        assert faces.size and np.allclose(faces, np.rint(faces)), ranks
    boxes = bisection_boxes(points, 2, (low, size))
    assert np.isfinite(boxes[0, 1, 0]) and np.all(np.isinf(boxes[:, :, 1:]))   # normal to x
    owners = owner_of(points, boxes)
    ghosts = ghost_ranks(points, owners, boxes, size)
    # the rows of rank 0 (its own and its ghosts) in the sort's order: one stretch
    local = (owners == 0) | ghosts[:, 0]
    assert np.count_nonzero(np.diff(local.astype(np.int8)) != 0) == 1


def test_a_ghost_is_nearer_than_the_cutoff_in_the_euclidean_distance_to_the_box():
    """Points owned by rank 0 at Euclidean distances 0, 1, sqrt(3) and sqrt(5) from rank 1's
    box (0 inside it): each is a ghost on rank 1 for a cutoff just above its distance, and
    not for one just below."""
    box = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    boxes = np.stack([np.array([[-9.0, -9.0, -9.0], [-8.0, -8.0, -8.0]]), box])
    points = np.array([[0.5, 1.0, 1.0], [2.0, 1.0, 1.0], [2.0, 3.0, 4.0], [-1.0, -2.0, 1.0]])
    owners = np.zeros(4, np.int64)
    for point, distance in zip(points, [0.0, 1.0, np.sqrt(3.0), np.sqrt(5.0)]):
        near = ghost_ranks(point[None, :], owners[:1], boxes, distance + 1e-9)
        assert near[0, 1] and not near[0, 0]
        if distance:
            assert not ghost_ranks(point[None, :], owners[:1], boxes, distance - 1e-9)[0, 1]


@given(points=arrays(np.float64, st.tuples(st.integers(2, 60), st.just(3)),
                     elements=st.floats(0.0, 1.0, allow_nan=False, width=64)),
       ranks=st.integers(2, 6), cutoff=st.floats(0.01, 0.5))
@settings(max_examples=150, deadline=None)
def test_migration_then_ghosts_loses_and_duplicates_nothing(points, ranks, cutoff):
    """Owners from the boxes (migration), then ghosts: each particle is owned by one rank, is
    nowhere a ghost and owned at once, and every pair closer than the cutoff that has a
    particle owned by rank r has its other particle on r (owned or ghost)."""
    boxes = bisection_boxes(points[: points.shape[0] // 2 + 1], ranks)   # cuts of the past
    owners = owner_of(points, boxes)
    assert np.all((owners >= 0) & (owners < ranks))
    ghosts = ghost_ranks(points, owners, boxes, cutoff)
    assert not np.any(ghosts[np.arange(points.shape[0]), owners])
    present = ghosts.copy()
    present[np.arange(points.shape[0]), owners] = True
    distance = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    a, b = np.nonzero(distance < cutoff)
    assert np.all(present[b, owners[a]])


def test_a_point_on_a_cut_belongs_to_the_upper_box():
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    boxes = bisection_boxes(points, 2)
    assert boxes[0, 1, 0] == boxes[1, 0, 0] == 0.5
    assert owner_of(np.array([[0.5, 0.0, 0.0], [np.nextafter(0.5, 0.0), 7.0, -7.0]]),
                    boxes).tolist() == [1, 0]


@given(points=arrays(np.float64, st.tuples(st.integers(2, 50), st.just(3)),
                     elements=st.floats(0.0, 0.999, allow_nan=False, width=64)),
       ranks=st.integers(2, 5), cutoff=st.floats(0.01, 0.3),
       periodic=st.tuples(st.booleans(), st.booleans(), st.booleans()))
@settings(max_examples=150, deadline=None)
def test_ghosts_across_periodic_faces(points, ranks, cutoff, periodic):
    """In a periodic unit box, every pair closer than the cutoff in the minimum image that
    has a particle owned by rank r has its other particle on r."""
    length = np.ones(3)
    boxes = bisection_boxes(points, ranks)
    owners = owner_of(points, boxes)
    ghosts = ghost_ranks(points, owners, boxes, cutoff, periodic, length)
    present = ghosts.copy()
    present[np.arange(points.shape[0]), owners] = True
    delta = points[:, None, :] - points[None, :, :]
    delta -= np.asarray(periodic) * length * np.rint(delta / length)
    a, b = np.nonzero(np.linalg.norm(delta, axis=2) < cutoff)
    assert np.all(present[b, owners[a]])


def test_imbalance_is_the_largest_count_over_the_mean():
    from fragdem.parallel.domain import imbalance
    assert imbalance([280, 694]) == pytest.approx(694 / 487.0, rel=1e-15)
    assert imbalance([5, 5, 5]) == 1.0
    assert imbalance([0, 0]) == 1.0   # (no particles: balanced)
    assert imbalance([0, 9, 0]) == 3.0


@given(count=st.integers(0, 500), wanted=st.integers(1, 600))
def test_a_regular_sample_takes_every_kth_row_and_at_most_the_count(count, wanted):
    """The re-cut's sample (DecomposedRun._cut_boxes beyond CUT_SAMPLE): every k-th row from
    the first, at most ``wanted`` rows, all of them where there are fewer."""
    points = np.arange(3.0 * count).reshape(count, 3)
    sample = regular_sample(points, wanted)
    assert sample.shape[0] == min(count, sample.shape[0]) <= wanted
    assert sample.shape[0] == count if count <= wanted else sample.shape[0] >= wanted // 2
    if sample.shape[0] > 1:
        steps = np.diff(sample[:, 0]) / 3.0
        assert np.all(steps == steps[0]) and np.array_equal(sample[0], points[0])
