"""The instability guard stops a run whose time step is far too large, with a message that names
the step, the particles and the cause."""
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
