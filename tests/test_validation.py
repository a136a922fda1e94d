"""Bad input through the Python API fails at once with a message that names the parameter, the
value and the allowed range; particles leaving the domain are counted or stop the run."""
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import fragdem
from fragdem import ValidationError, validation
from helpers import make_simulation

RADIUS = 1e-3


@pytest.mark.parametrize("keyword, value, words", [
    ("density", 0.0, ["density", "0.0", "> 0"]),
    ("youngs_modulus", -1e7, ["youngs_modulus", "-1", "> 0"]),
    ("poissons_ratio", 0.5000001, ["poissons_ratio", "0.5000001", "(-1, 0.5]"]),
    ("poissons_ratio", -1.0, ["poissons_ratio", "(-1, 0.5]"]),
    ("youngs_modulus", float("nan"), ["youngs_modulus", "finite"]),
])
def test_material_properties(keyword, value, words):
    sim = fragdem.Simulation(timestep=1e-6)
    properties = dict(density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    properties[keyword] = value
    with pytest.raises(ValidationError) as error:
        sim.add_material("glass", **properties)
    for word in words:
        assert word in str(error.value)


@pytest.mark.parametrize("keyword, value, words", [
    ("breakage_e0_times_d", -1.0, ["breakage_e0_times_d", ">= 0"]),
    ("breakage_probability_param", -2.0, ["breakage_probability_param", ">= 0"]),
    ("breakage_size_param", 120.0, ["breakage_size_param", "[0, 100]"]),
    ("energy_dissipation_coeff", 0.0, ["energy_dissipation_coeff", "(0, 1]"]),
    ("energy_dissipation_coeff", 1.5, ["energy_dissipation_coeff", "(0, 1]"]),
])
def test_breakage_properties(keyword, value, words):
    sim = fragdem.Simulation(timestep=1e-6)
    breakage = dict(breakage_e0_times_d=1e-6, breakage_probability_param=1e3,
                    breakage_size_param=40.0)
    breakage[keyword] = value
    with pytest.raises(ValidationError) as error:
        sim.add_material("ore", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                         **breakage)
    for word in words:
        assert word in str(error.value)


def test_unknown_material_property_suggests_the_closest():
    sim = fragdem.Simulation(timestep=1e-6)
    with pytest.raises(ValidationError, match="did you mean 'breakage_size_param'"):
        sim.add_material("ore", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                         breakage_size_parm=40.0)


@pytest.mark.parametrize("restitution, friction, words", [
    (0.0, 0.5, ["restitution", "(0, 1]"]),
    (1.2, 0.5, ["restitution", "(0, 1]"]),
    (0.5, -0.1, ["friction", ">= 0"]),
])
def test_interaction_properties(restitution, friction, words):
    sim = make_simulation(1e-6)
    with pytest.raises(ValidationError) as error:
        sim.set_interaction("glass", "glass", restitution=restitution, friction=friction)
    for word in words:
        assert word in str(error.value)


@pytest.mark.parametrize("keyword, value, words", [
    ("growth_rate", 0.0, ["growth_rate", "(0, 1]"]), ("growth_rate", 1.5, ["growth_rate"]),
    ("fragmentation_interval", 0, ["fragmentation_interval", ">= 1"]),
    ("max_fragments", 1, ["max_fragments", ">= 2"]), ("fines", "dust", ["fines", "lump"]),
    ("fragment_size_classes", 0, ["fragment_size_classes", ">= 1"]),
    ("normal", "hertz/fragmentation", ["normal", "did you mean"]),
])
def test_contact_model_settings(keyword, value, words):
    with pytest.raises(ValidationError) as error:
        fragdem.ContactModel(**{keyword: value})
    for word in words:
        assert word in str(error.value)


def test_time_step_and_radius():
    for timestep in (0.0, -1e-6):
        with pytest.raises(ValidationError, match="timestep.*> 0"):
            fragdem.Simulation(timestep=timestep)
    sim = make_simulation(1e-6)
    with pytest.raises(ValidationError, match="radius.*> 0"):
        sim.add_particles([[0, 0, 0]], 0.0, "glass")


def test_unknown_material_and_missing_pair():
    sim = make_simulation(1e-6)
    with pytest.raises(ValidationError, match="did you mean 'glass'"):
        sim.add_particles([[0, 0, 0]], RADIUS, "glas")
    sim.add_material("steel", density=7800.0, youngs_modulus=2e11, poissons_ratio=0.3)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, -0.01), normal=(0, 0, 1), material="steel"))
    sim.add_particles([[0, 0, 0]], RADIUS, "glass")
    with pytest.raises(ValidationError, match="'glass'.*'steel'|'steel'.*'glass'"):
        sim.run(1)


