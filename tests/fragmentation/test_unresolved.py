"""Unresolved fragmentation in whole simulations: PSD and Sauter diameter per particle, energy
dissipation on the fragmenting impact, same broken fraction as the resolved mode."""
import math

import numpy as np
import pytest

import fragdem
from fragdem.fragmentation.size_distribution import halving_class_diameters
from fragdem.outputs import population_mass_per_class

from test_stage import DENSITY, MASS, POISSON, RADIUS, YOUNGS, drop_on_wall, wall_timestep


def unresolved_simulation(timestep, e0_times_d=0.0, beta=1e9, size_param=40.0, restitution=0.5,
                          dissipation=None, classes=6, **model):
    sim = fragdem.Simulation(timestep=timestep)
    extra = {} if dissipation is None else {"energy_dissipation_coeff": dissipation}
    sim.add_material("rock", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON,
                     breakage_e0_times_d=e0_times_d, breakage_probability_param=beta,
                     breakage_size_param=size_param, **extra)
    sim.set_interaction("rock", "rock", restitution=restitution, friction=0.5)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             unresolved_fragmentation=True,
                                             fragment_size_classes=classes, **model)
    return sim


@pytest.mark.parametrize("dissipation", [1.0, 0.7, 0.4])
def test_rebound_scaled_by_energy_dissipation_coeff(dissipation):
    speed = 2.0
    restitution = 0.5
    timestep, contact = wall_timestep(speed, 200)
    sim = unresolved_simulation(timestep, restitution=restitution, dissipation=dissipation)
    drop_on_wall(sim, speed)
    sim.run(int(2 * contact / timestep))
    particles = sim.particles
    assert particles.fragmented[0] == 1 and particles.count == 1
    assert particles.velocities[0, 2] / speed == pytest.approx(restitution * dissipation,
                                                               rel=0.02)


def _rebound_over_restitution(steps_per_contact, dissipation, restitution=0.5, speed=2.0):
    timestep, contact = wall_timestep(speed, steps_per_contact)
    sim = unresolved_simulation(timestep, restitution=restitution, dissipation=dissipation)
    drop_on_wall(sim, speed)
    sim.run(int((1.0 + 1.2 / dissipation) * contact / timestep))
    return sim.particles.velocities[0, 2] / speed / restitution


def test_dissipation_lag_of_one_step_is_first_order_in_the_time_step():
    """The force of the step at which the impact completes is not scaled (the stage decides
    after it; docs/physics.md): the rebound exceeds e c by an error that halves with the time
    step. c = 0.2: rebound / (e c) - 1 = 0.132 at 50 steps per contact, 0.024 at 100, 0.012
    at 200 (with the rebound of c = 1 at the same step as e)."""
    errors = []
    for steps in (50, 100, 200):
        base = _rebound_over_restitution(steps, 1.0)
        errors.append(_rebound_over_restitution(steps, 0.2) / (0.2 * base) - 1.0)
    assert 0.0 < errors[2] < errors[1] < errors[0]
    assert errors[2] < 0.015
    assert 1.6 < errors[1] / errors[2] < 2.4


def test_impact_without_fragmentation_is_not_dissipated():
    speed = 2.0
    timestep, contact = wall_timestep(speed, 200)
    energy = 0.5 * MASS * speed ** 2
    sim = unresolved_simulation(timestep, e0_times_d=2 * energy * 2 * RADIUS, dissipation=0.3)
    drop_on_wall(sim, speed)
    sim.run(int(2 * contact / timestep))
    assert sim.particles.fragmented[0] == 0
    assert sim.particles.velocities[0, 2] / speed == pytest.approx(0.5, abs=1e-3)


