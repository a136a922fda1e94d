"""Clumps in a Simulation: a clump of one sphere is that sphere bit for bit, a two-sphere
clump dropped flat on a plane gives the closed-form Hertz impact of two contacts on one rigid
body, spheres of one clump never touch, the results do not depend on the thread count, and
what is not supported with clumps yet is refused."""
import math

import numpy as np
import pytest

import fragdem
from fragdem.clumps.arrays import ClumpArrays
from fragdem.contact.hertz import hertz_contact_time, hertz_max_overlap
from helpers import DENSITY, POISSON, YOUNGS, effective_youngs, sphere_mass

RADIUS = 1e-3


def simulation(timestep, restitution=0.5, friction=0.5, gravity=(0.0, 0.0, -9.81),
               floor=True, threads=None):
    sim = fragdem.Simulation(timestep=timestep, gravity=gravity, threads=threads)
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.set_interaction("glass", "glass", restitution=restitution, friction=friction)
    if floor:
        sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="glass"))
    return sim


def test_a_clump_of_one_sphere_is_that_sphere_bit_for_bit():
    # a spinning sphere thrown at a plane with friction: it bounces, slides and rolls
    start = dict(velocities=[[0.3, -0.1, -0.5]], angular_velocities=[[20.0, -50.0, 30.0]])
    sphere = simulation(1e-6)
    sphere.add_particles([[0.0, 0.0, 1.05e-3]], RADIUS, "glass", **start)
    clump = simulation(1e-6)
    one = fragdem.ClumpTemplate(centres=[[0.0, 0.0, 0.0]], radii=[RADIUS])
    clump.add_clumps(template=one, positions=[[0.0, 0.0, 1.05e-3]], material="glass", **start)
    assert clump.particles.masses[0] == sphere.particles.masses[0]
    for _ in range(6):
        sphere.run(500)
        clump.run(500)
        for name in ("positions", "velocities", "angular_velocities", "forces", "torques"):
            assert np.array_equal(getattr(sphere.particles, name),
                                  getattr(clump.particles, name)), name
        assert np.array_equal(clump.clumps.positions, sphere.particles.positions)
        assert np.array_equal(clump.clumps.angular_velocities,
                              sphere.particles.angular_velocities)
        assert np.array_equal(sphere.particles.wall_shear, clump.particles.wall_shear)
    # it hit the plane: bounced, and friction changed its spin
    assert sphere.particles.velocities[0, 2] > 0.0
    assert not np.allclose(sphere.particles.angular_velocities[0], [20.0, -50.0, 30.0],
                           rtol=0.1)


