"""The cell-list Verlet list finds exactly the pairs within R_i + R_j + skin (brute force),
touching pairs first in each owner's block."""
import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fragdem import neighbor as nb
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
    found = [tuple(sorted((int(ids[i]), int(ids[j]))))
             for i, j in zip(neighbors.pair_i, neighbors.pair_j)]
    assert len(found) == len(set(found)), "duplicate pairs"
    assert set(found) == brute_force_pairs(positions, radii, ids, skin, upper - lower, periodic)
    # owned blocks are contiguous and the partner lists hold every pair once
    assert neighbors.owned_start[-1] == neighbors.pair_count
    assert np.all(np.diff(neighbors.owned_start) >= 0)
    for row in range(count):
        owned = slice(neighbors.owned_start[row], neighbors.owned_start[row + 1])
        assert np.all(neighbors.pair_i[owned] == row)
    # inside each block the pairs touching at the build come first (what the kernel relies on
    # for its branch prediction, not for correctness)
    delta = positions[neighbors.pair_i] - positions[neighbors.pair_j]
    delta -= periodic * (upper - lower) * np.rint(delta / (upper - lower))
    touching = (np.linalg.norm(delta, axis=1)
                < radii[neighbors.pair_i] + radii[neighbors.pair_j])
    for row in range(count):
        block = touching[neighbors.owned_start[row]:neighbors.owned_start[row + 1]]
        assert np.all(np.diff(block.astype(int)) <= 0), f"block of row {row}: {block}"
    assert neighbors.partner_offsets[-1] == neighbors.pair_count
    assert np.array_equal(np.sort(neighbors.partner_pairs), np.arange(neighbors.pair_count))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10**6), threads=st.sampled_from([1, 2, 3]),
       room=st.sampled_from([0.0, 0.3, 8.0]), scratch=st.sampled_from([1, 64]),
       multilevel=st.booleans())
def test_one_pass_search_does_not_depend_on_chunks_or_room(seed, threads, room, scratch,
                                                           multilevel):
    """The half-stencil search writes each chunk of owners into its own stretch, with room
    from the last build and a retry with more when a chunk or an owner's scratch overflows:
    the list is the same, bit for bit and in the same order, for any number of chunks (8 per
    thread) and any room, on one grid or on grids per size class."""
    import fragdem.neighbor as neighbor_module
    rng = np.random.default_rng(seed)
    count = 400
    upper = np.full(3, 0.01)
    positions = rng.uniform(0.0, 0.01, (count, 3))
    radii = rng.uniform(2e-4, 1.2e-3, count)
    ids = np.arange(count, dtype=np.int64)
    periodic = np.zeros(3, np.bool_)
    reference = NeighborList(2e-4, multilevel=multilevel)
    reference.build(positions, radii, ids, np.zeros(3), upper, periodic)
    neighbors = NeighborList(2e-4, multilevel=multilevel)
    neighbors._pairs_per_particle = room   # 0 and 0.3: at least one retry
    neighbors._found_scratch = scratch     # 1: the scratch grows
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(neighbor_module.numba, "get_num_threads", lambda: threads)
        neighbors.build(positions, radii, ids, np.zeros(3), upper, periodic)
    assert reference.pair_count > count   # several pairs per particle
    for name in ("pair_i", "pair_j", "build_gap", "owned_start", "touching_end"):
        assert np.array_equal(getattr(neighbors, name), getattr(reference, name)), name
    # the next build gets room for the pairs found, 25 % more
    assert neighbors._pairs_per_particle == pytest.approx(
        1.25 * neighbors.pair_count / count + 1.0)


