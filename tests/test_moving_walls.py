"""Prescribed wall motion (constant velocity, rotation, vibration) and the loads on walls."""
import math

import numpy as np
import pytest

import fragdem
from fragdem.io.thermo import DEFAULT_COLUMNS, read_thermo
from fragdem.motion import ConstantVelocity, Rotation, Vibration, rotation_matrix
from fragdem.outputs import ThermoWriter
from helpers import make_simulation
from test_mesh_walls import RADIUS, box_mesh, grid_plane

GRAVITY = np.array([0.0, 0.0, -9.81])


# -- motions ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("motion", [
    ConstantVelocity((0.1, -0.2, 0.3)),
    Rotation((0.01, 0.02, -0.01), (1.0, 1.0, 0.5), 7.0),
    Vibration((1e-3, 0.0, 2e-3), 30.0, phase=0.4),
])
def test_motion_velocity_is_the_time_derivative_of_the_positions(motion):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(10, 3)) * 0.05
    for time in (0.0, 0.013, 0.4):
        h = 1e-6
        derivative = (motion.positions(points, time + h)
                      - motion.positions(points, time - h)) / (2 * h)
        current = motion.positions(points, time)
        np.testing.assert_allclose(motion.velocity_at(current, time), derivative, rtol=1e-6,
                                   atol=1e-9)
    # positions come from the initial points and the time only (restart-safe, rigid)
    later = motion.positions(points, 0.4)
    distances = np.linalg.norm(points[:, None] - points[None], axis=2)
    np.testing.assert_allclose(np.linalg.norm(later[:, None] - later[None], axis=2), distances,
                               atol=1e-15)


COMPILED_MOTIONS = [
    ConstantVelocity((0.1, -0.2, 0.3)),
    ConstantVelocity((0.0, 0.0, -0.7), start_time=0.01, end_time=0.3),
    Rotation((0.01, 0.02, -0.01), (1.0, 1.0, 0.5), 7.0),
    Rotation((0.0, 0.5, 0.0), (0.0, 0.0, 1.0), -3.0, start_time=0.02),
    Vibration((1e-3, 0.0, 2e-3), 30.0, phase=0.4),
    Vibration((0.0, 2e-4, 0.0), 55.0, phase=-math.pi / 2, start_time=0.005, end_time=0.25),
]


def bits(array):
    return np.ascontiguousarray(array, dtype=np.float64).view(np.int64)


@pytest.mark.parametrize("motion", COMPILED_MOTIONS)
def test_the_compiled_motions_give_the_bits_of_the_methods(motion):
    """fragdem.motion's kernels (the walls' placement in the time loop) against the motions'
    own methods: the same bits at times before, inside and after a time window."""
    from fragdem.motion import motion_row, motion_transform, motion_velocity
    row = motion_row(motion)
    rotation, translation = np.empty((3, 3)), np.empty(3)
    linear, omega, point = np.empty(3), np.empty(3), np.empty(3)
    for time in (0.0, 1e-9, 0.004, 0.01, 0.0137, 0.02, 0.2, 0.3, 0.31, 4.0, -0.5):
        motion_transform(row, time, rotation, translation)
        expected_rotation, expected_translation = motion.transform(time)
        assert np.array_equal(bits(rotation), bits(expected_rotation)), time
        assert np.array_equal(bits(translation), bits(expected_translation)), time
        motion_velocity(row, time, linear, omega, point)
        for value, expected in zip((linear, omega, point), motion.velocity_field(time)):
            assert np.array_equal(bits(value), bits(expected)), time