def test_a_two_sphere_clump_dropped_flat_gives_the_closed_form_impact():
    # two spheres side by side, axis along x: both touch the plane at once. Two Hertz contacts
    # of stiffness 4/3 Y* sqrt(R) delta^(3/2) on one rigid body of mass M: M delta'' = -2 F,
    # the impact of a mass M/2 on one contact (Johnson, Contact Mechanics, section 11.4).
    # Undamped (restitution 1): rebound speed = impact speed, impulse 2 M v.
    speed = 0.2
    template = fragdem.ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0]],
                                     radii=[RADIUS, RADIUS])
    mass = 2.0 * sphere_mass(RADIUS)
    youngs = effective_youngs()
    contact_time = hertz_contact_time(0.5 * mass, RADIUS, youngs, speed)
    max_overlap = hertz_max_overlap(0.5 * mass, RADIUS, youngs, speed)
    timestep = contact_time / 2000.0
    sim = simulation(timestep, restitution=1.0, gravity=(0.0, 0.0, 0.0))
    sim.add_clumps(template=template, positions=[[0.0, 0.0, RADIUS + 1e-6]], material="glass",
                   velocities=[[0.0, 0.0, -speed]])
    assert sim.clumps.masses[0] == pytest.approx(mass, rel=1e-15)
    steps = int(1e-6 / speed / timestep) + 2600
    deepest, touching, peak_force = 0.0, 0, 0.0
    impulse = 0.0
    for _ in range(steps // 20):
        sim.run(20)
        overlap = sim.particles.wall_overlap[:, 0]
        deepest = max(deepest, float(overlap.max()))
        touching += 20 * int(overlap[0] > 0.0)
        peak_force = max(peak_force, float(sim.clumps.forces[0, 2]))
    velocity = sim.clumps.velocities[0]
    assert sim.particles.wall_overlap.max() == 0.0   # off the plane again
    assert velocity[2] == pytest.approx(speed, rel=1e-4)
    impulse = mass * (velocity[2] + speed)
    assert impulse == pytest.approx(2.0 * mass * speed, rel=1e-4)
    assert deepest == pytest.approx(max_overlap, rel=1e-3)
    assert touching * timestep == pytest.approx(contact_time, rel=2e-2)
    # both contacts alike: no tilt, no turn
    assert np.abs(sim.clumps.angular_velocities).max() < 1e-9
    assert np.abs(velocity[:2]).max() < 1e-12


def test_a_damped_two_sphere_clump_rebounds_as_a_sphere_of_half_its_mass():
    # With damping, each of the two contacts is a sphere-plane contact whose effective mass
    # is the clump's M (the constituent's mass, as LIGGGHTS gives a multisphere body's) on a
    # body of mass M: the motion of a sphere of mass M/2 whose damping coefficient
    # 2 sqrt(5/6) beta sqrt(S_n m*) is that of m* = M, i.e. beta' = sqrt(2) beta with m* = M/2
    # (LIGGGHTS documentation, pair gran model hertz). That sphere: one of the clump's two.
    speed, restitution = 0.2, 0.6
    template = fragdem.ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0]],
                                     radii=[RADIUS, RADIUS])
    log_e = math.log(restitution)
    beta = log_e / math.sqrt(log_e ** 2 + math.pi ** 2)
    beta_sphere = math.sqrt(2.0) * beta
    # restitution whose beta is beta_sphere: ln e' = beta' pi / sqrt(1 - beta'^2)
    restitution_sphere = math.exp(beta_sphere * math.pi / math.sqrt(1.0 - beta_sphere ** 2))
    mass = 2.0 * sphere_mass(RADIUS)
    timestep = hertz_contact_time(0.5 * mass, RADIUS, effective_youngs(), speed) / 1000.0
    clump = simulation(timestep, restitution=restitution, gravity=(0.0, 0.0, 0.0))
    clump.add_clumps(template=template, positions=[[0.0, 0.0, RADIUS + 1e-6]],
                     material="glass", velocities=[[0.0, 0.0, -speed]])
    sphere = simulation(timestep, restitution=restitution_sphere, gravity=(0.0, 0.0, 0.0))
    sphere.add_particles([[0.0, 0.0, RADIUS + 1e-6]], RADIUS, "glass",
                         velocities=[[0.0, 0.0, -speed]])
    clump.run(2000)
    sphere.run(2000)
    rebound = clump.clumps.velocities[0, 2]
    assert 0.0 < rebound < speed
    assert rebound == pytest.approx(sphere.particles.velocities[0, 2], rel=1e-9)


def test_spheres_of_one_clump_never_touch_each_other():
    # heavily overlapping spheres: without the exclusion their contact would push them apart
    # (and set the clump spinning or drifting through its own internal forces)
    template = fragdem.ClumpTemplate(centres=[[-4e-4, 0, 0], [4e-4, 0, 0], [0, 5e-4, 0]],
                                     radii=[RADIUS, RADIUS, 0.8 * RADIUS])
    sim = simulation(1e-6, gravity=(0.0, 0.0, 0.0), floor=False)
    sim.add_clumps(template=template, positions=[[0.0, 0.0, 0.0]], material="glass",
                   orientations=[[0.8, 0.0, 0.6, 0.0]])
    sim.run(100)
    assert sim.neighbors.pair_count == 0
    assert sim.contact_count() == 0
    assert np.abs(sim.particles.forces).max() == 0.0
    assert np.abs(sim.clumps.velocities).max() == 0.0
    assert np.abs(sim.clumps.angular_velocities).max() == 0.0


