"""The pair kernel skips a pair that was apart at the neighbour build while its gap then is
larger than the two particles' displacements plus radius growths since: no touching contact is
skipped, and the results are bit-identical to evaluating every candidate pair."""
import fragdem
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fragdem.contact import kernels
from fragdem.neighbor import NeighborList
from test_kernel_oracle import HERTZ_MODEL, NO_PARTNERS, NO_STREAM, no_planes, pair_table
from test_wall_candidates import pile


def run_pair_kernel(neighbors, positions, radii, velocities, omegas, moved):
    count = positions.shape[0]
    pairs = neighbors.pair_count
    chunk_start, shared_start, partner_early, late_partners = \
        neighbors.partner_split(2)
    shared = int(shared_start[-1])
    # tangential spring, rolling spring (no columns: no rolling friction), impact fields
    history = [np.zeros((pairs, 3)), np.zeros((pairs, 0)), np.zeros(pairs),
               np.zeros(pairs, np.int8), np.zeros(pairs), np.ones(pairs)]
    overlap = np.zeros(pairs)
    completed = np.zeros(pairs)
    forces = np.zeros((count, 3))
    torques = np.zeros((count, 3))
    flags = np.zeros(count, np.bool_)
    masses = 2500.0 * 4 / 3 * np.pi * radii ** 3
    kernels.pair_forces(
        count, chunk_start, neighbors.owned_start, neighbors.touching_end, neighbors.build_gap,
        moved, neighbors.pair_j, positions, velocities, omegas, radii, masses,
        np.zeros(count, np.int32), pair_table(0.4, 0.5), *HERTZ_MODEL,
        np.array([0.0, 0.0, -9.81]),
        np.ones(3), np.zeros(3, np.bool_), *history, 1e-6, False, True, True, False, True,
        overlap, completed, neighbors.partner_offsets,
        neighbors.partner_pairs if shared else NO_PARTNERS, shared_start,
        np.full((shared, 8), np.nan),
        partner_early, late_partners, np.zeros((count, 6)), np.zeros(count, np.bool_),
        *no_planes(count), forces, torques, flags, *NO_STREAM)
    return (forces, torques, overlap, completed, flags, *history)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_no_touching_pair_is_skipped_before_the_next_build(seed):
    """A loose packing, then every sphere moved and grown by up to half the skin (the most a
    build allows): every output equals the one of evaluating every pair, while many pairs were
    skipped and many pairs apart at the build touch now."""
    rng = np.random.default_rng(seed)
    radius, skin = 1e-3, 2e-4
    grid = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)
    count = grid.shape[0]
    reference = grid * 2.05 * radius + rng.normal(scale=0.05 * radius, size=(count, 3))
    reference_radii = radius * rng.uniform(0.95, 1.05, count)
    neighbors = NeighborList(skin)
    neighbors.build(reference, reference_radii, np.arange(count, dtype=np.int64),
                    reference.min(0), reference.max(0), np.zeros(3, np.bool_))
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    share = rng.uniform(0.0, 1.0, count)   # of the budget: displacement, the rest growth
    budget = 0.4999 * skin * rng.uniform(0.0, 1.0, count)
    positions = reference + direction * (share * budget)[:, None]
    radii = reference_radii + (1.0 - share) * budget
    moved = np.linalg.norm(positions - reference, axis=1) + (radii - reference_radii)
    velocities = rng.normal(size=(count, 3))
    omegas = rng.normal(size=(count, 3)) * 100.0
    skipping = run_pair_kernel(neighbors, positions, radii, velocities, omegas, moved)
    every = run_pair_kernel(neighbors, positions, radii, velocities, omegas,
                            np.full(count, np.inf))
    for with_skips, without in zip(skipping, every):
        assert np.array_equal(with_skips, without)
    owner = np.repeat(np.arange(count), np.diff(neighbors.owned_start))
    apart_at_build = np.arange(neighbors.pair_count) >= neighbors.touching_end[owner]
    skipped = apart_at_build & (neighbors.build_gap
                                > moved[neighbors.pair_i] + moved[neighbors.pair_j])
    assert skipped.sum() > 0.2 * apart_at_build.sum()
    assert (apart_at_build & (every[2] > 0)).sum() > 5   # contacts formed since the build


def test_a_settling_pile_gives_the_same_bits_without_skipping(monkeypatch):
    """Spheres thrown into a box settle over many builds (contacts open and close, and rows
    that touched at the last step are apart at a build): skipping changes no bit."""
    states = []
    for skip in (True, False):
        sim = pile(moving_lid=False)
        if not skip:
            # nothing known about the displacements: every candidate pair is evaluated
            monkeypatch.setattr(type(sim), "_moved_since_build",
                                lambda self: np.full(self.particles.count, np.inf))
        sim.run(10000, progress=False)
        assert sim.neighbors.builds > 5 and sim.contact_count() > 50
        states.append((sim.particles.snapshot(), sim.pair_history.shear.copy(),
                       sim.pair_history.overlap.copy()))
        monkeypatch.undo()
    for name, values in states[0][0].items():
        assert np.array_equal(values, states[1][0][name]), name
    assert np.array_equal(states[0][1], states[1][1])
    assert np.array_equal(states[0][2], states[1][2])