def test_the_search_repeats_only_the_chunks_that_did_not_fit():
    """Room for one pair less than it has in every other chunk: only those chunks are
    searched again, and the list is the same. The next build has room for each chunk's pairs
    (25 % more) and an owner's scratch as large as needed so far: it searches once."""
    import fragdem.neighbor as neighbor_module
    rng = np.random.default_rng(4)
    count = 600
    positions = rng.uniform(0.0, 0.012, (count, 3))
    radii = rng.uniform(2e-4, 1.2e-3, count)
    radii[0] = 4e-3   # an owner with more pairs than the first scratch holds
    ids = np.arange(count, dtype=np.int64)
    arguments = (positions, radii, ids, np.zeros(3), np.full(3, 0.012), np.zeros(3, np.bool_))
    reference = NeighborList(2e-4)
    reference.build(*arguments)
    chunks = 8 * numba.get_num_threads()
    bounds = np.arange(chunks + 1) * count // chunks
    chunk_pairs = reference.owned_start[bounds[1:]] - reference.owned_start[bounds[:-1]]
    assert chunk_pairs.min() > 16
    short = np.arange(chunks) % 2 == 1
    searched = []   # the chunks given to each call of the search
    search = neighbor_module._find_pairs_half

    def recording(*args):
        searched.append(args[18].copy())   # chunk_list
        return search(*args)

    neighbors = NeighborList(2e-4)
    neighbors._chunk_room = ((count, chunks), chunk_pairs - 16 - short)   # (+16 in the search)
    neighbors._found_scratch = 1024
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(neighbor_module, "_find_pairs_half", recording)
        neighbors.build(*arguments)
        assert [list(chunk_list) for chunk_list in searched] == [
            list(range(chunks)), list(np.flatnonzero(short))]
        for name in ("pair_i", "pair_j", "build_gap", "owned_start", "touching_end"):
            assert np.array_equal(getattr(neighbors, name), getattr(reference, name)), name
        assert np.array_equal(neighbors._chunk_room[1], np.ceil(1.25 * chunk_pairs))
        # an owner with more pairs than the scratch: its chunk again with 4x the scratch,
        # which the next build keeps
        fresh = NeighborList(2e-4)
        fresh._found_scratch = 4
        del searched[:]
        fresh.build(*arguments)
        assert len(searched) > 1 and fresh._found_scratch > 4
        assert np.array_equal(fresh.pair_i, reference.pair_i)
        del searched[:]
        fresh.build(*arguments)
        assert len(searched) == 1
        assert np.array_equal(fresh.pair_j, reference.pair_j)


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
    rows, flipped = source
    for row, flip, key in zip(rows, flipped, neighbors.keys):
        old = old_keys[row]
        assert row >= 0
        # the same pair, with the orientation flag telling whether owner and partner swapped
        assert (old == key and not flip) or (old == ((key & 0xFFFFFFFF) << 32 | key >> 32)
                                             and flip)


@pytest.mark.parametrize("same_particles", [True, False])
def test_orientation_changes_flip_the_spring_sign(same_particles):
    """Moving the particles across cells changes which particle of a pair finds (owns) it; the
    transfer reports it, so the history of each pair is the same physical spring."""
    rng = np.random.default_rng(3)
    count = 400
    positions = rng.uniform(0, 0.02, (count, 3))
    radii = np.full(count, 1e-3)
    ids = np.arange(1, count + 1, dtype=np.int64)
    neighbors = NeighborList(5e-4)
    neighbors.build(positions, radii, ids, np.zeros(3), np.ones(3), np.zeros(3, bool))
    before = {}
    for i, j in zip(neighbors.pair_i, neighbors.pair_j):
        before[frozenset((ids[i], ids[j]))] = ids[i]
    old_keys = neighbors.keys.copy()
    # a shift of the grid origin by a fraction of a cell re-bins particles
    shifted = positions + rng.normal(scale=2e-5, size=positions.shape)
    shifted[np.argmin(shifted[:, 0]), 0] -= 1.1e-3
    if not same_particles:
        # force the sort-based transfer: the ids at the build unknown, as in a state written
        # without them (whose keys are stored)
        neighbors.keys = neighbors.keys.copy()
        neighbors.reference_ids = None
    rows, flipped = neighbors.build(shifted, radii, ids, np.zeros(3), np.ones(3),
                                    np.zeros(3, bool))
    assert flipped.any() and not flipped.all()
    for k, (i, j) in enumerate(zip(neighbors.pair_i, neighbors.pair_j)):
        pair = frozenset((ids[i], ids[j]))
        if pair not in before:
            assert rows[k] == -1
            continue
        assert rows[k] >= 0 and old_keys[rows[k]] >> 32 == before[pair]
        assert flipped[k] == (before[pair] != ids[i])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), replaced=st.floats(0.0, 0.5), appended=st.integers(0, 40),
       swap=st.booleans())
