"""Clump templates from closed triangle meshes (fragdem.clumps.from_mesh): the union of the
inscribed spheres lies inside the mesh and misses at most the stated fraction of its volume
(against the mesh's exact volume), for a cube and a sphere; from Python and a case file."""
import numpy as np
import pytest
import trimesh

import fragdem
from fragdem.clumps.from_mesh import template_from_mesh
from fragdem.io.case import build_simulation, parse_case

from test_clump_case import CASE

SIDE = 0.01
RADIUS = 0.005


@pytest.fixture(scope="module")
def cube():
    return template_from_mesh(trimesh.creation.box((SIDE, SIDE, SIDE)), volume_tolerance=0.15,
                              grid=20)


def test_a_cube_is_filled_to_the_stated_volume_error(cube):
    fit = cube.mesh_fit
    assert fit.mesh_volume == pytest.approx(SIDE ** 3, rel=1e-12)
    # the union lies inside the cube (its quadrature error aside) and misses at most 15 %
    assert -3.0 * cube.volume_error <= fit.volume_error <= 0.15
    assert fit.volume_error == pytest.approx(1.0 - cube.volume / SIDE ** 3, rel=1e-12)
    # every sphere inside the cube (in the cube's frame: the template's input frame)
    centres = cube.centres @ cube.input_rotation.T + cube.input_centre_of_mass
    assert np.all(np.abs(centres) + cube.radii[:, None] <= 0.5 * SIDE * (1 + 1e-9))
    # the mass properties of the union against the cube's own: the centre of mass within a
    # cell, the moments (1/6 m a^2 each) within about twice the volume error
    assert fit.centre_offset < fit.grid_spacing
    assert 0.0 < fit.inertia_error < 2.5 * 0.15
    assert cube.principal_inertia_per_density == pytest.approx(
        SIDE ** 5 / 6.0, rel=fit.inertia_error * 1.0001)


def test_a_sphere_is_filled_to_the_stated_volume_error():
    ball = trimesh.creation.icosphere(subdivisions=3, radius=RADIUS)
    template = template_from_mesh(ball, volume_tolerance=0.1, grid=20)
    fit = template.mesh_fit
    assert fit.mesh_volume == pytest.approx(ball.volume, rel=1e-12)
    assert 0.0 <= fit.volume_error <= 0.1
    centres = template.centres @ template.input_rotation.T + template.input_centre_of_mass
    assert np.all(np.linalg.norm(centres, axis=1) + template.radii <= RADIUS * (1 + 1e-9))
    assert fit.centre_offset < fit.grid_spacing


def test_meshes_that_cannot_be_filled_are_refused():
    open_box = trimesh.creation.box((SIDE, SIDE, SIDE))
    open_box.update_faces(np.arange(len(open_box.faces)) > 1)   # two triangles removed
    with pytest.raises(fragdem.ValidationError, match="not a closed triangle mesh"):
        template_from_mesh(open_box)
    with pytest.raises(fragdem.ValidationError, match=r"miss .* more than volume_tolerance "
                                                      r"= 0\.05 \(max_spheres = 3"):
        template_from_mesh(trimesh.creation.box((SIDE, SIDE, SIDE)), volume_tolerance=0.05,
                           grid=12, max_spheres=3)
    with pytest.raises(fragdem.ValidationError, match="volume_tolerance = 0.7"):
        template_from_mesh(trimesh.creation.box((SIDE, SIDE, SIDE)), volume_tolerance=0.7)
    with pytest.raises(fragdem.ValidationError, match="does not exist"):
        template_from_mesh("no_such_file.stl")


def test_a_case_file_takes_a_clump_shape_from_a_mesh_file(tmp_path, cube):
    # the cube in mm, read with mesh_scale = 1e-3: the same template
    trimesh.creation.box((10.0, 10.0, 10.0)).export(tmp_path / "cube.stl")
    text = CASE.replace("centres = [[-5e-4, 0.0, 0.0], [5e-4, 0.0, 0.0], [0.0, 6e-4, 0.0]]\n"
                        "radii = [1e-3, 1e-3, 8e-4]\n",
                        "mesh = \"cube.stl\"\nmesh_scale = 1e-3\nvolume_tolerance = 0.15\n"
                        "grid = 20\n")
    text = text.replace("positions = [[0.0, 0.0, 0.01], [0.004, 0.0, 0.01]]",
                        "positions = [[0.0, 0.0, 0.01], [0.02, 0.0, 0.01]]")
    (tmp_path / "case.toml").write_text(text)
    sim, _ = build_simulation(parse_case(tmp_path / "case.toml"))
    template = sim.clumps.templates[0]
    assert template.sphere_count == cube.sphere_count
    assert np.allclose(np.sort(template.radii), np.sort(cube.radii), rtol=1e-9)
    assert template.mesh_fit.volume_error <= 0.15
    with pytest.raises(fragdem.ValidationError, match="either centres and radii or mesh"):
        build_simulation(parse_case(CASE.replace("radii = [1e-3, 1e-3, 8e-4]\n",
                                                 "radii = [1e-3, 1e-3, 8e-4]\nmesh = "
                                                 "\"cube.stl\"\n")))
