"""Spatial sorting of the particle rows: rows change, physics does not (ids carry the state)."""
import numpy as np
import pytest

import fragdem
from fragdem import simulation as simulation_module
from fragdem.io.checkpoint import load_checkpoint, save_checkpoint
from helpers import make_simulation


def settling_box(sort_every):
    sim = make_simulation(1.5e-5, restitution=0.3, friction=0.6, gravity=(0.0, 0.0, -9.81))
    sim.sort_every = sort_every
    sim.add_box((0, 0, 0), (0.02, 0.02, 0.06), "glass", open_top=True)
    rng = np.random.default_rng(11)
    grid = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(6), indexing="ij"),
                    -1).reshape(-1, 3)
    positions = 1.2e-3 + grid * 2.3e-3 + rng.uniform(-1e-4, 1e-4, grid.shape)
    sim.add_particles(positions[rng.permutation(len(positions))], 1e-3, "glass",
                      velocities=rng.normal(scale=0.05, size=(len(positions), 3)))
    return sim


@pytest.fixture
def sort_small_systems(monkeypatch):
    monkeypatch.setattr(simulation_module, "SORT_MIN_PARTICLES", 1)


def by_id(sim, field):
    order = np.argsort(sim.particles.ids)
    return getattr(sim.particles, field)[order]


def test_sorting_reorders_rows_but_not_the_motion(sort_small_systems):
    plain = settling_box(0)
    sorted_ = settling_box(40)
    plain.run(400, progress=False)
    sorted_.run(400, progress=False)
    assert sorted_._last_sort_step > 0
    assert not np.array_equal(plain.particles.ids, sorted_.particles.ids)
    for field in ("positions", "velocities", "angular_velocities"):
        reference = by_id(plain, field)
        scale = np.abs(reference).max()
        np.testing.assert_allclose(by_id(sorted_, field), reference, rtol=0,
                                   atol=1e-9 * scale)
    # neighbours are near in memory after a sort: a partner is on average few rows away
    sorted_._rebuild_neighbors()
    gap = np.abs(sorted_.neighbors.pair_i - sorted_.neighbors.pair_j).mean()
    plain_gap = np.abs(plain.neighbors.pair_i - plain.neighbors.pair_j).mean()
    assert gap < 0.5 * plain_gap


def test_resume_with_sorting_is_bit_identical(sort_small_systems, tmp_path):
    straight = settling_box(40)
    straight.run(300, progress=False)
    first = settling_box(40)
    first.run(130, progress=False)
    save_checkpoint(first, tmp_path / "c.h5")
    resumed = load_checkpoint(tmp_path / "c.h5")
    assert (resumed.sort_every, resumed._last_sort_step) == (40, first._last_sort_step)
    resumed.run(170, progress=False)
    for name in ("ids", "positions", "velocities", "angular_velocities", "wall_shear"):
        assert np.array_equal(straight.particles.field(name), resumed.particles.field(name)), name
    assert np.array_equal(straight.pair_history.shear, resumed.pair_history.shear)


def test_sort_every_is_validated():
    with pytest.raises(fragdem.ValidationError, match="sort_every"):
        fragdem.Simulation(timestep=1e-5, sort_every=-1)


def test_sorted_runs_identical_with_one_and_two_threads(sort_small_systems):
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    previous = numba.get_num_threads()
    try:
        results = []
        for threads in (1, 2):
            sim = settling_box(40)
            numba.set_num_threads(threads)
            sim.run(200, progress=False)
            results.append(sim)
    finally:
        numba.set_num_threads(previous)
    one, two = results
    for name in ("ids", "positions", "velocities", "angular_velocities", "forces"):
        assert np.array_equal(one.particles.field(name), two.particles.field(name)), name
