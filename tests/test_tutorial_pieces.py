"""The pieces the LIGGGHTS tutorials need: motions that start later, mesh transforms at load,
conveyor belts, the inserted/removed thermo columns, the time-step report of a case fed from
empty, and the command line's reports."""
from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner

import fragdem
from fragdem.cli import main
from fragdem.errors import ValidationError
from fragdem.insertion import BoxRegion
from fragdem.io.thermo import read_thermo
from fragdem.mesh import MeshWall, apply_transforms, belt_velocities
from fragdem.motion import ConstantVelocity, Rotation, Vibration, motion_from_spec, \
    rotation_matrix
from fragdem.outputs import ThermoWriter
from helpers import make_simulation
from test_mesh_walls import RADIUS, grid_plane


# -- motions in a time window ----------------------------------------------------------------
@pytest.mark.parametrize("motion, moved", [
    (ConstantVelocity((0.1, 0.0, -0.2), start_time=1.0, end_time=3.0),
     lambda t: np.array([0.1, 0.0, -0.2]) * t),
    (Vibration((1e-3, 0.0, 0.0), 5.0, phase=0.3, start_time=1.0, end_time=3.0),
     lambda t: np.array([1e-3, 0.0, 0.0]) * (math.sin(2 * math.pi * 5 * t + 0.3)
                                             - math.sin(0.3))),
])
def test_a_motion_starts_from_where_the_wall_is_then(motion, moved):
    point = np.array([[0.5, 0.2, 0.1]])
    for time in (0.0, 0.5, 1.0):
        np.testing.assert_array_equal(motion.positions(point, time), point)
        assert not np.any(motion.velocity_at(point, time - 1e-9 if time else time))
    for time in (1.25, 2.9):
        np.testing.assert_allclose(motion.positions(point, time), point + moved(time - 1.0),
                                   rtol=0, atol=1e-15)
        h = 1e-7
        derivative = (motion.positions(point, time + h) - motion.positions(point, time - h)) \
            / (2 * h)
        np.testing.assert_allclose(motion.velocity_at(point, time), derivative, rtol=1e-6,
                                   atol=1e-12)
    # after the end: it rests where the motion left it
    np.testing.assert_allclose(motion.positions(point, 7.0), point + moved(2.0), atol=1e-15)
    assert not np.any(motion.velocity_at(point, 3.0))


