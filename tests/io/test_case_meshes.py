"""Case files with mesh walls ([[meshes]]), wall motions (motion tables) and [output]
wall_loads: a mesh case runs, and every bad input names its key path, the value and what is
allowed."""
import copy
import math
import tomllib

import numpy as np
import pytest

import fragdem
from fragdem.errors import ValidationError
from fragdem.io import case as case_module
from fragdem.io.case import build_simulation, load_case, parse_case, wall_lines
from fragdem.io.thermo import DEFAULT_COLUMNS, read_thermo
from fragdem.motion import MOTION_KEYS, RPM

DRUM_RADIUS = 0.014
DRUM_LENGTH = 0.0105


def write_drum(folder, name="drum.stl", scale=1.0, file_type=None):
    """A closed cylinder along y (40 sections, 160 triangles) written with trimesh."""
    import trimesh
    cylinder = trimesh.creation.cylinder(radius=DRUM_RADIUS / scale, height=DRUM_LENGTH / scale,
                                         sections=40)
    cylinder.vertices = cylinder.vertices[:, [0, 2, 1]]     # axis z -> y
    path = folder / name
    cylinder.export(path, file_type=file_type)
    return path


CASE_TOML = """
[simulation]
timestep = 1.5e-5
gravity = [0.0, 0.0, -9.81]
steps = 60

[[materials]]
name = "glass"
density = 2500
youngs_modulus = 1e7
poissons_ratio = 0.3

[[materials]]
name = "steel"
density = 7850
youngs_modulus = 1e7
poissons_ratio = 0.3

[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5

[[interactions]]
materials = ["glass", "steel"]
restitution = 0.5
friction = 0.5

[[interactions]]
materials = ["steel", "steel"]
restitution = 0.5
friction = 0.5

[[walls]]
type = "plane"
name = "plate"
point = [0.0, 0.0, -0.0125]
normal = [0.0, 0.0, 1.0]
material = "steel"
motion = {type = "vibration", amplitude = [0.0, 0.0, 1e-4], frequency = 20.0, phase = 0.3}

[[meshes]]
file = "drum.stl"
material = "steel"
motion = {type = "rotation", point = [0.0, 0.0, 0.0], axis = [0.0, 1.0, 0.0], rpm = 60.0}

[[particles]]
material = "glass"

[particles.insert]
count = 30
seed = 2
region = {type = "box", lower = [-0.008, -0.003, -0.011], upper = [0.008, 0.003, -0.002]}
distribution = {kind = "monodisperse", diameter = 2e-3}

[output]
vtk_every = 0
thermo_every = 20
checkpoint_every = 0
"""

CASE = tomllib.loads(CASE_TOML)


def document():
    return copy.deepcopy(CASE)


@pytest.fixture
def folder(tmp_path):
    write_drum(tmp_path)
    return tmp_path


def error_of(data, folder):
    """The ValidationError message of parsing + building ``data`` (which must fail)."""
    with pytest.raises(ValidationError) as caught:
        build_simulation(parse_case(data, base_dir=folder), with_outputs=False)
    return str(caught.value)


# -- valid cases -----------------------------------------------------------------------------------


def test_mesh_case_builds_runs_and_writes_wall_loads(folder):
    path = folder / "case.toml"
    path.write_text(CASE_TOML)
    case = load_case(path)
    out = folder / "out"
    sim, steps = build_simulation(case, output_dir=out)
    drum = sim.mesh_walls.meshes[0]
    assert (drum.name, drum.material, drum.triangle_count, drum.scale) == ("drum", "steel", 160,
                                                                         1.0)
    assert drum.source == str(folder / "drum.stl")
    assert isinstance(drum.motion, fragdem.Rotation)
    assert drum.motion.angular_velocity == 60.0 * RPM == pytest.approx(2.0 * math.pi)  # rad/s
    np.testing.assert_array_equal(drum.motion.axis, [0.0, 1.0, 0.0])
    plate = sim.walls.walls[0]
    assert isinstance(plate.motion, fragdem.Vibration) and plate.motion.phase == 0.3
    # mesh slots follow the plane columns in the particle arrays
    assert sim.particles.wall_count == 1 + drum.max_contacts
    sim.run(steps, progress=False)
    assert sim.step == 60 and sim.particles.count == 30
    inside = np.hypot(sim.particles.positions[:, 0], sim.particles.positions[:, 2])
    assert np.all(inside < DRUM_RADIUS)
    # wall_loads = "auto" (default): walls move, so the thermo table has the load columns
    table = read_thermo(out / "thermo.csv")
    loads = [f"{label}_{suffix}" for label in ("wall_plate", "mesh_drum")
             for suffix in ("fx", "fy", "fz", "tx", "ty", "tz", "power")]
    assert tuple(table) == DEFAULT_COLUMNS + tuple(loads)
    assert table["step"].tolist() == [0, 20, 40, 60]
    assert table["mesh_drum_fz"][-1] == pytest.approx(sim.wall_loads()[1].force[2], rel=1e-12)
    # the normalised copy (absolute mesh path) loads and builds again from any folder
    again = load_case(out / "case.toml")
    assert again.model.meshes[0].file == str(folder / "drum.stl")
    assert again.model.meshes[0].motion == case.model.meshes[0].motion
    assert again.model.output.wall_loads == "auto"
    rebuilt, _ = build_simulation(again, with_outputs=False)
    np.testing.assert_array_equal(rebuilt.mesh_walls.meshes[0].vertices, drum.vertices)