def test_transfer_by_kept_rows_equals_transfer_by_keys(seed, replaced, appended, swap):
    """After some particles were replaced in their rows by new ones and others appended (as
    fragmentation does), the transfer that searches by row finds the same history rows as the
    one that sorts pair keys; when an old particle moved to another row, the rows are mapped
    through a table by id, with the same result."""
    rng = np.random.default_rng(seed)
    count = 300
    positions = rng.uniform(0, 0.02, (count, 3))
    radii = rng.uniform(5e-4, 1e-3, count)
    ids = np.arange(1, count + 1, dtype=np.int64)
    neighbors = NeighborList(5e-4)
    neighbors.build(positions, radii, ids, np.zeros(3), np.ones(3), np.zeros(3, bool))
    old_keys = neighbors.keys.copy()
    new_ids = ids.copy()
    gone = rng.random(count) < replaced
    new_ids[gone] = count + 1 + np.arange(gone.sum())
    new_ids = np.concatenate([new_ids, new_ids.max() + 1 + np.arange(appended)])
    moved = positions + rng.normal(scale=1e-4, size=positions.shape)
    new_positions = np.concatenate([moved, rng.uniform(0, 0.02, (appended, 3))])
    new_radii = np.concatenate([radii, rng.uniform(5e-4, 1e-3, appended)])
    if swap:   # two old particles change rows
        pair = np.flatnonzero(~gone)[:2]
        new_ids[pair] = new_ids[pair[::-1]]
        new_positions[pair] = new_positions[pair[::-1]]
        new_radii[pair] = new_radii[pair[::-1]]
        assert neighbors._kept_rows(new_ids) is None
        assert neighbors._old_rows(new_ids) is not None
    else:
        assert neighbors._kept_rows(new_ids) is not None
    rows, flipped = neighbors.build(new_positions, new_radii, new_ids, np.zeros(3), np.ones(3),
                                    np.zeros(3, bool))
    from fragdem.neighbor import transfer_rows
    expected_rows, expected_flipped = transfer_rows(old_keys, neighbors.keys)
    np.testing.assert_array_equal(rows, expected_rows)
    np.testing.assert_array_equal(flipped, expected_flipped)
    assert (rows >= 0).any() and ((rows < 0).any() or not (gone.any() or appended))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), removed=st.floats(0.0, 0.3), appended=st.integers(0, 40),
       id_gap=st.sampled_from([0, 500, 10**6]))
def test_transfer_after_a_sort_and_removals_equals_transfer_by_keys(seed, removed, appended,
                                                                     id_gap):
    """A spatial sort puts every particle in another row, and removed particles shift the
    rows after them: the transfer through the id-to-row table finds the same history rows and
    orientations as the sort of the pair keys. Ids too sparse for a table (a gap of 10**6
    among 300 particles) take the keys."""
    rng = np.random.default_rng(seed)
    count = 300
    positions = rng.uniform(0, 0.02, (count, 3))
    radii = rng.uniform(5e-4, 1e-3, count)
    ids = np.arange(1, count + 1, dtype=np.int64)
    ids[count // 2:] += id_gap
    neighbors = NeighborList(5e-4)
    neighbors.build(positions, radii, ids, np.zeros(3), np.ones(3), np.zeros(3, bool))
    old_keys = neighbors.keys.copy()
    kept = rng.random(count) >= removed
    order = rng.permutation(np.flatnonzero(kept))
    new_ids = np.concatenate([ids[order], ids.max() + 1 + np.arange(appended)])
    moved = positions[order] + rng.normal(scale=1e-4, size=(order.size, 3))
    new_positions = np.concatenate([moved, rng.uniform(0, 0.02, (appended, 3))])
    new_radii = np.concatenate([radii[order], rng.uniform(5e-4, 1e-3, appended)])
    old_rows = neighbors._old_rows(new_ids)
    if id_gap == 10**6:
        assert old_rows is None
    else:
        expected = np.concatenate([order, np.full(appended, -1)])
        np.testing.assert_array_equal(old_rows, expected)
    rows, flipped = neighbors.build(new_positions, new_radii, new_ids, np.zeros(3), np.ones(3),
                                    np.zeros(3, bool))
    from fragdem.neighbor import transfer_rows
    expected_rows, expected_flipped = transfer_rows(old_keys, neighbors.keys)
    np.testing.assert_array_equal(rows, expected_rows)
    np.testing.assert_array_equal(flipped, expected_flipped)
    assert (rows >= 0).any() and flipped.any()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), ratio=st.floats(4.0, 40.0), periodic=st.booleans(),
       big_fraction=st.floats(0.01, 0.5))
def test_multilevel_grids_find_the_pairs_of_widely_different_sizes(seed, ratio, periodic,
                                                                   big_fraction):
    """Spheres of two sizes 4 to 40 apart (as after breakage) sit on grids of several levels;
    the pairs within each level and across levels are found once each, as brute force finds
    them, also through periodic boundaries."""
    rng = np.random.default_rng(seed)
    count = 400
    big = rng.random(count) < big_fraction
    big[:2] = True, False
    radii = np.where(big, 1e-3, 1e-3 / ratio) * rng.uniform(0.9, 1.0, count)
    skin = 5e-5
    upper = np.full(3, 0.012)
    positions = rng.uniform(0.0, upper, (count, 3))
    periodic = np.array([periodic, periodic, False])
    ids = np.arange(1, count + 1, dtype=np.int64)
    neighbors = NeighborList(skin, multilevel=True)
    grid = neighbors._grids(positions, radii, periodic, upper, np.zeros(3), 6)
    # the hierarchy halves the cells from the largest reach down to the smallest; only the
    # grids that hold particles are kept (two sizes: two grids, however far apart)
    hierarchy = 1 + min(5, int(np.log2((2 * radii.max() + skin) / (2 * radii.min() + skin))))
    cells = (2 * radii.max() + skin) * 0.5 ** np.arange(hierarchy - 1, -1, -1)
    occupied = np.unique(np.minimum(np.searchsorted(cells, 2 * radii + skin), hierarchy - 1))
    assert grid[3].shape[0] == occupied.size >= 2
    if ratio >= 8:
        assert occupied.size < hierarchy   # empty grids between the sizes were left out
    neighbors.build(positions, radii, ids, np.zeros(3), upper, periodic)
    found = [(int(ids[i]), int(ids[j])) for i, j in zip(neighbors.pair_i, neighbors.pair_j)]
    assert len(found) == len(set(found))   # each pair once
    found = {(min(pair), max(pair)) for pair in found}
    assert found == brute_force_pairs(positions, radii, ids, skin, upper, periodic)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), periodic=st.booleans(), multilevel=st.booleans())
