"""Output operations: the population PSD with a material filter."""
import numpy as np
import pytest

import fragdem
from fragdem.io.plots import read_psd_table
from fragdem.outputs import PSDWriter, population_mass_per_class


def mill_charge():
    sim = fragdem.Simulation(timestep=1e-6)
    sim.add_material("steel", density=7800.0, youngs_modulus=1e8, poissons_ratio=0.3)
    sim.add_material("ore", density=2700.0, youngs_modulus=1e7, poissons_ratio=0.25)
    for a, b in (("steel", "steel"), ("steel", "ore"), ("ore", "ore")):
        sim.set_interaction(a, b, restitution=0.5, friction=0.5)
    sim.add_particles([(0.0, 0.0, 0.0), (0.1, 0.0, 0.0)], 0.015, "steel")
    sim.add_particles([(0.0, 0.1, 0.0), (0.1, 0.1, 0.0), (0.2, 0.1, 0.0)], 0.004, "ore")
    return sim


def test_psd_of_one_material_leaves_the_others_out(tmp_path):
    sim = mill_charge()
    edges = np.array([0.0, 0.005, 0.01, 0.05])
    ore = sim.particles.material == sim.materials.index("ore")
    everything = population_mass_per_class(sim, edges)
    only_ore = population_mass_per_class(sim, edges, materials=["ore"])
    assert everything.sum() == pytest.approx(sim.particles.masses.sum(), rel=1e-14)
    assert only_ore.sum() == pytest.approx(sim.particles.masses[ore].sum(), rel=1e-14)
    assert only_ore[2] == 0.0 and everything[2] > 0.0     # the 30 mm balls
    writer = PSDWriter(tmp_path / "psd.csv", every=1, materials="ore")
    sim.add_operation(writer)
    sim.run(2, progress=False)
    times, written_edges, fractions = read_psd_table(tmp_path / "psd.csv")
    expected = population_mass_per_class(sim, written_edges, materials=["ore"])
    np.testing.assert_allclose(fractions[-1], expected / expected.sum(), rtol=1e-12)
    assert written_edges[-1] < 0.01        # classes sized for the ore, not for the balls


def test_psd_with_an_unknown_material_is_refused(tmp_path):
    sim = mill_charge()
    with pytest.raises(fragdem.ValidationError, match="'rock'.*not materials"):
        population_mass_per_class(sim, np.array([0.0, 1.0]), materials=["rock"])
    with pytest.raises(fragdem.ValidationError, match="not materials"):
        sim.add_operation(PSDWriter(tmp_path / "psd.csv", materials=["rock"]))
