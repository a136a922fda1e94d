"""The place of each of a rank's keys among the keys of all ranks, without gathering them: a
sample sort (Frazer & McKellar, J. ACM 17, 496-507, 1970; in its parallel form, Blelloch et
al., SPAA 1991). The spatial sort of a run on several ranks re-ranks the serial order with it
(``DecomposedRun._sort_keys``): O(keys per rank) of memory and traffic for every rank, where a
gather of every key on every rank is O(N).
"""
from __future__ import annotations

import numpy as np


def global_ranks(comm, keys: np.ndarray) -> np.ndarray:
    """For each of this rank's ``keys`` (int64, distinct over all ranks), the number of keys
    of all ranks below it (collective: every rank calls it).

    Each rank sorts its keys and gives up to P regular samples; the P - 1 splitters drawn
    from the sorted samples cut the key range into one bucket per rank; every key goes to its
    bucket's rank, which sorts what it received and numbers it from the count of keys in the
    buckets below; the numbers go back to the ranks the keys came from."""
    keys = np.asarray(keys, dtype=np.int64)
    size = comm.Get_size()
    order = np.argsort(keys)
    ordered = keys[order]
    if size == 1:
        result = np.empty(keys.shape[0], np.int64)
        result[order] = np.arange(keys.shape[0])
        return result
    picks = (ordered[np.linspace(0, ordered.shape[0] - 1, min(size, ordered.shape[0]))
                     .astype(np.int64)] if ordered.shape[0] else ordered)
    samples = np.sort(np.concatenate(comm.allgather(picks)))
    if samples.shape[0]:
        splitters = samples[np.linspace(0, samples.shape[0] - 1, size + 1)[1:-1]
                            .astype(np.int64)]
    else:
        splitters = np.zeros(size - 1, np.int64)
    # bucket b: splitters[b - 1] < key <= splitters[b] (a key equal to a splitter goes below
    # it, on every rank alike); the ordered keys' buckets ascend
    bucket = np.searchsorted(splitters, ordered, side="left")
    bounds = np.searchsorted(bucket, np.arange(size + 1), side="left")
    incoming = comm.alltoall([ordered[bounds[rank]:bounds[rank + 1]] for rank in range(size)])
    received = np.concatenate(incoming)
    below = sum(comm.allgather(int(received.shape[0]))[:comm.Get_rank()])
    numbers = np.empty(received.shape[0], np.int64)
    numbers[np.argsort(received)] = below + np.arange(received.shape[0])
    starts = np.cumsum([0] + [piece.shape[0] for piece in incoming])
    returned = comm.alltoall([numbers[starts[rank]:starts[rank + 1]] for rank in range(size)])
    result = np.empty(keys.shape[0], np.int64)
    result[order] = np.concatenate(returned)
    return result
