"""Outputs with clumps: VTK frames show the clumps' spheres with their clump id and
orientation; the population PSD counts a clump once, with its mass, at its equivalent
diameter."""
import meshio
import numpy as np
import pytest

from fragdem.clumps import ClumpTemplate
from fragdem.outputs import VTKWriter, default_psd_edges, population_mass_per_class

from helpers import DENSITY
from test_clump_simulation import RADIUS, simulation


def clumps_and_a_sphere():
    sim = simulation(1e-6, gravity=(0.0, 0.0, 0.0), floor=False)
    template = ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0], [0, 1.5e-3, 0]],
                             radii=[RADIUS, RADIUS, 0.5 * RADIUS])
    turn = [np.cos(0.3), 0.0, 0.0, np.sin(0.3)]
    sim.add_clumps(template=template, positions=[[0, 0, 0], [0, 0, 5e-3]],
                   orientations=[[1, 0, 0, 0], turn], material="glass")
    sim.add_particles([[0.0, 0.0, -5e-3]], 0.7 * RADIUS, "glass")
    return sim, template


def test_a_vtk_frame_gives_each_sphere_its_clump_id_and_orientation(tmp_path):
    sim, _ = clumps_and_a_sphere()
    sim.add_operation(VTKWriter(tmp_path, every=1))
    sim.run(1)
    frame = meshio.read(sorted(tmp_path.glob("particles_*.vtu"))[-1])
    ids = frame.point_data["clump_id"]
    assert ids.tolist() == [1, 1, 1, 2, 2, 2, -1]
    orientation = frame.point_data["orientation"]
    assert np.array_equal(orientation[3], sim.clumps.orientations[1])
    assert np.array_equal(orientation[6], [1.0, 0.0, 0.0, 0.0])
    assert np.allclose(frame.points[:3], sim.particles.positions[:3], rtol=0, atol=1e-15)


def test_the_population_psd_counts_a_clump_once_at_its_equivalent_diameter():
    sim, template = clumps_and_a_sphere()
    edges = default_psd_edges(sim, classes=20)
    assert edges[-1] >= template.equivalent_diameter
    masses = population_mass_per_class(sim, edges)
    sphere = sim.particles.masses[sim.particles.clump < 0][0]
    assert masses.sum() == pytest.approx(2.0 * template.mass(DENSITY) + sphere, rel=1e-12)
    top = np.searchsorted(edges, template.equivalent_diameter, side="right") - 1
    assert masses[top] == pytest.approx(2.0 * template.mass(DENSITY), rel=1e-12)


def test_psd_rows_say_fragmentation_is_off_from_the_first_clump_of_a_feed(tmp_path):
    """psd.csv's last column fragmentation_off (fragdem.clumps.tables): there from the start
    when a clump feed is attached, 0 in the rows written before its first clump came, 1 from
    that clump on; a run without clumps or a clump feed has no such column."""
    import csv

    from fragdem.outputs import PSDWriter

    from test_clump_feed import fed_box
    edges = np.geomspace(1e-3, 1e-2, 6)
    sim = fed_box(start_time=100 * 2e-6)   # (its first packet after step 100, before its row)
    sim.add_particles([[0.005, 0.005, RADIUS]], RADIUS, "glass")
    sim.add_operation(PSDWriter(tmp_path / "psd.csv", every=50, edges=edges))
    sim.run(200, progress=False)
    with open(tmp_path / "psd.csv", newline="") as handle:
        lines = list(csv.reader(handle))
    assert lines[0][-1] == "fragmentation_off"
    rows = [dict(zip(lines[0], line)) for line in lines[1:]]
    assert [(row["step"], row["fragmentation_off"]) for row in rows] == [
        ("0", "0"), ("50", "0"), ("100", "1"), ("150", "1"), ("200", "1")]
    plain = simulation(2e-6)
    plain.add_particles([[0.0, 0.0, RADIUS]], RADIUS, "glass")
    plain.add_operation(PSDWriter(tmp_path / "plain.csv", every=50, edges=edges))
    plain.run(50, progress=False)
    with open(tmp_path / "plain.csv", newline="") as handle:
        assert "fragmentation_off" not in next(csv.reader(handle))
