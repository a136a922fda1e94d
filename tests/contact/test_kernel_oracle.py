"""The numba kernels agree with the plain NumPy reference of the contact law."""
import numpy as np
from hypothesis import given, settings, strategies as st

from fragdem.contact import kernels
from fragdem.contact.hertz import contact_force_reference
from fragdem.contact.submodels.registry import (PAIR_BETA, PAIR_FRICTION, PAIR_SHEAR_EFFECTIVE,
                                                PAIR_YOUNGS_EFFECTIVE)
from fragdem.materials import Material, MaterialTable


# the kernel key and global constants of model hertz + tangential history (no rolling
# friction, no cohesion): fragdem.ContactModel().kernel_arguments
HERTZ_MODEL = (None, np.full(1, np.nan))
# the stream arguments of the pair kernel when no particle is held (release_time, force_time)
NO_STREAM = (np.zeros(0), 0.0)
# the partner list of a split without shared partners
NO_PARTNERS = np.zeros(0, np.int64)


def no_planes(count):
    """The plane-wall arguments of the pair kernel for a case without planes."""
    return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 4)),
            np.zeros(0, np.int32),
            np.zeros((count, 0, 3)), np.zeros((count, 0, 0)), np.zeros((count, 0)),
            np.zeros((count, 0), np.int8),
            np.zeros((count, 0)), np.ones((count, 0)), np.zeros((count, 0)),
            np.zeros((count, 0)))


def pair_row(table):
    """(E*, G*, beta, mu) of the pair (a, b), read by the registry's column names."""
    return (table[0, 1, PAIR_YOUNGS_EFFECTIVE], table[0, 1, PAIR_SHEAR_EFFECTIVE],
            table[0, 1, PAIR_BETA], table[0, 1, PAIR_FRICTION])


def pair_table(restitution, friction):
    table = MaterialTable()
    table.add(Material("a", 2500.0, 7e10, 0.22))
    table.add(Material("b", 7800.0, 2e11, 0.29))
    for x, y in (("a", "a"), ("a", "b"), ("b", "b")):
        table.set_interaction(x, y, restitution, friction)
    return table.pair_table()


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), restitution=st.floats(0.05, 1.0),
       friction=st.floats(0.0, 1.5), limit_force=st.booleans(), damping=st.booleans(),
       wall=st.booleans())