def test_fines_find_the_largest_spheres_at_the_edge_of_their_reach(seed, periodic, multilevel):
    """A sphere smaller than the largest of its grid looks for partners only in the cells its
    reach R + R_max + skin overlaps. Each fine here sits just inside that reach from a
    largest sphere (1e-3 to 1e-8 of it short), in a random direction, so that the pair is
    often in a neighbour cell of the fine's forward half stencil: every such pair must be
    found (a search interval 3 % too short loses some in most examples)."""
    rng = np.random.default_rng(seed)
    skin = 2e-4
    largest = 1e-3
    sites = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    upper = np.full(3, 5 * 8e-3)
    centres = (sites + 0.5) * 8e-3 + rng.uniform(-1e-3, 1e-3, sites.shape)
    fine_radii = rng.uniform(1e-4, 6e-4, len(sites))
    direction = rng.normal(size=sites.shape)
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    short = 10.0 ** -rng.uniform(3, 8, len(sites))
    fines = centres + direction * ((fine_radii + largest + skin) * (1 - short))[:, None]
    positions = np.concatenate([centres, fines])
    radii = np.concatenate([np.full(len(sites), largest), fine_radii])
    ids = rng.permutation(len(positions)).astype(np.int64) + 1
    periodic = np.full(3, periodic)
    neighbors = NeighborList(skin, multilevel=multilevel)
    neighbors.build(positions, radii, ids, np.zeros(3), upper, periodic)
    found = {tuple(sorted((int(ids[i]), int(ids[j]))))
             for i, j in zip(neighbors.pair_i, neighbors.pair_j)}
    expected = brute_force_pairs(positions, radii, ids, skin, upper, periodic)
    assert len(expected) == len(sites)   # each fine with its largest sphere, nothing else
    assert found == expected


def test_grids_per_size_class_are_chosen_when_the_one_grid_is_crowded():
    """Fine spheres ten times smaller than the coarse ones, of equal total volume, crowd the
    cells of one grid (about 100 per cell): the build then uses one grid per size class and
    finds the same pairs; a monodisperse packing keeps one grid."""
    rng = np.random.default_rng(5)
    radii = np.concatenate([np.full(20, 1e-3), np.full(20000, 1e-4)])
    side = ((4 / 3 * np.pi * radii ** 3).sum() / 0.3) ** (1 / 3)
    positions = rng.uniform(0.0, side, (radii.size, 3))
    ids = np.arange(1, radii.size + 1, dtype=np.int64)
    args = (positions, radii, ids, np.zeros(3), np.ones(3), np.zeros(3, bool))
    levels = []
    automatic = NeighborList(1e-4)
    original = nb._bin_particles.py_func

    def spy(*grid_args):
        levels.append(grid_args[3].shape[0])
        return original(*grid_args)

    nb._bin_particles, saved = spy, nb._bin_particles
    try:
        automatic.build(*args)
    finally:
        nb._bin_particles = saved
    assert levels[-1] >= 2
    one = NeighborList(1e-4, multilevel=False)
    one.build(*args)
    assert automatic.pair_count == one.pair_count > 0
    def unoriented(keys):
        return {(min(k >> 32, k & 0xFFFFFFFF), max(k >> 32, k & 0xFFFFFFFF))
                for k in keys.tolist()}

    assert unoriented(automatic.keys) == unoriented(one.keys)
    levels.clear()
    nb._bin_particles = spy
    try:
        NeighborList(1e-4).build(positions[20:], np.full(20000, 1e-4), ids[20:], np.zeros(3),
                                 np.ones(3), np.zeros(3, bool))
    finally:
        nb._bin_particles = saved
    assert levels == [1]


