"""Damage with clumps present (seed document: fragmentation only when every particle is a
sphere; otherwise only the damage energy per particle is tracked): per clump the surplus of
its spheres' impacts over the clump's threshold, the breakage probability of the material's
criterion, one warning, and nothing breaks."""
import math
import warnings

import numpy as np
import pytest

import fragdem
from helpers import DENSITY, POISSON, YOUNGS, effective_youngs, sphere_mass
from fragdem.contact.hertz import hertz_contact_time

RADIUS = 1e-3
E0_TIMES_D = 2e-8      # [J m]
RATE = 5e8             # breakage_probability_param [1/(J m)]: p near 1 after one impact
SPEED = 2.0


def breakage_simulation(timestep):
    sim = fragdem.Simulation(timestep=timestep)
    sim.add_material("rock", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON,
                     breakage_e0_times_d=E0_TIMES_D, breakage_probability_param=RATE,
                     breakage_size_param=40.0)
    sim.set_interaction("rock", "rock", restitution=1.0, friction=0.0)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             unresolved_fragmentation=False, seed=3)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
    return sim


def test_a_clump_takes_the_damage_of_its_spheres_impacts_and_nothing_breaks():
    template = fragdem.ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0]],
                                     radii=[RADIUS, RADIUS])
    mass = 2.0 * sphere_mass(RADIUS)
    # (the same contact time for the clump, M/2 per contact, and for the sphere of mass M/2)
    contact = hertz_contact_time(0.5 * mass, RADIUS, effective_youngs(), SPEED)
    sim = breakage_simulation(contact / 400.0)
    sim.add_clumps(template=template, positions=[[0.0, 0.0, 1.001 * RADIUS]], material="rock",
                   velocities=[[0.0, 0.0, -SPEED]])
    sim.add_particles([[0.0, 5e-3, 1.001 * RADIUS]], RADIUS, "rock",
                      velocities=[[0.0, 0.0, -SPEED]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.run(600)
        sim.run(600)
    off = [w for w in caught if issubclass(w.category, fragdem.FragmentationOffWarning)]
    assert len(off) == 1
    assert "fragmentation is off" in str(off[0].message)
    assert "non-spherical" in str(off[0].message)
    # each of the two contacts does the work 1/2 (M/2) v^2 while it is compressed (the impact
    # energy of the criterion, fragdem.contact.kernels), against the threshold of the clump's
    # size: the diameter of the sphere of its volume
    diameter = (6.0 * template.volume / math.pi) ** (1.0 / 3.0)
    impact = 0.5 * (0.5 * mass) * SPEED ** 2
    expected = 2.0 * (impact - E0_TIMES_D / diameter)
    clumps = sim.clumps
    assert clumps.damage[0] == pytest.approx(expected, rel=2e-3)
    assert clumps.breakage_probability[0] == pytest.approx(
        -math.expm1(-RATE * clumps.damage[0] * diameter), rel=1e-12)
    assert clumps.breakage_probability[0] > 0.99   # a sphere would have broken
    spheres = sim.particles.clump == 0
    assert np.all(sim.particles.damage[spheres] == clumps.damage[0])
    assert np.all(sim.particles.breakage_probability[spheres] == clumps.breakage_probability[0])
    # the free sphere: its own impact against its own threshold, and it does not break either
    free = sim.particles.clump < 0
    sphere_damage = 0.5 * sphere_mass(RADIUS) * SPEED ** 2 - E0_TIMES_D / (2.0 * RADIUS)
    assert sim.particles.damage[free][0] == pytest.approx(sphere_damage, rel=2e-3)
    assert sim.particles.breakage_probability[free][0] > 0.99
    assert sim.particles.count == 3
    assert sim.breakage_events == []
    assert not sim.particles.marked.any()
