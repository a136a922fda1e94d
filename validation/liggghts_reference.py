"""Reference trajectories from LIGGGHTS for the contact law, stored for the tests.

fragdem claims the Hertz normal force, tangential history friction, the walls and the
integration of LIGGGHTS 3.8 (`pair_style gran model hertz tangential history`, `fix wall/gran`
on primitives and on `fix mesh/surface` meshes, `fix nve/sphere`), with its options
`limitForce` and `tangential_damping`, and its other sub-models: model hooke and
hooke/hysteresis, tangential no_history, rolling_friction cdt, epsd and epsd2, cohesion sjkr and
sjkr2. This
script runs LIGGGHTS (the Debian package: `apt-get install -y liggghts`) on small cases and
writes what it computed, every few steps, to `tests/data/liggghts/CASE.json`, together with the
case itself. `tests/contact/test_liggghts_reference.py` builds each case in fragdem from the
same file and compares, step for step: positions, velocities, angular velocities, forces and
torques.

    python validation/liggghts_reference.py           # run LIGGGHTS, compare with the stored files
                                                      # (exit status 1 where they differ)
    python validation/liggghts_reference.py --write   # run LIGGGHTS, (re)write the stored files
    python validation/liggghts_reference.py --differences  # the two differences from LIGGGHTS

The cases are pure data (SI units). Each material has one density (LIGGGHTS reads a density per
atom; fragdem per material) and is one LIGGGHTS atom type, in the order given; restitution and
friction are given for every pair of materials. A plane wall is a LIGGGHTS `xplane`, `yplane`
or `zplane` primitive; in fragdem it is a one-sided plane whose normal points to the side where
the particles are (`side`: +1 or -1); a `velocity` in its own plane along one axis is LIGGGHTS'
`shear`. A wall with `cylinder` ("x", "y" or "z"), `radius` and `centre` (the other two coordinates of
its axis in cyclic order: y z, z x, x y) is a LIGGGHTS `xcylinder`/`ycylinder`/`zcylinder` primitive, optionally with `shear`
(dim, vshear), and a fragdem CylinderWall touched from both sides. A wall with `vertices` and
`triangles` is a triangle mesh (an ASCII STL file for
LIGGGHTS), optionally turned at constant speed (`rotation`: point, axis, period; LIGGGHTS
`fix move/mesh ... rotate`, fragdem `Rotation` with 2 pi / period). `periodic` (three booleans,
default none) makes axes of the box periodic.

A case may choose other contact sub-models in `contact` (the defaults are those of the cases
without it): `normal` ("hertz", "hooke" or "hooke/hysteresis", the last two with their
`characteristic_velocity` in m/s, LIGGGHTS characteristicVelocity), `tangential` ("history", "no_history"), `rolling_friction` ("off",
"cdt", "epsd", "epsd2") and `cohesion` ("off", "sjkr", "sjkr2"): LIGGGHTS `pair_style gran` and
`fix wall/gran` with `model ... tangential ... cohesion ... rolling_friction ...`, fragdem
`ContactModel(normal=..., tangential=..., rolling_friction=..., cohesion=...)`. Their per-pair
coefficients are keys of the interactions, given for every pair or for none:
`rolling_friction` (coefficientRollingFriction), `rolling_viscous_damping`
(coefficientRollingViscousDamping, epsd), `cohesion_energy_density` (cohesionEnergyDensity,
J/m^3), and of hooke/hysteresis `max_elastic_stiffness_ratio`
(coefficientMaxElasticStiffness), `adhesion_stiffness_ratio` (coefficientAdhesionStiffness)
and `plasticity_depth` (coefficientPlasticityDepth), passed to fragdem's `set_interaction`
under the same names.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REFERENCE_FOLDER = Path(__file__).resolve().parent.parent / "tests" / "data" / "liggghts"
# the per-atom columns dumped by LIGGGHTS and compared by the test, in this order
COLUMNS = ("id", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
           "fx", "fy", "fz", "tqx", "tqy", "tqz")

GLASS = {"name": "glass", "density": 2500.0, "youngs_modulus": 1e7, "poissons_ratio": 0.3}
ORE = {"name": "ore", "density": 2700.0, "youngs_modulus": 3e7, "poissons_ratio": 0.25}
STEEL = {"name": "steel", "density": 7800.0, "youngs_modulus": 5e7, "poissons_ratio": 0.28}


def _interactions(table):
    """[(a, b, restitution, friction)] -> the list of dicts of a case."""
    return [{"a": a, "b": b, "restitution": e, "friction": mu} for a, b, e, mu in table]


# the pairs of the cases with steel walls: a damped glass/steel and ore/steel impact, and (for
# the box of spheres) livelier ones
WITH_STEEL = _interactions([
    ("glass", "glass", 0.5, 0.5), ("glass", "ore", 0.6, 0.3), ("glass", "steel", 0.4, 0.3),
    ("ore", "ore", 0.7, 0.4), ("ore", "steel", 0.3, 0.35), ("steel", "steel", 0.9, 0.2)])
WITH_STEEL_LIVELY = _interactions([
    ("glass", "glass", 0.5, 0.5), ("glass", "ore", 0.6, 0.3), ("glass", "steel", 0.7, 0.3),
    ("ore", "ore", 0.7, 0.4), ("ore", "steel", 0.6, 0.35), ("steel", "steel", 0.9, 0.2)])


def _lattice_spheres(count, lower, spacing, per_row, materials, seed):
    """`count` spheres on a jittered lattice with random velocities and spins (deterministic)."""
    rng = np.random.default_rng(seed)
    spheres = []
    for index in range(count):
        cell = (index % per_row, (index // per_row) % per_row, index // (per_row * per_row))
        material, diameter = materials[index % len(materials)]
        position = (np.asarray(lower) + (np.asarray(cell) + 0.5) * spacing
                    + rng.uniform(-0.1, 0.1, 3) * (spacing - diameter))
        spheres.append({"id": index + 1, "material": material, "diameter": diameter,
                        "position": position.tolist(),
                        "velocity": rng.uniform(-0.3, 0.3, 3).tolist(),
                        "angular_velocity": rng.uniform(-50.0, 50.0, 3).tolist()})
    return spheres


def _pyramid(side, bottom_diameter, top_diameter, top_overlap,
             top_velocity=(0.0, 0.0, 0.0), top_angular_velocity=(1.0, -2.0, 5.0)):
    """Three spheres on the floor (z = R) at the corners of an equilateral triangle of the
    given side, and a fourth in their pocket, `top_overlap` into each of them."""
    bottom_radius, top_radius = 0.5 * bottom_diameter, 0.5 * top_diameter
    centre_distance = side / math.sqrt(3.0)
    spheres = []
    for index in range(3):
        angle = 2.0 * math.pi * index / 3.0
        spheres.append({"id": index + 1, "material": "glass", "diameter": bottom_diameter,
                        "position": [0.005 + centre_distance * math.cos(angle),
                                     0.005 + centre_distance * math.sin(angle), bottom_radius],
                        "velocity": [0.0, 0.0, 0.0], "angular_velocity": [0.0, 0.0, 0.0]})
    height = math.sqrt((bottom_radius + top_radius - top_overlap) ** 2 - centre_distance ** 2)
    spheres.append({"id": 4, "material": "ore", "diameter": top_diameter,
                    "position": [0.005, 0.005, bottom_radius + height],
                    "velocity": list(top_velocity),
                    "angular_velocity": list(top_angular_velocity)})
    return spheres


def _floor_and_wall_mesh(length, half_width, height):
    """A floor at z = 0 (x from 0 to `length`) and a wall at x = `length` up to `height`, two
    triangles each: the floor's diagonal is an edge between coplanar faces, the foot of the
    wall a concave edge."""
    vertices = [[0.0, -half_width, 0.0], [length, -half_width, 0.0], [length, half_width, 0.0],
                [0.0, half_width, 0.0], [length, -half_width, height],
                [length, half_width, height]]
    triangles = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
    return {"vertices": vertices, "triangles": triangles, "material": "steel"}


def _step_mesh(edge_x, drop, half_width, length):
    """A floor at z = 0 for x < edge_x, a vertical face down to z = -drop and a lower floor
    beyond, two triangles each: the edge at (edge_x, 0) is convex."""
    vertices = [[0.0, -half_width, 0.0], [edge_x, -half_width, 0.0], [edge_x, half_width, 0.0],
                [0.0, half_width, 0.0], [edge_x, -half_width, -drop],
                [edge_x, half_width, -drop], [length, -half_width, -drop],
                [length, half_width, -drop]]
    triangles = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2], [4, 6, 7], [4, 7, 5]]
    return {"vertices": vertices, "triangles": triangles, "material": "steel"}


CASES = {
    "pair_oblique": {
        "description": "two spheres of two materials and sizes, oblique impact with spins; "
                       "limitForce off, tangential_damping on (LIGGGHTS defaults)",
        "timestep": 1e-6, "steps": 1500, "dump_every": 50, "gravity": [0.0, 0.0, 0.0],
        "skin": 5e-4, "box": [[-0.01, -0.01, -0.01], [0.01, 0.01, 0.01]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE],
        "interactions": _interactions([("glass", "glass", 0.5, 0.5), ("glass", "ore", 0.6, 0.3),
                                       ("ore", "ore", 0.7, 0.4)]),
        "walls": [],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [-0.00102, 0.0, 0.0],
             "velocity": [0.5, 0.1, 0.0], "angular_velocity": [10.0, -20.0, 30.0]},
            {"id": 2, "material": "ore", "diameter": 0.003, "position": [0.00155, 0.0003, 0.0],
             "velocity": [-0.4, 0.0, 0.05], "angular_velocity": [-5.0, 0.0, 15.0]}],
    },
    "pair_limit_force": {
        "description": "two spheres, strongly damped (e = 0.1) oblique impact where the "
                     "normal force would turn attractive at the end; limitForce on, "
                     "tangential_damping off",
        "timestep": 1e-6, "steps": 1500, "dump_every": 50, "gravity": [0.0, 0.0, 0.0],
        "skin": 5e-4, "box": [[-0.01, -0.01, -0.01], [0.01, 0.01, 0.01]],
        "limit_force": True, "tangential_damping": False,
        "materials": [GLASS, ORE],
        "interactions": _interactions([("glass", "glass", 0.1, 0.5), ("glass", "ore", 0.1, 0.2),
                                       ("ore", "ore", 0.1, 0.4)]),
        "walls": [],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [-0.00103, 0.0, 0.0],
             "velocity": [1.0, 0.2, -0.1], "angular_velocity": [0.0, 40.0, -10.0]},
            {"id": 2, "material": "ore", "diameter": 0.0025, "position": [0.0013, 0.0004, 0.0],
             "velocity": [-0.8, 0.0, 0.1], "angular_velocity": [20.0, 0.0, 0.0]}],
    },
    "planes_sliding_rolling": {
        "description": "under gravity, a sphere set down on a floor with a slip between its "
                       "spin and its speed slides, then rolls; a second one is thrown "
                       "obliquely with spin against a side wall and falls to the floor; the "
                       "walls of a third material",
        "timestep": 2e-6, "steps": 30000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
        "skin": 5e-4, "box": [[0.0, -0.01, 0.0], [0.03, 0.01, 0.02]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"},
                  {"axis": "x", "coordinate": 0.03, "side": -1, "material": "steel"}],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [0.004, 0.0, 0.001],
             "velocity": [0.3, 0.05, 0.0], "angular_velocity": [20.0, 100.0, 30.0]},
            {"id": 2, "material": "ore", "diameter": 0.003, "position": [0.0275, 0.004, 0.004],
             "velocity": [0.4, -0.1, -0.2], "angular_velocity": [50.0, 100.0, 0.0]}],
    },
    "mesh_floor_and_wall": {
        "description": "planes_sliding_rolling with its floor and wall as one triangle mesh: "
                       "the rolling sphere crosses the floor's diagonal edge, the thrown one "
                       "lands at the concave foot of the wall (LIGGGHTS fix mesh/surface)",
        "timestep": 2e-6, "steps": 30000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
        "skin": 5e-4, "box": [[0.0, -0.01, 0.0], [0.03, 0.01, 0.02]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [_floor_and_wall_mesh(0.03, 0.01, 0.01)],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [0.004, 0.0, 0.001],
             "velocity": [0.3, 0.05, 0.0], "angular_velocity": [20.0, 100.0, 30.0]},
            {"id": 2, "material": "ore", "diameter": 0.003, "position": [0.0283, 0.004, 0.0015],
             "velocity": [0.2, -0.1, 0.0], "angular_velocity": [50.0, 100.0, 0.0]}],
    },
    "conveyor_belt": {
        "description": "two spheres dropped onto a floor moving at 0.5 m/s in its own plane "
                       "(LIGGGHTS primitive wall with shear): they slip, are carried to the "
                       "belt's speed and rolled against a fixed end wall",
        "timestep": 2e-6, "steps": 40000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
        "skin": 5e-4, "box": [[0.0, -0.01, 0.0], [0.03, 0.01, 0.02]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel",
                   "velocity": [0.5, 0.0, 0.0]},
                  {"axis": "x", "coordinate": 0.03, "side": -1, "material": "steel"}],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [0.012, 0.002, 0.0012],
             "velocity": [0.0, 0.0, 0.0], "angular_velocity": [0.0, 0.0, 0.0]},
            {"id": 2, "material": "ore", "diameter": 0.003, "position": [0.005, -0.003, 0.0016],
             "velocity": [0.0, 0.0, -0.1], "angular_velocity": [10.0, 0.0, -20.0]}],
    },
    "turntable_mesh": {
        "description": "two spheres set down on a square triangle-mesh plate turning about "
                       "the vertical at 2 revolutions per second (LIGGGHTS fix move/mesh "
                       "rotate): friction carries them along, then outwards",
        "timestep": 2e-6, "steps": 40000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
        "skin": 5e-4, "box": [[-0.03, -0.03, -0.01], [0.03, 0.03, 0.02]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"vertices": [[-0.02, -0.02, 0.0], [0.02, -0.02, 0.0], [0.02, 0.02, 0.0],
                                [-0.02, 0.02, 0.0]],
                   "triangles": [[0, 1, 2], [0, 2, 3]], "material": "steel",
                   "rotation": {"point": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0],
                                "period": 0.5}}],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [0.008, 0.0, 0.001],
             "velocity": [0.0, 0.0, 0.0], "angular_velocity": [0.0, 0.0, 0.0]},
            {"id": 2, "material": "ore", "diameter": 0.003, "position": [-0.004, 0.009, 0.0015],
             "velocity": [0.0, 0.0, 0.0], "angular_velocity": [0.0, 0.0, 0.0]}],
    },
    "periodic_crossing": {
        "description": "spheres on a floor in a box periodic along x and y, moving across its "
                       "faces and colliding with each other across them (minimum image)",
        "timestep": 2e-6, "steps": 10000, "dump_every": 250, "gravity": [0.0, 0.0, -9.81],
        "skin": 3e-4, "box": [[0.0, 0.0, 0.0], [0.01, 0.01, 0.02]],
        "periodic": [True, True, False],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"}],
        "particles": [
            {"id": 1, "material": "glass", "diameter": 0.002, "position": [0.0012, 0.005, 0.001],
             "velocity": [-0.3, 0.0, 0.0], "angular_velocity": [0.0, -300.0, 0.0]},
            {"id": 2, "material": "ore", "diameter": 0.002, "position": [0.0088, 0.0052, 0.0011],
             "velocity": [0.3, 0.02, 0.0], "angular_velocity": [0.0, 0.0, 10.0]},
            {"id": 3, "material": "glass", "diameter": 0.002, "position": [0.003, 0.0088, 0.001],
             "velocity": [0.05, 0.4, 0.0], "angular_velocity": [400.0, 0.0, 0.0]},
            {"id": 4, "material": "ore", "diameter": 0.0025, "position": [0.0035, 0.0016, 0.0013],
             "velocity": [0.0, -0.2, 0.0], "angular_velocity": [0.0, 0.0, 0.0]}],
    },
    "pyramid_rolling_apart": {
        "description": "three spheres on a floor, 2 um apart, and a fourth set down into "
                       "their pocket with a spin, under gravity: the lower ones roll apart "
                       "without slipping on the floor (springs that stick), and all six "
                       "contacts last the whole run",
        "timestep": 2e-6, "steps": 20000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
        "skin": 2e-4, "box": [[0.0, 0.0, 0.0], [0.01, 0.01, 0.01]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"}],
        "particles": _pyramid(0.002002, 0.002, 0.0016, 0.0),
    },
    "pyramid_reopening": {
        "description": "the pyramid with its top sphere set 1 um into the lower ones and "
                       "nudged: it bounces, and its contacts open and close again. LIGGGHTS "
                       "runs with a neighbour skin of 10 nm, so that its neighbour list drops "
                       "an opened contact before it closes again; with a larger skin "
                       "LIGGGHTS 3.8 resumes the old tangential spring (docs/physics.md)",
        "timestep": 2e-6, "steps": 4000, "dump_every": 100, "gravity": [0.0, 0.0, -9.81],
        "skin": 1e-8, "box": [[0.0, 0.0, 0.0], [0.01, 0.01, 0.01]],
        "limit_force": False, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"}],
        "particles": _pyramid(0.002, 0.002, 0.0016, 1e-6,
                              top_velocity=[0.002, -0.001, 0.0],
                              top_angular_velocity=[0.0, 0.0, 5.0]),
    },
    "box_of_spheres": {
        "description": "27 spheres of two materials and sizes, a few tenths of a millimetre "
                       "apart, with random velocities and spins, in a box of five planes "
                       "under gravity: many simultaneous pair and wall contacts, limitForce on",
        "timestep": 2e-6, "steps": 10000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
        "skin": 2e-4, "box": [[0.0, 0.0, 0.0], [0.0063, 0.0063, 0.02]],
        "limit_force": True, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL_LIVELY,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"},
                  {"axis": "x", "coordinate": 0.0, "side": 1, "material": "steel"},
                  {"axis": "x", "coordinate": 0.0063, "side": -1, "material": "steel"},
                  {"axis": "y", "coordinate": 0.0, "side": 1, "material": "steel"},
                  {"axis": "y", "coordinate": 0.0063, "side": -1, "material": "steel"}],
        "particles": _lattice_spheres(27, (0.0, 0.0, 0.0), 0.0021, 3,
                                      [("glass", 0.002), ("ore", 0.0016)], seed=7),
    },
}


def _with_pair_values(interactions, **columns):
    """A copy of a case's interactions with more per-pair values: ``key=[value per entry]``
    in the order of the entries."""
    return [{**entry, **{key: values[row] for key, values in columns.items()}}
            for row, entry in enumerate(interactions)]


# the sub-models' coefficients for the steel-wall pairs (glass-glass, glass-ore, glass-steel,
# ore-ore, ore-steel, steel-steel)
ROLLING = _with_pair_values(WITH_STEEL, rolling_friction=[0.1, 0.15, 0.3, 0.2, 0.25, 0.1])
ROLLING_DAMPED = _with_pair_values(ROLLING,
                                   rolling_viscous_damping=[0.3, 0.2, 0.4, 0.25, 0.5, 0.3])
COHESIVE = _with_pair_values(WITH_STEEL,
                             cohesion_energy_density=[2e5, 3e5, 4e5, 2.5e5, 3.5e5, 1e5])
# (sjkr2's contact area, 2 pi delta 2R*, is about twice sjkr's: half the energy densities)
COHESIVE_SJKR2 = _with_pair_values(WITH_STEEL,
                                   cohesion_energy_density=[1e5, 1.5e5, 2e5, 1.25e5, 1.75e5, 5e4])
COHESION_TABLES = {"sjkr": COHESIVE, "sjkr2": COHESIVE_SJKR2}
ROLLING_COHESIVE = _with_pair_values(ROLLING, cohesion_energy_density=[2e5, 3e5, 4e5, 2.5e5,
                                                                       3.5e5, 1e5])
ROLLING_TABLES = {"cdt": ROLLING, "epsd": ROLLING_DAMPED, "epsd2": ROLLING}


def _sphere(identifier, material, diameter, position, velocity=(0.0, 0.0, 0.0),
            angular_velocity=(0.0, 0.0, 0.0)):
    return {"id": identifier, "material": material, "diameter": diameter,
            "position": list(position), "velocity": list(velocity),
            "angular_velocity": list(angular_velocity)}


def _approaching_pair(first_id, centre, material_a, diameter_a, material_b, diameter_b, speed,
                      gap, offset, spins=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))):
    """Two spheres `gap` apart along x around `centre`, b shifted by `offset` along y,
    closing at `speed` (each at half of it)."""
    x, y, z = centre
    reach = 0.5 * (diameter_a + diameter_b) + gap
    return [_sphere(first_id, material_a, diameter_a, (x - 0.5 * reach, y, z),
                    (0.5 * speed, 0.0, 0.0), spins[0]),
            _sphere(first_id + 1, material_b, diameter_b, (x + 0.5 * reach, y + offset, z),
                    (-0.5 * speed, 0.0, 0.0), spins[1])]


def _hooke_pair_impacts():
    particles = []
    for index, (material_a, material_b, speed, offset) in enumerate(
            [("glass", "glass", 0.05, 0.0), ("glass", "ore", 0.3, 0.0004),
             ("ore", "ore", 1.0, -0.0006)]):
        particles += _approaching_pair(2 * index + 1, (0.0, -0.006 + 0.006 * index, 0.0),
                                       material_a, 0.002, material_b,
                                       0.002 if material_b == "glass" else 0.0025, speed,
                                       1e-5, offset,
                                       spins=((0.0, 30.0 * index, 10.0), (-20.0, 0.0, 5.0)))
    return particles


def _rolling_floor_spheres():
    """A glass sphere set down sliding without spin and an ore sphere with backspin, both
    with a small spin about the vertical (which nothing damps without torsion: cdt's torque,
    mu_r k_n delta R* w_t / |w_r|, then fades out continuously as the rolling stops instead of
    flipping sign every step)."""
    return [_sphere(1, "glass", 0.002, (0.004, 0.0, 0.001), (0.05, 0.01, 0.0), (0.0, 0.0, 2.0)),
            _sphere(2, "ore", 0.003, (0.012, 0.005, 0.0015), (0.03, 0.0, 0.0),
                    (0.0, -30.0, -1.5))]


def _spinning_pairs():
    """An oblique low-speed impact with large spins, and a head-on one whose spins are
    about the line of centres only (no rolling, only torsion)."""
    return (_approaching_pair(1, (0.0, 0.0, 0.0), "glass", 0.002, "ore", 0.0025, 0.1, 5e-6,
                              0.0005, spins=((200.0, -300.0, 100.0), (-100.0, 50.0, 400.0)))
            + _approaching_pair(3, (0.0, 0.006, 0.0), "glass", 0.002, "glass", 0.002, 0.08,
                                5e-6, 0.0, spins=((300.0, 0.0, 0.0), (-200.0, 0.0, 0.0))))


def _cohesive_pairs():
    """A slow pair that sticks and a faster one that bounces apart despite the cohesion."""
    return (_approaching_pair(1, (0.0, 0.0, 0.0), "glass", 0.002, "ore", 0.0025, 0.02, 2e-6,
                              0.0003, spins=((0.0, 50.0, -20.0), (10.0, 0.0, 30.0)))
            + _approaching_pair(3, (0.0, 0.006, 0.0), "glass", 0.002, "glass", 0.002, 0.5,
                                2e-6, 0.0002,
                                spins=((0.0, 0.0, 40.0), (0.0, 0.0, 0.0))))


def _cohesive_wall_spheres():
    """On a plane floor, on a plane side wall (held to it by the cohesion, it rolls down it)
    and under a triangle-mesh ceiling (hanging)."""
    return [_sphere(1, "glass", 0.002, (0.003, 0.0, 0.000998), (0.01, 0.0, 0.0),
                    (0.0, 5.0, 0.0)),
            _sphere(2, "ore", 0.0025, (0.01 - 0.00125 + 2e-6, 0.002, 0.004), (0.0, 0.0, 0.0),
                    (0.0, 0.0, 3.0)),
            _sphere(3, "glass", 0.002, (0.005, -0.002, 0.008 - 0.001 + 2e-6), (0.0, 0.005, 0.0),
                    (-4.0, 0.0, 0.0))]


CEILING = {"vertices": [[0.0, -0.005, 0.008], [0.01, -0.005, 0.008], [0.01, 0.005, 0.008],
                        [0.0, 0.005, 0.008]],
           "triangles": [[0, 1, 2], [0, 2, 3]], "material": "steel"}
FLOOR_AND_SIDE = [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"},
                  {"axis": "x", "coordinate": 0.01, "side": -1, "material": "steel"}]
ZERO_GRAVITY_PAIRS = {"gravity": [0.0, 0.0, 0.0], "skin": 5e-4,
                      "box": [[-0.01, -0.01, -0.01], [0.01, 0.01, 0.01]], "walls": []}
ON_THE_FLOOR = {"gravity": [0.0, 0.0, -9.81], "skin": 5e-4,
                "box": [[0.0, -0.01, 0.0], [0.03, 0.01, 0.02]]}
DEFAULT_OPTIONS = {"limit_force": False, "tangential_damping": True}

SUB_MODEL_CASES = {
    "hooke_pair_impacts": {
        "description": "model hooke (characteristicVelocity 1 m/s): three pairs, glass-glass "
                       "head-on at 0.05 m/s, glass-ore and ore-ore oblique at 0.3 and 1 m/s, "
                       "with spins",
        "contact": {"normal": "hooke", "characteristic_velocity": 1.0},
        "timestep": 1e-6, "steps": 2000, "dump_every": 50, **ZERO_GRAVITY_PAIRS,
        **DEFAULT_OPTIONS, "materials": [GLASS, ORE], "interactions": _interactions(
            [("glass", "glass", 0.5, 0.5), ("glass", "ore", 0.6, 0.3), ("ore", "ore", 0.7, 0.4)]),
        "particles": _hooke_pair_impacts(),
    },
    "hooke_wall_impacts": {
        "description": "model hooke (characteristicVelocity 0.5 m/s), limitForce on: three "
                       "spheres hit a plane floor obliquely with spin at 0.05, 0.3 and 1 m/s "
                       "under gravity",
        "contact": {"normal": "hooke", "characteristic_velocity": 0.5},
        "timestep": 1e-6, "steps": 3000, "dump_every": 50, **ON_THE_FLOOR,
        "limit_force": True, "tangential_damping": True,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": FLOOR_AND_SIDE[:1],
        "particles": [
            _sphere(1, "glass", 0.002, (0.004, 0.0, 0.00101), (0.02, 0.0, -0.05), (0.0, 10.0, 0.0)),
            _sphere(2, "ore", 0.0025, (0.012, 0.003, 0.001255), (-0.1, 0.05, -0.3),
                    (20.0, 0.0, -10.0)),
            _sphere(3, "glass", 0.002, (0.02, -0.004, 0.00101), (0.3, 0.0, -1.0),
                    (0.0, -50.0, 30.0))],
    },
    "hooke_floor_history": {
        "description": "model hooke with tangential history (characteristicVelocity 0.5 m/s) "
                       "on planes_sliding_rolling: a sphere slides, then rolls on the floor; "
                       "another is thrown against the side wall and falls",
        "contact": {"normal": "hooke", "characteristic_velocity": 0.5},
        "timestep": 2e-6, "steps": 20000, "dump_every": 500, **ON_THE_FLOOR, **DEFAULT_OPTIONS,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"},
                  {"axis": "x", "coordinate": 0.03, "side": -1, "material": "steel"}],
        "particles": [
            # 0.1 um above the floor, not touching it: LIGGGHTS counts a wall contact at
            # zero overlap, where hooke's damping, unlike hertz's, does not vanish
            _sphere(1, "glass", 0.002, (0.004, 0.0, 0.0010001), (0.3, 0.05, 0.0),
                    (20.0, 100.0, 30.0)),
            _sphere(2, "ore", 0.003, (0.0275, 0.004, 0.004), (0.4, -0.1, -0.2),
                    (50.0, 100.0, 0.0))],
    },
    "no_history_pair_and_wall": {
        "description": "tangential no_history (viscous friction only, limited by Coulomb): "
                       "an oblique pair impact with spins in the air and a sphere sliding on "
                       "the floor, under gravity",
        "contact": {"tangential": "no_history"},
        "timestep": 2e-6, "steps": 10000, "dump_every": 250, **ON_THE_FLOOR, **DEFAULT_OPTIONS,
        "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": FLOOR_AND_SIDE[:1],
        "particles": _approaching_pair(1, (0.01, 0.0, 0.008), "glass", 0.002, "ore", 0.0025,
                                       0.6, 1e-5, 0.0005,
                                       spins=((50.0, -100.0, 20.0), (0.0, 30.0, -60.0)))
        + [_sphere(3, "glass", 0.002, (0.004, -0.005, 0.001), (0.2, 0.0, 0.0),
                   (0.0, 0.0, 10.0))],
    },
}
for rolling_model in ("cdt", "epsd", "epsd2"):
    SUB_MODEL_CASES[f"{rolling_model}_rolling_to_rest"] = {
        "description": f"rolling_friction {rolling_model}: on a plane floor a sphere set down "
                       "sliding slides, rolls and comes to rest; a second one with backspin "
                       "likewise",
        "contact": {"rolling_friction": rolling_model},
        "timestep": 2e-6, "steps": 15000, "dump_every": 250, **ON_THE_FLOOR, **DEFAULT_OPTIONS,
        "materials": [GLASS, ORE, STEEL], "interactions": ROLLING_TABLES[rolling_model],
        "walls": FLOOR_AND_SIDE[:1], "particles": _rolling_floor_spheres(),
    }
    SUB_MODEL_CASES[f"{rolling_model}_pair_spin"] = {
        "description": f"rolling_friction {rolling_model}: an oblique low-speed pair impact "
                       "with large relative spins, and a head-on one spinning about the line "
                       "of centres only",
        "contact": {"rolling_friction": rolling_model},
        "timestep": 1e-6, "steps": 1500, "dump_every": 50, **ZERO_GRAVITY_PAIRS,
        **DEFAULT_OPTIONS, "materials": [GLASS, ORE, STEEL],
        "interactions": ROLLING_TABLES[rolling_model], "particles": _spinning_pairs(),
    }
    SUB_MODEL_CASES[f"{rolling_model}_mesh_floor_and_wall"] = {
        "description": f"rolling_friction {rolling_model} on a triangle mesh: a sphere set down "
                       "sliding rolls across the floor's diagonal edge into the wall; a second "
                       "one spins in the concave foot of the wall, touching both faces",
        "contact": {"rolling_friction": rolling_model},
        "timestep": 2e-6, "steps": 16000, "dump_every": 500, **ON_THE_FLOOR, **DEFAULT_OPTIONS,
        "box": [[0.0, -0.005, 0.0], [0.01, 0.005, 0.01]],
        "materials": [GLASS, ORE, STEEL], "interactions": ROLLING_TABLES[rolling_model],
        "walls": [_floor_and_wall_mesh(0.01, 0.005, 0.005)],
        "particles": [_sphere(1, "glass", 0.002, (0.005, 0.0012, 0.001), (0.2, 0.0, 0.0),
                              (0.0, 0.0, 10.0)),
                      _sphere(2, "ore", 0.003, (0.008501, -0.0025, 0.001499), (0.0, 0.0, 0.0),
                              (0.0, 40.0, 20.0))],
    }
for cohesion_model in ("sjkr", "sjkr2"):
    SUB_MODEL_CASES[f"{cohesion_model}_pair_sticks"] = {
        "description": f"cohesion {cohesion_model}: a glass-ore pair meeting at 0.02 m/s "
                       "sticks; a glass pair at 0.5 m/s bounces apart despite the cohesion",
        "contact": {"cohesion": cohesion_model},
        "timestep": 1e-6, "steps": 5000, "dump_every": 100, **ZERO_GRAVITY_PAIRS,
        **DEFAULT_OPTIONS, "materials": [GLASS, ORE, STEEL],
        "interactions": COHESION_TABLES[cohesion_model], "particles": _cohesive_pairs(),
    }
    SUB_MODEL_CASES[f"{cohesion_model}_resting_on_walls"] = {
        "description": f"cohesion {cohesion_model} under gravity: a sphere resting on a plane "
                       "floor, one rolling down a plane side wall that the cohesion holds it "
                       "to, one hanging under a triangle-mesh ceiling",
        "contact": {"cohesion": cohesion_model},
        "timestep": 2e-6, "steps": 10000, "dump_every": 250, **ON_THE_FLOOR, **DEFAULT_OPTIONS,
        "box": [[0.0, -0.005, 0.0], [0.01, 0.005, 0.01]],
        "materials": [GLASS, ORE, STEEL], "interactions": COHESION_TABLES[cohesion_model],
        "walls": FLOOR_AND_SIDE + [CEILING], "particles": _cohesive_wall_spheres(),
    }
SUB_MODEL_CASES["epsd_tilting_mesh"] = {
    "description": "rolling_friction epsd on a triangle-mesh plate turning about a horizontal "
                   "axis in its plane (LIGGGHTS fix move/mesh rotate, period 1 s): two spheres "
                   "set on it are carried and tilted; LIGGGHTS' rolling models take the "
                   "wall's angular velocity as zero, so the rolling torque resists the spin the "
                   "plate gives them",
    "contact": {"rolling_friction": "epsd"},
    "timestep": 2e-6, "steps": 20000, "dump_every": 500, **DEFAULT_OPTIONS,
    "gravity": [0.0, 0.0, -9.81], "skin": 5e-4, "box": [[-0.02, -0.02, -0.02], [0.02, 0.02, 0.02]],
    "materials": [GLASS, ORE, STEEL], "interactions": ROLLING_DAMPED,
    "walls": [{"vertices": [[-0.012, -0.012, 0.0], [0.012, -0.012, 0.0], [0.012, 0.012, 0.0],
                            [-0.012, 0.012, 0.0]],
               "triangles": [[0, 1, 2], [0, 2, 3]], "material": "steel",
               "rotation": {"point": [0.0, 0.0, 0.0], "axis": [1.0, 0.0, 0.0], "period": 1.0}}],
    # on the rising half, 0.1 um above it: at set-up LIGGGHTS takes a moving mesh's velocity
    # as zero, so a contact already there at step 0 would start without the plate's damping
    "particles": [_sphere(1, "glass", 0.002, (0.002, 0.004, 0.0010001)),
                  _sphere(2, "ore", 0.003, (-0.003, 0.008, 0.0015001), (0.0, 0.0, 0.0),
                          (0.0, 0.0, 5.0))],
}
SUB_MODEL_CASES["epsd2_sjkr_box"] = {
    "description": "rolling_friction epsd2 with cohesion sjkr: 8 spheres of two materials "
                   "with random velocities and spins in a box of five planes under gravity "
                   "settle and clump",
    "contact": {"rolling_friction": "epsd2", "cohesion": "sjkr"},
    "timestep": 2e-6, "steps": 10000, "dump_every": 500, "gravity": [0.0, 0.0, -9.81],
    "skin": 2e-4, "box": [[0.0, 0.0, 0.0], [0.0044, 0.0044, 0.01]],
    "limit_force": True, "tangential_damping": True,
    "materials": [GLASS, ORE, STEEL], "interactions": ROLLING_COHESIVE,
    "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"},
              {"axis": "x", "coordinate": 0.0, "side": 1, "material": "steel"},
              {"axis": "x", "coordinate": 0.0044, "side": -1, "material": "steel"},
              {"axis": "y", "coordinate": 0.0, "side": 1, "material": "steel"},
              {"axis": "y", "coordinate": 0.0044, "side": -1, "material": "steel"}],
    "particles": _lattice_spheres(8, (0.0, 0.0, 0.0), 0.0022, 2,
                                  [("glass", 0.002), ("ore", 0.0016)], seed=11),
}

# model hooke/hysteresis: the per-pair coefficients (coefficientMaxElasticStiffness,
# coefficientAdhesionStiffness, coefficientPlasticityDepth) for the steel-wall pairs
# (glass-glass, glass-ore, glass-steel, ore-ore, ore-steel, steel-steel): glass-glass and
# glass-steel strongly damped, plastic and adhesive (such contacts stick), glass-ore plastic
# beyond delta*_max at 0.8 m/s (then elastic), ore-ore and ore-steel livelier
HYSTERESIS = _with_pair_values(
    _interactions([("glass", "glass", 0.2, 0.3), ("glass", "ore", 0.7, 0.3),
                   ("glass", "steel", 0.3, 0.4), ("ore", "ore", 0.9, 0.4),
                   ("ore", "steel", 0.6, 0.35), ("steel", "steel", 0.9, 0.2)]),
    max_elastic_stiffness_ratio=[4.0, 3.0, 5.0, 2.0, 2.5, 2.0],
    adhesion_stiffness_ratio=[1.5, 0.3, 1.0, 0.2, 0.5, 0.1],
    plasticity_depth=[0.02, 0.02, 0.005, 0.05, 0.03, 0.05])
HYSTERESIS_CONTACT = {"normal": "hooke/hysteresis", "characteristic_velocity": 1.0}
SUB_MODEL_CASES["hysteresis_pair_impacts"] = {
    "description": "model hooke/hysteresis (characteristicVelocity 1 m/s): an ore pair "
                   "head-on at 0.3 m/s loads along k1, unloads along the stiffer k2 and leaves "
                   "through the adhesive branch; a glass-ore pair at 0.8 m/s, oblique with "
                   "spins, overlaps beyond delta*_max (elastic there) and slides",
    "contact": HYSTERESIS_CONTACT,
    "timestep": 1e-6, "steps": 1500, "dump_every": 50, **ZERO_GRAVITY_PAIRS, **DEFAULT_OPTIONS,
    "materials": [GLASS, ORE, STEEL], "interactions": HYSTERESIS,
    "particles": _approaching_pair(1, (0.0, 0.0, 0.0), "ore", 0.0025, "ore", 0.0025, 0.3, 1e-6,
                                   0.0)
    + _approaching_pair(3, (0.0, 0.006, 0.0), "glass", 0.002, "ore", 0.003, 0.8, 1e-6, 0.0006,
                        spins=((0.0, 40.0, -20.0), (10.0, 0.0, 30.0))),
}
SUB_MODEL_CASES["hysteresis_adhesive_pair"] = {
    "description": "model hooke/hysteresis: a glass pair meeting at 0.1 m/s sticks (the "
                   "adhesive branch pulls it back, lowering the largest overlap, and it "
                   "settles on an unloading line); a second one at 0.05 m/s, slightly oblique "
                   "with spin, deforms less and escapes the adhesion",
    "contact": HYSTERESIS_CONTACT,
    "timestep": 1e-6, "steps": 4000, "dump_every": 100, **ZERO_GRAVITY_PAIRS, **DEFAULT_OPTIONS,
    "materials": [GLASS, ORE, STEEL], "interactions": HYSTERESIS,
    "particles": _approaching_pair(1, (0.0, 0.0, 0.0), "glass", 0.002, "glass", 0.002, 0.1,
                                   1e-6, 0.0)
    + _approaching_pair(3, (0.0, 0.006, 0.0), "glass", 0.002, "glass", 0.002, 0.05, 1e-6,
                        0.0002, spins=((0.0, 0.0, 20.0), (0.0, 0.0, 0.0))),
}
SUB_MODEL_CASES["hysteresis_plane_walls"] = {
    "description": "model hooke/hysteresis under gravity, limitForce on (which LIGGGHTS 3.8 "
                   "does not apply to this model): a glass sphere dropped on a plane floor "
                   "stays on it (plastic and adhesive) and rolls; an ore sphere thrown with "
                   "spin against a plane side wall bounces off it and falls to the floor",
    "contact": HYSTERESIS_CONTACT,
    "timestep": 1e-6, "steps": 20000, "dump_every": 500, **ON_THE_FLOOR,
    "limit_force": True, "tangential_damping": True,
    "materials": [GLASS, ORE, STEEL], "interactions": HYSTERESIS,
    "walls": [{"axis": "z", "coordinate": 0.0, "side": 1, "material": "steel"},
              {"axis": "x", "coordinate": 0.03, "side": -1, "material": "steel"}],
    "particles": [_sphere(1, "glass", 0.002, (0.004, 0.0, 0.0010001), (0.05, 0.0, -0.3),
                          (0.0, 20.0, 0.0)),
                  _sphere(2, "ore", 0.003, (0.0283, 0.004, 0.004), (0.4, -0.1, -0.1),
                          (50.0, 100.0, 0.0))],
}
SUB_MODEL_CASES["hysteresis_mesh_floor_and_wall"] = {
    "description": "model hooke/hysteresis on a triangle mesh: a glass sphere dropped on the "
                   "floor near its diagonal edge stays on it and rolls; an ore sphere thrown "
                   "at the foot of the wall bounces off the floor, then off the wall",
    "contact": HYSTERESIS_CONTACT,
    "timestep": 1e-6, "steps": 20000, "dump_every": 500, **ON_THE_FLOOR, **DEFAULT_OPTIONS,
    "materials": [GLASS, ORE, STEEL], "interactions": HYSTERESIS,
    "walls": [_floor_and_wall_mesh(0.03, 0.01, 0.01)],
    "particles": [_sphere(1, "glass", 0.002, (0.010, -0.003, 0.0010001), (0.02, 0.0, -0.3),
                          (0.0, 10.0, 5.0)),
                  _sphere(2, "ore", 0.003, (0.0265, -0.004, 0.0018), (0.3, 0.05, -0.2),
                          (0.0, 50.0, 20.0))],
}
CASES.update(SUB_MODEL_CASES)


def _cylinder(axis, radius, centre, shear=None):
    """A LIGGGHTS `xcylinder`/`ycylinder`/`zcylinder` primitive of steel: `centre` = the two
    other coordinates of its axis (in x, y, z order), `shear` = (dim, vshear) or None."""
    wall = {"cylinder": axis, "radius": radius, "centre": list(centre), "material": "steel"}
    if shear is not None:
        wall["shear"] = list(shear)
    return wall


# the cylinder walls (LIGGGHTS fix wall/gran primitive, touched from inside and outside)
CYLINDER_CASES = {
    "cylinder_inside_and_outside_impacts": {
        "description": "a zcylinder (off the origin) struck obliquely with spin from inside by "
                       "a glass and an ore sphere and from outside by a third; no gravity",
        "timestep": 1e-6, "steps": 6000, "dump_every": 200, "gravity": [0.0, 0.0, 0.0],
        "skin": 5e-4, "box": [[-0.03, -0.03, -0.01], [0.03, 0.03, 0.01]],
        **DEFAULT_OPTIONS, "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [_cylinder("z", 0.01, (0.001, -0.0005))],
        "particles": [
            _sphere(1, "glass", 0.002, (0.0075, 0.002, 0.0), (0.5, 0.3, 0.05),
                    (20.0, -30.0, 80.0)),
            _sphere(2, "ore", 0.003, (-0.004, -0.004, 0.001), (-0.4, -0.45, 0.0),
                    (0.0, 40.0, -60.0)),
            _sphere(3, "glass", 0.002, (0.001, 0.0118, -0.001), (0.1, -0.4, 0.0),
                    (50.0, 0.0, 10.0))],
    },
    "cylinder_rolling_inside_epsd2": {
        "description": "rolling_friction epsd2: under gravity across a zcylinder's axis, two "
                       "spheres set down inside it sliding and spinning roll to and fro at "
                       "the bottom and come to rest",
        "contact": {"rolling_friction": "epsd2"},
        "timestep": 2e-6, "steps": 25000, "dump_every": 500, "gravity": [0.0, -9.81, 0.0],
        "skin": 5e-4, "box": [[-0.015, -0.015, -0.01], [0.015, 0.015, 0.01]],
        **DEFAULT_OPTIONS, "materials": [GLASS, ORE, STEEL], "interactions": ROLLING,
        "walls": [_cylinder("z", 0.01, (0.0, 0.0))],
        "particles": [
            _sphere(1, "glass", 0.002, (0.0, -0.0089999, 0.002), (0.15, 0.0, 0.02),
                    (0.0, 0.0, 30.0)),
            _sphere(2, "ore", 0.003, (-0.006, -0.006, -0.003), (0.0, 0.0, 0.0),
                    (10.0, 0.0, -40.0))],
    },
    "cylinders_x_y_z_sliding": {
        "description": "under gravity, a zcylinder whose surface slides along its axis at 0.2 "
                       "m/s (LIGGGHTS shear z 0.2) drags two spheres set down inside it; a "
                       "ycylinder at rest is struck from outside by a third sphere, an "
                       "xcylinder from inside by a fourth",
        "timestep": 2e-6, "steps": 20000, "dump_every": 500, "gravity": [0.0, -9.81, 0.0],
        "skin": 5e-4, "box": [[-0.05, -0.05, -0.05], [0.05, 0.05, 0.05]],
        **DEFAULT_OPTIONS, "materials": [GLASS, ORE, STEEL], "interactions": WITH_STEEL,
        "walls": [_cylinder("z", 0.012, (0.0, 0.0), ("z", 0.2)),
                  _cylinder("y", 0.004, (0.0, 0.03)),
                  _cylinder("x", 0.008, (-0.03, 0.03))],
        "particles": [
            _sphere(1, "glass", 0.002, (0.0, -0.0109999, 0.0)),
            _sphere(2, "ore", 0.003, (0.003, -0.01, 0.004), (0.0, 0.0, 0.0),
                    (0.0, 0.0, -20.0)),
            _sphere(3, "glass", 0.002, (0.0365, 0.01, 0.0005), (-0.3, 0.0, 0.0),
                    (0.0, 10.0, 0.0)),
            _sphere(4, "ore", 0.003, (0.0, -0.0325, 0.0305), (0.1, -0.2, 0.05),
                    (0.0, 0.0, 0.0))],
    },
}
CASES.update(CYLINDER_CASES)

# the per-pair coefficients of the sub-models: the key of a case's interaction (and of
# fragdem's set_interaction) and the LIGGGHTS property/global (peratomtypepair)
INTERACTION_KEYS = {"rolling_friction": "coefficientRollingFriction",
                    "rolling_viscous_damping": "coefficientRollingViscousDamping",
                    "cohesion_energy_density": "cohesionEnergyDensity",
                    "max_elastic_stiffness_ratio": "coefficientMaxElasticStiffness",
                    "adhesion_stiffness_ratio": "coefficientAdhesionStiffness",
                    "plasticity_depth": "coefficientPlasticityDepth"}
# the normal models with a characteristic velocity (LIGGGHTS characteristicVelocity)
WITH_CHARACTERISTIC_VELOCITY = ("hooke", "hooke/hysteresis")
# a case's `contact` settings and their defaults (the model of the cases without them)
CONTACT_DEFAULTS = {"normal": "hertz", "tangential": "history", "rolling_friction": "off",
                    "cohesion": "off"}


def contact_settings(case):
    """The contact sub-models of a case (`contact`, defaults for what it leaves out); a hooke
    or hooke/hysteresis case must give its `characteristic_velocity` (m/s, LIGGGHTS
    characteristicVelocity)."""
    contact = {**CONTACT_DEFAULTS, **case.get("contact", {})}
    if (contact["normal"] in WITH_CHARACTERISTIC_VELOCITY
            and "characteristic_velocity" not in contact):
        raise ValueError(f"a case with normal model {contact['normal']} needs "
                         "contact.characteristic_velocity")
    return contact


def build_simulation(case, normal=None, skin=None):
    """The case as a fragdem simulation (with another normal model than the case's, e.g.
    hertz/fragmentation/bruchmueller for a hertz case, and another neighbour skin if
    ``normal`` and ``skin`` are given)."""
    import fragdem
    import fragdem.motion

    normal = contact_settings(case)["normal"] if normal is None else normal
    sim = fragdem.Simulation(timestep=case["timestep"], gravity=case["gravity"],
                             skin=case["skin"] if skin is None else skin)
    for material in case["materials"]:
        sim.add_material(material["name"], density=material["density"],
                         youngs_modulus=material["youngs_modulus"],
                         poissons_ratio=material["poissons_ratio"])
    for entry in case["interactions"]:
        # the sub-models' per-pair coefficients only where the case gives them
        extra = {key: entry[key] for key in INTERACTION_KEYS if key in entry}
        sim.set_interaction(entry["a"], entry["b"], restitution=entry["restitution"],
                            friction=entry["friction"], **extra)
    contact = contact_settings(case)
    options = {}
    if contact["normal"] in WITH_CHARACTERISTIC_VELOCITY:
        options["characteristic_velocity"] = contact["characteristic_velocity"]
    for kind in ("rolling_friction", "cohesion"):
        if contact[kind] != "off":
            options[kind] = contact[kind]
    sim.contact_model = fragdem.ContactModel(normal=normal, tangential=contact["tangential"],
                                             limit_force=case["limit_force"],
                                             tangential_damping=case["tangential_damping"],
                                             **options)
    if any(case.get("periodic", [False] * 3)):
        (lower, upper) = case["box"]
        sim.set_domain(lower, upper, periodic=tuple(case["periodic"]))
    for wall in case["walls"]:
        if "vertices" in wall:
            # a LIGGGHTS fix mesh/surface, turned by fix move/mesh rotate (omega = 2 pi / period)
            motion = None
            if "rotation" in wall:
                rotation = wall["rotation"]
                motion = fragdem.motion.Rotation(rotation["point"], rotation["axis"],
                                                 2.0 * math.pi / rotation["period"])
            sim.add_mesh_wall((np.asarray(wall["vertices"]), np.asarray(wall["triangles"])),
                              material=wall["material"], motion=motion)
            continue
        if "cylinder" in wall:
            sim.add_cylinder_wall(cylinder_point(wall), wall["cylinder"], wall["radius"],
                                  wall["material"], **cylinder_surface_motion(wall))
            continue
        # a LIGGGHTS xplane/yplane/zplane primitive; fragdem planes are one-sided, with the
        # normal towards the particles
        axis = "xyz".index(wall["axis"])
        point, normal_vector = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        point[axis] = wall["coordinate"]
        normal_vector[axis] = float(wall["side"])
        sim.add_wall(fragdem.PlaneWall(point=tuple(point), normal=tuple(normal_vector),
                                       material=wall["material"],
                                       velocity=tuple(wall.get("velocity", (0.0, 0.0, 0.0)))))
    for particle in case["particles"]:
        sim.add_particles([particle["position"]], 0.5 * particle["diameter"],
                          particle["material"], velocities=[particle["velocity"]],
                          angular_velocities=[particle["angular_velocity"]])
    return sim


# the axes of a cylinder's `centre` (LIGGGHTS' c1 c2): the other two in cyclic order, which
# puts a ycylinder's c1 on z and c2 on x (measured with LIGGGHTS 3.8)
CENTRE_AXES = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}


def cylinder_point(wall):
    """The point of a case's cylinder on its axis (`centre`: LIGGGHTS' c1 c2)."""
    point = [0.0, 0.0, 0.0]
    for axis, coordinate in zip(CENTRE_AXES[wall["cylinder"]], wall["centre"]):
        point[axis] = float(coordinate)
    return tuple(point)


def cylinder_surface_motion(wall):
    """fragdem's surface motion of a case's cylinder from LIGGGHTS' `shear dim vshear`: along
    the axis it slides the surface (axial_velocity = vshear, matched step for step). Across
    the axis LIGGGHTS 3.8 turns an x- or zcylinder at vshear rad/s about +axis (measured, not
    the surface speed its documentation says) with the wall velocity taken at the particle's
    centre, and a ycylinder otherwise; fragdem takes the velocity of the surface at the contact
    point, so the reference cases do not turn cylinders (docs/physics.md)."""
    if "shear" not in wall:
        return {}
    dim, speed = wall["shear"]
    if dim != wall["cylinder"]:
        raise ValueError(f"shear {dim} on an {wall['cylinder']}cylinder: a turning cylinder "
                         "differs from LIGGGHTS by design (docs/physics.md)")
    return {"axial_velocity": float(speed)}


def state_by_id(sim, ids):
    """fragdem's state in the columns of a LIGGGHTS frame after the id (COLUMNS[1:]), a row
    per id in ``ids`` order."""
    particles = sim.particles
    row_of_id = {int(identifier): row for row, identifier in enumerate(particles.ids)}
    rows = [row_of_id[int(identifier)] for identifier in ids]
    return np.column_stack([particles.positions, particles.velocities,
                            particles.angular_velocities, particles.forces,
                            particles.torques])[rows]


def fragdem_frames(case, steps):
    """{step: state_by_id} of fragdem at the given steps (ids 1..n)."""
    sim = build_simulation(json.loads(json.dumps(case)))
    ids = [particle["id"] for particle in case["particles"]]
    frames, done = {}, 0
    for step in sorted(steps):
        if step > done:
            sim.run(step - done, progress=False)
            done = step
        frames[step] = state_by_id(sim, ids)
    return frames


def show_differences(executable):
    """Measure the two differences from LIGGGHTS 3.8 that docs/physics.md describes."""
    # 1. a contact that opens and closes again: LIGGGHTS with a skin of 0.2 mm and of 10 nm
    bouncing = json.loads(json.dumps(CASES["pyramid_reopening"]))
    bouncing["steps"], bouncing["dump_every"] = 600, 600
    spins = {}
    for skin in (2e-4, 1e-8):
        bouncing["skin"] = skin
        spins[skin] = run_liggghts(bouncing, executable)[600][:, 7:10]
    mine = fragdem_frames(bouncing, [600])[600][:, 6:9]
    print("bouncing pyramid after 600 steps, largest difference of the angular velocities:\n"
          f"  LIGGGHTS skin 0.2 mm against 10 nm: {np.abs(spins[2e-4] - spins[1e-8]).max():.3g}"
          f" rad/s\n  fragdem against LIGGGHTS 0.2 mm:   {np.abs(mine - spins[2e-4]).max():.3g}"
          f" rad/s\n  fragdem against LIGGGHTS 10 nm:    {np.abs(mine - spins[1e-8]).max():.3g}"
          " rad/s")
    # 2. a sphere rolling over a convex mesh edge
    step_case = json.loads(json.dumps(CASES["mesh_floor_and_wall"]))
    step_case["walls"] = [_step_mesh(0.012, 0.004, 0.01, 0.03)]
    step_case["box"] = [[0.0, -0.01, -0.005], [0.03, 0.01, 0.02]]
    step_case["particles"] = [{"id": 1, "material": "glass", "diameter": 0.002,
                               "position": [0.006, 0.001, 0.001], "velocity": [0.3, 0.0, 0.0],
                               "angular_velocity": [0.0, 300.0, 0.0]}]
    step_case["steps"], step_case["dump_every"] = 12000, 1
    theirs = run_liggghts(step_case, executable)
    mine = fragdem_frames(step_case, theirs)
    sphere = step_case["particles"][0]
    density = next(material["density"] for material in step_case["materials"]
                   if material["name"] == sphere["material"])
    radius = 0.5 * sphere["diameter"]
    weight = density * 4.0 / 3.0 * math.pi * radius ** 3 * -step_case["gravity"][2]
    first = next(step for step in sorted(theirs)[1:]
                 if abs(theirs[step][0, 12] - mine[step][0, 11]) > 1e-6 * weight)
    print(f"sphere rolling over a convex mesh edge at x = 0.012 m (m g = {weight:.3e} N): forces "
          f"part at step {first}, centre at x = {theirs[first][0, 1]:.6f} m, overlap "
          f"{radius - theirs[first][0, 3]:.2g} m;\n  the normal force there: LIGGGHTS "
          f"{theirs[first][0, 12] + weight:.3e} N, fragdem {mine[first][0, 11] + weight:.3e} N;"
          f" velocities after {step_case['steps']} steps differ by "
          f"{np.abs(theirs[12000][0, 4:7] - mine[12000][0, 3:6]).max():.2g} m/s")


def _atom_types(case):
    return {material["name"]: index + 1 for index, material in enumerate(case["materials"])}


def liggghts_files(case):
    """The data file and the input deck of a case (texts), and {file name: text} of its
    meshes (ASCII STL)."""
    types = _atom_types(case)
    density = {material["name"]: material["density"] for material in case["materials"]}
    (xlo, ylo, zlo), (xhi, yhi, zhi) = case["box"]
    particles = case["particles"]
    data = [f"fragdem reference case\n\n{len(particles)} atoms\n{len(types)} atom types\n",
            f"{xlo!r} {xhi!r} xlo xhi\n{ylo!r} {yhi!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi\n",
            "Atoms\n"]
    data += [f"{p['id']} {types[p['material']]} {p['diameter']!r} {density[p['material']]!r} "
             + " ".join(repr(float(c)) for c in p["position"]) for p in particles]
    data += ["\nVelocities\n"]
    data += [f"{p['id']} " + " ".join(repr(float(c)) for c in p["velocity"] + p["angular_velocity"])
             for p in particles]

    names = [material["name"] for material in case["materials"]]
    pair_values = {}
    for entry in case["interactions"]:
        pair_values[(entry["a"], entry["b"])] = pair_values[(entry["b"], entry["a"])] = entry
    missing = [pair for pair in itertools.product(names, names) if pair not in pair_values]
    if missing:
        raise ValueError(f"case has no interaction for the material pairs {missing}")
    restitution = " ".join(repr(pair_values[(a, b)]["restitution"])
                           for a, b in itertools.product(names, names))
    friction = " ".join(repr(pair_values[(a, b)]["friction"])
                        for a, b in itertools.product(names, names))
    # the sub-models' per-pair coefficients, where the case's interactions give them
    pair_properties = []
    for key, liggghts_name in INTERACTION_KEYS.items():
        given = [key in entry for entry in case["interactions"]]
        if not any(given):
            continue
        if not all(given):
            raise ValueError(f"case gives {key} for some material pairs only")
        pair_properties.append(
            f"fix m{5 + len(pair_properties)} all property/global {liggghts_name} "
            f"peratomtypepair {len(names)} "
            + " ".join(repr(pair_values[(a, b)][key]) for a, b in itertools.product(names, names)))
    contact = contact_settings(case)
    if contact["normal"] in WITH_CHARACTERISTIC_VELOCITY:
        pair_properties.append("fix characteristic_velocity all property/global "
                               f"characteristicVelocity scalar "
                               f"{contact['characteristic_velocity']!r}")
    # LIGGGHTS wants the sub-models in the order model, tangential, cohesion, rolling_friction
    model = f"model {contact['normal']} tangential {contact['tangential']}"
    for kind in ("cohesion", "rolling_friction"):
        if contact[kind] != "off":
            model += f" {kind} {contact[kind]}"
    options = (f"limitForce {'on' if case['limit_force'] else 'off'} "
               f"tangential_damping {'on' if case['tangential_damping'] else 'off'}")
    gravity = np.asarray(case["gravity"], dtype=float)
    deck = [
        "atom_style granular", "atom_modify map array",
        "boundary " + " ".join("p" if flag else "f" for flag in case.get("periodic", [False] * 3)),
        "newton off",
        "communicate single vel yes", "units si", "read_data case.data",
        f"neighbor {case['skin']!r} bin", "neigh_modify delay 0 every 1 check yes",
        "fix m1 all property/global youngsModulus peratomtype "
        + " ".join(repr(m["youngs_modulus"]) for m in case["materials"]),
        "fix m2 all property/global poissonsRatio peratomtype "
        + " ".join(repr(m["poissons_ratio"]) for m in case["materials"]),
        f"fix m3 all property/global coefficientRestitution peratomtypepair {len(names)} "
        + restitution,
        f"fix m4 all property/global coefficientFriction peratomtypepair {len(names)} "
        + friction,
        *pair_properties,
        f"pair_style gran {model} {options}", "pair_coeff * *",
        f"timestep {case['timestep']!r}",
    ]
    meshes, motions = {}, []
    for index, wall in enumerate(case["walls"]):
        if "vertices" in wall:
            name = f"mesh{index}"
            meshes[f"{name}.stl"] = ascii_stl(name, wall["vertices"], wall["triangles"])
            deck.append(f"fix {name} all mesh/surface file {name}.stl type "
                        f"{types[wall['material']]}")
            if "rotation" in wall:
                rotation = wall["rotation"]
                motions.append(f"fix move{index} all move/mesh mesh {name} rotate origin "
                               + " ".join(repr(float(c)) for c in rotation["point"]) + " axis "
                               + " ".join(repr(float(c)) for c in rotation["axis"])
                               + f" period {rotation['period']!r}")
            continue
        if "cylinder" in wall:
            shear = (f" shear {wall['shear'][0]} {float(wall['shear'][1])!r}"
                     if "shear" in wall else "")
            deck.append(f"fix wall{index} all wall/gran {model} primitive "
                        f"type {types[wall['material']]} {wall['cylinder']}cylinder "
                        f"{float(wall['radius'])!r} "
                        + " ".join(repr(float(c)) for c in wall["centre"]) + f"{shear} {options}")
            continue
        deck.append(f"fix wall{index} all wall/gran {model} primitive "
                    f"type {types[wall['material']]} {wall['axis']}plane "
                    f"{wall['coordinate']!r}{_shear(wall)} {options}")
    if meshes:
        names = " ".join(name[:-4] for name in meshes)
        deck.append(f"fix meshes all wall/gran {model} mesh "
                    f"n_meshes {len(meshes)} meshes {names} {options}")
    deck += motions
    magnitude = float(np.linalg.norm(gravity))
    if magnitude > 0.0:
        direction = gravity / magnitude
        deck.append(f"fix gravity all gravity {magnitude!r} vector "
                    + " ".join(repr(float(c)) for c in direction))
    deck += ["fix integrate all nve/sphere",
             f"dump trajectory all custom {case['dump_every']} trajectory.txt " + " ".join(COLUMNS),
             "dump_modify trajectory sort id format \"%d" + " %.17g" * (len(COLUMNS) - 1) + "\"",
             f"run {case['steps']}"]
    return "\n".join(data) + "\n", "\n".join(deck) + "\n", meshes


def _shear(wall):
    """The LIGGGHTS `shear` keyword of a plane moving in its own plane along one axis."""
    velocity = wall.get("velocity")
    if velocity is None:
        return ""
    moving = [axis for axis, component in zip("xyz", velocity) if component != 0.0]
    if len(moving) != 1 or moving[0] == wall["axis"]:
        raise ValueError(f"wall velocity {velocity}: LIGGGHTS' shear moves a plane along one "
                         "axis within the plane")
    return f" shear {moving[0]} {velocity['xyz'.index(moving[0])]!r}"


def ascii_stl(name, vertices, triangles):
    """An ASCII STL file of a triangle mesh (the facet normals by the right-hand rule)."""
    vertices = np.asarray(vertices, dtype=float)
    lines = [f"solid {name}"]
    for triangle in triangles:
        a, b, c = vertices[list(triangle)]
        normal = np.cross(b - a, c - a)
        normal /= np.linalg.norm(normal)
        lines += [" facet normal " + " ".join(repr(float(v)) for v in normal), "  outer loop"]
        lines += ["   vertex " + " ".join(repr(float(v)) for v in point) for point in (a, b, c)]
        lines += ["  endloop", " endfacet"]
    return "\n".join(lines + [f"endsolid {name}"]) + "\n"


def read_dump(path):
    """{step: (n, len(COLUMNS)) array} from a LIGGGHTS dump custom file."""
    frames = {}
    for block in Path(path).read_text().split("ITEM: TIMESTEP\n")[1:]:
        rows = block.splitlines()
        step, count = int(rows[0]), int(rows[2])
        frames[step] = np.array([[float(value) for value in row.split()]
                                 for row in rows[8:8 + count]])
    return frames


def liggghts_version(executable):
    """The version line LIGGGHTS prints at start ('LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, ..')."""
    with tempfile.TemporaryDirectory() as folder:
        Path(folder, "in.empty").write_text("units si\n")
        output = subprocess.run([executable, "-in", "in.empty", "-log", "none"], cwd=folder,
                                capture_output=True, text=True, check=True).stdout
    return next((line.strip() for line in output.splitlines() if "Version" in line), "unknown")


def run_liggghts(case, executable="liggghts"):
    """Run LIGGGHTS on a case; returns {step: frame}."""
    data, deck, meshes = liggghts_files(case)
    with tempfile.TemporaryDirectory() as folder:
        Path(folder, "case.data").write_text(data)
        Path(folder, "in.case").write_text(deck)
        for name, text in meshes.items():
            Path(folder, name).write_text(text)
        # (the screen output goes to a file: with -screen none, LIGGGHTS 3.8 crashes reading
        # a mesh)
        result = subprocess.run([executable, "-in", "in.case", "-log", "log.txt",
                                 "-screen", "screen.txt"], cwd=folder, capture_output=True,
                                text=True)
        if result.returncode != 0:
            log = Path(folder, "log.txt")
            tail = log.read_text()[-2000:] if log.exists() else result.stderr
            raise RuntimeError(f"LIGGGHTS failed (exit {result.returncode}):\n{tail}")
        frames = read_dump(Path(folder, "trajectory.txt"))
    expected = list(range(0, case["steps"] + 1, case["dump_every"]))
    if sorted(frames) != expected:
        raise RuntimeError(f"LIGGGHTS dumped the steps {sorted(frames)}, expected {expected}")
    if any(frame.shape[0] != len(case["particles"]) for frame in frames.values()):
        raise RuntimeError("LIGGGHTS lost particles: make the case's box larger")
    return frames


def reference_text(case, version, frames):
    """The JSON of a reference file: the case, the LIGGGHTS version, the columns and the frames
    ({step: rows}), one atom per line (numbers as Python writes them: they read back exactly)."""
    frame_texts = []
    for step, frame in sorted(frames.items()):
        rows = ",\n".join("   " + json.dumps(row) for row in frame.tolist())
        frame_texts.append(f'  "{step}": [\n{rows}]')
    return ('{\n "case": ' + json.dumps(case, indent=1).replace("\n", "\n ")
            + f',\n "liggghts": {json.dumps(version)},\n "columns": {json.dumps(list(COLUMNS))},'
            + '\n "frames": {\n' + ",\n".join(frame_texts) + "\n }\n}\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true",
                        help=f"write the reference files into {REFERENCE_FOLDER}")
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), default=sorted(CASES))
    parser.add_argument("--liggghts", default="liggghts", help="LIGGGHTS executable")
    parser.add_argument("--differences", action="store_true",
                        help="measure the two differences from LIGGGHTS that docs/physics.md "
                             "describes (runs fragdem too)")
    parser.add_argument("--tolerance", type=float, default=0.0,
                        help="largest difference from the stored frames that compares as the "
                             "same (default 0: the same LIGGGHTS gives the same numbers)")
    args = parser.parse_args(argv)
    if shutil.which(args.liggghts) is None:
        parser.error(f"--liggghts {args.liggghts!r} is not an executable on PATH "
                     "(apt-get install -y liggghts)")
    version = liggghts_version(args.liggghts)
    print(version)
    if args.differences:
        show_differences(args.liggghts)
        return 0
    mismatches = []
    for name in args.cases:
        case = CASES[name]
        frames = run_liggghts(case, args.liggghts)
        path = REFERENCE_FOLDER / f"{name}.json"
        if args.write:
            REFERENCE_FOLDER.mkdir(parents=True, exist_ok=True)
            path.write_text(reference_text(case, version, frames))
            print(f"{name}: {len(frames)} frames written to {path}")
            continue
        stored = json.loads(path.read_text())
        same_steps = sorted(stored["frames"]) == sorted(str(step) for step in frames)
        largest = max(float(np.max(np.abs(np.asarray(stored["frames"][str(step)]) - frame)))
                      for step, frame in frames.items()) if same_steps else math.inf
        same_case = stored["case"] == json.loads(json.dumps(case))
        same_version = stored.get("liggghts") == version
        notes = [note for note, fine in (
            (" (the stored case differs from this script: --write)", same_case),
            (f" (stored by another LIGGGHTS: {stored.get('liggghts')!r})", same_version),
            (" (the stored frames are of other steps)", same_steps)) if not fine]
        print(f"{name}: largest difference from {path.name}: {largest:.3g}" + "".join(notes))
        if not (same_case and same_steps and largest <= args.tolerance):
            mismatches.append(name)
    if mismatches:
        print(f"differ from the stored files: {', '.join(mismatches)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