def test_spring_survives_an_orientation_change():
    """A sheared contact keeps its force when its orientation flips at a rebuild."""
    from fragdem.state import PairHistory
    history = PairHistory(track_impacts=True)
    history.resize(2)
    history.shear[:] = [[1.0, -2.0, 3.0], [0.5, 0.0, 0.0]]
    history.impact_energy[:] = [1e-6, 2e-6]
    history.impact_state[:] = [1, 2]
    history.unloading_scale[:] = [0.5, 0.25]
    history.remap(np.array([1, 0, -1]), np.array([False, True, False]))
    np.testing.assert_array_equal(history.shear, [[0.5, 0, 0], [-1.0, 2.0, -3.0], [0, 0, 0]])
    np.testing.assert_array_equal(history.impact_energy, [2e-6, 1e-6, 0.0])
    np.testing.assert_array_equal(history.impact_state, [2, 1, 0])
    np.testing.assert_array_equal(history.unloading_scale, [0.25, 0.5, 1.0])
    # without impact tracking the impact fields have no rows, before and after a remap
    plain = PairHistory()
    plain.resize(2)
    plain.shear[:] = [[1.0, -2.0, 3.0], [0.5, 0.0, 0.0]]
    plain.remap(np.array([1, 0, -1]), np.array([False, True, False]))
    np.testing.assert_array_equal(plain.shear, [[0.5, 0, 0], [-1.0, 2.0, -3.0], [0, 0, 0]])
    assert all(getattr(plain, name).shape == (0,) for name in PairHistory.IMPACT_FIELDS)
    plain.set_impact_tracking(True)   # fresh rows for every pair
    np.testing.assert_array_equal(plain.unloading_scale, [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(plain.impact_state, [0, 0, 0])


def test_forces_unchanged_by_a_rebuild_that_reorients_pairs():
    """A settled, frictional pile (springs loaded): rebuilding the list with another cell size
    changes which particle owns many pairs; the forces stay the same to round-off, so every
    spring was carried over with the right sign."""
    from helpers import make_simulation
    sim = make_simulation(1.5e-5, restitution=0.3, friction=0.8, gravity=(0.0, 0.0, -9.81))
    sim.add_box((0, 0, 0), (0.012, 0.012, 0.05), "glass", open_top=True)
    rng = np.random.default_rng(5)
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(5), np.arange(8), indexing="ij"),
                    -1).reshape(-1, 3)
    positions = 1.2e-3 + grid * 2.3e-3 + rng.uniform(-1e-4, 1e-4, grid.shape)
    sim.add_particles(positions, 1e-3, "glass")
    sim.run(4000, progress=False)
    assert np.abs(sim.pair_history.shear).max() > 0
    sim._compute_forces(update_history=False)
    forces = sim.particles.forces.copy()
    torques = sim.particles.torques.copy()
    owners = {frozenset(p): p[0] for p in zip(sim.particles.ids[sim.neighbors.pair_i],
                                              sim.particles.ids[sim.neighbors.pair_j])}
    sim.neighbors.skin *= 1.7
    sim._rebuild_neighbors()
    new_owners = {frozenset(p): p[0] for p in zip(sim.particles.ids[sim.neighbors.pair_i],
                                                  sim.particles.ids[sim.neighbors.pair_j])}
    assert sum(owners[p] != new_owners[p] for p in owners) > 20
    sim._compute_forces(update_history=False)
    scale = np.abs(forces).max()
    np.testing.assert_allclose(sim.particles.forces, forces, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(sim.particles.torques, torques, rtol=0,
                               atol=1e-12 * np.abs(torques).max())


def test_forces_unchanged_when_the_list_switches_to_grids_per_size_class():
    """A frictional pile of two sizes four apart (springs loaded): rebuilding on one grid and
    then again on grids per size class changes the owner of every pair of two sizes; the
    forces stay the same to round-off, so the springs were carried over with the right
    sign."""
    from helpers import make_simulation
    sim = make_simulation(4e-6, restitution=0.3, friction=0.8, gravity=(0.0, 0.0, -9.81))
    sim.add_box((0, 0, 0), (0.0085, 0.0085, 0.03), "glass", open_top=True)
    rng = np.random.default_rng(2)
    grid = np.stack(np.meshgrid(np.arange(3), np.arange(3), np.arange(4), indexing="ij"),
                    -1).reshape(-1, 3)
    sim.add_particles((1.05e-3, 1.05e-3, 1.01e-3) + grid * 2.05e-3
                      + rng.uniform(-2e-5, 2e-5, grid.shape), 1e-3, "glass")
    fine = np.stack(np.meshgrid(np.arange(10), np.arange(10), np.arange(3), indexing="ij"),
                    -1).reshape(-1, 3)
    sim.add_particles((1.5e-3, 1.5e-3, 8.46e-3) + fine * 5.2e-4
                      + rng.uniform(-5e-6, 5e-6, fine.shape), 2.5e-4, "glass")
    sim.run(3000, progress=False)
    assert np.abs(sim.pair_history.shear).max() > 0
    # the fines crowd the cells of one grid: the automatic choice took grids per size class,
    # where the smaller particle owns every pair of two sizes
    radii = sim.particles.radii
    owner, partner = radii[sim.neighbors.pair_i], radii[sim.neighbors.pair_j]
    assert np.count_nonzero(owner < partner) > 20 and not np.any(owner > partner)
    for multilevel in (False, True):
        sim._compute_forces(update_history=False)
        forces = sim.particles.forces.copy()
        torques = sim.particles.torques.copy()
        owners = {frozenset(p): p[0] for p in zip(sim.particles.ids[sim.neighbors.pair_i],
                                                  sim.particles.ids[sim.neighbors.pair_j])}
        sim.neighbors.multilevel = multilevel
        sim._rebuild_neighbors()
        new_owners = {frozenset(p): p[0] for p in zip(sim.particles.ids[sim.neighbors.pair_i],
                                                      sim.particles.ids[sim.neighbors.pair_j])}
        assert sum(owners[p] != new_owners[p] for p in owners if p in new_owners) > 10
        sim._compute_forces(update_history=False)
        np.testing.assert_allclose(sim.particles.forces, forces, rtol=0,
                                   atol=1e-12 * np.abs(forces).max())
        np.testing.assert_allclose(sim.particles.torques, torques, rtol=0,
                                   atol=1e-12 * np.abs(torques).max())


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), old_count=st.integers(0, 300), new_count=st.integers(0, 300),
       kept_fraction=st.floats(0.0, 1.0))