def test_wall_lines_list_meshes_with_triangles_and_motions(folder):
    sim, _ = build_simulation(parse_case(document(), base_dir=folder), with_outputs=False)
    lines = wall_lines(sim)
    assert lines[0] == "walls: 1 planes:"
    assert lines[1].startswith("  plate: point [0.0, 0.0, -0.0125]")
    assert "motion vibration: amplitude [0.0, 0.0, 0.0001], frequency 20.0, phase 0.3" in lines[1]
    assert lines[2] == "mesh walls: 1:"
    assert lines[3].startswith("  drum: 160 triangles, material steel")
    assert "motion rotation" in lines[3] and "(60 rpm)" in lines[3]


@pytest.mark.parametrize("file_type, suffix", [("stl_ascii", "stl"), ("obj", "obj")])
def test_ascii_stl_and_obj_with_scale_name_and_options(tmp_path, file_type, suffix):
    write_drum(tmp_path, f"drum_mm.{suffix}", scale=1e-3, file_type=file_type)   # in mm
    data = document()
    data["meshes"][0].update(file=f"drum_mm.{suffix}", scale=1e-3, name="mill", max_contacts=6,
                             merge_cosine=0.99,
                             motion={"type": "rotation", "point": [0.0, 0.0, 0.0],
                                     "axis": [0.0, 2.0, 0.0], "angular_velocity": -3.0})
    sim, _ = build_simulation(parse_case(data, base_dir=tmp_path), with_outputs=False)
    mesh = sim.mesh_walls.meshes[0]
    assert (mesh.name, mesh.max_contacts, mesh.merge_cosine, mesh.scale) == ("mill", 6, 0.99,
                                                                           1e-3)
    assert mesh.triangle_count == 160
    np.testing.assert_allclose(np.abs(mesh.vertices).max(axis=0),
                               [DRUM_RADIUS, DRUM_LENGTH / 2, DRUM_RADIUS], rtol=1e-6)
    assert mesh.motion.angular_velocity == -3.0
    np.testing.assert_array_equal(mesh.motion.axis, [0.0, 1.0, 0.0])   # normalised
    assert sim.particles.wall_count == 1 + 6


def test_constant_velocity_motions_and_a_vibrating_box(folder):
    data = document()
    data["walls"] = [{"type": "box", "lower": [-0.02, -0.02, -0.0125], "upper": [0.02, 0.02, 0.02],
                      "material": "steel",
                      "motion": {"type": "vibration", "amplitude": [1e-4, 0.0, 0.0],
                                 "frequency": 15.0}}]
    data["meshes"][0]["motion"] = {"type": "constant_velocity", "velocity": [0.0, 0.0, 1e-3]}
    sim, _ = build_simulation(parse_case(data, base_dir=folder), with_outputs=False)
    planes = sim.walls.walls
    assert len(planes) == 6
    assert all(isinstance(plane.motion, fragdem.Vibration) for plane in planes)
    assert all(plane.motion.phase == 0.0 for plane in planes)     # the default phase
    assert isinstance(sim.mesh_walls.meshes[0].motion, fragdem.ConstantVelocity)
    sim.run(20, progress=False)
    # every plane of the box follows the one motion
    shift = planes[0].motion.transform(sim.time)[1]
    for plane in planes:
        np.testing.assert_array_equal(plane.position_at(sim.time), plane.origin + shift)


@pytest.mark.parametrize("setting, expected", [
    (True, True), (False, False), ("auto", True)])
def test_output_wall_loads(folder, setting, expected):
    data = document()
    data["output"]["wall_loads"] = setting
    case = parse_case(data, base_dir=folder)
    sim, _ = build_simulation(case, output_dir=folder / "out")
    sim.run(20, progress=False)
    columns = tuple(read_thermo(folder / "out" / "thermo.csv"))
    assert ("mesh_drum_power" in columns) is expected
    assert columns[:len(DEFAULT_COLUMNS)] == DEFAULT_COLUMNS