def colliding_clumps(threads):
    template = fragdem.ClumpTemplate(centres=[[-6e-4, 0, 0], [6e-4, 0, 0], [0, 7e-4, 2e-4]],
                                     radii=[RADIUS, 0.9 * RADIUS, 0.7 * RADIUS])
    sim = simulation(2e-6, threads=threads)
    positions = [[x, y, 3e-3] for x in (0.0, 3.1e-3, 6.2e-3) for y in (0.0, 3.1e-3)]
    rng = np.random.default_rng(5)
    orientations = rng.normal(size=(len(positions), 4))
    orientations /= np.linalg.norm(orientations, axis=1)[:, None]
    sim.add_clumps(template=template, positions=positions, orientations=orientations,
                   material="glass", velocities=rng.normal(scale=0.2, size=(len(positions), 3)),
                   angular_velocities=rng.normal(scale=50.0, size=(len(positions), 3)))
    sim.run(3000)
    return sim


def test_colliding_clumps_give_the_same_bits_for_one_and_two_threads():
    one, two = colliding_clumps(1), colliding_clumps(2)
    assert one.contact_count() > 0
    for name in ("positions", "orientations", "velocities", "angular_velocities"):
        assert np.array_equal(getattr(one.clumps, name), getattr(two.clumps, name)), name
    assert np.array_equal(one.particles.positions, two.particles.positions)


def test_invalid_clumps_are_refused_naming_the_parameter():
    template = fragdem.ClumpTemplate(centres=[[0, 0, 0], [1e-3, 0, 0]], radii=[RADIUS, RADIUS])
    sim = simulation(1e-6)
    with pytest.raises(fragdem.ValidationError, match=r"orientations\[1\].*norm 1\.1"):
        sim.add_clumps(template=template, positions=[[0, 0, 0.01], [0, 0, 0.02]],
                       orientations=[[1, 0, 0, 0], [1.1, 0, 0, 0]], material="glass")
    with pytest.raises(fragdem.ValidationError, match=r"positions has shape \(2, 2\)"):
        sim.add_clumps(template=template, positions=[[0, 0], [0, 1]], material="glass")
    with pytest.raises(fragdem.ValidationError, match=r"velocities has shape \(3, 3\).*\(2, 3\)"):
        sim.add_clumps(template=template, positions=[[0, 0, 0.01], [0, 0, 0.02]],
                       velocities=np.zeros((3, 3)), material="glass")
    with pytest.raises(fragdem.ValidationError, match="must be a fragdem.ClumpTemplate"):
        sim.add_clumps(template=[[0, 0, 0]], positions=[[0, 0, 0.01]], material="glass")
    with pytest.raises(fragdem.ValidationError, match="unknown|not defined|material"):
        sim.add_clumps(template=template, positions=[[0, 0, 0.01]], material="steel")
    assert sim.clumps.count == 0 and sim.particles.count == 0   # nothing half added
    periodic = simulation(1e-6, floor=False)
    periodic.set_domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01), (True, False, False))
    with pytest.raises(fragdem.ValidationError, match="periodic.*not supported yet"):
        periodic.add_clumps(template=template, positions=[[0, 0, 0]], material="glass")


def test_clumps_that_overlap_at_insertion_are_refused_at_the_run():
    template = fragdem.ClumpTemplate(centres=[[0, 0, 0], [1e-3, 0, 0]], radii=[RADIUS, RADIUS])
    sim = simulation(1e-6, gravity=(0.0, 0.0, 0.0), floor=False)
    sim.add_clumps(template=template, positions=[[0, 0, 0], [0, 1.5e-3, 0]], material="glass")
    with pytest.raises(fragdem.ValidationError, match="overlap by more than"):
        sim.run(1)