def test_transfer_rows_finds_each_pair_by_its_ids_in_either_orientation(
        seed, old_count, new_count, kept_fraction):
    """The key-matching history transfer (used after particles changed rows) against a
    dictionary of unordered id pairs: the old row of every pair that existed, -1 for new pairs,
    and a flip exactly where the owner and the partner swapped."""
    from fragdem.neighbor import transfer_rows
    rng = np.random.default_rng(seed)
    ids = rng.choice(np.arange(1, 200), size=(old_count, 2))
    ids = ids[ids[:, 0] != ids[:, 1]]
    # each unordered pair once in the old list
    _, first = np.unique(np.sort(ids, axis=1), axis=0, return_index=True)
    old_pairs = ids[np.sort(first)]
    kept = old_pairs[rng.random(old_pairs.shape[0]) < kept_fraction]
    kept = np.where(rng.random((kept.shape[0], 1)) < 0.5, kept, kept[:, ::-1])
    fresh = rng.choice(np.arange(200, 400), size=(new_count, 2))
    fresh = fresh[fresh[:, 0] != fresh[:, 1]]
    _, first = np.unique(np.sort(fresh, axis=1), axis=0, return_index=True)
    new_pairs = np.concatenate([kept, fresh[np.sort(first)]])
    new_pairs = new_pairs[rng.permutation(new_pairs.shape[0])]
    old_keys = (old_pairs[:, 0].astype(np.int64) << 32) | old_pairs[:, 1]
    new_keys = (new_pairs[:, 0].astype(np.int64) << 32) | new_pairs[:, 1]
    rows, flipped = transfer_rows(old_keys, new_keys)
    where = {frozenset(map(int, pair)): (row, int(pair[0])) for row, pair in enumerate(old_pairs)}
    for k, pair in enumerate(new_pairs):
        found = where.get(frozenset(map(int, pair)))
        if found is None:
            assert rows[k] == -1 and not flipped[k]
        else:
            assert rows[k] == found[0]
            assert flipped[k] == (found[1] != int(pair[0]))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), count=st.integers(1, 200), repeats=st.integers(1, 4))
def test_transfer_rows_takes_the_first_row_of_a_pair_listed_more_than_once(seed, count,
                                                                              repeats):
    """At a build on several MPI ranks the old rows are a rank's own and those that migrating
    particles bring, so a pair may be there twice (the same numbers from both ranks): its
    first row is taken, whatever order the sort left equal keys in."""
    from fragdem.neighbor import transfer_rows
    rng = np.random.default_rng(seed)
    ids = rng.choice(np.arange(1, 30), size=(count, 2))
    ids = ids[ids[:, 0] != ids[:, 1]]
    old_pairs = np.concatenate([ids] * repeats)[rng.permutation(ids.shape[0] * repeats)]
    old_keys = (old_pairs[:, 0].astype(np.int64) << 32) | old_pairs[:, 1]
    new_pairs = rng.choice(np.arange(1, 30), size=(count, 2))
    new_pairs = new_pairs[new_pairs[:, 0] != new_pairs[:, 1]]
    new_keys = np.unique((new_pairs[:, 0].astype(np.int64) << 32) | new_pairs[:, 1])
    rows, flipped = transfer_rows(old_keys, new_keys)
    first = {}
    for row, pair in enumerate(old_pairs):
        first.setdefault(frozenset(map(int, pair)), (row, int(pair[0])))
    for k, key in enumerate(new_keys.tolist()):
        found = first.get(frozenset((key >> 32, key & 0xFFFFFFFF)))
        assert rows[k] == (-1 if found is None else found[0])
        assert flipped[k] == (found is not None and found[1] != key >> 32)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10**6), ratio=st.floats(1.0, 6.0), periodic=st.booleans())
