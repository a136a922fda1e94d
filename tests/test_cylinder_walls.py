"""Cylinder walls (fragdem.CylinderWall, LIGGGHTS primitive x/y/zcylinder): closed-form checks
of the contact geometry and the turning surface, one-sided cylinders, wall loads, checkpoints,
case files and refused input. The step-for-step agreement with LIGGGHTS is in
tests/contact/test_liggghts_reference.py (the cylinder_* cases)."""
import math

import fragdem
import numpy as np
import pytest
from fragdem.errors import ValidationError
from fragdem.io.case import build_simulation, parse_case
from fragdem.io.checkpoint import load_checkpoint, save_checkpoint
from helpers import DENSITY, POISSON, YOUNGS, effective_youngs, sphere_mass

RADIUS = 1e-3
DRUM = 0.01
GRAVITY = 9.81


def drum_simulation(side="both", angular_velocity=0.0, friction=0.5, belt_speed=None):
    """A glass sphere at the bottom of a glass drum (axis z through (0.002, 0, 0), gravity -y);
    with ``belt_speed``, a plane floor at the drum's bottom sliding along +x instead."""
    sim = fragdem.Simulation(timestep=1e-6, gravity=(0.0, -GRAVITY, 0.0))
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.set_interaction("glass", "glass", restitution=0.3, friction=friction)
    if belt_speed is not None:
        drum = sim.add_wall(fragdem.PlaneWall(point=(0.0, -DRUM, 0.0), normal=(0.0, 1.0, 0.0),
                                              material="glass",
                                              velocity=(belt_speed, 0.0, 0.0)))
    else:
        drum = sim.add_cylinder_wall((0.002, 0.0, 0.0), "z", DRUM, "glass", side=side,
                                     angular_velocity=angular_velocity, name="drum")
    sim.add_particles([[0.002, -(DRUM - RADIUS), 0.0]], RADIUS, "glass")
    return sim, drum


def test_a_sphere_resting_inside_has_the_hertz_static_overlap():
    """m g = 4/3 E* sqrt(R) delta^(3/2) (Hertz; a wall contact has R* = R, E* of the pair)."""
    sim, _ = drum_simulation()
    sim.run(40000, progress=False)
    static = (sphere_mass(RADIUS) * GRAVITY
              / (4.0 / 3.0 * effective_youngs() * math.sqrt(RADIUS))) ** (2.0 / 3.0)
    position = sim.particles.positions[0]
    overlap = RADIUS - (DRUM - math.hypot(position[0] - 0.002, position[1]))
    assert overlap == pytest.approx(static, rel=1e-6)
    assert abs(position[0] - 0.002) < 1e-12 and position[2] == 0.0   # at the very bottom


def test_a_sphere_outside_rests_on_the_top_of_the_cylinder():
    """Touched from both sides (as LIGGGHTS): a sphere set on the cylinder from above rests on
    its outer surface with the same static overlap."""
    sim, _ = drum_simulation()
    sim.particles.positions[0] = (0.002, DRUM + RADIUS, 0.0)
    sim.run(40000, progress=False)
    static = (sphere_mass(RADIUS) * GRAVITY
              / (4.0 / 3.0 * effective_youngs() * math.sqrt(RADIUS))) ** (2.0 / 3.0)
    assert DRUM + RADIUS - sim.particles.positions[0, 1] == pytest.approx(static, rel=1e-6)


@pytest.mark.parametrize("side, centre_height", [("inside", -(DRUM - RADIUS)),
                                                  ("outside", DRUM + RADIUS)])
def test_a_one_sided_cylinder_holds_a_sphere_on_its_side(side, centre_height):
    sim, _ = drum_simulation(side=side)
    sim.particles.positions[0] = (0.002, centre_height, 0.0)
    sim.run(20000, progress=False)
    assert abs(sim.particles.positions[0, 1] - centre_height) < 1e-5


def test_a_sphere_behind_a_one_sided_cylinder_is_refused():
    for side, height in (("inside", -(DRUM + 2 * RADIUS)), ("outside", -(DRUM - RADIUS))):
        sim, _ = drum_simulation(side=side)
        sim.particles.positions[0] = (0.002, height, 0.0)
        with pytest.raises(ValidationError, match="behind a wall .*'drum'"):
            sim.run(1, progress=False)


def test_a_turning_drum_drives_a_sphere_as_a_belt_at_the_speed_of_its_surface():
    """The wall velocity of a contact is that of the drum's surface at the contact point,
    omega R_drum: a sphere pressed into the bottom of a drum turning at omega gets, step for
    step while it has not moved, the force and torque of the same sphere pressed as deep
    into a plane floor sliding at omega R_drum (the same normal, overlap and relative
    velocity at the contact)."""
    omega, depth = 2.0, 2e-6   # rad/s, m
    drum_sim, _ = drum_simulation(angular_velocity=omega)
    drum_sim.particles.positions[0] = (0.002, -(DRUM - RADIUS + depth), 0.0)
    belt_sim, _ = drum_simulation(belt_speed=omega * DRUM)
    belt_sim.particles.positions[0] = (0.002, -(DRUM - RADIUS + depth), 0.0)
    for sim in (drum_sim, belt_sim):
        sim.run(1, progress=False)
    # (1e-6: after one drift the drum's normal has turned by 1e-8; the wall velocity of the
    # surface at the centre's radius, LIGGGHTS' choice, would be 10 % slower here)
    np.testing.assert_allclose(drum_sim.particles.forces, belt_sim.particles.forces,
                               rtol=1e-6)
    np.testing.assert_allclose(drum_sim.particles.torques, belt_sim.particles.torques,
                               rtol=1e-6)
    assert drum_sim.particles.forces[0, 0] > 0.0   # dragged along +x by the turning surface