def test_auto_wall_loads_without_moving_walls_or_meshes(folder):
    data = document()
    del data["meshes"], data["walls"][0]["motion"]
    sim, _ = build_simulation(parse_case(data, base_dir=folder), output_dir=folder / "auto")
    data["output"]["wall_loads"] = True
    forced, _ = build_simulation(parse_case(data, base_dir=folder), output_dir=folder / "on")
    for simulation in (sim, forced):
        simulation.run(1, progress=False)
    assert tuple(read_thermo(folder / "auto" / "thermo.csv")) == DEFAULT_COLUMNS
    assert "wall_plate_fz" in tuple(read_thermo(folder / "on" / "thermo.csv"))


def test_motion_tables_have_the_keys_of_fragdem_motion():
    tables = {"constant_velocity": case_module.ConstantVelocityMotion,
              "rotation": case_module.RotationMotion, "vibration": case_module.VibrationMotion}
    assert set(tables) == set(MOTION_KEYS)
    for kind, table in tables.items():
        assert tuple(table.model_fields) == MOTION_KEYS[kind]


# -- errors ----------------------------------------------------------------------------------------
ROTATION = {"type": "rotation", "point": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0],
            "angular_velocity": 1.0}


def edit(data, path, value):
    target = data
    for part in path[:-1]:
        target = target[part]
    if value is DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value


DELETE = object()


@pytest.mark.parametrize("path, value, expected", [
    # unknown motion type (with the closest type)
    (("meshes", 0, "motion", "type"), "rotate",
     "meshes[0].motion.type = 'rotate' is not allowed: choose one of ['constant_velocity', "
     "'rotation', 'vibration'] (did you mean 'rotation'?)"),
    (("walls", 0, "motion", "type"), "shake",
     "walls[0].motion.type = 'shake' is not allowed: choose one of"),
    (("meshes", 0, "motion", "type"), DELETE,
     "meshes[0].motion.type is required: choose one of ['constant_velocity', 'rotation', "
     "'vibration']"),
    (("meshes", 0, "motion"), 3,
     "meshes[0].motion = 3 must be a table with type = one of ['constant_velocity', 'rotation', "
     "'vibration']"),
    # a plane cannot rotate
    (("walls", 0, "motion"), ROTATION,
     "walls[0].motion.type = 'rotation' is not allowed for a plane wall (type = 'plane'): an "
     "infinite plane cannot rotate; choose one of ['constant_velocity', 'vibration']"),
    # rotation: exactly one of angular_velocity and rpm
    (("meshes", 0, "motion", "angular_velocity"), 2.0,
     "meshes[0].motion: give exactly one of angular_velocity [rad/s] or rpm [revolutions per "
     "minute]; got angular_velocity = 2.0 and rpm = 60.0"),
    (("meshes", 0, "motion", "rpm"), DELETE,
     "meshes[0].motion: give exactly one of angular_velocity [rad/s] or rpm [revolutions per "
     "minute]; got neither"),
    (("meshes", 0, "motion", "rpm"), "fast", "meshes[0].motion.rpm = 'fast' must be a number"),
    (("meshes", 0, "motion", "rpm"), True, "meshes[0].motion.rpm = true must be a number"),
    (("meshes", 0, "motion", "axis"), [0.0, 0.0, 0.0],
     "meshes[0].motion.axis = [0.0, 0.0, 0.0] must be a non-zero vector"),
    (("meshes", 0, "motion", "axis"), [0.0, 1.0],
     "meshes[0].motion.axis = [0.0, 1.0] has 2 items: must have exactly 3"),
    (("meshes", 0, "motion", "rpmm"), 1.0,
     "meshes[0].motion.rpmm is not a known key in meshes[0].motion: allowed keys are ['type', "
     "'point', 'axis', 'angular_velocity', 'rpm', 'start_time', 'end_time'] (did you mean 'rpm'?)"),
    (("walls", 0, "motion", "velocity"), [0.0, 0.0, 1.0],
     "walls[0].motion.velocity is not a known key in walls[0].motion: allowed keys are ['type', "
     "'amplitude', 'frequency', 'phase', 'start_time', 'end_time']"),
    (("walls", 0, "motion", "frequency"), 0.0,
     "walls[0].motion.frequency = 0.0 is out of range: must be > 0"),
    (("walls", 0, "motion", "phase"), 1e7,
     "walls[0].motion.phase = 10000000.0 is out of range: must be in [-1e+06, 1e+06]"),
    (("walls", 0, "motion", "amplitude"), DELETE,
     "walls[0].motion.amplitude is required (missing in walls[0].motion)"),
    (("walls", 0, "velocity"), [0.0, 0.0, 0.1],
     "walls[0].velocity = [0.0, 0.0, 0.1] and walls[0].motion are both given: give one of them"),
    # the mesh itself
    (("meshes", 0, "file"), "nope.stl", "meshes[0].file = 'nope.stl': mesh file "),
    (("meshes", 0, "file"), DELETE, "meshes[0].file is required (missing in meshes[0])"),
    (("meshes", 0, "scale"), -1e-3, "meshes[0].scale = -0.001 is out of range: must be > 0"),
    (("meshes", 0, "scale"), 0, "meshes[0].scale = 0 is out of range: must be > 0"),
    (("meshes", 0, "scale"), 1e306, "meshes[0].file = 'drum.stl': mesh wall 'drum': scale = "
                                    "1e+306 makes the vertices overflow: the scaled "
                                    "coordinates must be at most 1e+150 m"),
    (("meshes", 0, "max_contacts"), 0,
     "meshes[0].max_contacts = 0 is out of range: must be in [1, 32]"),
    (("meshes", 0, "merge_cosine"), 1.0,
     "meshes[0].merge_cosine = 1.0 is out of range: must be in (0, 1)"),
    (("meshes", 0, "material"), "steal",
     "meshes[0].material = 'steal' is not a defined material: defined materials are ['glass', "
     "'steel'] (did you mean 'steel'?)"),
    (("meshes", 0, "scael"), 2.0,
     "meshes[0].scael is not a known key in meshes[0]: allowed keys are ['file', 'material', "
     "'name', 'scale', 'max_contacts', 'merge_cosine', 'motion', 'transforms', "
     "'surface_velocity', 'contacts_from'] (did you mean 'scale'?)"),
    (("meshes",), {"file": "drum.stl"}, "meshes = {'file': 'drum.stl'} must be a list of tables"),
    # [output] wall_loads
    (("output", "wall_loads"), "yes", "output.wall_loads = 'yes' must be true, false or \"auto\""),
    (("output", "wall_loads"), 1, "output.wall_loads = 1 must be true, false or \"auto\""),
])
def test_bad_input_names_key_path_value_and_allowed(folder, path, value, expected):
    data = document()
    edit(data, path, value)
    message = error_of(data, folder)
    assert expected in message, message