def test_the_search_finds_the_same_list_with_and_without_the_branch(seed, ratio, periodic):
    """Keeping candidates by counting (branch-free) or by a branch on the distance test gives
    the same pairs in the same rows, with the same gaps."""
    rng = np.random.default_rng(seed)
    count = 500
    radii = 1e-3 * np.where(rng.random(count) < 0.3, 1.0, 1.0 / ratio)
    positions = rng.uniform(0.0, 0.025, (count, 3))
    ids = np.arange(1, count + 1, dtype=np.int64)
    lists = []
    for threshold in (0.0, 2.0):   # always branch-free, never
        original = nb.BRANCH_FREE_HIT_RATE
        nb.BRANCH_FREE_HIT_RATE = threshold
        try:
            neighbors = NeighborList(3e-4)
            neighbors.build(positions, radii, ids, np.zeros(3), np.full(3, 0.025),
                            np.full(3, periodic))
        finally:
            nb.BRANCH_FREE_HIT_RATE = original
        lists.append(neighbors)
    first, second = lists
    assert first.pair_count > 0
    for name in ("pair_i", "pair_j", "owned_start", "touching_end", "build_gap"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))


def test_search_hit_rate_estimate():
    """0.155 for spheres of one size in cells of their reach (the half sphere of the reach
    over the 13.5 cells of the half stencil), less for fines in cells of the largest reach."""
    neighbors = NeighborList(2e-4)
    one_size = np.full(1000, 1e-3)
    positions = np.random.default_rng(3).uniform(0, 0.02, (1000, 3))   # cells of the reach
    grid = neighbors._grids(positions, one_size, np.zeros(3, bool), np.ones(3), np.zeros(3), 1)
    assert nb.search_hit_rate(one_size, 2e-4, grid) == pytest.approx(2 * np.pi / 3 / 13.5)
    mixed = np.where(np.arange(1000) < 100, 1e-3, 2.5e-4)
    grid = neighbors._grids(positions, mixed, np.zeros(3, bool), np.ones(3), np.zeros(3), 1)
    rate = nb.search_hit_rate(mixed, 2e-4, grid)
    assert rate < nb.BRANCH_FREE_HIT_RATE < nb.HALF_STENCIL_HIT_RATE
    assert nb.search_hit_rate(np.zeros(0), 2e-4, grid) == 0.0


def _half_stencil_reference(positions, radii, skin, periodic, box_length, grid, binned):
    """The half-stencil list of one grid level in its documented order, one cell at a time:
    each owner a (ascending) visits offsets 13..26 of the 27 ((0,0,0) from after a), each
    cell's particles in ascending index; a block holds the pairs touching at the build first
    (in the order found), then the others from the back."""
    level_of, level_lower, level_size, level_cells, level_offset = grid
    cell_of, cell_start, sorted_particles, slot_of = binned
    cells = level_cells[0]
    pair_i, pair_j, gaps = [], [], []
    for a in range(positions.shape[0]):
        flat = cell_of[a]
        cz, cy, cx = flat % cells[2], (flat // cells[2]) % cells[1], flat // (cells[1] * cells[2])
        found = []
        for offset in range(13, 27):
            o = (offset // 9 - 1, (offset // 3) % 3 - 1, offset % 3 - 1)
            n = [cx + o[0], cy + o[1], cz + o[2]]
            if any(not periodic[axis] and not 0 <= n[axis] < cells[axis] for axis in range(3)):
                continue
            n = [n[axis] % cells[axis] if periodic[axis] else n[axis] for axis in range(3)]
            cell = (n[0] * cells[1] + n[1]) * cells[2] + n[2]
            first = slot_of[a] + 1 if offset == 13 else cell_start[cell]
            for slot in range(first, cell_start[cell + 1]):
                b = sorted_particles[slot]
                d = positions[a] - positions[b]
                d -= np.where(periodic, box_length * np.rint(d / box_length), 0.0)
                if d @ d < (radii[a] + radii[b] + skin) ** 2:
                    found.append((b, d @ d))
        touching = [(b, d2) for b, d2 in found if d2 < (radii[a] + radii[b]) ** 2]
        apart = [(b, d2) for b, d2 in found if d2 >= (radii[a] + radii[b]) ** 2]
        for b, d2 in touching + apart[::-1]:
            contact = radii[a] + radii[b]
            pair_i.append(a)
            pair_j.append(b)
            gaps.append(np.sqrt(d2) - contact - nb.GAP_MARGIN * contact)
    return np.array(pair_i, np.int64), np.array(pair_j, np.int64), np.array(gaps)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), periodic_x=st.booleans(), periodic_y=st.booleans(),
       periodic_z=st.booleans(), thin=st.booleans())