def test_a_falling_clump_counts_its_weight_once_at_its_centre_of_mass():
    # two unequal spheres: the centre of mass is not the mean of the centres, so a weight on
    # each sphere (or a lever arm on the weight) would turn the clump
    radii = (RADIUS, 0.6 * RADIUS)
    template = fragdem.ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0]], radii=radii)
    sim = simulation(1e-6, gravity=(0.0, 0.0, -9.81), floor=False)
    sim.add_clumps(template=template, positions=[[0, 0, 0.01]], material="glass",
                   velocities=[[0.1, 0, 0]], angular_velocities=[[0, 0, 10.0]])
    masses = [sphere_mass(r) for r in radii]
    mass = sum(masses)
    centre = (masses[1] - masses[0]) * 1.5e-3 / mass
    # about the z axis through the centre of mass (Steiner)
    inertia_z = sum(0.4 * m * r * r + m * (x - centre) ** 2
                    for m, r, x in zip(masses, radii, (-1.5e-3, 1.5e-3)))
    translational, rotational = sim.kinetic_energy()
    assert translational == pytest.approx(0.5 * mass * 0.01, rel=1e-12)
    assert rotational == pytest.approx(0.5 * inertia_z * 100.0, rel=1e-12)
    assert sim.potential_energy() == pytest.approx(mass * 9.81 * 0.01, rel=1e-12)
    total = translational + rotational + sim.potential_energy()
    sim.run(1000)   # free fall: kinetic + potential energy stay, the spin stays
    assert sum(sim.kinetic_energy()) + sim.potential_energy() == pytest.approx(total,
                                                                               rel=1e-9)
    assert sim.clumps.velocities[0, 2] == pytest.approx(-9.81 * 1000e-6, rel=1e-9)
    assert np.allclose(sim.clumps.angular_velocities[0], [0, 0, 10.0], rtol=0, atol=1e-9)


def test_a_fresh_clump_set_is_empty():
    clumps = ClumpArrays()
    assert clumps.count == 0 and clumps.positions.shape == (0, 3)
    assert clumps.orientations.shape == (0, 4) and clumps.inertia.shape == (0, 3)


def test_clumps_edited_between_runs_move_their_spheres_along():
    template = fragdem.ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0]],
                                     radii=[RADIUS, 0.6 * RADIUS])
    sim = simulation(1e-6, gravity=(0.0, 0.0, 0.0), floor=False)
    sim.add_clumps(template=template, positions=[[0, 0, 0]], material="glass")
    sim.run(10)
    clumps = sim.clumps
    clumps.positions[0] = [0.01, 0.0, 0.0]
    clumps.angular_velocities[0] = [0.0, 0.0, 5.0]
    clumps.velocities[0] = [0.0, 1.0, 0.0]
    sim.particles_edited()
    sim.run(0)
    levers = sim.particles.positions - clumps.positions[0]
    assert np.allclose(np.linalg.norm(levers, axis=1),
                       np.linalg.norm(template.centres, axis=1), rtol=1e-12, atol=0)
    expected = np.array([0.0, 1.0, 0.0]) + np.cross([0.0, 0.0, 5.0], levers)
    assert np.allclose(sim.particles.velocities, expected, rtol=1e-12, atol=0)
    # the body-frame angular momentum follows the edited angular velocity
    _, rotational = sim.kinetic_energy()
    inertia_z = template.principal_inertia(DENSITY)[2]   # (the spheres lie on body x)
    assert rotational == pytest.approx(0.5 * inertia_z * 25.0, rel=1e-12)
    sim.run(1000)
    assert clumps.positions[0, 1] == pytest.approx(1000e-6, rel=1e-9)
    assert np.allclose(clumps.angular_velocities[0], [0, 0, 5.0], rtol=0, atol=1e-9)
    clumps.orientations[0] = [2.0, 0.0, 0.0, 0.0]
    sim.particles_edited()
    with pytest.raises(fragdem.ValidationError, match=r"orientations\[0\].*norm 2"):
        sim.run(1)


def test_clumps_on_several_mpi_ranks_are_refused_as_not_supported_yet():
    from fragdem.parallel import SerialCommunicator

    class TwoRanks(SerialCommunicator):
        def Get_size(self):   # noqa: N802
            return 2

    template = fragdem.ClumpTemplate(centres=[[0, 0, 0]], radii=[RADIUS])
    sim = fragdem.Simulation(timestep=1e-6, comm=TwoRanks())
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    with pytest.raises(fragdem.ValidationError, match="several MPI ranks.*not supported yet"):
        sim.add_clumps(template=template, positions=[[0, 0, 0]], material="glass")