def test_a_mesh_is_placed_by_the_compiled_motions_as_by_the_motions_methods():
    """The world arrays of moving meshes (compiled) against Motion.positions and the normals
    turned by the motion's rotation, mesh by mesh; a motion of another class is placed by its
    own methods."""
    from fragdem.mesh import MeshWallSet
    from fragdem.motion import rotate_rows
    vertices, triangles = grid_plane(3, size=0.3)
    meshes = MeshWallSet()
    for motion in (COMPILED_MOTIONS[2], None, COMPILED_MOTIONS[5], COMPILED_MOTIONS[3]):
        meshes.add(fragdem.mesh.MeshWall(vertices + 0.1, triangles, "glass", motion=motion))
    arrays = meshes._static_arrays(lambda name: 0)
    assert arrays["motion_rows"] is not None
    for time in (0.0, 0.03, 0.2, 1.7):
        world, normals, rotation, translation, linear, omega, point, _ = \
            meshes._moving_arrays(arrays, time)
        for m, mesh in enumerate(meshes.meshes):
            rows = slice(arrays["vertex_start"][m], arrays["vertex_start"][m + 1])
            faces = slice(arrays["triangle_start"][m], arrays["triangle_start"][m + 1])
            assert np.array_equal(bits(world[rows]), bits(mesh.vertices_at(time)))
            turn, shift = mesh.transform(time)
            expected = rotate_rows(mesh.normals, turn) if mesh.motion is not None \
                and mesh.motion.rotates else mesh.normals
            assert np.array_equal(bits(normals[faces]), bits(expected))
            assert np.array_equal(bits(rotation[m]), bits(turn))
            assert np.array_equal(bits(translation[m]), bits(shift))
            for value, field in zip((linear[m], omega[m], point[m]), mesh.velocity_field(time)):
                assert np.array_equal(bits(value), bits(field))

    class Turning(Rotation):
        """A motion of another class (not compiled)."""
    meshes.meshes[1].motion = Turning((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 2.0)
    arrays = meshes._static_arrays(lambda name: 0)
    assert arrays["motion_rows"] is None
    world = meshes._moving_arrays(arrays, 0.4)[0]
    rows = slice(arrays["vertex_start"][1], arrays["vertex_start"][2])
    assert np.array_equal(bits(world[rows]), bits(meshes.meshes[1].vertices_at(0.4)))


def test_rotated_positions_are_those_of_a_matrix_product_to_rounding():
    """Motion.positions sums x R^T in a fixed order (machine-independent): to rounding the
    matrix product."""
    rng = np.random.default_rng(4)
    points = rng.normal(size=(200, 3))
    for angle in (1e-7, 0.3, 2.0, 100.0):
        turn = rotation_matrix((0.6, 0.0, 0.8), angle)
        np.testing.assert_allclose(fragdem.motion.rotate_rows(points, turn),
                                   np.einsum("ij,kj->ik", points, turn), rtol=0, atol=1e-15)


def test_rotation_is_exact_and_about_the_axis():
    motion = Rotation((1.0, 2.0, 0.0), (0.0, 0.0, 2.0), math.pi / 2)
    np.testing.assert_allclose(motion.positions([(2.0, 2.0, 5.0)], 1.0), [(1.0, 3.0, 5.0)],
                               atol=1e-15)
    np.testing.assert_allclose(motion.velocity_at([(2.0, 2.0, 5.0)], 0.0),
                               [(0.0, math.pi / 2, 0.0)], atol=1e-15)
    np.testing.assert_allclose(rotation_matrix((0, 0, 1), 0.3) @ rotation_matrix((0, 0, 1), -0.3),
                               np.eye(3), atol=1e-15)
    vertices, triangles = grid_plane(2, size=1.0)
    wall = fragdem.mesh.MeshWall(vertices, triangles, "glass", motion=motion)
    np.testing.assert_allclose(wall.vertices_at(3.0), motion.positions(vertices, 3.0))
    np.testing.assert_array_equal(wall.vertices_at(0.0), vertices)


def test_motion_validation():
    with pytest.raises(fragdem.ValidationError, match="cannot rotate"):
        fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass",
                          motion=Rotation((0, 0, 0), (0, 0, 1), 1.0))
    with pytest.raises(fragdem.ValidationError, match="both given"):
        fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass", velocity=(0, 0, 1),
                          motion=ConstantVelocity((0, 0, 1)))
    with pytest.raises(fragdem.ValidationError, match="must be a fragdem.motion"):
        fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass", motion="spin")
    with pytest.raises(fragdem.ValidationError, match="non-zero"):
        Rotation((0, 0, 0), (0, 0, 0), 1.0)
    with pytest.raises(fragdem.ValidationError, match="frequency"):
        Vibration((0, 0, 1e-3), 0.0)
    with pytest.raises(fragdem.ValidationError, match="angular_velocity"):
        Rotation((0, 0, 0), (0, 0, 1), "fast")


# -- translation -----------------------------------------------------------------------------------
def single_sphere(wall_kind, motion, position, velocity, steps, gravity=(0, 0, 0), friction=0.5,
                  restitution=0.5, timestep=5e-6, record=None):
    sim = make_simulation(timestep, restitution=restitution, friction=friction, gravity=gravity)
    if wall_kind == "plane":
        sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass", motion=motion))
    else:
        sim.add_mesh_wall(grid_plane(12, 1e-3), "glass", motion=motion)
    sim.add_particles([position], RADIUS, "glass", velocities=[velocity])
    if record is not None:
        sim.stages.append(record)
    sim.run(steps, progress=False)
    return sim