def test_half_stencil_list_in_its_documented_order(seed, periodic_x, periodic_y, periodic_z,
                                                   thin):
    """The one-grid search gives the reference's pairs in the same rows with the same gaps:
    along a z axis that is not periodic it scans runs of consecutive cells, along a periodic
    one the cells one by one; both must keep the order of the 14 cells (the pair rows, and so
    the bits of the sums, depend on it). ``thin``: one or two cells along z."""
    rng = np.random.default_rng(seed)
    count = 250
    periodic = np.array([periodic_x, periodic_y, periodic_z and not thin])
    upper = np.array([0.012, 0.012, 0.003 if thin else 0.012])
    positions = rng.uniform(0.0, 1.0, (count, 3)) * upper
    radii = rng.uniform(4e-4, 1e-3, count)
    ids = np.arange(1, count + 1, dtype=np.int64)
    skin = 2e-4
    neighbors = NeighborList(skin, multilevel=False)
    neighbors.build(positions, radii, ids, np.zeros(3), upper, periodic)
    grid = neighbors._grids(positions, radii, periodic, upper, np.zeros(3), 1)
    if np.any(periodic & (grid[3][0] < 3)):
        return   # a full-stencil case: not the half-stencil search
    binned = nb._bin_particles(positions, *grid, periodic)
    pair_i, pair_j, gaps = _half_stencil_reference(positions, radii, skin, periodic, upper,
                                                   grid, binned)
    assert pair_i.size > 0
    np.testing.assert_array_equal(neighbors.pair_i, pair_i)
    np.testing.assert_array_equal(neighbors.pair_j, pair_j)
    np.testing.assert_allclose(neighbors.build_gap, gaps, rtol=0, atol=1e-15)


def test_a_skin_changed_between_runs_is_used():
    """The list is rebuilt with the new skin at the next step: it then holds exactly the pairs
    within 2 R + skin (brute force over all pairs)."""
    import fragdem

    rng = np.random.default_rng(7)
    sim = fragdem.Simulation(timestep=1e-6, skin=1e-4)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    radius = 1e-3
    grid = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    sim.add_particles(grid * 2.3 * radius + rng.uniform(0, 0.2 * radius, grid.shape), radius,
                      "glass")
    sim.run(5, progress=False)

    def brute_force_pairs(skin):
        positions = sim.neighbors.reference_positions
        distance = np.linalg.norm(positions[:, None] - positions[None], axis=-1)
        return int(np.count_nonzero(np.triu(distance < 2 * radius + skin, 1)))

    assert sim.neighbors.pair_count == brute_force_pairs(1e-4)
    builds = sim.neighbors.builds
    sim.skin = 8e-4
    sim.run(1, progress=False)
    assert sim.neighbors.builds == builds + 1 and sim.neighbors.skin == 8e-4
    assert sim.neighbors.pair_count == brute_force_pairs(8e-4) > brute_force_pairs(1e-4)
    with pytest.raises(fragdem.ValidationError, match="skin"):
        sim.skin = -1.0
    assert sim.skin == 8e-4


@settings(max_examples=60, deadline=None)
@given(sizes=st.lists(st.tuples(st.integers(0, 30), st.integers(0, 8)), min_size=1,
                      max_size=12))
def test_search_rows_moved_together_equal_their_concatenation(sizes):
    """The search's buffers (each chunk's rows in its stretch of room, unused room after
    them) moved together in place and shrunk (neighbor._compacted) hold exactly the
    concatenation of the stretches, as the copy into new arrays did."""
    from fragdem.neighbor import _compacted
    used = np.array([size for size, _ in sizes], np.int64)
    room = used + np.array([extra for _, extra in sizes], np.int64)
    capacity_start = np.zeros(used.shape[0] + 1, np.int64)
    np.cumsum(room, out=capacity_start[1:])
    buffer = np.random.default_rng(int(room.sum())).integers(0, 10**9, int(room.sum()))
    expected = np.concatenate([buffer[start:start + size]
                               for start, size in zip(capacity_start[:-1], used)])
    compacted = _compacted(buffer, capacity_start, used)
    assert compacted.shape == (int(used.sum()),)
    assert np.array_equal(compacted, expected)