def test_psd_and_sauter_diameter_of_fragmented_particles():
    speed = 2.0
    timestep, contact = wall_timestep(speed, 60)
    classes = 6
    sim = unresolved_simulation(timestep, classes=classes)
    drop_on_wall(sim, speed, count=4, spacing=4 * RADIUS)
    diameter = 2 * RADIUS
    before = sim.particles.d_sauter.copy()
    assert np.all(before == diameter)
    sim.run(int(2 * contact / timestep))
    particles = sim.particles
    assert particles.psd.shape == (4, classes)
    assert np.all(particles.fragmented == 1)
    class_diameters = halving_class_diameters(diameter, classes)
    volumes = particles.psd @ class_diameters ** 3
    np.testing.assert_allclose(volumes, diameter ** 3, rtol=1e-12)
    assert np.all(particles.d_sauter < diameter)
    assert np.all(particles.d_sauter >= diameter / 2 ** classes)
    # mass and contact radius unchanged
    np.testing.assert_array_equal(particles.radii, RADIUS)
    np.testing.assert_allclose(particles.masses, MASS, rtol=1e-15)
    # population PSD holds all the mass
    edges = np.concatenate([[0.0], np.geomspace(1e-6, 2.1e-3, 30)])
    assert population_mass_per_class(sim, edges).sum() == pytest.approx(4 * MASS, rel=1e-12)


def test_later_impacts_refine_the_psd():
    """A second impact adds damage; p grows and the PSD gets finer (Sauter diameter falls)."""
    speed = 1.0
    timestep, contact = wall_timestep(speed, 60)
    sim = unresolved_simulation(timestep, beta=5e7, restitution=0.9)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 2.3 * RADIUS), normal=(0, 0, -1),
                                   material="rock"))
    sim.add_particles([[0, 0, 1.15 * RADIUS]], RADIUS, "rock", velocities=[[0, 0, -speed]])
    sauter = []
    probability = []
    for _ in range(30):
        sim.run(int(contact / timestep))
        if sim.particles.fragmented[0]:
            sauter.append(sim.particles.d_sauter[0])
            probability.append(sim.particles.breakage_probability[0])
    assert len(set(probability)) >= 2
    assert all(later <= earlier for earlier, later in zip(sauter, sauter[1:]))
    assert sauter[-1] < sauter[0]


def test_resolved_and_unresolved_break_the_same_particles():
    count = 200
    speed = 2.0
    energy = 0.5 * MASS * speed ** 2
    diameter = 2 * RADIUS
    beta = math.log(2.0) / (diameter * 0.5 * energy)
    timestep, contact = wall_timestep(speed, 40)
    broken = []
    for unresolved in (False, True):
        sim = fragdem.Simulation(timestep=timestep)
        sim.add_material("rock", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON,
                         breakage_e0_times_d=0.5 * energy * diameter,
                         breakage_probability_param=beta, breakage_size_param=40.0)
        sim.set_interaction("rock", "rock", restitution=0.5, friction=0.5)
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                                 unresolved_fragmentation=unresolved, seed=11,
                                                 fragmentation_interval=5)
        ids = set(drop_on_wall(sim, speed, count).tolist())
        sim.run(int(1.5 * contact / timestep) + 5)
        events = sim._fragmentation_stage.events
        broken.append(sorted(e["parent_id"] for e in events if e["parent_id"] in ids))
    assert broken[0] == broken[1]
    assert 0.3 < len(broken[0]) / count < 0.7


def test_unresolved_is_thread_count_and_repeat_independent():
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    speed = 2.0
    timestep, contact = wall_timestep(speed, 60)
    results = []
    for threads in (1, 2, 2):
        sim = unresolved_simulation(timestep, beta=1.6e7, dissipation=0.6, seed=5)
        numba.set_num_threads(threads)
        ids = drop_on_wall(sim, speed, count=60, spacing=2.05 * RADIUS)
        sim.particles.velocities[:, 0] = np.linspace(-0.5, 0.5, ids.size)
        sim.run(int(3 * contact / timestep))
        assert sim.particles.fragmented.any() and not sim.particles.fragmented.all()
        results.append(sim.particles.snapshot())
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for other in results[1:]:
        for name in results[0]:
            assert np.array_equal(results[0][name], other[name]), name
