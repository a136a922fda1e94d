"""The closing half kick of a step is left to the next step's first pass when nothing looks
at the particles in between (Simulation._advance): a run of many steps must be bit-identical
to the same steps run one at a time (each call ends with a complete step), through outputs,
guard checks, fragment replacement and growth, and interrupts."""
import numpy as np
import pytest

import fragdem
from fragdem.insertion import BoxRegion, Monodisperse, fill_region
from fragdem.outputs import ThermoWriter


def breaking_box(tmp_path, name):
    sim = fragdem.Simulation(timestep=2e-6, gravity=(0.0, 0.0, -9.81), check_every=70)
    sim.add_material("rock", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                     breakage_e0_times_d=2e-9, breakage_size_param=40.0,
                     breakage_probability_param=1e7)
    sim.set_interaction("rock", "rock", restitution=0.6, friction=0.4)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             fragmentation_interval=7, max_fragments=6, seed=3)
    sim.add_box((0, 0, 0), (0.01, 0.01, 0.01), "rock")
    positions, radii = fill_region(BoxRegion((0, 0, 0), (0.01, 0.01, 0.01)),
                                   Monodisperse(1.6e-3), count=60, seed=5)
    rng = np.random.default_rng(9)
    sim.add_particles(positions, radii, "rock", velocities=rng.normal(0.0, 2.0, (60, 3)),
                      angular_velocities=rng.normal(0.0, 100.0, (60, 3)))
    sim.add_operation(ThermoWriter(tmp_path / f"{name}.csv", every=33))
    return sim


def test_many_steps_at_once_equal_steps_one_at_a_time(tmp_path, monkeypatch):
    kicks = []
    final_kick = fragdem.Simulation._final_kick
    monkeypatch.setattr(fragdem.Simulation, "_final_kick",
                        lambda self: (kicks.append(self.step), final_kick(self)))
    together = breaking_box(tmp_path, "together")
    together.run(900, progress=False)
    assert len(kicks) < 900   # some steps left their closing kick to the next one
    kicks.clear()
    apart = breaking_box(tmp_path, "apart")
    for _ in range(900):
        apart.run(1, progress=False)
    assert len(kicks) == 900
    assert len(together.breakage_events) > 5 and together.particles.count > 60
    assert together._fragmentation_stage.growing or together.particles.count > 80
    for name, values in together.particles.snapshot().items():
        assert np.array_equal(values, apart.particles.field(name)), name
    assert (tmp_path / "together.csv").read_text().splitlines()[1:] != []


def test_a_stage_sees_complete_steps():
    """A user stage runs after every step and must see the closing half kick done."""
    seen = []
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0.0, 0.0, -9.81))
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_particles([(0.0, 0.0, 1.0)], 1e-3, "glass")
    sim.stages.append(lambda s: seen.append(s.particles.velocities[0, 2]))
    sim.run(10, progress=False)
    # free fall: v = g t exactly at the end of every step (velocity Verlet)
    expected = [-9.81 * 1e-5 * (step + 1) for step in range(10)]
    np.testing.assert_allclose(seen, expected, rtol=1e-12)


def test_no_kick_is_left_pending_after_a_run():
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0.0, 0.0, -9.81), check_every=1000)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_particles([(0.0, 0.0, 1.0)], 1e-3, "glass")
    sim.run(50, progress=False)
    assert not sim._kick_pending
    assert sim.particles.velocities[0, 2] == pytest.approx(-9.81 * 50e-5, rel=1e-12)
