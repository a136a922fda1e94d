"""The contact sub-models against closed forms and conservation laws (their agreement with
LIGGGHTS 3.8 step for step is tests/contact/test_liggghts_reference.py).

- hooke: a linear spring-dashpot, so restitution and contact time do not depend on the impact
  speed and follow from k_n and gamma_n in closed form;
- hooke/hysteresis: the restitution of its loading and unloading stiffnesses (Walton & Braun),
  and an adhesive pair at rest where its unloading force vanishes;
- sjkr, sjkr2: the overlap at which cohesion and the Hertz force balance;
- cdt, epsd, epsd2: a sphere rolling on a floor slows down at 5/7 mu_r g;
- every combination: the forces and torques of an isolated pair sum to zero (linear and
  angular momentum);
- cohesion with hertz/fragmentation/bruchmueller: the impact energy is the work of the normal
  model's force alone.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import fragdem

DENSITY = 2500.0
YOUNGS = 1e7
POISSON = 0.3
RADIUS = 1e-3
GRAVITY = 9.81
YOUNGS_EFFECTIVE_PAIR = YOUNGS / (2.0 * (1.0 - POISSON ** 2))   # 1/Y* = 2 (1 - nu^2) / Y
MASS = DENSITY * 4.0 / 3.0 * math.pi * RADIUS ** 3


def simulation(timestep, restitution=0.5, friction=0.5, gravity=(0.0, 0.0, 0.0), floor=False,
               interaction=None, **model):
    sim = fragdem.Simulation(timestep=timestep, gravity=gravity)
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.set_interaction("glass", "glass", restitution=restitution, friction=friction,
                        **(interaction or {}))
    sim.contact_model = fragdem.ContactModel(**model)
    if floor:
        sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="glass"))
    return sim


# -- hooke -------------------------------------------------------------------------------------
def hooke_closed_form(restitution, characteristic_velocity):
    """k_n, gamma_n (LIGGGHTS documentation of model hooke), and the contact time and
    restitution of a linear spring-dashpot with them (a damped half oscillation)."""
    effective_mass, effective_radius = 0.5 * MASS, 0.5 * RADIUS
    stiffness = (16.0 / 15.0 * math.sqrt(effective_radius) * YOUNGS_EFFECTIVE_PAIR
                 * (15.0 * effective_mass * characteristic_velocity ** 2
                    / (16.0 * math.sqrt(effective_radius) * YOUNGS_EFFECTIVE_PAIR)) ** 0.2)
    log_e = math.log(restitution)
    damping = math.sqrt(4.0 * effective_mass * stiffness / (1.0 + (math.pi / log_e) ** 2))
    ratio = damping / (2.0 * math.sqrt(effective_mass * stiffness))
    frequency = math.sqrt(stiffness / effective_mass) * math.sqrt(1.0 - ratio ** 2)
    return math.pi / frequency, math.exp(-ratio * math.pi / math.sqrt(1.0 - ratio ** 2))


@pytest.mark.parametrize("speed", [0.1, 1.0, 4.0])
def test_hooke_restitution_and_contact_time_do_not_depend_on_speed(speed):
    contact_time, restitution = hooke_closed_form(0.5, characteristic_velocity=1.0)
    timestep = contact_time / 2000.0
    sim = simulation(timestep, restitution=0.5, normal="hooke", characteristic_velocity=1.0)
    gap = 0.5 * speed * 20 * timestep   # they touch after about 10 steps
    sim.add_particles([[-RADIUS - gap, 0, 0], [RADIUS + gap, 0, 0]], RADIUS, "glass",
                      velocities=[[0.5 * speed, 0, 0], [-0.5 * speed, 0, 0]])
    touching_steps = 0
    for _ in range(2200):
        sim.run(1, progress=False)
        touching_steps += sim.contact_count()
    assert sim.contact_count() == 0
    separation_speed = sim.particles.velocities[1, 0] - sim.particles.velocities[0, 0]
    assert separation_speed / speed == pytest.approx(restitution, rel=2e-3)
    assert restitution == pytest.approx(0.5, rel=1e-12)   # the formula gives e itself
    assert touching_steps * timestep == pytest.approx(contact_time, rel=2e-3)


# -- hooke/hysteresis --------------------------------------------------------------------------
def hysteresis_restitution(speed, max_ratio, plasticity_depth):
    """(restitution, largest overlap) of an undamped (e = 1) head-on pair of model
    hooke/hysteresis without adhesion, in closed form (Walton & Braun 1986): it loads along k1
    to delta_max = v sqrt(m*/k1) and unloads along k2(delta_max), so e = sqrt(k1 / k2).
    Beyond delta*_max it loads and unloads elastically along k2^ around
    delta_0* = (1 - k1/k2^) delta*_max: the energy lost is the triangle
    1/2 k1 delta*^2 (1 - k1/k2^), so e^2 = 1 - k1 delta*^2 (1 - k1/k2^) / (m* v^2)."""
    effective_mass, effective_radius = 0.5 * MASS, 0.5 * RADIUS
    loading = (16.0 / 15.0 * math.sqrt(effective_radius) * YOUNGS_EFFECTIVE_PAIR
               * (15.0 * effective_mass / (16.0 * math.sqrt(effective_radius)
                                           * YOUNGS_EFFECTIVE_PAIR)) ** 0.2)   # V = 1 m/s
    largest = max_ratio * loading
    plastic_limit = largest / (largest - loading) * plasticity_depth * 2.0 * effective_radius
    kinetic = 0.5 * effective_mass * speed ** 2
    max_overlap = speed * math.sqrt(effective_mass / loading)
    if max_overlap < plastic_limit:
        unloading = loading + (largest - loading) * max_overlap / plastic_limit
        return math.sqrt(loading / unloading), max_overlap
    plastic_overlap = (1.0 - loading / largest) * plastic_limit
    max_overlap = plastic_overlap + math.sqrt(
        (2.0 * kinetic - loading * plastic_limit ** 2) / largest
        + (plastic_limit - plastic_overlap) ** 2)
    lost = 0.5 * loading * plastic_limit ** 2 * (1.0 - loading / largest)
    return math.sqrt(1.0 - lost / kinetic), max_overlap


@pytest.mark.parametrize("speed, max_ratio, plasticity_depth", [
    (0.1, 3.0, 0.05), (0.5, 2.0, 0.05), (1.0, 5.0, 0.05), (1.0, 3.0, 0.03)])
def test_hysteresis_restitution_is_that_of_the_loading_and_unloading_stiffnesses(
        speed, max_ratio, plasticity_depth):
    expected, max_overlap = hysteresis_restitution(speed, max_ratio, plasticity_depth)
    assert 0.3 < expected < 0.95
    timestep = 2e-7   # (k1 does not depend on the speed: the contact lasts about 1000 steps)
    sim = simulation(timestep, restitution=1.0, friction=0.0, normal="hooke/hysteresis",
                     characteristic_velocity=1.0,
                     interaction=dict(max_elastic_stiffness_ratio=max_ratio,
                                      adhesion_stiffness_ratio=0.0,
                                      plasticity_depth=plasticity_depth))
    gap = 0.5 * speed * 10 * timestep
    sim.add_particles([[-RADIUS - gap, 0, 0], [RADIUS + gap, 0, 0]], RADIUS, "glass",
                      velocities=[[0.5 * speed, 0, 0], [-0.5 * speed, 0, 0]])
    largest = 0.0
    while sim.step < 20 or sim.contact_count():
        sim.run(20, progress=False)
        largest = max(largest, float(sim.pair_history.contact_history.max(initial=0.0)))
        assert sim.step < 10 ** 5
    separation_speed = sim.particles.velocities[1, 0] - sim.particles.velocities[0, 0]
    assert separation_speed / speed == pytest.approx(expected, rel=2e-3)
    # the history column is the largest overlap
    assert largest == pytest.approx(max_overlap, rel=2e-3)


def hysteresis_plastic_limit(max_ratio, plasticity_depth):
    """delta*_max = k2^ / (k2^ - k1) phi_f 2 R* of a pair of the test spheres."""
    return max_ratio / (max_ratio - 1.0) * plasticity_depth * RADIUS


def test_an_adhesive_hysteresis_pair_sticks_at_rest_on_its_unloading_line():
    """A slow, damped glass pair with adhesion comes to rest touching: at rest the force
    k2 (delta - delta_0) is zero, so the overlap is delta_0 = (1 - k1/k2) delta_max of the
    largest overlap the contact keeps (lowered on the adhesive branch)."""
    sim = simulation(1e-7, restitution=0.2, friction=0.3, normal="hooke/hysteresis",
                     characteristic_velocity=1.0,
                     interaction=dict(max_elastic_stiffness_ratio=4.0,
                                      adhesion_stiffness_ratio=1.5, plasticity_depth=0.02))
    sim.add_particles([[-RADIUS - 1e-7, 0, 0], [RADIUS + 1e-7, 0, 0]], RADIUS, "glass",
                      velocities=[[0.05, 0, 0], [-0.05, 0, 0]])
    sim.run(40000, progress=False)
    assert sim.contact_count() == 1
    assert np.abs(sim.particles.velocities).max() < 1e-6
    overlap = 2.0 * RADIUS - (sim.particles.positions[1, 0] - sim.particles.positions[0, 0])
    max_overlap = float(sim.pair_history.contact_history[0, 0])
    plastic_limit = hysteresis_plastic_limit(4.0, 0.02)
    assert max_overlap < plastic_limit
    unloading_ratio = 1.0 + 3.0 * max_overlap / plastic_limit   # k2 / k1
    assert overlap == pytest.approx((1.0 - 1.0 / unloading_ratio) * max_overlap, rel=1e-6)


# -- cohesion ----------------------------------------------------------------------------------
def hertz_force(overlap, effective_radius, youngs_effective):
    return 4.0 / 3.0 * youngs_effective * math.sqrt(effective_radius) * overlap ** 1.5


def intersection_area(radius_i, radius_j, distance):
    """Area of the circle where two sphere surfaces cut: radius a with a^2 = R_i^2 - x^2, x the
    distance from centre i to the plane of the circle (geometry, not the code's formula)."""
    x = (distance ** 2 + radius_i ** 2 - radius_j ** 2) / (2.0 * distance)
    return math.pi * (radius_i ** 2 - x ** 2)


@pytest.mark.parametrize("cohesion", ["sjkr", "sjkr2"])
def test_cohesive_pair_settles_where_cohesion_and_hertz_balance(cohesion):
    energy_density = 3e4   # J/m^3: an equilibrium overlap of about 1e-3 R
    radius_j = 1.5 * RADIUS
    effective_radius = RADIUS * radius_j / (RADIUS + radius_j)
    if cohesion == "sjkr":
        def balance(overlap):
            area = intersection_area(RADIUS, radius_j, RADIUS + radius_j - overlap)
            return hertz_force(overlap, effective_radius, YOUNGS_EFFECTIVE_PAIR) \
                - energy_density * area
    else:
        def balance(overlap):   # A = 2 pi delta (2 R*) for a pair (LIGGGHTS 3.8)
            return hertz_force(overlap, effective_radius, YOUNGS_EFFECTIVE_PAIR) \
                - energy_density * 2.0 * math.pi * overlap * 2.0 * effective_radius
    expected = brentq(balance, 1e-9 * RADIUS, 0.1 * RADIUS, xtol=1e-18)
    if cohesion == "sjkr2":   # closed form: delta = 9 pi^2 k^2 R* / Y*^2
        assert expected == pytest.approx(9 * math.pi ** 2 * energy_density ** 2
                                         * effective_radius / YOUNGS_EFFECTIVE_PAIR ** 2)
    sim = simulation(2e-7, restitution=0.1, cohesion=cohesion,
                     interaction={"cohesion_energy_density": energy_density})
    sim.add_particles([[0, 0, 0]], RADIUS, "glass")
    sim.add_particles([[RADIUS + radius_j - 0.5 * expected, 0, 0]], radius_j, "glass")
    sim.run(40000, progress=False)
    overlap = sim.pair_history.overlap.max()
    assert overlap == pytest.approx(expected, rel=1e-6)
    assert np.abs(sim.particles.velocities).max() < 1e-9
    assert np.abs(sim.particles.forces).max() < 1e-9 * energy_density * RADIUS ** 2


def test_sphere_held_by_cohesion_rests_deeper_on_a_floor():
    """sjkr2 on a plane: m g + k 2 pi delta R_i = 4/3 Y* sqrt(R) delta^1.5 (a wall: rho = R_i,
    LIGGGHTS 3.8), with Y* of the sphere and the wall's material (the same here)."""
    energy_density = 3e4
    expected = brentq(lambda overlap: hertz_force(overlap, RADIUS, YOUNGS_EFFECTIVE_PAIR)
                      - MASS * GRAVITY - energy_density * 2.0 * math.pi * overlap * RADIUS,
                      1e-9 * RADIUS, 0.1 * RADIUS, xtol=1e-18)
    sim = simulation(2e-7, restitution=0.1, gravity=(0, 0, -GRAVITY), floor=True,
                     cohesion="sjkr2", interaction={"cohesion_energy_density": energy_density})
    sim.add_particles([[0, 0, RADIUS - 0.5 * expected]], RADIUS, "glass")
    sim.run(40000, progress=False)
    assert sim.particles.wall_overlap.max() == pytest.approx(expected, rel=1e-6)
    without = brentq(lambda overlap: hertz_force(overlap, RADIUS, YOUNGS_EFFECTIVE_PAIR)
                     - MASS * GRAVITY, 1e-9 * RADIUS, 0.1 * RADIUS, xtol=1e-18)
    assert expected > 1.5 * without   # (the cohesion matters in this test)


# -- rolling friction --------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["cdt", "epsd", "epsd2"])
def test_rolling_sphere_slows_down_at_five_sevenths_mu_r_g(model):
    """A sphere rolling without slipping on a floor: m a = F_t, I dw/dt = -R F_t - M_r with
    M_r = mu_r R m g (at rest on the floor k_n delta = |F_n| = m g), so a = -5/7 mu_r g."""
    rolling_friction = 0.1
    speed = 0.05
    resting = brentq(lambda overlap: hertz_force(overlap, RADIUS, YOUNGS_EFFECTIVE_PAIR)
                     - MASS * GRAVITY, 1e-12, 0.1 * RADIUS, xtol=1e-20)
    sim = simulation(1e-6, restitution=0.3, friction=0.5, gravity=(0, 0, -GRAVITY), floor=True,
                     rolling_friction=model,
                     interaction={"rolling_friction": rolling_friction,
                                  "rolling_viscous_damping": 0.3})
    sim.add_particles([[0, 0, RADIUS - resting]], RADIUS, "glass", velocities=[[speed, 0, 0]],
                      angular_velocities=[[0, speed / RADIUS, 0]])
    sim.run(2000, progress=False)   # the rolling spring reaches its limit within this
    start_speed, start_time = sim.particles.velocities[0, 0], sim.time
    sim.run(40000, progress=False)
    deceleration = (sim.particles.velocities[0, 0] - start_speed) / (sim.time - start_time)
    assert deceleration == pytest.approx(-5.0 / 7.0 * rolling_friction * GRAVITY, rel=1e-2)
    # still rolling without slipping
    assert sim.particles.angular_velocities[0, 1] * RADIUS == pytest.approx(
        sim.particles.velocities[0, 0], rel=1e-2)


# -- action and reaction -----------------------------------------------------------------------
MODELS = [dict(normal="hertz", tangential="history", rolling_friction="epsd", cohesion="sjkr"),
          dict(normal="hooke", tangential="no_history", rolling_friction="cdt",
               cohesion="sjkr2", characteristic_velocity=0.5),
          dict(normal="hertz", tangential="history", rolling_friction="epsd2", cohesion="off")]


@pytest.mark.parametrize("model", MODELS, ids=lambda model: "+".join(
    str(value) for value in model.values()))
@settings(max_examples=15, deadline=None)
@given(overlap=st.floats(1e-4, 9e-3), speed=st.floats(0.0, 0.5),
       spin=st.lists(st.floats(-300.0, 300.0), min_size=6, max_size=6),
       steps=st.integers(1, 30), radius_ratio=st.floats(0.5, 2.0))
def test_pair_forces_and_torques_balance(model, overlap, speed, spin, steps, radius_ratio):
    """Of an isolated pair, F_i + F_j = 0 and r_i x F_i + r_j x F_j + T_i + T_j = 0 at every
    evaluation: the contact conserves linear and angular momentum, whatever the sub-models
    (the rolling torque is equal and opposite, the cohesion central)."""
    radius_j = radius_ratio * RADIUS
    sim = simulation(1e-7, restitution=0.4, friction=0.3,
                     interaction={"rolling_friction": 0.2, "rolling_viscous_damping": 0.5,
                                  "cohesion_energy_density": 1e5}, **model)
    distance = RADIUS + radius_j - overlap * min(RADIUS, radius_j)
    direction = np.array([1.0, 0.4, -0.3]) / np.linalg.norm([1.0, 0.4, -0.3])
    sim.add_particles([[0.001, 0.002, -0.001], (0.001, 0.002, -0.001) + distance * direction],
                      [RADIUS, radius_j], "glass",
                      # approaching (speed along the line of centres), so that the contact
                      # lasts the few steps run
                      velocities=[speed * direction + (0.0, 0.1, 0.0),
                                  -speed * direction + (0.0, 0.0, 0.2)],
                      angular_velocities=[spin[:3], spin[3:]])
    sim.run(steps, progress=False)
    particles = sim.particles
    assert sim.contact_count() == 1
    forces, torques, positions = particles.forces, particles.torques, particles.positions
    scale = float(np.abs(forces).max())
    assert np.abs(forces.sum(axis=0)).max() <= 1e-12 * scale
    total_torque = np.cross(positions, forces).sum(axis=0) + torques.sum(axis=0)
    assert np.abs(total_torque).max() <= 1e-11 * scale * RADIUS


# -- cohesion and the impact energy ------------------------------------------------------------
def test_impact_energy_is_the_work_of_the_normal_model_without_cohesion():
    """With hertz/fragmentation/bruchmueller and cohesion, the impact energy summed while a
    contact loads (seed document: F_n v_n dt) takes the normal model's force, not the
    cohesive attraction: the criterion measures the compression that loads the particle,
    and cohesion pulls (docs/physics.md). An elastic impact (e = 1) on a floor: the work of
    the Hertz force up to the largest overlap, 8/15 Y* sqrt(R) delta_max^(5/2)."""
    energy_density = 2e5
    sim = fragdem.Simulation(timestep=2e-8, gravity=(0, 0, 0))
    sim.add_material("ore", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON,
                     breakage_e0_times_d=0.0, breakage_probability_param=0.0,
                     breakage_size_param=10.0)   # takes damage = impact energy, never breaks
    sim.set_interaction("ore", "ore", restitution=1.0, friction=0.5,
                        cohesion_energy_density=energy_density)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             cohesion="sjkr2")
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="ore"))
    sim.add_particles([[0, 0, RADIUS + 1e-7]], RADIUS, "ore", velocities=[[0, 0, -0.2]])
    deepest = 0.0
    while sim.particles.damage[0] == 0.0 and sim.step < 20000:
        sim.run(1, progress=False)
        deepest = max(deepest, float(sim.particles.wall_overlap.max()))
    hertz_work = 8.0 / 15.0 * YOUNGS_EFFECTIVE_PAIR * math.sqrt(RADIUS) * deepest ** 2.5
    cohesion_work = energy_density * math.pi * RADIUS * deepest ** 2
    assert cohesion_work > 0.05 * hertz_work   # (a sum with cohesion would fail by that much)
    assert sim.particles.damage[0] == pytest.approx(hertz_work, rel=2e-3)