def test_the_loads_of_a_turning_drum_balance_the_sphere():
    """The load on the drum is minus the contact force on the sphere, its torque is about the
    axis point, and its thermo columns are written (its surface moves)."""
    sim, drum = drum_simulation(angular_velocity=2.0, friction=0.8)
    sim.run(20000, progress=False)
    load = sim.wall_loads()[0]
    assert load.kind == "cylinder" and load.contacts == 1
    contact_force = sim.particles.forces[0] - sphere_mass(RADIUS) * np.array(sim.gravity)
    np.testing.assert_allclose(load.force, -contact_force, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(load.point, drum.origin)
    np.testing.assert_allclose(load.angular_velocity, [0.0, 0.0, 2.0])
    assert load.power == pytest.approx(-load.torque[2] * 2.0)
    assert sim.thermo()["wall_drum_tz"] == pytest.approx(load.torque[2])


def test_a_checkpoint_of_a_drum_continues_bit_for_bit(tmp_path):
    sim, _ = drum_simulation(angular_velocity=3.0)
    sim.run(3000, progress=False)
    path = save_checkpoint(sim, tmp_path / "drum.h5")
    resumed = load_checkpoint(path)
    wall = resumed.walls.walls[0]
    assert isinstance(wall, fragdem.CylinderWall)
    assert (wall.radius, wall.side, wall.angular_velocity, wall.name) == (DRUM, "both", 3.0,
                                                                         "drum")
    sim.run(3000, progress=False)
    resumed.run(3000, progress=False)
    assert np.array_equal(sim.particles.positions, resumed.particles.positions)
    assert np.array_equal(sim.particles.angular_velocities,
                          resumed.particles.angular_velocities)


def test_a_state_with_planes_only_has_no_cylinder_columns():
    sim = fragdem.Simulation(timestep=1e-6)
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="glass"))
    assert "kind" not in sim.walls.state_dict()
    sim.add_cylinder_wall((0, 0, 0), "x", 0.1, "glass")
    assert sim.walls.state_dict()["kind"] == ["plane", "cylinder"]


CASE = """
[simulation]
timestep = 1e-6
steps = 10
gravity = [0.0, -9.81, 0.0]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.3
friction = 0.5
[[walls]]
type = "cylinder"
material = "glass"
axis = "z"
radius = 0.01
point = [0.002, 0.0, 0.0]
{extra}
[[particles]]
material = "glass"
positions = [[0.002, -0.009, 0.0]]
radius = 1e-3
"""


def test_a_case_file_cylinder_is_the_python_one():
    sim, _ = build_simulation(parse_case(CASE.format(
        extra='side = "inside"\nangular_velocity = 1.5\nname = "mill"')))
    wall = sim.walls.walls[0]
    assert isinstance(wall, fragdem.CylinderWall)
    assert (tuple(wall.point), wall.axis, wall.radius, wall.side, wall.angular_velocity,
            wall.axial_velocity, wall.name) == ((0.002, 0.0, 0.0), "z", 0.01, "inside", 1.5,
                                                0.0, "mill")


@pytest.mark.parametrize("extra, message", [
    ('axis_name = "z"', "axis_name"),
    ('normal = [0.0, 0.0, 1.0]', "normal"),
    ('side = "around"', "side"),
])
def test_bad_case_file_cylinders_are_refused(extra, message):
    with pytest.raises(ValidationError, match=message):
        build_simulation(parse_case(CASE.format(extra=extra)))


def test_bad_case_file_radius_and_axis_are_refused():
    text = CASE.format(extra="")
    with pytest.raises(ValidationError, match="radius"):
        build_simulation(parse_case(text.replace("radius = 0.01", "radius = -0.01")))
    with pytest.raises(ValidationError, match="axis"):
        build_simulation(parse_case(text.replace('axis = "z"', 'axis = "w"')))


@pytest.mark.parametrize("options, message", [
    ({"radius": 0.0}, r"radius = 0.0 is out of range: must be > 0"),
    ({"axis": "w"}, r"axis = 'w' must be 'x', 'y', 'z'"),
    ({"axis": (0, 0, 0)}, r"axis = \(0, 0, 0\) must be"),
    ({"side": "top"}, r"side"),
    ({"angular_velocity": math.nan}, r"angular_velocity = nan must be a finite number"),
])
def test_bad_python_cylinders_are_refused(options, message):
    arguments = {"point": (0, 0, 0), "axis": "z", "radius": 0.01, "material": "glass",
                 **options}
    with pytest.raises(ValidationError, match=message):
        fragdem.CylinderWall(**arguments)


def test_an_edited_radius_is_used_and_a_bad_edit_refused():
    sim, drum = drum_simulation()
    sim.run(2000, progress=False)
    drum.radius = 0.02     # the sphere falls freely now
    with pytest.raises(ValidationError, match="radius"):
        drum.radius = -1.0
    assert drum.radius == 0.02
    speed_before = sim.particles.velocities[0, 1]
    sim.run(1000, progress=False)
    # (free fall, but for the first half kick of the run, made with the last contact force)
    assert sim.particles.velocities[0, 1] == pytest.approx(speed_before - GRAVITY * 1e-3,
                                                            abs=1e-5)