def test_kernel_matches_reference(seed, restitution, friction, limit_force, damping, wall):
    rng = np.random.default_rng(seed)
    radii = rng.uniform(1e-4, 5e-3, 2)
    masses = np.array([2500.0, 7800.0]) * 4 / 3 * np.pi * radii ** 3
    materials = np.array([0, 1], np.int32)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    overlap = rng.uniform(1e-4, 0.05) * radii.min()
    positions = np.zeros((2, 3))
    velocities = rng.normal(size=(2, 3))
    omegas = rng.normal(size=(2, 3)) * 100.0
    shear = rng.normal(size=3) * overlap * 0.3
    timestep = 1e-6
    table = pair_table(restitution, friction)
    if wall:
        wall_normal = direction
        positions[0] = wall_normal * (radii[0] - overlap)
        closest = np.zeros(3)
        reference = contact_force_reference(
            positions[0], closest, velocities[0], np.zeros(3), omegas[0], np.zeros(3), radii[0],
            0.0, masses[0], 0.0, *pair_row(table),
            shear, timestep, limit_force, damping, wall=True)
        forces = np.zeros((1, 3))
        torques = np.zeros((1, 3))
        shear_history = shear.reshape(1, 1, 3).copy()
        # one particle, no pairs: the pair kernel evaluates its plane contacts
        kernels.pair_forces(
            1, np.array([0, 1]), np.array([0, 0]), np.array([0]), np.zeros(0), np.zeros(1),
            np.zeros(0, np.int64), positions[:1], velocities[:1], omegas[:1], radii[:1],
            masses[:1], materials[:1], table, *HERTZ_MODEL, np.zeros(3), np.ones(3),
            np.zeros(3, np.bool_), np.zeros((0, 3)), np.zeros((0, 0)), np.zeros(0),
            np.zeros(0, np.int8), np.zeros(0), np.ones(0),
            timestep, limit_force, damping, False, False, True, np.zeros(0), np.zeros(0),
            np.zeros(2, np.int64), NO_PARTNERS, np.zeros(2, np.int64), np.zeros((0, 8)),
            np.zeros(1, np.bool_), np.zeros(0, np.int64), np.zeros((1, 6)), np.zeros(1, np.bool_),
            np.array([0]),
            np.full(1, kernels.ALL_WALLS, np.int64), np.zeros((1, 3)), wall_normal.reshape(1, 3),
            np.zeros((1, 3)), np.zeros((1, 4)), np.array([1], np.int32),
            shear_history, np.zeros((1, 1, 0)), np.zeros((1, 1)), np.zeros((1, 1), np.int8),
            np.zeros((1, 1)),
            np.ones((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), forces, torques,
            np.zeros(1, np.bool_), *NO_STREAM)
        np.testing.assert_allclose(forces[0], reference[0], rtol=1e-10, atol=1e-14 *
                                   np.abs(reference[0]).max())
        np.testing.assert_allclose(torques[0], reference[1], rtol=1e-9,
                                   atol=1e-12 * (np.abs(reference[1]).max() + 1e-30))
        np.testing.assert_allclose(shear_history[0, 0], reference[3], rtol=1e-10,
                                   atol=1e-15 * overlap)
        return
    positions[1] = -direction * (radii.sum() - overlap)
    reference = contact_force_reference(
        positions[0], positions[1], velocities[0], velocities[1], omegas[0], omegas[1], radii[0],
        radii[1], masses[0], masses[1], *pair_row(table), shear, timestep, limit_force,
        damping)
    pair_overlap = np.zeros(1)
    shear_history = shear.reshape(1, 3).copy()
    forces = np.zeros((2, 3))
    torques = np.zeros((2, 3))
    # one pair owned by particle 0, touching at the build (rows 0..1 of its block)
    kernels.pair_forces(2, np.array([0, 2]), np.array([0, 1, 1]), np.array([1, 1]),
                        np.zeros(1), np.zeros(2), np.array([1]), positions,
                        velocities, omegas, radii, masses, materials, table, *HERTZ_MODEL,
                        np.zeros(3), np.ones(3), np.zeros(3, np.bool_), shear_history,
                        np.zeros((1, 0)), np.zeros(1),
                        np.zeros(1, np.int8), np.zeros(1), np.ones(1), timestep, limit_force,
                        damping, False, False, True, pair_overlap, np.zeros(1),
                        np.array([0, 0, 1]), NO_PARTNERS, np.zeros(3, np.int64), np.zeros((0, 8)),
                        np.array([False, True]), np.zeros(0, np.int64), np.zeros((2, 6)),
                        np.zeros(2, np.bool_), *no_planes(2), forces, torques,
                        np.zeros(2, np.bool_), *NO_STREAM)
    scale = np.abs(reference[0]).max()
    np.testing.assert_allclose(forces[0], reference[0], rtol=1e-10, atol=1e-13 * scale)
    np.testing.assert_allclose(forces[1], -reference[0], rtol=1e-10, atol=1e-13 * scale)
    torque_scale = np.abs(reference[1]).max() + 1e-30
    np.testing.assert_allclose(torques[0], reference[1], rtol=1e-9, atol=1e-12 * torque_scale)
    np.testing.assert_allclose(torques[1], reference[2], rtol=1e-9, atol=1e-12 * torque_scale)
    np.testing.assert_allclose(shear_history[0], reference[3], rtol=1e-10, atol=1e-15 * overlap)
    assert pair_overlap[0] == np.float64(reference[4]) or \
        abs(pair_overlap[0] - reference[4]) < 1e-12 * radii.sum()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), track=st.booleans(), update=st.booleans())