@pytest.mark.parametrize("kind", ["plane", "mesh"])
def test_moving_wall_collision_is_galilean_invariant(kind):
    """A wall moving at v onto a sphere at rest = the sphere moving at -v onto the wall at rest
    (oblique, with friction): the final velocity is v plus the rebound velocity."""
    v = np.array([0.0, 0.0, 0.4])
    sphere_v = np.array([0.3, -0.1, 0.0])
    start = (0.0, 0.0, 1.0 * RADIUS + 0.4 * 40.37 * 5e-6)   # onset not on a step (no tie)
    moving = single_sphere(kind, ConstantVelocity(v), start, sphere_v, 300)
    static = single_sphere(kind, None, start, sphere_v - v, 300)
    np.testing.assert_allclose(moving.particles.velocities[0],
                               static.particles.velocities[0] + v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moving.particles.angular_velocities[0],
                               static.particles.angular_velocities[0], rtol=1e-9, atol=1e-9)
    assert static.particles.velocities[0, 2] > 0.1       # it bounced
    # the wall pushed: momentum the wall gave = impulse of its load over time
    assert moving.particles.velocities[0, 2] > v[2]


@pytest.mark.parametrize("kind", ["plane", "mesh"])
def test_constant_velocity_wall_pushes_a_sphere_up(kind):
    """An elevator: a sphere resting on a floor that rises at 0.05 m/s moves with it, and the
    floor carries its weight."""
    v = 0.05
    sim = single_sphere(kind, ConstantVelocity((0, 0, v)), (0, 0, 0.9994 * RADIUS), (0, 0, v),
                        6000, gravity=GRAVITY, restitution=0.3)
    particle = sim.particles
    np.testing.assert_allclose(particle.velocities[0], (0, 0, v), atol=2e-4 * v)
    weight = particle.masses[0] * 9.81
    load = sim.wall_loads()[0]
    np.testing.assert_allclose(load.force, (0, 0, -weight), rtol=1e-3, atol=1e-9 * weight)
    np.testing.assert_allclose(load.power, weight * v, rtol=1e-3)   # lifting power m g v
    assert particle.positions[0, 2] > RADIUS + 0.9 * v * sim.time


@pytest.mark.parametrize("kind", ["plane", "mesh"])
def test_conveyor_belt_spins_a_sphere_up_to_two_sevenths(kind):
    """A sphere put on a belt moving at V along itself: friction spins it up until it rolls;
    angular momentum about the contact line gives v = 2/7 V. The wall velocity enters the
    contact's relative velocity."""
    V = 0.2
    sim = single_sphere(kind, ConstantVelocity((V, 0, 0)), (0, 0, 0.9994 * RADIUS), (0, 0, 0),
                        6000, gravity=GRAVITY, friction=0.5)
    velocity = sim.particles.velocities[0]
    omega = sim.particles.angular_velocities[0]
    np.testing.assert_allclose(velocity[0], 2.0 / 7.0 * V, rtol=2e-3)
    # rolling without slipping on the belt: v + omega x (-R n) = V
    np.testing.assert_allclose(velocity[0] - omega[1] * RADIUS, V, rtol=2e-3)


def test_moving_mesh_belt_equals_moving_plane_belt():
    V = 0.2
    results = []
    for kind in ("plane", "mesh"):
        sim = single_sphere(kind, ConstantVelocity((V, 0, 0)), (0.2e-3, 0.1e-3, 0.9994 * RADIUS),
                            (0, 0.05, 0), 2000, gravity=GRAVITY, friction=0.3)
        p = sim.particles
        results.append(np.concatenate([p.positions[0] / RADIUS, p.velocities[0] / V,
                                       p.angular_velocities[0] * RADIUS / V]))
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-9)


# -- vibration -------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["plane", "mesh"])
def test_sphere_on_a_vibrating_plate_moves_with_it(kind):
    """Plate vibrating vertically at 50 Hz, 0.05 mm (peak acceleration 0.5 g): the sphere stays
    in contact and moves with the plate."""
    amplitude, frequency = 5e-5, 50.0
    motion = Vibration((0, 0, amplitude), frequency, phase=-math.pi / 2)   # starts at rest
    overlap_static = 5.8e-7
    start = (0.0, 0.0, RADIUS - overlap_static)
    peak = amplitude * 2 * math.pi * frequency
    samples = []

    def record(s):
        plate_v = motion.velocity_field(s.time)[0][2]
        plate_z = motion.transform(s.time)[1][2]
        samples.append((s.time, s.particles.velocities[0, 2], plate_v,
                        s.particles.positions[0, 2] - plate_z, s.particles.wall_overlap[0].max()))

    single_sphere(kind, motion, start, (0, 0, 0), 6000, gravity=GRAVITY, record=record)
    samples = np.array(samples)
    assert np.all(samples[:, 4] > 0.0)                 # never lifts off
    settled = samples[1000:]                            # after the start-up transient
    np.testing.assert_allclose(settled[:, 1], settled[:, 2], atol=0.03 * peak)
    assert np.ptp(settled[:, 3]) < 1e-3 * RADIUS       # rides at a fixed height above the plate
    assert np.ptp(samples[:, 1]) > 1.9 * peak          # and really moved up and down