@pytest.mark.parametrize("fragmentation", [False, True])
def test_rows_apart_at_a_build_get_clean_history(monkeypatch, fragmentation):
    """A contact that opened in the drift of the step that rebuilds the list still has the
    history of its last evaluation; the build cleans it (the kernel may skip the pair from then
    on). Checked after every build of a settling pile, which has such rows."""
    original = kernels.reset_pairs_open_at_build
    dirty_rows = []

    def checked(owned_start, touching_end, build_gap, shear, rolling, energy, state, previous,
                scale, overlap, completed, track_impacts):
        owner = np.repeat(np.arange(owned_start.shape[0] - 1), np.diff(owned_start))
        apart = (np.arange(owner.shape[0]) >= touching_end[owner]) & (build_gap > 0.0)
        dirty_rows.append(int(np.count_nonzero(overlap[apart])))
        original(owned_start, touching_end, build_gap, shear, rolling, energy, state, previous,
                 scale, overlap, completed, track_impacts)
        assert np.all(overlap[apart] == 0.0) and np.all(shear[apart] == 0.0)
        assert track_impacts == fragmentation
        if not track_impacts:   # the impact fields have no rows
            assert energy.size == state.size == previous.size == scale.size == completed.size == 0
            return
        assert np.all(state[apart] == kernels.IMPACT_NONE) and np.all(scale[apart] == 1.0)
        assert np.all(energy[apart] == 0.0) and np.all(previous[apart] == 0.0)
        assert np.all(completed[apart] == 0.0)

    monkeypatch.setattr(kernels, "reset_pairs_open_at_build", checked)
    sim = pile(moving_lid=False)
    if fragmentation:   # impacts tracked (glass has no breakage properties: nothing breaks)
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller")
    sim.run(10000, progress=False)
    assert len(dirty_rows) == sim.neighbors.builds
    assert sum(dirty_rows) > 0   # the case occurs


def bouncing_pair(spin):
    """Two spheres that meet head-on and bounce apart well within one neighbour build
    (each moves about 0.03 mm of the 0.1 mm that half the skin allows), optionally spinning
    about z so that the contact loads its tangential spring."""
    sim = fragdem.Simulation(timestep=1e-6, gravity=(0.0, 0.0, 0.0), skin=2e-4)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    radius, gap = 1e-3, 5e-5
    sim.set_domain((-0.01,) * 3, (0.01,) * 3)
    sim.add_particles(np.array([[-radius - gap / 2, 0.0, 0.0], [radius + gap / 2, 0.0, 0.0]]),
                      np.full(2, radius), "glass",
                      velocities=np.array([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]]),
                      angular_velocities=np.array([[0.0, 0.0, spin], [0.0, 0.0, spin]]))
    return sim


@pytest.mark.parametrize("spin", [0.0, 5.0])
def test_a_contact_that_opens_between_builds_gets_clean_history(monkeypatch, spin):
    """After a bounce the gap of a head-on pair is exactly its gap at the build less the two
    displacements, so a bound from the present displacements would skip the pair from the
    step its contact opens and keep the overlap and spring of its last contact until the next
    build (a contact counted between spheres 0.03 mm apart; with spin, a spring of 3e-8 m
    that a new contact of the pair would start from). The bound is the largest
    displacement since the build: the opened contact is clean, bit for bit as when every
    pair is evaluated."""
    runs = []
    for skip in (True, False):
        sim = bouncing_pair(spin)
        if not skip:
            monkeypatch.setattr(type(sim), "_moved_since_build",
                                lambda self: np.full(self.particles.count, np.inf))
        touched = False
        for _ in range(15):
            sim.run(100, progress=False)
            touched |= sim.contact_count() > 0
        monkeypatch.undo()
        # apart by more than half their gap at the build, nearer than it (then the present
        # displacements would reach the build gap again and the pair would be evaluated)
        positions = sim.particles.positions
        gap = np.linalg.norm(positions[1] - positions[0]) - 2e-3
        assert touched and sim.neighbors.builds == 1 and 2.5e-5 < gap < 5e-5
        assert sim.contact_count() == 0
        assert np.all(sim.pair_history.overlap == 0.0) and np.all(sim.pair_history.shear == 0.0)
        runs.append(sim.particles.snapshot())
    for name, values in runs[0].items():
        assert np.array_equal(values, runs[1][name]), name