def test_pair_kernel_results_do_not_depend_on_the_chunks(seed, track, update):
    """The pair kernel cuts the owners into one chunk per thread; a partner shared by two
    chunks gets its shares through rows, the others at once. Either way its shares are summed
    from zero in ascending pair order: every output is bit-identical for 1, 2, 3 and 5 chunks
    (run with the threads numba has), so results do not depend on the thread count. The
    unloading scales are all 1 and read with 1 and 3 chunks only (``unloading_scaled``): the
    same bits."""
    from fragdem.neighbor import NeighborList
    rng = np.random.default_rng(seed)
    side = 7
    radius = 1e-3
    grid = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    count = grid.shape[0]
    radii = radius * rng.uniform(0.9, 1.1, count)
    positions = grid * 1.9 * radius + rng.normal(scale=0.1 * radius, size=(count, 3))
    order = rng.permutation(count)   # ids in no spatial order
    ids = np.arange(count, dtype=np.int64)[order]
    velocities = rng.normal(size=(count, 3))
    omegas = rng.normal(size=(count, 3)) * 100.0
    masses = 2500.0 * 4 / 3 * np.pi * radii ** 3
    materials = rng.integers(0, 2, count).astype(np.int32)
    table = pair_table(0.4, 0.5)
    neighbors = NeighborList(0.2 * radius)
    neighbors.build(positions, radii, ids, positions.min(0), positions.max(0),
                    np.zeros(3, np.bool_))
    pairs = neighbors.pair_count
    start_shear = rng.normal(size=(pairs, 3)) * 1e-6
    start_state = rng.integers(0, 4, pairs).astype(np.int8)   # IMPACT_NONE .. IMPACT_PUBLISHED
    start_overlap = rng.uniform(0.0, 1e-5, pairs) * (rng.random(pairs) < 0.5)
    start_flags = rng.random(count) < 0.5   # stale flags of the last step
    gaps = (np.linalg.norm(positions[neighbors.pair_i] - positions[neighbors.pair_j], axis=1)
            - radii[neighbors.pair_i] - radii[neighbors.pair_j])
    touching = gaps < 0.0
    results = []
    for chunks in (1, 2, 3, 5):
        chunk_start, shared_start, partner_early, late_partners = \
            neighbors.partner_split(chunks)
        assert chunk_start[0] == 0 and chunk_start[-1] == count
        assert np.all(np.diff(chunk_start) > 0)
        shared = int(shared_start[-1])
        assert (shared > 0) == (chunks > 1)   # the shared rows are exercised
        # shared: exactly the partners whose pairs have owners in more than one chunk (two
        # threads would add to their sums), with one row per such pair (in the order of the
        # partner list, where the kernel looks each pair up)
        owner_chunk = np.searchsorted(chunk_start, neighbors.pair_i, side="right") - 1
        for j in range(count):
            partner = neighbors.partner_pairs[
                neighbors.partner_offsets[j]:neighbors.partner_offsets[j + 1]]
            if len(set(owner_chunk[partner].tolist())) > 1:
                assert shared_start[j + 1] - shared_start[j] == len(partner)
            else:
                assert shared_start[j + 1] == shared_start[j]
            # early: j's partner sum is complete when the thread comes to j as an owner
            owner_rows = neighbors.pair_i[partner]
            j_chunk = np.searchsorted(chunk_start, j, side="right") - 1
            assert partner_early[j] == (len(partner) > 0 and np.all(owner_rows < j)
                                        and np.all(owner_chunk[partner] == j_chunk))
        # the last pass gets every other partner of a pair, in ascending rows
        has_partner_pairs = np.diff(neighbors.partner_offsets) > 0
        assert np.array_equal(late_partners, np.flatnonzero(has_partner_pairs & ~partner_early))
        assert partner_early.any() and len(late_partners) > 0   # both ways are exercised
        shear = start_shear.copy()
        state = start_state.copy()
        energy = np.full(pairs, 1e-9)
        previous = np.full(pairs, 1e-3)
        overlap = start_overlap.copy()
        # the energy published at the last step, by the touching contacts in state 3
        completed = np.where((start_state == kernels.IMPACT_PUBLISHED) & touching, 1e-9, 0.0)
        forces = np.zeros((count, 3))
        torques = np.zeros((count, 3))
        flags = start_flags.copy()
        partner_sums = np.zeros((count, 6))
        partner_completed = np.zeros(count, np.bool_)
        # NaN first: every shared row must be written, zeros for pairs that are not touching
        kernels.pair_forces(
            count, chunk_start, neighbors.owned_start, neighbors.touching_end,
            neighbors.build_gap, np.zeros(count), neighbors.pair_j, positions, velocities,
            omegas, radii, masses, materials, table, *HERTZ_MODEL, np.array([0.0, 0.0, -9.81]),
            np.ones(3), np.zeros(3, np.bool_), shear, np.zeros((pairs, 0)), energy, state,
            previous, np.ones(pairs), 1e-6,
            False, True, track, chunks % 2 == 1, update, overlap, completed,
            neighbors.partner_offsets, neighbors.partner_pairs if shared else NO_PARTNERS,
            shared_start,
            np.full((shared, 8), np.nan), partner_early, late_partners,
            partner_sums, partner_completed,
            *no_planes(count), forces, torques, flags, *NO_STREAM)
        # the partner scratch is left cleared, as the next call needs it
        assert not partner_sums.any() and not partner_completed.any()
        results.append((forces, torques, shear, state, energy, previous, overlap, completed,
                        flags))
    assert (results[0][6] > 0).sum() > count   # many contacts, most particles with several
    if track and update:
        # an impact's energy is published for the step it completed only (state 3), and the
        # energy published at the step before is cleared where that contact still touches
        completed = results[0][7] > 0
        assert np.array_equal(completed[touching],
                              results[0][3][touching] == kernels.IMPACT_PUBLISHED)
        cleared = touching & (start_state == kernels.IMPACT_PUBLISHED)
        assert cleared.any() and np.all(results[0][3][cleared] == kernels.IMPACT_DONE)
        assert not np.any(completed[cleared])
        # every particle of a pair whose impact completed is flagged, owner and partner
        assert completed.any()
        expected = np.zeros(count, np.bool_)
        expected[neighbors.pair_i[completed]] = True
        expected[neighbors.pair_j[completed]] = True
        assert np.array_equal(results[0][8], expected)
    for other in results[1:]:
        for one, two in zip(results[0], other):
            assert np.array_equal(one, two)