def test_vibrating_mesh_equals_vibrating_plane():
    """Inside a step the positions are at t + dt, so a moving wall must be evaluated at t + dt:
    a plane and a triangulated plane with the same vibration give the same trajectory (a plane
    evaluated at t would lag by one step, an O(dt) error in the overlap)."""
    motion = Vibration((0, 0, 5e-5), 120.0, phase=0.3)
    results = []
    for kind in ("plane", "mesh"):
        sim = single_sphere(kind, motion, (0.2e-3, 0.1e-3, 0.9994 * RADIUS), (0.01, 0, 0), 3000,
                            gravity=GRAVITY, friction=0.3)
        p = sim.particles
        results.append(np.concatenate([p.positions[0] / RADIUS, p.velocities[0],
                                       p.angular_velocities[0] * RADIUS]))
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-9)


# -- loads -----------------------------------------------------------------------------------------
def settled_bed(kind, steps=3000):
    """Nine spheres on the floor of a snug square cup and four in the pockets above them."""
    sim = make_simulation(1e-5, restitution=0.2, friction=0.5, gravity=GRAVITY)
    half = 3.0003e-3
    if kind == "plane":
        sim.add_box((-half, -half, 0), (half, half, 0.02), "glass", open_top=True)
    else:
        sim.add_mesh_wall(box_mesh((-half, -half, 0), (half, half, 0.02), divisions=3), "glass",
                          name="cup")
    spacing = 2.0001e-3
    bottom = [(x, y, 0.9999 * RADIUS) for x in (-spacing, 0, spacing)
              for y in (-spacing, 0, spacing)]
    top = [(x, y, RADIUS * (1 + 1.0001 * math.sqrt(2))) for x in (-spacing / 2, spacing / 2)
           for y in (-spacing / 2, spacing / 2)]
    sim.add_particles(bottom + top, RADIUS, "glass")
    sim.run(steps, progress=False)
    return sim


@pytest.mark.parametrize("kind", ["plane", "mesh"])
def test_wall_loads_of_a_resting_bed_equal_its_weight(kind):
    sim = settled_bed(kind)
    weight = sim.particles.masses.sum() * GRAVITY
    loads = sim.wall_loads()
    total = np.sum([load.force for load in loads], axis=0)
    np.testing.assert_allclose(total, weight, rtol=0, atol=1e-6 * np.linalg.norm(weight))
    assert sum(load.contacts for load in loads) >= 9
    if kind == "plane":
        floor = loads[[load.name for load in loads].index("z_lower")]
        assert floor.force[2] < 0.9 * weight[2]        # the floor carries most of it
    # static planes: loads evaluated on the first request, then tracked at every step; the
    # load is exactly minus the wall forces on the particles (the pair forces cancel)
    sim.run(10, progress=False)
    total = np.sum([load.force for load in sim.wall_loads()], axis=0)
    contact = sim.particles.forces - sim.particles.masses[:, None] * GRAVITY
    np.testing.assert_allclose(total, -contact.sum(axis=0), rtol=0,
                               atol=1e-13 * np.linalg.norm(weight))
    assert sim.walls.loads_tracked or kind == "mesh"