# -- rolling torques on mesh walls --------------------------------------------------------------
def test_a_mesh_wall_takes_the_opposite_of_the_rolling_torque():
    """The torque on a mesh wall is the moment of the contact forces plus, with rolling
    friction, the opposite of each sphere's rolling torque (cdt: mu_r k_n delta R along the
    spin), so that the drive power of a mill includes the rolling resistance."""
    rolling_friction, spin = 0.2, 40.0
    floor = (np.array([[-0.01, -0.01, 0.0], [0.01, -0.01, 0.0], [0.01, 0.01, 0.0],
                       [-0.01, 0.01, 0.0]]), np.array([[0, 1, 2], [0, 2, 3]]))
    loads = {}
    for model in ("off", "cdt"):
        sim = simulation(1e-6, gravity=(0, 0, -GRAVITY), rolling_friction=model,
                         interaction={"rolling_friction": rolling_friction})
        sim.add_mesh_wall(floor, material="glass")
        sim.add_particles([[0.001, 0.002, RADIUS - 1e-7]], RADIUS, "glass",
                          velocities=[[spin * RADIUS, 0, 0]], angular_velocities=[[0, spin, 0]])
        sim.run(5, progress=False)
        (load,) = sim.wall_loads()
        overlap = float(sim.particles.wall_overlap.max())
        moment = np.cross(sim.particles.wall_contact_point[0], sim.particles.wall_force[0]).sum(0)
        loads[model] = (load.torque - moment, overlap, sim.particles.angular_velocities[0])
    assert np.array_equal(loads["off"][0], np.zeros(3))
    extra, overlap, spin_now = loads["cdt"]
    elastic_force = 4.0 / 3.0 * YOUNGS_EFFECTIVE_PAIR * math.sqrt(RADIUS * overlap) * overlap
    expected = rolling_friction * elastic_force * RADIUS * spin_now / np.linalg.norm(spin_now)
    assert np.allclose(extra, expected, rtol=1e-9, atol=0.0)


