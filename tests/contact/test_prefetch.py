"""The prefetch hint of the kernels (fragdem.contact.prefetch) changes no value, accepts the
index types and array shapes the kernels use, and is lowered to a prefetch instruction."""
import platform

import numpy as np
import pytest
from numba import njit

from fragdem.contact.prefetch import prefetch


@njit
def _sum_with_prefetch(values, rows, ahead):
    total = 0.0
    for k in range(rows.shape[0]):
        if k + ahead < rows.shape[0]:
            prefetch(values, np.uint64(rows[k + ahead]), np.uint64(values.shape[1] - 1))
            prefetch(values, rows[k + ahead], 0)
        total += values[rows[k], 0] - 0.5 * values[rows[k], values.shape[1] - 1]
    return total


@njit
def _prefetch_shapes(one, two, three, small):
    prefetch(one, 3, 0)
    prefetch(two, np.uint64(3), np.uint64(1))
    prefetch(three, np.int32(3), np.int32(2))
    prefetch(small, 3, 4)


def test_prefetch_changes_no_value():
    rng = np.random.default_rng(7)
    values = rng.normal(size=(5000, 5))
    rows = rng.integers(0, 5000, 20000)
    expected = 0.0
    for k in rows:
        expected += values[k, 0] - 0.5 * values[k, 4]
    assert _sum_with_prefetch(values, rows, 8) == expected
    assert _sum_with_prefetch(values, rows, 0) == expected


def test_prefetch_takes_the_arrays_of_the_kernels():
    one = np.zeros(10)
    two = np.zeros((10, 5))
    three = np.zeros((10, 5, 3))
    small = np.zeros((10, 5), np.int8)
    before = [array.copy() for array in (one, two, three, small)]
    _prefetch_shapes(one, two, three, small)
    for array, copy in zip((one, two, three, small), before):
        assert np.array_equal(array, copy)


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"),
                    reason="the instruction's name is x86's")
def test_prefetch_is_lowered_to_an_instruction():
    values = np.zeros((100, 5))
    rows = np.arange(100)
    _sum_with_prefetch(values, rows, 8)
    assembly = next(iter(_sum_with_prefetch.inspect_asm().values()))
    assert "prefetch" in assembly