def test_thermo_columns_for_wall_loads(tmp_path):
    # static planes: the thermo row keeps its default columns
    static = make_simulation(1e-5, gravity=GRAVITY)
    static.add_box((-3e-3, -3e-3, 0), (3e-3, 3e-3, 0.02), "glass", open_top=True)
    static.add_particles([(0, 0, RADIUS)], RADIUS, "glass")
    static.run(10, progress=False)
    assert set(static.thermo()) == set(DEFAULT_COLUMNS)
    # a moving wall adds <wall>_fx ... _power columns; ThermoWriter(wall_loads=True) writes them
    sim = make_simulation(1e-5, gravity=GRAVITY)
    sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass", name="plate",
                                   motion=Vibration((0, 0, 1e-5), 20.0)))
    sim.add_mesh_wall(box_mesh((-3e-3, -3e-3, 0), (3e-3, 3e-3, 0.02)), "glass", name="cup")
    sim.add_particles([(0, 0, 1.001 * RADIUS)], RADIUS, "glass")
    writer = sim.add_operation(ThermoWriter(tmp_path / "thermo.csv", every=50, wall_loads=True))
    sim.run(200, progress=False)
    row = sim.thermo()
    names = [f"wall_plate_{s}" for s in ("fx", "fy", "fz", "tx", "ty", "tz", "power")] + \
        [f"mesh_cup_{s}" for s in ("fx", "fy", "fz", "tx", "ty", "tz", "power")]
    assert all(name in row for name in names)
    table = read_thermo(tmp_path / "thermo.csv")
    columns = tuple(table)
    assert columns[:len(DEFAULT_COLUMNS)] == DEFAULT_COLUMNS
    assert columns[len(DEFAULT_COLUMNS):] == tuple(names)
    assert len(table["step"]) == 5
    assert writer.table is not None
    plate = sim.wall_loads()[0]
    assert table["wall_plate_fz"][-1] == pytest.approx(plate.force[2], rel=1e-12)


# -- rotating drum ---------------------------------------------------------------------------------
def drum_mesh(radius, length, sections=40):
    """Closed cylinder along y through the origin (side triangles and end-cap fans)."""
    import trimesh
    cylinder = trimesh.creation.cylinder(radius=radius, height=length, sections=sections)
    vertices = cylinder.vertices[:, [0, 2, 1]]          # axis z -> y
    return vertices, cylinder.faces


def test_rotating_drum_power_equals_torque_times_omega_and_is_positive():
    drum_radius, length, omega = 0.014, 0.0105, 12.0
    sim = make_simulation(1.5e-5, restitution=0.5, friction=0.5, gravity=GRAVITY)
    drum = sim.add_mesh_wall(drum_mesh(drum_radius, length), "glass", name="drum",
                             motion=Rotation((0, 0, 0), (0, 1, 0), omega))
    spacing = 2.15 * RADIUS
    grid = np.array([(x, y, z)
                     for x in np.arange(-drum_radius + 1.2e-3, drum_radius - 1.1e-3, spacing)
                     for y in np.arange(-length / 2 + 1.1e-3, length / 2 - 1.09e-3, spacing)
                     for z in np.arange(-drum_radius + 1.2e-3, 0.0, spacing)])
    inside = np.hypot(grid[:, 0], grid[:, 2]) < drum_radius * math.cos(math.pi / 40) - 1.2 * RADIUS
    sim.add_particles(grid[inside], RADIUS, "glass")
    count = sim.particles.count
    assert 150 <= count <= 400
    powers = []

    def record(s):
        if s.step % 20 == 0:
            powers.append(s.wall_loads()[0].power)

    sim.stages.append(record)
    sim.run(7000, progress=False)
    load = sim.wall_loads()[0]
    omega_vector = np.array([0.0, omega, 0.0])
    np.testing.assert_allclose(load.power, -np.dot(load.torque, omega_vector), rtol=1e-12)
    # independently: sum over contacts of (force on the particle) . (wall velocity there)
    columns = sim.mesh_walls.columns(0)
    force_on_particles = -sim.particles.wall_force[:, columns].reshape(-1, 3)
    points = sim.particles.wall_contact_point[:, columns].reshape(-1, 3)
    wall_velocity = np.cross(omega_vector, points)
    np.testing.assert_allclose(load.power, np.sum(force_on_particles * wall_velocity),
                               rtol=1e-9)
    assert load.contacts > 15
    # the drum lifts the bed: on average it does work on the particles
    late = np.array(powers[len(powers) // 2:])
    assert late.mean() > 0.0
    # everyone is still inside the drum
    positions = sim.particles.positions
    assert sim.particles.count == count
    assert np.all(np.hypot(positions[:, 0], positions[:, 2]) < drum_radius)
    assert np.all(np.abs(positions[:, 1]) < 0.5 * length)
    # the bed was dragged along the rotation (mean x of the bed moves to +x for omega_y > 0
    # at the bottom the wall moves toward -x ... either way it left the symmetric position)
    assert abs(positions[:, 0].mean()) > 2e-4
    # the mesh the kernels saw is the initial one turned by omega t about the axis
    turned = drum.vertices @ rotation_matrix((0, 1, 0), omega * sim.time).T
    np.testing.assert_allclose(drum.vertices_at(sim.time), turned, rtol=0, atol=1e-15)
    assert sim.mesh_walls.force_time == sim.time
