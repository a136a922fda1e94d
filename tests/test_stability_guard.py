"""The instability guard stops a run whose time step is far too large, with a message that names
the step, the particles and the cause."""
import numpy as np
import pytest

import fragdem
from helpers import make_simulation

RADIUS = 1e-3


def test_too_large_time_step_is_stopped_with_a_clear_message():
    sim = make_simulation(1e-4, restitution=0.9)
    sim.add_particles([[-1.01 * RADIUS, 0, 0], [1.01 * RADIUS, 0, 0]], RADIUS, "glass",
                      velocities=[[5, 0, 0], [-5, 0, 0]])
    sim.check_every = 1
    with pytest.warns(fragdem.TimestepWarning):
        with pytest.raises(fragdem.SimulationError) as error:
            sim.run(100)
    message = str(error.value)
    assert "step" in message and "time step" in message
    assert "particles 1 and 2" in message or "non-finite" in message


def test_guard_accepts_a_stable_run():
    sim = make_simulation(1e-6)
    sim.add_particles([[-1.01 * RADIUS, 0, 0], [1.01 * RADIUS, 0, 0]], RADIUS, "glass",
                      velocities=[[0.5, 0, 0], [-0.5, 0, 0]])
    sim.check_every = 1
    sim.run(500)


def test_a_diverging_run_is_stopped_at_a_neighbour_rebuild_before_check_every():
    """A time step far too large blows the state up within a few tens of steps, long before
    the next check_every step: every neighbour rebuild forced by the large displacements runs
    the guard, so the run stops with its message (before, the cell counts of the neighbour
    grid overflowed on particles 1e10 m away: ValueError: negative dimensions)."""
    timestep = 1.5e-4   # the Rayleigh time of these spheres is 1.5e-4 s
    sim = fragdem.Simulation(timestep=timestep, gravity=(0.0, 0.0, -9.81))
    sim.add_material("ore", density=2500.0, youngs_modulus=5e7, poissons_ratio=0.3)
    sim.set_interaction("ore", "ore", restitution=0.5, friction=0.5)
    sim.add_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.05), "ore", open_top=True)
    rng = np.random.default_rng(4)
    grid = np.stack(np.meshgrid(*[np.arange(4)] * 3, indexing="ij"), -1).reshape(-1, 3)
    positions = 0.0025 + grid * 0.0045 + rng.uniform(-1e-4, 1e-4, grid.shape)
    sim.add_particles(positions, 2e-3, "ore", velocities=np.tile([0.0, 0.0, -3.0], (64, 1)))
    sim.check_every = 100000
    with pytest.warns(fragdem.TimestepWarning):
        with pytest.raises(fragdem.SimulationError) as error:
            sim.run(5000, progress=False)
    assert "reduce the time step" in str(error.value)
    assert sim.step < 5000


def test_neighbour_grid_of_particles_kilometres_apart_does_not_overflow():
    """Cells along an axis are capped (MAX_CELLS_PER_AXIS), so a build over particles 1e10 m
    apart finds the same pairs as any other."""
    sim = make_simulation(1e-6)
    sim.add_particles([[0, 0, 0], [2.01 * RADIUS, 0, 0], [3e10, 1e10, -2e10]], RADIUS, "glass")
    sim.check_every = 1
    sim.run(2, progress=False)
    assert sim.neighbors.pair_count == 1
