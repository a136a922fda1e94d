"""The sample sort of the serial order on several ranks (fragdem.parallel.ordering), run on
P ranks played by threads of one process (a communicator of the collectives it calls): each
key's place among all ranks' keys is the number of keys below it."""
import threading

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fragdem.parallel.ordering import global_ranks


class ThreadRanks:
    """allgather and alltoall among ``size`` threads, each with its own rank."""

    def __init__(self, size):
        self.size = size
        self.barrier = threading.Barrier(size)
        self.slots = [None] * size

    def rank(self, rank):
        shared = self

        class Communicator:
            def Get_rank(self):   # noqa: N802 (mpi4py's names)
                return rank

            def Get_size(self):   # noqa: N802
                return shared.size

            def allgather(self, value):
                return shared._collect(rank, value)

            def alltoall(self, values):
                everyone = shared._collect(rank, values)
                return [everyone[source][rank] for source in range(shared.size)]

        return Communicator()

    def _collect(self, rank, value):
        self.slots[rank] = value
        self.barrier.wait()
        everyone = list(self.slots)
        self.barrier.wait()
        return everyone


def ranks_of(parts):
    """global_ranks of each part on its own thread-rank."""
    world = ThreadRanks(len(parts))
    results = [None] * len(parts)

    def work(rank):
        results[rank] = global_ranks(world.rank(rank), parts[rank])

    threads = [threading.Thread(target=work, args=(rank,)) for rank in range(len(parts))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    return results


@settings(max_examples=80, deadline=None)
@given(keys=st.lists(st.integers(-2**62, 2**62), unique=True, max_size=300),
       ranks=st.integers(1, 5), seed=st.integers(0, 2**32 - 1))
def test_each_key_gets_the_number_of_keys_below_it_on_all_ranks(keys, ranks, seed):
    keys = np.array(keys, np.int64)
    owner = np.random.default_rng(seed).integers(0, ranks, keys.shape[0])
    parts = [keys[owner == rank] for rank in range(ranks)]
    everyone = np.sort(keys)
    for part, result in zip(parts, ranks_of(parts)):
        assert np.array_equal(result, np.searchsorted(everyone, part))


def test_ranks_without_keys_and_lopsided_shares():
    """A rank with no key, and one with nearly all of them."""
    keys = np.arange(1000, dtype=np.int64)[::-1] * 7
    parts = [keys[:990], np.zeros(0, np.int64), keys[990:], np.zeros(0, np.int64)]
    everyone = np.sort(keys)
    for part, result in zip(parts, ranks_of(parts)):
        assert np.array_equal(result, np.searchsorted(everyone, part))


@settings(max_examples=40, deadline=None)
@given(cells=st.lists(st.integers(0, 500), max_size=400))
def test_crowding_summed_by_cell_equals_the_sum_over_every_cell(cells):
    """GlobalExtent.crowding sends each occupied cell's count to the rank that sums it: on
    one rank it is fragdem.neighbor's sum over every cell of the grid, n_c**2 / N."""
    from fragdem.neighbor import _crowding
    from fragdem.parallel.communicator import SerialCommunicator
    from fragdem.parallel.domain import GlobalExtent
    cell_of = np.array(cells, np.int64)
    extent = GlobalExtent(SerialCommunicator(), np.ones(cell_of.shape[0], np.bool_))
    cell_start = np.concatenate([[0], np.cumsum(np.bincount(cell_of, minlength=501))])
    expected = _crowding(cell_start, cell_of.shape[0]) if cell_of.shape[0] else 0.0
    assert extent.crowding(cell_of, 501) == expected
