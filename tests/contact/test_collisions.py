"""Closed-form checks of the contact law in whole simulations: restitution, Hertz contact time and
overlap, sliding impulse, rolling, energy and momentum conservation."""

import numpy as np
import pytest

import fragdem
from fragdem.contact.hertz import hertz_contact_time, hertz_max_overlap
from helpers import effective_youngs, hertz_time_step, make_simulation, sphere_mass

RADIUS = 1e-3
SPEED = 1.0


def head_on_pair(restitution, limit_force=False, steps_per_contact=400):
    timestep, contact = hertz_time_step(RADIUS, SPEED, steps_per_contact)
    sim = make_simulation(timestep, restitution=restitution, limit_force=limit_force)
    gap = 0.01 * RADIUS
    sim.add_particles([[-RADIUS - gap, 0, 0], [RADIUS + gap, 0, 0]], RADIUS, "glass",
                      velocities=[[SPEED / 2, 0, 0], [-SPEED / 2, 0, 0]])
    return sim, contact, timestep


def wall_drop(restitution, limit_force=False, steps_per_contact=400, tangential_speed=0.0,
              friction=0.5, tangential_damping=True):
    timestep, contact = hertz_time_step(RADIUS, SPEED, steps_per_contact, wall=True)
    sim = make_simulation(timestep, restitution=restitution, friction=friction,
                          limit_force=limit_force, tangential_damping=tangential_damping)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="glass"))
    sim.add_particles([[0, 0, 1.01 * RADIUS]], RADIUS, "glass",
                      velocities=[[tangential_speed, 0, -SPEED]])
    return sim, contact, timestep


def run_until_separated(sim, contact, timestep):
    sim.run(int(3 * contact / timestep))


@pytest.mark.parametrize("restitution", [0.1, 0.5, 0.9])
def test_restitution_sphere_sphere(restitution):
    sim, contact, timestep = head_on_pair(restitution)
    run_until_separated(sim, contact, timestep)
    velocities = sim.particles.velocities
    achieved = (velocities[1, 0] - velocities[0, 0]) / SPEED
    assert achieved == pytest.approx(restitution, abs=1e-3)


@pytest.mark.parametrize("restitution", [0.1, 0.5, 0.9])
def test_restitution_sphere_wall(restitution):
    sim, contact, timestep = wall_drop(restitution)
    run_until_separated(sim, contact, timestep)
    assert sim.particles.velocities[0, 2] / SPEED == pytest.approx(restitution, abs=1e-3)


def test_limit_force_raises_restitution():
    """Without the attractive tail at the end of the contact the rebound is faster (about 0.550
    for e = 0.5, the value LIGGGHTS gives with limitForce on)."""
    sim, contact, timestep = head_on_pair(0.5, limit_force=True)
    run_until_separated(sim, contact, timestep)
    velocities = sim.particles.velocities
    achieved = (velocities[1, 0] - velocities[0, 0]) / SPEED
    assert achieved > 0.5 + 0.02
    assert achieved == pytest.approx(0.550, abs=0.01)


def test_elastic_hertz_contact_time_and_overlap():
    sim, contact, timestep = head_on_pair(1.0, steps_per_contact=1000)
    touching_steps = 0
    max_overlap = 0.0
    for _ in range(int(2.5 * contact / timestep)):
        sim.run(1)
        distance = np.linalg.norm(sim.particles.positions[1] - sim.particles.positions[0])
        overlap = 2 * RADIUS - distance
        if overlap > 0:
            touching_steps += 1
            max_overlap = max(max_overlap, overlap)
    mass = sphere_mass(RADIUS)
    expected_time = hertz_contact_time(mass / 2, RADIUS / 2, effective_youngs(), SPEED)
    expected_overlap = hertz_max_overlap(mass / 2, RADIUS / 2, effective_youngs(), SPEED)
    assert touching_steps * timestep == pytest.approx(expected_time, rel=0.01)
    assert max_overlap == pytest.approx(expected_overlap, rel=0.01)
    assert (sim.particles.velocities[1, 0] - sim.particles.velocities[0, 0]) == \
        pytest.approx(SPEED, rel=1e-4)


def test_gross_sliding_impulse_is_mu_times_normal_impulse():
    """limit_force on (F_n >= 0) and no tangential damping: while sliding, |F_t| = mu F_n at every
    step, so the tangential impulse equals mu times the normal impulse."""
    friction = 0.1
    sim, contact, timestep = wall_drop(0.5, limit_force=True, tangential_speed=3.0,
                                       friction=friction, tangential_damping=False)
    run_until_separated(sim, contact, timestep)
    velocity = sim.particles.velocities[0]
    normal_impulse = velocity[2] + SPEED
    tangential_impulse = 3.0 - velocity[0]
    assert tangential_impulse == pytest.approx(friction * normal_impulse, rel=2e-3)
    # the friction torque spins the sphere up: I dw = (R - delta/2) m dv_t with the lever arm
    # between R - delta_max/2 and R
    omega = sim.particles.angular_velocities[0, 1]
    mass = sphere_mass(RADIUS)
    expected_overlap = hertz_max_overlap(mass, RADIUS, effective_youngs(), SPEED)
    angular_impulse = omega * 0.4 * RADIUS ** 2
    assert (RADIUS - 0.5 * expected_overlap) * tangential_impulse < angular_impulse
    assert angular_impulse < RADIUS * tangential_impulse


def test_high_friction_leaves_rolling():
    sim, contact, timestep = wall_drop(0.5, tangential_speed=0.5, friction=10.0)
    run_until_separated(sim, contact, timestep)
    velocity = sim.particles.velocities[0]
    omega = sim.particles.angular_velocities[0]
    slip = velocity[0] - RADIUS * omega[1]   # contact point speed v_x - R w_y for normal +z
    # rolling without slip conserves angular momentum about the contact point: v = 5/7 v0;
    # the elastic tangential spring leaves a small residual slip (a few per cent)
    assert velocity[0] == pytest.approx(5.0 / 7.0 * 0.5, rel=0.02)
    assert abs(slip) < 0.1 * abs(velocity[0])
