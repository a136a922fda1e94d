"""The places in the serial order of the fragments a rank appends (fragdem.parallel.fragments)
are those the serial run gives them: it appends all but the first fragment of every parent,
parent after parent; the parents are shared among ranks at random here."""
import numpy as np

from fragdem.parallel.fragments import appended_order_keys, runs


def test_runs_are_consecutive_integers():
    assert runs(np.array([5, 0, 10]), np.array([2, 0, 3])).tolist() == [5, 6, 10, 11, 12]
    assert runs(np.zeros(0, np.int64), np.zeros(0, np.int64)).shape == (0,)


def test_appended_fragments_take_the_serial_append_order():
    rng = np.random.default_rng(4)
    for _ in range(20):
        parents = int(rng.integers(1, 30))
        counts = rng.integers(1, 9, parents)
        first_fragment = np.concatenate([[0], np.cumsum(counts)])
        largest_key = int(rng.integers(0, 1000))
        # the serial run: fragment k > 0 of parent g is appended as number ...
        serial = {}
        for g in range(parents):
            for k in range(1, counts[g]):
                serial[(g, k)] = largest_key + 1 + len(serial)
        rank_of = rng.integers(0, 3, parents)
        seen = []
        for rank in range(3):
            local = np.flatnonzero(rank_of == rank)
            keys = appended_order_keys(largest_key, first_fragment, local, counts)
            expected = [serial[(g, k)] for g in local.tolist() for k in range(1, counts[g])]
            assert keys.tolist() == expected
            seen.extend(keys.tolist())
        assert sorted(seen) == sorted(serial.values())
