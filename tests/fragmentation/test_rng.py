"""Tests of the counter-based generator fragdem.fragmentation.rng."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numba import njit
from scipy import stats

from fragdem.errors import ValidationError
from fragdem.fragmentation.rng import (INT64_MAX, INT64_MIN, open01_from_uint64, strengths_for_ids,
                                       uniform_open01)

SAMPLE_SIZE = 100_000
# Five standard deviations of a sample correlation coefficient of independent values.
CORRELATION_LIMIT = 5.0 / np.sqrt(SAMPLE_SIZE)

int64s = st.integers(min_value=INT64_MIN, max_value=INT64_MAX)


@njit
def _numba_loop(seed, ids, stream):
    out = np.empty(ids.shape[0])
    for i in range(ids.shape[0]):
        out[i] = uniform_open01(seed, ids[i], stream)
    return out


def test_values_strictly_inside_unit_interval():
    values = strengths_for_ids(12345, np.arange(SAMPLE_SIZE))
    assert np.all(values > 0.0) and np.all(values < 1.0)
    # The extreme hashes map inside (0, 1) as well.
    assert 0.0 < open01_from_uint64(np.uint64(0)) < 1e-15
    assert 1.0 - 1e-15 < open01_from_uint64(np.uint64(2 ** 64 - 1)) < 1.0


@pytest.mark.parametrize("seed", [0, 1, 987654321, -42])
def test_uniformity_kolmogorov_smirnov(seed):
    values = strengths_for_ids(seed, np.arange(SAMPLE_SIZE))
    assert stats.kstest(values, "uniform").pvalue > 1e-4


def test_pairs_of_neighbouring_ids_fill_the_unit_square_uniformly():
    values = strengths_for_ids(7, np.arange(SAMPLE_SIZE + 1))
    counts, _, _ = np.histogram2d(values[:-1], values[1:], bins=10, range=[[0, 1], [0, 1]])
    assert stats.chisquare(counts.ravel()).pvalue > 1e-4


def test_neighbouring_ids_seeds_and_streams_are_uncorrelated():
    ids = np.arange(SAMPLE_SIZE)
    base = strengths_for_ids(2024, ids)
    assert abs(np.corrcoef(base[:-1], base[1:])[0, 1]) < CORRELATION_LIMIT
    for other in (strengths_for_ids(2025, ids), strengths_for_ids(2024, ids, stream=1),
                  strengths_for_ids(2024, ids + 1)):
        assert abs(np.corrcoef(base, other)[0, 1]) < CORRELATION_LIMIT


def test_distinct_ids_give_distinct_values():
    values = strengths_for_ids(99, np.arange(SAMPLE_SIZE))
    assert np.unique(values).size == SAMPLE_SIZE


def test_each_output_bit_is_balanced():
    values = strengths_for_ids(3, np.arange(SAMPLE_SIZE))
    bits = (values * 2.0 ** 52 - 0.5).astype(np.uint64)
    for bit in range(52):
        ones = np.count_nonzero((bits >> np.uint64(bit)) & np.uint64(1))
        assert abs(ones / SAMPLE_SIZE - 0.5) < 5 * 0.5 / np.sqrt(SAMPLE_SIZE)


@settings(max_examples=150, deadline=None)
@given(seed=int64s, stream=int64s,
       ids=st.lists(int64s, min_size=1, max_size=20))
def test_numba_and_vectorised_agree_bit_for_bit(seed, stream, ids):
    ids = np.array(ids, dtype=np.int64)
    vectorised = strengths_for_ids(seed, ids, stream)
    scalar = np.array([uniform_open01(seed, int(i), stream) for i in ids])
    assert np.array_equal(vectorised.view(np.uint64), scalar.view(np.uint64))


def test_numba_inside_a_kernel_agrees_with_vectorised():
    ids = np.arange(-5000, 5000, dtype=np.int64) * 7919
    assert np.array_equal(_numba_loop(11, ids, 3), strengths_for_ids(11, ids, 3))


def test_deterministic_and_shape_preserving():
    ids = np.arange(12).reshape(3, 4)
    first = strengths_for_ids(5, ids, stream=2)
    assert first.shape == (3, 4)
    assert np.array_equal(first, strengths_for_ids(5, ids, stream=2))
    assert strengths_for_ids(5, []).shape == (0,)
    assert np.array_equal(strengths_for_ids(5, np.uint32(4)), strengths_for_ids(5, [4])[0])


@pytest.mark.parametrize("kwargs, name", [
    (dict(seed=1.5, ids=[1]), "seed"),
    (dict(seed=True, ids=[1]), "seed"),
    (dict(seed=2 ** 63, ids=[1]), "seed"),
    (dict(seed=1, ids=[1.5]), "ids"),
    (dict(seed=1, ids=[1], stream="a"), "stream"),
    (dict(seed=1, ids=np.array([2 ** 64 - 1], dtype=np.uint64)), "ids"),
])
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValidationError, match=name):
        strengths_for_ids(**kwargs)