def _rolling_load(floor_kind, model, steps):
    """(torque on the floor beyond the moment of the contact forces, the sphere's angular
    velocity) after ``steps`` of a sphere spinning on a plane or a two-triangle mesh floor."""
    sim = simulation(1e-6, gravity=(0, 0, -GRAVITY), rolling_friction=model,
                     interaction={"rolling_friction": 0.2, "rolling_viscous_damping": 0.3})
    if floor_kind == "plane":
        sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="glass"))
    else:
        sim.add_mesh_wall((np.array([[-0.01, -0.01, 0.0], [0.01, -0.01, 0.0],
                                     [0.01, 0.01, 0.0], [-0.01, 0.01, 0.0]]),
                           np.array([[0, 1, 2], [0, 2, 3]])), material="glass")
    sim.add_particles([[0.001, 0.002, RADIUS - 1e-7]], RADIUS, "glass",
                      velocities=[[0.5 * RADIUS, 0, 0]], angular_velocities=[[0, 0.5, 3.0]])
    sim.wall_loads()     # (the plane's loads tracked from the first step on)
    sim.run(steps, progress=False)
    (load,) = sim.wall_loads()
    moment = np.cross(sim.particles.wall_contact_point[0], sim.particles.wall_force[0]).sum(0)
    return load.torque - moment, sim.particles.angular_velocities[0].copy()