def test_a_rotation_that_starts_later_turns_by_omega_times_the_time_since():
    motion = Rotation((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 2.0, start_time=0.5)
    point = np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(motion.positions(point, 0.4), point)
    expected = rotation_matrix((0.0, 0.0, 1.0), 2.0 * 0.25) @ point[0]
    np.testing.assert_allclose(motion.positions(point, 0.75)[0], expected, atol=1e-15)


def test_motion_windows_in_specs_and_checks():
    motion = ConstantVelocity((1.0, 0.0, 0.0), start_time=0.5, end_time=2.0)
    spec = motion.to_spec()
    assert spec == {"type": "constant_velocity", "velocity": [1.0, 0.0, 0.0],
                    "start_time": 0.5, "end_time": 2.0}
    again = motion_from_spec(spec)
    assert (again.start_time, again.end_time) == (0.5, 2.0)
    # a motion without a window has the spec it always had
    assert ConstantVelocity((1.0, 0.0, 0.0)).to_spec() == {"type": "constant_velocity",
                                                           "velocity": [1.0, 0.0, 0.0]}
    with pytest.raises(ValidationError, match=r"motion.end_time = 0.5 is out of range: must "
                                              r"be > start_time = 0.5"):
        motion_from_spec({**spec, "end_time": 0.5})
    with pytest.raises(ValidationError, match="start_time = -1.0 is out of range"):
        motion_from_spec({**spec, "start_time": -1.0})


def test_a_mesh_wall_moved_later_in_a_run_does_not_jump():
    """A mesh that starts moving at t = 1 ms is where it was at 1 ms, and then moves by v (t -
    1 ms): a sphere resting above it is not hit by a jump."""
    vertices, triangles = grid_plane(8, 2e-3)
    sim = make_simulation(1e-5)
    mesh = sim.add_mesh_wall((vertices, triangles), "glass",
                             motion=ConstantVelocity((0.0, 0.0, 0.1), start_time=1e-3))
    sim.add_particles([[0.0, 0.0, 5e-3]], RADIUS, "glass")
    sim.run(100, progress=False)        # 1 ms: the mesh has not moved
    np.testing.assert_array_equal(mesh.vertices_at(sim.time), vertices)
    sim.run(10, progress=False)
    np.testing.assert_allclose(mesh.vertices_at(sim.time)[:, 2], 0.1 * 1e-4, atol=1e-15)


# -- mesh transforms ---------------------------------------------------------------------------
def test_transforms_apply_in_their_order():
    point = [[1.0, 0.0, 0.0]]
    turn = {"rotate": {"axis": [0.0, 0.0, 2.0], "angle_degrees": 90.0}}
    # move then rotate: (2, 0, 0) turned to (0, 2, 0); rotate then move: (0, 1, 0) + (1, 0, 0)
    np.testing.assert_allclose(apply_transforms(point, [{"move": [1.0, 0.0, 0.0]}, turn]),
                               [[0.0, 2.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(apply_transforms(point, [turn, {"move": [1.0, 0.0, 0.0]}]),
                               [[1.0, 1.0, 0.0]], atol=1e-15)
    # a scale after a move scales the move too (as LIGGGHTS: move -50 -250 0 scale 0.002)
    np.testing.assert_allclose(apply_transforms(point, [{"move": [-50.0, 0.0, 0.0]},
                                                        {"scale": 0.002}]),
                               [[-0.098, 0.0, 0.0]], rtol=1e-14)


@pytest.mark.parametrize("transforms, message", [
    ([{"spin": 1.0}], r"transforms\[0\].spin is not a transform"),
    ([{"move": [0.0, 0.0]}], r"transforms\[0\].move"),
    ([{"scale": -1.0}], r"transforms\[0\].scale"),
    ([{"rotate": {"axis": [0, 0, 0], "angle_degrees": 1.0}}], "must be a non-zero vector"),
    ([{"rotate": {"axis": [0, 0, 1]}}], "axis .* and angle_degrees"),
    ([{"move": [1, 2, 3], "scale": 2.0}], "exactly one key"),
])
def test_bad_transforms_are_refused(transforms, message):
    vertices, triangles = grid_plane(2)
    with pytest.raises(ValidationError, match=message):
        MeshWall(vertices, triangles, "glass", transforms=transforms)


def test_the_case_key_transforms_places_the_mesh(tmp_path):
    vertices, triangles = grid_plane(2, 1.0)
    stl = tmp_path / "plate.obj"
    stl.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in triangles))
    from fragdem.io.case import build_simulation, parse_case
    text = f"""
[simulation]
timestep = 1e-6
steps = 1
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
[[meshes]]
file = "{stl}"
material = "glass"
scale = 0.01
transforms = [{{move = [0.0, 0.0, 1.0]}}, {{rotate = {{axis = [1.0, 0.0, 0.0], angle_degrees = 90.0}}}}]
surface_velocity = [0.2, 0.0, 0.0]
[[particles]]
material = "glass"
positions = [[0.0, -0.5, 0.0]]
radius = 1e-3
"""
    sim, _ = build_simulation(parse_case(text), with_outputs=False)
    mesh = sim.mesh_walls.meshes[0]
    # z = 1 after the move, turned about x: y = -1
    np.testing.assert_allclose(mesh.vertices[:, 1], -1.0, atol=1e-12)
    np.testing.assert_allclose(mesh.surface_velocity, [0.2, 0.0, 0.0])
    with pytest.raises(ValidationError, match=r"meshes\[0\].transforms\[0\].spin is not"):
        parse_case(text.replace("{move =", "{spin ="))


# -- belts -------------------------------------------------------------------------------------
def test_belt_velocities_follow_each_triangle():
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
    velocity = belt_velocities([3.0, 0.0, 4.0], normals)
    # in each plane, with the magnitude 5 of the belt velocity (LIGGGHTS surface_vel)
    np.testing.assert_allclose(np.linalg.norm(velocity, axis=1), 5.0)
    np.testing.assert_allclose(np.einsum("ij,ij->i", velocity, normals), 0.0, atol=1e-14)
    np.testing.assert_allclose(velocity[0], [5.0, 0.0, 0.0])
    np.testing.assert_allclose(velocity[1], [0.0, 0.0, 5.0])
    np.testing.assert_allclose(belt_velocities([0.0, 0.0, 1.0], [[0.0, 0.0, 1.0]]), [[0, 0, 0]])


def test_a_sphere_on_a_belt_rolls_at_two_sevenths_of_the_belt_speed():
    """A sphere dropped onto a belt slides until its contact point moves with the belt, then
    rolls: v = 2/7 V (rigid body with I = 2/5 m R^2: m v = R^-1 I omega and v + omega R = V).
    The belt's geometry does not move."""
    belt_speed = 0.2
    vertices, triangles = grid_plane(8, 4e-3)
    sim = make_simulation(2e-6, restitution=0.3, friction=0.5, gravity=(0.0, 0.0, -9.81))
    mesh = sim.add_mesh_wall(MeshWall(vertices, triangles, "glass",
                                      surface_velocity=(belt_speed, 0.0, 0.0)))
    sim.add_particles([[0.0, 0.0, RADIUS * 0.9999]], RADIUS, "glass")
    sim.run(20000, progress=False)    # 40 ms: the sliding phase lasts 2/7 V / (mu g) = 12 ms
    velocity = sim.particles.velocities[0]
    assert velocity[0] == pytest.approx(2.0 / 7.0 * belt_speed, rel=2e-3)
    spin = sim.particles.angular_velocities[0]
    assert -spin[1] * RADIUS == pytest.approx(5.0 / 7.0 * belt_speed, rel=2e-3)
    np.testing.assert_array_equal(mesh.vertices_at(sim.time), mesh.vertices)


# -- thermo columns ----------------------------------------------------------------------------
def test_thermo_counts_what_came_in_and_what_left(tmp_path):
    sim = make_simulation(1e-5, gravity=(0.0, 0.0, -9.81))
    sim.set_domain((-0.05, -0.05, 0.0), (0.05, 0.05, 0.1))
    feed = fragdem.Feed(BoxRegion((-0.04, -0.04, 0.002), (0.04, 0.04, 0.01)),
                        {"kind": "monodisperse", "diameter": 2e-3}, "glass",
                        particle_rate=2e4, every=50, velocity=(0.0, 0.0, -2.0))
    sim.add_operation(feed)
    sim.add_operation(ThermoWriter(tmp_path / "thermo.csv", every=100))
    sim.run(1000, progress=False)
    table = read_thermo(tmp_path / "thermo.csv")
    assert table["inserted_count"][-1] == feed.inserted_count > 0
    assert table["inserted_mass"][-1] == pytest.approx(feed.inserted_mass, rel=1e-15)
    assert table["removed_count"][-1] == sim.lost_count > 0
    assert table["removed_mass"][-1] == pytest.approx(sim.lost_mass, rel=1e-15)
    assert table["inserted_count"][-1] - table["removed_count"][-1] == sim.particles.count
    assert np.all(np.diff(table["inserted_count"]) >= 0)


def test_the_time_step_report_of_a_case_fed_from_empty():
    sim = make_simulation(1e-6)
    sim.add_operation(fragdem.Feed(BoxRegion((0, 0, 0), (0.01, 0.01, 0.01)),
                                   {"kind": "uniform", "min_diameter": 1e-3,
                                    "max_diameter": 2e-3}, "glass", particle_rate=10.0,
                                   velocity=(0.0, 0.0, -3.0)))
    report = sim.timestep_report()
    reference = make_simulation(1e-6)
    reference.add_particles([[0, 0, 0]], 0.5e-3, "glass", velocities=[[0.0, 0.0, -3.0]])
    expected = reference.timestep_report()
    assert report.rayleigh_time == expected.rayleigh_time       # of the smallest fed size
    assert report.impact_speed == expected.impact_speed == 6.0
    with pytest.raises(ValidationError, match="needs particles, or feeds"):
        make_simulation(1e-6).timestep_report()


# -- the command line --------------------------------------------------------------------------
def test_run_counts_mesh_walls_and_info_prints_periodic_flags(tmp_path):
    vertices, triangles = grid_plane(2, 1.0)
    mesh = tmp_path / "floor.obj"
    mesh.write_text("".join(f"v {x} {y} {z - 0.01}\n" for x, y, z in vertices)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in triangles))
    case = tmp_path / "case.toml"
    case.write_text(f"""
[simulation]
timestep = 1e-6
steps = 2
[domain]
lower = [-1.0, -1.0, -1.0]
upper = [1.0, 1.0, 1.0]
periodic = [true, false, false]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
[[meshes]]
file = "{mesh.name}"
material = "glass"
[[particles]]
material = "glass"
positions = [[0.0, 0.0, 0.0]]
radius = 1e-3
[output]
vtk_every = 0
""")
    runner = CliRunner()
    ran = runner.invoke(main, ["run", str(case), "-o", str(tmp_path / "out")])
    assert ran.exit_code == 0, ran.output
    assert "walls: 0 planes, 1 mesh;" in ran.output
    info = runner.invoke(main, ["info", str(case)])
    assert "periodic [true, false, false]" in info.output


def test_case_files_and_python_together(tmp_path):
    """fragdem.load_case and fragdem.build_simulation are public."""
    from fragdem.cli import default_case_text
    path = tmp_path / "case.toml"
    path.write_text(default_case_text())
    case = fragdem.load_case(path)
    assert isinstance(case, fragdem.io.case.Case)
    assert fragdem.build_simulation is fragdem.io.case.build_simulation
    assert "load_case" in fragdem.__all__ and "load_case" in dir(fragdem)
    with pytest.raises(AttributeError, match="no attribute 'load_cases'"):
        fragdem.load_cases


def test_a_belt_is_kept_in_checkpoints():
    vertices, triangles = grid_plane(2)
    mesh = MeshWall(vertices, triangles, "glass", surface_velocity=(0.5, 0.0, 0.0))
    state = mesh.state_dict()
    np.testing.assert_array_equal(MeshWall.from_state_dict(state).surface_velocity,
                                  [0.5, 0.0, 0.0])
    del state["surface_velocity"]          # a state written before belts: no belt
    np.testing.assert_array_equal(MeshWall.from_state_dict(state).surface_velocity, 0.0)