def test_overlapping_initial_particles_are_reported_with_ids():
    sim = make_simulation(1e-6)
    sim.add_particles([[0, 0, 0], [1.5 * RADIUS, 0, 0], [0.1, 0, 0]], RADIUS, "glass")
    with pytest.raises(ValidationError, match=r"ids \[\(1, 2\)\]"):
        sim.run(1)


def test_particles_behind_a_wall_are_refused():
    sim = make_simulation(1e-6)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="glass"))
    sim.add_particles([[0, 0, 0.01], [0, 0.01, -0.01]], RADIUS, "glass")
    with pytest.raises(ValidationError, match=r"ids \[2\]"):
        sim.run(1)


def test_leaving_the_domain_is_counted_or_an_error():
    for on_leave in ("remove", "error"):
        sim = make_simulation(1e-6)
        sim.on_leave = on_leave
        sim.set_domain((0, 0, 0), (0.01, 0.01, 0.01))
        sim.add_particles([[0.005, 0.005, 0.005], [0.005, 0.005, 0.0095]], RADIUS, "glass",
                          velocities=[[0, 0, 0], [0, 0, 50.0]])
        mass = sim.particles.masses.sum()
        if on_leave == "error":
            with pytest.raises(fragdem.SimulationError, match=r"left the domain \(ids \[2\]\)"):
                sim.run(2000)
            continue
        sim.run(2000)
        assert sim.particles.count == 1 and sim.lost_count == 1
        assert sim.particles.masses.sum() + sim.lost_mass == pytest.approx(mass, rel=1e-15)
        assert np.all(np.isfinite(sim.particles.positions))


@pytest.mark.parametrize("name, bad, match", [
    ("on_leave", "bounce", "on_leave"),
    ("max_overlap_fraction", 0.0, "max_overlap_fraction = 0"),
    ("max_overlap_fraction", 1.5, "max_overlap_fraction = 1.5"),
    ("check_every", 0, "check_every = 0"),
    ("check_every", 2.5, "check_every"),
    ("sort_every", -1, "sort_every = -1"),
    ("rebalance_threshold", 0.99, r"rebalance_threshold = 0.99 is out of range: must be a "
                                  r"number >= 1"),
    ("rebalance_threshold", float("inf"), "rebalance_threshold = inf must be a finite number"),
    ("rebalance_threshold", "1.2", "rebalance_threshold = '1.2' is not a number"),
    ("timestep", 0.0, "timestep = 0"),
    ("skin", -1e-4, "skin"),
    ("gravity", (0.0, -9.81), "gravity"),
])
def test_settings_set_after_construction_are_checked(name, bad, match):
    """Set after the constructor (between runs), a setting gets the constructor's check: the
    invalid value is refused, naming it, and the old value is kept (check_every = 0 was a
    ZeroDivisionError inside the next run; max_overlap_fraction = 1.5 turned the guard off)."""
    sim = make_simulation(1e-6)
    sim.add_particles([[0, 0, 0]], RADIUS, "glass")
    sim.run(2)
    before = getattr(sim, name)
    with pytest.raises(ValidationError, match=match):
        setattr(sim, name, bad)
    assert np.array_equal(getattr(sim, name), before)
    sim.run(2)


def test_particles_behind_several_walls_are_all_named():
    """Explicit particles behind two walls of a box: the refusal names both walls and their
    particles, not only the first wall checked."""
    sim = fragdem.Simulation(timestep=1e-6)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_box((0.0, 0.0, 0.0), (0.01, 0.01, 0.02), "glass", open_top=True)
    sim.add_particles([[0.005, 0.005, -0.001], [0.005, 0.005, 0.005], [0.012, 0.005, 0.005]],
                      1e-3, "glass")
    with pytest.raises(fragdem.ValidationError) as error:
        sim.run(1, progress=False)
    message = str(error.value)
    assert message.startswith("2 particles behind a wall")
    assert "wall 'z_lower': ids [1]" in message and "wall 'x_upper': ids [3]" in message


def test_radius_message_shows_the_value_as_written():
    """A radius from a NumPy array is shown as the number, not as np.float64(-1.0)."""
    sim = make_simulation(1e-6)
    for radii in (-1.0, np.array([-1.0]), [np.float64(-1.0)]):
        with pytest.raises(ValidationError) as error:
            sim.add_particles(positions=[[0.0, 0.0, 0.0]], radii=radii, material="glass")
        assert str(error.value) == "radius = -1.0 (particle 0) is out of range: must be > 0"