@pytest.mark.parametrize("model", ["epsd2", "cdt"])
def test_a_plane_wall_takes_the_opposite_of_the_rolling_torque_as_a_mesh_wall_does(model):
    """A plane floor's reported torque includes the opposite of the sphere's rolling torque,
    as a mesh floor's does: the same sphere spinning on either gives the same torque beyond
    the moment of the forces, at every step, also while the rolling spring of epsd2 grows
    (the load evaluation starts from the spring the force evaluation started from, so its
    increment is not counted twice)."""
    for steps in (1, 3, 40, 400):
        on_plane, spin_plane = _rolling_load("plane", model, steps)
        on_mesh, spin_mesh = _rolling_load("mesh", model, steps)
        assert np.allclose(spin_plane, spin_mesh, rtol=1e-9, atol=0.0)
        assert np.linalg.norm(on_mesh) > 0.0
        assert np.allclose(on_plane, on_mesh, rtol=1e-9, atol=1e-25)
    off, _ = _rolling_load("plane", "off", 3)
    assert np.array_equal(off, np.zeros(3))


# -- threads -----------------------------------------------------------------------------------
def settling_with_sub_models(threads):
    from fragdem.insertion import BoxRegion, Monodisperse, fill_region
    sim = fragdem.Simulation(timestep=2e-6, gravity=(0, 0, -GRAVITY), threads=threads)
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5, rolling_friction=0.1,
                        rolling_viscous_damping=0.3, cohesion_energy_density=5e4)
    sim.contact_model = fragdem.ContactModel(rolling_friction="epsd", cohesion="sjkr")
    sim.add_box((0, 0, 0), (0.02, 0.02, 0.05), "glass", open_top=True)
    positions, radii = fill_region(BoxRegion((0, 0, 0), (0.02, 0.02, 0.04)),
                                   Monodisperse(2 * RADIUS), count=500, seed=11)
    rng = np.random.default_rng(11)
    sim.add_particles(positions, radii, "glass", velocities=rng.normal(0.0, 0.5, (500, 3)),
                      angular_velocities=rng.normal(0.0, 100.0, (500, 3)))
    sim.run(1500, progress=False)
    return sim