def test_missing_file_names_the_key_and_the_resolved_path(folder):
    data = document()
    data["meshes"][0]["file"] = "parts/nope.stl"
    message = error_of(data, folder)
    assert message.startswith("meshes[0].file = 'parts/nope.stl': mesh file ")
    assert str(folder / "parts" / "nope.stl") in message and "does not exist" in message


def test_unreadable_mesh_file(folder):
    (folder / "broken.stl").write_bytes(b"solid x\n facet normal 0 0 1\n  outer loop\n")
    data = document()
    data["meshes"][0]["file"] = "broken.stl"
    message = error_of(data, folder)
    assert message.startswith("meshes[0].file = 'broken.stl': mesh file ")
    assert "could not be read" in message or "holds no triangles" in message


def test_mesh_material_needs_its_interactions(folder):
    data = document()
    data["interactions"] = [entry for entry in data["interactions"]
                            if entry["materials"] != ["glass", "steel"]]
    data["walls"][0]["material"] = "glass"
    assert "('glass', 'steel') is missing" in error_of(data, folder)


def test_particles_outside_the_mesh_are_refused(folder):
    data = document()
    # a sphere cut by the drum's mantle
    data["particles"] = [{"material": "glass", "positions": [[DRUM_RADIUS, 0.0, 0.0]],
                          "radius": 1e-3}]
    message = error_of(data, folder)
    assert "overlap mesh wall drum" in message


def test_rpm_is_converted_with_two_pi_over_sixty():
    motion = fragdem.motion.motion_from_spec({"type": "rotation", "point": [0, 0, 0],
                                              "axis": [0, 0, 1], "rpm": 30.0})
    assert motion.angular_velocity == 30.0 * RPM == math.pi


def test_fragdem_info_lists_the_mesh_walls(folder):
    from click.testing import CliRunner
    from fragdem.cli import main
    path = folder / "case.toml"
    path.write_text(CASE_TOML)
    result = CliRunner().invoke(main, ["info", str(path)])
    assert result.exit_code == 0, result.output
    assert "mesh walls: 1:" in result.output
    assert "drum: 160 triangles, material steel" in result.output
    assert "motion rotation" in result.output
