"""The cell-list Verlet list finds exactly the pairs within R_i + R_j + skin (brute force)."""
import numpy as np
from hypothesis import given, settings, strategies as st

from fragdem.neighbor import NeighborList


def brute_force_pairs(positions, radii, ids, skin, box_length, periodic):
    pairs = set()
    for a in range(len(positions)):
        delta = positions[a] - positions
        delta -= periodic * box_length * np.rint(delta / box_length)
        distance = np.linalg.norm(delta, axis=1)
        for b in np.flatnonzero(distance < radii[a] + radii + skin):
            if ids[a] < ids[b]:
                pairs.add((int(ids[a]), int(ids[b])))
    return pairs


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), count=st.integers(0, 300),
       periodic=st.tuples(st.booleans(), st.booleans(), st.booleans()),
       polydisperse=st.booleans())
def test_pairs_match_brute_force(seed, count, periodic, polydisperse):
    rng = np.random.default_rng(seed)
    lower = np.zeros(3)
    upper = rng.uniform(0.01, 0.05, 3)
    positions = rng.uniform(lower, upper, (count, 3))
    radii = rng.uniform(2e-4, 1.2e-3, count) if polydisperse else np.full(count, 1e-3)
    ids = rng.permutation(np.arange(1, count + 1)).astype(np.int64) * 3
    periodic = np.array(periodic)
    skin = 2e-4
    # a periodic axis must be longer than twice the reach
    reach = 2 * (radii.max() if count else 0) + skin
    upper = np.where(periodic, np.maximum(upper, 2.5 * reach), upper)
    positions = np.where(periodic, lower + np.mod(positions - lower, upper - lower), positions)
    neighbors = NeighborList(skin)
    neighbors.build(positions, radii, ids, lower, upper, periodic)
    found = [(int(ids[i]), int(ids[j])) for i, j in zip(neighbors.pair_i, neighbors.pair_j)]
    assert len(found) == len(set(found)), "duplicate pairs"
    assert set(found) == brute_force_pairs(positions, radii, ids, skin, upper - lower, periodic)
    # owned blocks are contiguous and the partner lists hold every pair once
    assert neighbors.owned_start[-1] == neighbors.pair_count
    assert np.all(np.diff(neighbors.owned_start) >= 0)
    for row in range(count):
        owned = slice(neighbors.owned_start[row], neighbors.owned_start[row + 1])
        assert np.all(neighbors.pair_i[owned] == row)
    assert neighbors.partner_offsets[-1] == neighbors.pair_count
    assert np.array_equal(np.sort(neighbors.partner_pairs), np.arange(neighbors.pair_count))


def test_history_rows_follow_ids_after_reordering():
    rng = np.random.default_rng(1)
    positions = rng.uniform(0, 0.02, (200, 3))
    radii = np.full(200, 1e-3)
    ids = np.arange(1, 201, dtype=np.int64)
    neighbors = NeighborList(5e-4)
    neighbors.build(positions, radii, ids, np.zeros(3), np.ones(3), np.zeros(3, bool))
    old_keys = neighbors.keys.copy()
    keep = rng.random(200) > 0.3          # remove some particles, keep the order of the rest
    source = neighbors.build(positions[keep], radii[keep], ids[keep], np.zeros(3), np.ones(3),
                             np.zeros(3, bool))
    for row, key in zip(source, neighbors.keys):
        assert row >= 0 and old_keys[row] == key