def settling_with_hysteresis(threads):
    """Spheres of model hooke/hysteresis with adhesion thrown into a box: they stick to each
    other and to the walls (every contact keeps its largest overlap)."""
    from fragdem.insertion import BoxRegion, Monodisperse, fill_region
    sim = fragdem.Simulation(timestep=2e-6, gravity=(0, 0, -GRAVITY), threads=threads)
    sim.add_material("glass", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5,
                        max_elastic_stiffness_ratio=3.0, adhesion_stiffness_ratio=0.5,
                        plasticity_depth=0.02)
    sim.contact_model = fragdem.ContactModel(normal="hooke/hysteresis",
                                             characteristic_velocity=1.0)
    sim.add_box((0, 0, 0), (0.02, 0.02, 0.05), "glass", open_top=True)
    positions, radii = fill_region(BoxRegion((0, 0, 0), (0.02, 0.02, 0.04)),
                                   Monodisperse(2 * RADIUS), count=500, seed=11)
    rng = np.random.default_rng(11)
    sim.add_particles(positions, radii, "glass", velocities=rng.normal(0.0, 0.5, (500, 3)),
                      angular_velocities=rng.normal(0.0, 100.0, (500, 3)))
    sim.run(1500, progress=False)
    return sim


@pytest.mark.parametrize("build", [settling_with_sub_models, settling_with_hysteresis],
                         ids=["epsd+sjkr", "hooke/hysteresis"])
def test_sub_model_results_identical_with_one_and_two_threads(build):
    """Two threads cut the pairs into two chunks; the particles both chunks touch get their
    shares, rolling torques included, through rows summed in pair order."""
    import numba
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    one = build(1)
    two = build(2)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert np.any(one.pair_history.contact_history != 0.0)
    assert np.any(one.particles.wall_contact_history != 0.0)
    for name, values in one.particles.snapshot().items():
        assert np.array_equal(values, two.particles.field(name)), name
    assert np.array_equal(one.pair_history.contact_history, two.pair_history.contact_history)