@pytest.mark.parametrize("check, value, shown", [
    (lambda value: validation.positive("density", value), np.float64(-2.5), "density = -2.5 "),
    (lambda value: validation.non_negative("friction", value), np.float32(-0.5),
     "friction = -0.5 "),
    (lambda value: validation.in_range("restitution", value, 0.0, 1.0), np.float64(1.5),
     "restitution = 1.5 "),
    (lambda value: validation.integer_at_least("every", value, 1), np.int64(0), "every = 0 "),
    (lambda value: validation.vector3("gravity", value), np.array([0.0, np.nan, -9.81]),
     "gravity = [0.0, nan, -9.81] "),
    (lambda value: validation.vector3("velocity", value), (np.float64(1.0), 2),
     "velocity = (1.0, 2) "),
    (lambda value: fragdem.PlaneWall(point=(0, 0, 0), normal=value, material="glass"),
     np.zeros(3), "wall normal = [0.0, 0.0, 0.0] "),
])
def test_numpy_values_are_shown_as_numbers(check, value, shown):
    with pytest.raises(ValidationError) as error:
        check(value)
    message = str(error.value)
    assert message.startswith(shown)
    assert "np." not in message and "array(" not in message


@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers(-2**63, 2**63 - 1))
def test_as_written_shows_a_numpy_scalar_as_its_python_number(number):
    numpy_value = np.float64(number) if isinstance(number, float) else np.int64(number)
    assert validation.as_written(numpy_value) == repr(number)
    assert validation.as_written(np.array([numpy_value])) == f"[{number!r}]"
    assert validation.as_written("steel") == "'steel'"


def test_poissons_ratio_one_half_is_allowed_and_every_use_is_finite():
    """nu = 0.5 (an incompressible solid, as LIGGGHTS accepts it): the effective moduli
    Y* = 1 / (2 (1 - nu^2) / Y) = Y / 1.5 and G* = 1 / (2 x 2 (2 - nu) (1 + nu) / Y) = Y / 9
    (two spheres of one material), the Rayleigh time pi R sqrt(rho / G) / (0.1631 nu + 0.8766)
    with G = Y / 3, and a head-on impact stays finite."""
    import math
    from fragdem.materials import PAIR_SHEAR_EFFECTIVE, PAIR_YOUNGS_EFFECTIVE
    youngs, density = 1e6, 1000.0
    sim = fragdem.Simulation(timestep=1e-6)
    sim.add_material("glass", density=density, youngs_modulus=youngs, poissons_ratio=0.5)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    table = sim.pair_table()
    assert table[0, 0, PAIR_YOUNGS_EFFECTIVE] == pytest.approx(youngs / 1.5, rel=1e-14)
    assert table[0, 0, PAIR_SHEAR_EFFECTIVE] == pytest.approx(youngs / 9.0, rel=1e-14)
    sim.add_particles([[0.0, 0.0, 0.0], [2.1 * RADIUS, 0.0, 0.0]], RADIUS, "glass",
                      velocities=[[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    report = sim.timestep_report()
    assert report.rayleigh_time == pytest.approx(
        math.pi * RADIUS * math.sqrt(density / (youngs / 3.0)) / (0.1631 * 0.5 + 0.8766),
        rel=1e-14)
    sim.run(400)
    assert np.all(np.isfinite(sim.particles.velocities))
    assert sim.particles.velocities[0, 0] < 0.0 < sim.particles.velocities[1, 0]   # rebounded


@pytest.mark.parametrize("normal", ["hertz", "hooke"])
def test_the_time_step_report_gives_the_contact_time_that_an_impact_takes(normal):
    """Two spheres meet head-on at 1 m/s each (2 m/s apart, the report's impact speed: twice
    the largest particle speed) with restitution 0.99: the steps they touch match the report's
    contact time of its law (Hertz, or half a period of model hooke's linear spring at the
    characteristic velocity) to 2 %, and so does the largest overlap."""
    radius = 1e-3
    sim = fragdem.Simulation(timestep=2e-8)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e8, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.99, friction=0.0)
    sim.contact_model = fragdem.ContactModel(
        normal=normal, characteristic_velocity=0.5 if normal == "hooke" else None)
    sim.add_particles([[0.0, 0.0, 0.0], [2.0 * radius + 1e-9, 0.0, 0.0]], radius, "glass",
                      velocities=[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    report = sim.timestep_report()
    assert report.impact_speed == 2.0
    assert report.contact_law == ("Hertz" if normal == "hertz" else "linear spring (model hooke)")
    touching, deepest = 0, 0.0
    for _ in range(int(2 * report.contact_time / sim.timestep)):   # (about 900 in contact)
        sim.run(1, progress=False)
        gap = sim.particles.positions[1, 0] - sim.particles.positions[0, 0] - 2.0 * radius
        touching += gap < 0.0
        deepest = max(deepest, -gap)
    assert touching * sim.timestep == pytest.approx(report.contact_time, rel=0.02)
    assert deepest == pytest.approx(report.max_overlap_at_speed, rel=0.02)
