"""The time step changed between runs (as a TimestepWarning advises): the time goes on from
where it was (it was step x new dt, so moving walls jumped back), the motion stays exact, and a
checkpoint taken after the change resumes bit for bit."""
import fragdem
import numpy as np
import pytest
from fragdem.errors import ValidationError
from fragdem.io.checkpoint import load_checkpoint, save_checkpoint
from fragdem.motion import ConstantVelocity

GRAVITY = 9.81
HEIGHT = 0.05


def falling_sphere_over_a_rising_floor(timestep):
    """A sphere falling freely above a plane that rises at 0.1 m/s (far below it all along)."""
    sim = fragdem.Simulation(timestep=timestep, gravity=(0.0, 0.0, -GRAVITY))
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_wall(fragdem.PlaneWall(point=(0.0, 0.0, -1.0), normal=(0.0, 0.0, 1.0),
                                   material="glass", motion=ConstantVelocity((0.0, 0.0, 0.1))))
    sim.add_particles([[0.0, 0.0, HEIGHT]], 1e-3, "glass")
    return sim


def test_the_time_goes_on_and_free_fall_stays_exact():
    """Velocity Verlet integrates a constant force exactly, whatever the steps: the height is
    z0 - g t^2 / 2 at the accumulated time, and the wall is where its motion puts it then."""
    sim = falling_sphere_over_a_rising_floor(1e-5)
    sim.run(400, progress=False)
    sim.timestep = 2.5e-6
    sim.run(800, progress=False)
    sim.timestep = 1.5e-5   # (17 % of the Rayleigh time)
    sim.run(100, progress=False)
    elapsed = 400 * 1e-5 + 800 * 2.5e-6 + 100 * 1.5e-5
    assert sim.step == 1300
    assert sim.time == pytest.approx(elapsed, rel=1e-12)
    assert sim.particles.positions[0, 2] == pytest.approx(HEIGHT - 0.5 * GRAVITY * elapsed ** 2,
                                                          rel=1e-9)
    assert sim.particles.velocities[0, 2] == pytest.approx(-GRAVITY * elapsed, rel=1e-9)
    points, _, velocities, _ = sim.walls.arrays(sim.materials.index, sim.time)
    assert points[0, 2] == pytest.approx(-1.0 + 0.1 * elapsed, rel=1e-12)
    assert velocities[0, 2] == 0.1


def test_an_unchanged_time_step_keeps_the_time_bit_for_bit():
    sim = falling_sphere_over_a_rising_floor(1e-5)
    sim.run(300, progress=False)
    sim.timestep = 1e-5   # the same value: nothing moves
    sim.run(300, progress=False)
    assert sim.time == 600 * 1e-5


def test_a_checkpoint_after_a_change_resumes_bit_for_bit(tmp_path):
    reference = falling_sphere_over_a_rising_floor(1e-5)
    reference.run(200, progress=False)
    reference.timestep = 3e-6
    reference.run(300, progress=False)
    save_checkpoint(reference, tmp_path / "changed.h5")
    reference.run(300, progress=False)
    resumed = load_checkpoint(tmp_path / "changed.h5")
    assert resumed.timestep == 3e-6 and resumed._time_origin == (200, 200 * 1e-5)
    resumed.run(300, progress=False)
    assert (resumed.step, resumed.time) == (reference.step, reference.time)
    assert np.array_equal(resumed.particles.positions, reference.particles.positions)
    assert np.array_equal(resumed.particles.velocities, reference.particles.velocities)


def test_an_invalid_time_step_or_gravity_is_refused():
    sim = falling_sphere_over_a_rising_floor(1e-5)
    sim.run(10, progress=False)
    for bad in (0.0, -1e-6, float("nan")):
        with pytest.raises(ValidationError, match="timestep"):
            sim.timestep = bad
    assert sim.timestep == 1e-5
    with pytest.raises(ValidationError, match="gravity"):
        sim.gravity = (0.0, -9.81)
    sim.gravity = (0, 0, -1)   # integers become a float vector (one compiled kernel serves)
    assert sim.gravity.dtype == np.float64 and sim.gravity[2] == -1.0
    sim.run(10, progress=False)
    assert sim.time == 20 * 1e-5


def test_a_time_step_raised_too_far_is_warned_about():
    """Raised between runs above 20 % of the Rayleigh time, the time step gets the warning of a
    too large step at the guard's next check (it was checked at step 0 only)."""
    sim = falling_sphere_over_a_rising_floor(1e-6)
    sim.run(100, progress=False)
    rayleigh = fragdem.contact.hertz.rayleigh_time(1e-3, 2500.0, 1e7, 0.3)
    sim.timestep = 0.5 * rayleigh
    with pytest.warns(fragdem.simulation.TimestepWarning, match="Rayleigh time"):
        sim.run(sim.check_every, progress=False)
