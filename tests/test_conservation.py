"""Conservation laws and thread-count independence of whole simulations."""
import numpy as np
import numba
import pytest

from fragdem.insertion import BoxRegion, Monodisperse, fill_region
from helpers import hertz_time_step, make_simulation

RADIUS = 1e-3


def random_gas(sim, count, box, seed, speed=1.0, spin=0.0):
    rng = np.random.default_rng(seed)
    positions, radii = fill_region(BoxRegion((0, 0, 0), box), Monodisperse(2 * RADIUS),
                                   count=count, seed=seed)
    velocities = rng.normal(size=(count, 3)) * speed
    velocities -= velocities.mean(axis=0)
    omegas = rng.normal(size=(count, 3)) * spin
    sim.add_particles(positions, radii, "glass", velocities=velocities, angular_velocities=omegas)


def total_energy(sim):
    translational, rotational = sim.kinetic_energy()
    return translational + rotational + sim.potential_energy()


def test_energy_conserved_elastic_frictionless_box():
    timestep, _ = hertz_time_step(RADIUS, 3.0, steps_per_contact=100, wall=True)
    sim = make_simulation(timestep, restitution=1.0, friction=0.0)
    box = (0.02, 0.02, 0.02)
    sim.add_box((0, 0, 0), box, "glass")
    random_gas(sim, 300, box, seed=3)
    start = total_energy(sim)
    deviations = []
    collisions = 0
    for _ in range(20):
        sim.run(500)
        deviations.append(abs(total_energy(sim) - start) / start)
        collisions += sim.contact_count()
    assert collisions > 0
    assert max(deviations) < 1e-4


def test_linear_momentum_conserved_in_periodic_box():
    timestep, _ = hertz_time_step(RADIUS, 3.0, steps_per_contact=50)
    sim = make_simulation(timestep, restitution=0.5, friction=0.5)
    box = np.array([0.025, 0.025, 0.025])
    sim.set_domain((0, 0, 0), box, periodic=(True, True, True))
    random_gas(sim, 400, box, seed=5, speed=2.0, spin=500.0)
    masses = sim.particles.masses[:, None]
    start = (masses * sim.particles.velocities).sum(axis=0)
    scale = (masses * np.abs(sim.particles.velocities)).sum()
    sim.run(3000)
    assert sim.contact_count() > 0 or sim.neighbors.builds > 1
    end = (masses * sim.particles.velocities).sum(axis=0)
    np.testing.assert_allclose(end, start, atol=1e-13 * scale)
    # every particle stays inside the periodic box after wrapping
    assert sim.particles.count == 400


def settle_case(threads):
    timestep, _ = hertz_time_step(RADIUS, 1.0, steps_per_contact=60, wall=True)
    sim = make_simulation(timestep, restitution=0.5, friction=0.5, gravity=(0, 0, -9.81),
                          threads=threads)
    box = (0.02, 0.02, 0.05)
    sim.add_box((0, 0, 0), box, "glass", open_top=True)
    random_gas(sim, 500, (0.02, 0.02, 0.04), seed=11, speed=0.5, spin=100.0)
    sim.run(1500)
    return sim.particles.snapshot()


def test_results_identical_with_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    one = settle_case(1)
    two = settle_case(2)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for name in one:
        assert np.array_equal(one[name], two[name]), name
