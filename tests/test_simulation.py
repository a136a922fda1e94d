"""Edits of the particle arrays between runs (Simulation.particles_edited)."""
import math

import numpy as np

import fragdem

RADIUS = 1e-3
YOUNGS_MODULUS = 1e7
POISSONS_RATIO = 0.3


def pressed_pair():
    """Two glass spheres moving into each other, in contact after 40 steps."""
    sim = fragdem.Simulation(timestep=1e-6, gravity=(0.0, 0.0, 0.0))
    sim.add_material("glass", density=2500.0, youngs_modulus=YOUNGS_MODULUS,
                     poissons_ratio=POISSONS_RATIO)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_particles(positions=[[-1.0001 * RADIUS, 0, 0], [1.0001 * RADIUS, 0, 0]],
                      radii=RADIUS, material="glass", velocities=[[0.5, 0, 0], [-0.5, 0, 0]])
    sim.run(40, progress=False)
    assert sim.contact_count() == 1
    return sim


def hertz_elastic_force(sim):
    """|F| = 4/3 Y* sqrt(R*) delta^(3/2) (LIGGGHTS model hertz without damping), with
    1/Y* = 2 (1 - nu^2) / E and R* = R / 2 for two equal spheres."""
    positions = sim.particles.positions
    overlap = 2.0 * RADIUS - float(np.linalg.norm(positions[1] - positions[0]))
    youngs_effective = YOUNGS_MODULUS / (2.0 * (1.0 - POISSONS_RATIO ** 2))
    return 4.0 / 3.0 * youngs_effective * math.sqrt(0.5 * RADIUS) * overlap ** 1.5


def test_forces_of_the_edited_state_after_particles_edited():
    """Stopped in contact, the spheres feel the elastic force alone (no damping at v = 0)."""
    sim = pressed_pair()
    sim.particles.velocities[:] = 0.0
    sim.particles.angular_velocities[:] = 0.0
    sim.particles_edited()
    sim.run(0, progress=False)
    np.testing.assert_allclose(sim.particles.forces[0], [-hertz_elastic_force(sim), 0.0, 0.0],
                               rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(sim.particles.forces[1], -sim.particles.forces[0])


def test_without_particles_edited_a_run_goes_on_from_the_last_forces():
    """The other side of the same: the forces of the last step, damping included, are kept
    (what makes a run split in two bit-identical to one run)."""
    sim = pressed_pair()
    before = sim.particles.forces.copy()
    sim.particles.velocities[:] = 0.0
    sim.particles.angular_velocities[:] = 0.0
    sim.run(0, progress=False)
    np.testing.assert_array_equal(sim.particles.forces, before)
    assert abs(abs(before[0, 0]) - hertz_elastic_force(sim)) > 1e-3 * hertz_elastic_force(sim)
