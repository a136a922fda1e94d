"""Walls edited after they were added: the simulation uses the edited geometry, material and
motion from its next force evaluation (static walls' kernel arrays are cached per run), and an
invalid edit is refused with the wall left as it was."""
import copy
import math
import pickle

import fragdem
import numpy as np
import pytest
from fragdem.errors import ValidationError
from fragdem.mesh import MeshWall
from helpers import DENSITY, POISSON, YOUNGS, sphere_mass
from test_mesh_walls import grid_plane

RADIUS = 1e-3
GRAVITY = 9.81
TIMESTEP = 1e-6
HARD = 1e9   # Young's modulus of the second wall material [Pa]


def resting_sphere(mesh=False):
    """A sphere that settles on a floor at z = 0 (a plane wall, or a triangle mesh), with a
    second, stiffer material for the floor to be switched to."""
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, -GRAVITY))
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.add_material("steel", density=7800.0, youngs_modulus=HARD, poissons_ratio=POISSON)
    for other in ("glass", "steel"):
        sim.set_interaction("glass", other, restitution=0.3, friction=0.5)
    sim.set_interaction("steel", "steel", restitution=0.3, friction=0.5)
    if mesh:
        vertices, triangles = grid_plane(cells=4, size=1e-3)
        floor = sim.add_mesh_wall(MeshWall(vertices, triangles, "glass"))
    else:
        floor = sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1),
                                               material="glass"))
    sim.add_particles([[0.0, 0.0, RADIUS]], RADIUS, "glass")
    sim.run(20000, progress=False)
    return sim, floor


def static_overlap(wall_youngs):
    """Hertz contact of a sphere on a wall at rest (LIGGGHTS fix wall/gran: R* = R, m* = m):
    m g = 4/3 E* sqrt(R) delta^(3/2), 1/E* = (1 - nu^2)/E_sphere + (1 - nu^2)/E_wall."""
    effective = 1.0 / ((1.0 - POISSON ** 2) / YOUNGS + (1.0 - POISSON ** 2) / wall_youngs)
    force = sphere_mass(RADIUS) * GRAVITY
    return (3.0 * force / (4.0 * effective * math.sqrt(RADIUS))) ** (2.0 / 3.0)


def overlap_with_floor(sim):
    return RADIUS - sim.particles.positions[0, 2]


@pytest.mark.parametrize("mesh", [False, True])
def test_an_edited_floor_material_gives_its_static_overlap(mesh):
    sim, floor = resting_sphere(mesh)
    assert overlap_with_floor(sim) == pytest.approx(static_overlap(YOUNGS), rel=1e-3)
    floor.material = "steel"
    sim.run(20000, progress=False)
    assert overlap_with_floor(sim) == pytest.approx(static_overlap(HARD), rel=1e-3)
    assert static_overlap(HARD) < 0.7 * static_overlap(YOUNGS)   # E* about twice as large


def test_a_lowered_plane_lets_the_sphere_fall_freely():
    """Velocity Verlet under a constant force is exact: after the floor drops away the sphere's
    speed grows by g dt per step, to round-off, less half a step: the first half kick of the
    run uses the forces of the last step, when the floor still carried the sphere."""
    sim, floor = resting_sphere()
    floor.point = (0.0, 0.0, -0.01)
    speed = sim.particles.velocities[0, 2]
    sim.run(1000, progress=False)
    assert sim.contact_count() == 0
    assert sim.particles.velocities[0, 2] == pytest.approx(speed - 999.5 * GRAVITY * TIMESTEP,
                                                           rel=1e-9, abs=1e-12)


def test_a_plane_moved_by_a_stage_is_used_from_the_next_step():
    sim, floor = resting_sphere()

    class Drop(fragdem.Operation):
        every = 1

        def __call__(self, simulation):
            if simulation.step == 20100:
                floor.point = (0.0, 0.0, -0.01)

    sim.add_operation(Drop())
    sim.run(99, progress=False)
    assert sim.contact_count() == 1
    sim.run(2, progress=False)   # the floor drops after step 20,100
    assert sim.contact_count() == 0


def test_a_mesh_given_a_motion_moves():
    sim, floor = resting_sphere(mesh=True)
    floor.motion = fragdem.motion.ConstantVelocity((0.0, 0.0, -1.0))   # away, at 1 m/s
    sim.run(500, progress=False)
    assert sim.contact_count() == 0
    assert sim.particles.velocities[0, 2] < -0.4 * GRAVITY * 500 * TIMESTEP


def test_invalid_edits_are_refused_and_the_wall_keeps_its_values():
    sim, floor = resting_sphere()
    with pytest.raises(ValidationError, match=r"wall normal = \(0, 0, 0\) must be a non-zero"):
        floor.normal = (0, 0, 0)
    with pytest.raises(ValidationError, match="wall point"):
        floor.point = (0.0, math.nan, 0.0)
    assert floor.normal == (0, 0, 1) and np.array_equal(floor.origin, np.zeros(3))
    sim.run(100, progress=False)
    assert sim.contact_count() == 1
    assert overlap_with_floor(sim) == pytest.approx(static_overlap(YOUNGS), rel=1e-3)
    _, mesh = resting_sphere(mesh=True)
    with pytest.raises(ValidationError, match="max_contacts = 4 cannot be changed"):
        mesh.max_contacts = 8
    with pytest.raises(ValidationError, match="merge_cosine"):
        mesh.merge_cosine = 1.5
    assert mesh.max_contacts == 4 and mesh.merge_cosine < 1.0


def test_copies_of_a_held_wall_belong_to_no_simulation():
    sim, floor = resting_sphere()
    for duplicate in (copy.deepcopy(floor), pickle.loads(pickle.dumps(floor))):
        duplicate.point = (0.0, 0.0, -0.01)   # moves the copy only
        sim.run(10, progress=False)
        assert sim.contact_count() == 1
        assert np.array_equal(floor.origin, np.zeros(3))
