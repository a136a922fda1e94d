"""Case files: a whole simulation described in TOML, validated completely before anything runs.

A case file has the sections ``[simulation]``, ``[domain]`` (optional), ``[contact_model]``
(optional), ``[[materials]]``, ``[[interactions]]``, ``[[walls]]``, ``[[meshes]]``,
``[[particles]]``, ``[[feeds]]`` and ``[output]`` (optional); all values are SI units.  See
``fragdem/data/default_case.toml`` for a complete example and the pydantic models below for
every key.

Validation happens in three layers, each of which reports problems as
:class:`fragdem.errors.ValidationError` whose message names the full key path (for example
``materials[0].youngs_modulus``), the offending value and what is allowed:

1. structure and types (pydantic models with ``extra="forbid"`` and strict types: booleans must
   be ``true``/``false``, integers must be integers; unknown keys name the closest valid key);
2. cross-checks of the parsed case (:func:`parse_case`): referenced materials exist, every pair
   of materials that can touch has an interaction, exactly one of ``steps``/``duration``,
   which keys go together for each wall type and particle group kind, size distributions;
3. building (:func:`build_simulation`): particle tables are read, regions are filled, and the
   initial state is checked by the simulation itself (overlaps, particles behind walls).

The LIGGGHTS / seed-document names are accepted as aliases (``youngsModulus``,
``poissonsRatio``, ``breakageE0timesD``, ``breakageProbabilityParam``, ``breakageSizeParam``,
``energyDissipationCoeff``, ``coefficientRestitution``, ``coefficientFriction``, ``limitForce``,
``tangentialDamping``, ``unresolvedFragmentation``); giving both names of one key is an error.

Particle groups (``[[particles]]``) are one of: ``file`` (a particle table,
:mod:`fragdem.io.particle_table`; its ``material`` column may replace the group's ``material``,
its velocity columns are used unless the group gives ``velocity``, a ``mass`` column must agree
with the density), ``positions`` with ``radius`` or ``radii``, or ``insert`` (``region``,
``distribution`` for :func:`fragdem.insertion.size_distribution_from_dict`, ``count`` or
``volume_fraction``, ``seed``, ``max_attempts``). ``held = true`` holds a group for the whole
run: no force acts on its particles and no contact sees them (LIGGGHTS atoms that no fix
nve/sphere integrates, when no other particle reaches them).

Walls: ``[[walls]]`` are planes (``type = "plane"``), boxes of planes (``type = "box"``) or
infinite cylinders (``type = "cylinder"``, :class:`WallSection`);
``[[meshes]]`` are triangle-mesh walls read from a file (``file``, ``material``, optional
``name``, ``scale`` = 1, ``max_contacts`` = 4, ``merge_cosine``; :class:`MeshSection`). Both
take an optional ``motion`` table whose ``type`` picks its keys (:mod:`fragdem.motion`,
converted by :func:`fragdem.motion.motion_from_spec`)::

    motion = {type = "constant_velocity", velocity = [vx, vy, vz]}                   # m/s
    motion = {type = "rotation", point = [..], axis = [..], angular_velocity = w}   # rad/s
    motion = {type = "rotation", point = [..], axis = [..], rpm = n}                # 1/min
    motion = {type = "vibration", amplitude = [..], frequency = f, phase = 0.0}     # m, Hz, rad

Planes and boxes cannot rotate; a plane takes ``velocity`` or ``motion``, not both.
``[output] wall_loads = true/false/"auto"`` adds per-wall force, torque and drive power columns
to thermo.csv (``"auto"``, the default: when a wall moves or a mesh wall exists).

Relative paths of particle tables (``particles[i].file``) and mesh files (``meshes[i].file``) are
relative to the folder of the case file; ``output.directory`` is relative to the current working
directory.  The ``case.toml`` written into the output folder is the normalised case that ran
(canonical key names, defaults filled in, command-line overrides applied, particle table and
mesh paths absolute); it loads again with :func:`load_case`.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import tomllib
import types
import typing
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import annotated_types
import numpy as np
import pydantic
from pydantic import AliasChoices, BaseModel, BeforeValidator, ConfigDict, Field, Strict, \
    AllowInfNan
from pydantic_core import PydanticCustomError

from .. import validation
from ..contact.model import (COHESION_MODELS, FINES_MODES, GLOBAL_PARAMETERS, NORMAL_MODELS,
                             ROLLING_FRICTION_MODELS, TANGENTIAL_MODELS, ContactModel)
from ..contact.submodels.base import Parameter
from ..contact.submodels.registry import SLOTS as _SLOTS
from ..materials import PAIR_PARAMETERS
from ..errors import SimulationError, ValidationError
from ..fragmentation.registry import BRUCHMUELLER
from ..materials import BASIS_KEYS, ENERGY_BASES, breakage_keys_problem
from ..mesh import DEFAULT_MERGE_COSINE
from ..motion import MOTION_KEYS, PHASE_LIMIT, RPM, motion_from_spec

CHECKPOINT_NAME = "checkpoint.h5"

__all__ = ["Case", "CaseModel", "load_case", "parse_case", "build_simulation", "attach_outputs",
           "output_directory", "wall_lines", "MAX_PARTICLES"]

#: Largest number of particles a case may create (a guard against typos such as count = 1e9).
MAX_PARTICLES = 5_000_000

# -- value types -------------------------------------------------------------------------------
# Strict: no silent conversion of "1e7" (text) or true (boolean) to a number, or of 2.0 to an
# integer; floats accept integers (youngs_modulus = 10000000 is natural TOML).
Float = Annotated[float, Strict(), AllowInfNan(False)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Name = Annotated[str, Strict(), annotated_types.MinLen(1)]
Positive = Annotated[Float, annotated_types.Gt(0)]
NonNegative = Annotated[Float, annotated_types.Ge(0)]
Vector3 = Annotated[list[Float], annotated_types.Len(3, 3)]


def _contact_default(name: str):
    for item in dataclasses.fields(ContactModel):
        if item.name == name:
            return item.default
    raise KeyError(name)  # pragma: no cover - programming error


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


def _declared_type(parameter: Parameter, required: bool = False):
    """The case-file type of a sub-model parameter: a float in its declared range (None where
    it may be left out)."""
    bounds = []
    if parameter.low is not None:
        bounds.append(annotated_types.Gt(parameter.low) if parameter.low_open
                      else annotated_types.Ge(parameter.low))
    if parameter.high is not None:
        bounds.append(annotated_types.Lt(parameter.high) if parameter.high_open
                      else annotated_types.Le(parameter.high))
    number = Annotated[Float, *bounds] if bounds else Float
    return number if required else number | None


def _declared_field(parameter: Parameter, required: bool = False):
    """Its key, with the LIGGGHTS spelling as an alias."""
    return Field(... if required else None,
                 validation_alias=AliasChoices(parameter.name, parameter.liggghts_name),
                 description=f"{parameter.description} [{parameter.unit}]")


class SimulationSection(_Section):
    timestep: Positive
    gravity: Vector3 = [0.0, 0.0, 0.0]
    steps: Annotated[Int, annotated_types.Ge(0)] | None = None
    duration: Positive | None = None
    skin: Positive | None = None
    threads: Annotated[Int, annotated_types.Ge(1)] | None = None
    on_leave: Literal["remove", "error"] = "remove"
    # spatial sort of the particle rows every N steps (0: never); see fragdem.Simulation
    sort_every: Annotated[Int, annotated_types.Ge(0)] = 1000
    # several MPI ranks: the imbalance (largest owned count / mean) above which a neighbour
    # build cuts the sub-domains anew; see fragdem.Simulation.rebalance_threshold
    rebalance_threshold: Annotated[Float, annotated_types.Ge(1)] = 1.1
    # the largest initial overlap allowed, as a fraction of the smaller radius
    initial_overlap_tolerance: Annotated[Float, annotated_types.Gt(0),
                                         annotated_types.Lt(1)] = 0.01


class DomainSection(_Section):
    lower: Vector3
    upper: Vector3
    periodic: Annotated[list[Bool], annotated_types.Len(3, 3)] = [False, False, False]


class ContactModelSection(_Section):
    """Every field of :class:`fragdem.ContactModel`; defaults are the ContactModel defaults."""

    normal: Literal[NORMAL_MODELS] = _contact_default("normal")  # type: ignore[valid-type]
    tangential: Literal[TANGENTIAL_MODELS] = _contact_default("tangential")  # type: ignore
    rolling_friction: Literal[ROLLING_FRICTION_MODELS] = \
        _contact_default("rolling_friction")  # type: ignore[valid-type]
    cohesion: Literal[COHESION_MODELS] = _contact_default("cohesion")  # type: ignore
    # (the global parameters of the sub-models, as declared in fragdem.contact.submodels)
    characteristic_velocity: _declared_type(GLOBAL_PARAMETERS["characteristic_velocity"]) = \
        _declared_field(GLOBAL_PARAMETERS["characteristic_velocity"])
    limit_force: Bool = Field(_contact_default("limit_force"),
                              validation_alias=AliasChoices("limit_force", "limitForce"))
    tangential_damping: Bool = Field(_contact_default("tangential_damping"),
                                     validation_alias=AliasChoices("tangential_damping",
                                                                   "tangentialDamping"))
    unresolved_fragmentation: Bool = Field(
        _contact_default("unresolved_fragmentation"),
        validation_alias=AliasChoices("unresolved_fragmentation", "unresolvedFragmentation"))
    fragmentation_interval: Annotated[Int, annotated_types.Ge(1)] = \
        _contact_default("fragmentation_interval")
    max_fragments: Annotated[Int, annotated_types.Ge(2)] = _contact_default("max_fragments")
    growth_rate: Annotated[Float, annotated_types.Gt(0), annotated_types.Le(1)] = \
        _contact_default("growth_rate")
    growth_overlap_limit: Annotated[Float, annotated_types.Gt(0), annotated_types.Le(1)] = \
        _contact_default("growth_overlap_limit")
    min_breakage_diameter: Annotated[Float, annotated_types.Ge(0)] = \
        _contact_default("min_breakage_diameter")
    fines: Literal[FINES_MODES] = _contact_default("fines")  # type: ignore[valid-type]
    seed: Annotated[Int, annotated_types.Ge(0)] = _contact_default("seed")
    fragment_size_classes: Annotated[Int, annotated_types.Ge(1)] = \
        _contact_default("fragment_size_classes")
    psd_output_classes: Annotated[Int, annotated_types.Ge(1)] | None = \
        _contact_default("psd_output_classes")


class MaterialSection(_Section):
    name: Name
    density: Positive
    youngs_modulus: Positive = Field(validation_alias=AliasChoices("youngs_modulus",
                                                                   "youngsModulus"))
    # Poisson's ratio of an isotropic elastic solid: -1 < nu <= 0.5 (0.5: incompressible).
    poissons_ratio: Annotated[Float, annotated_types.Gt(-1), annotated_types.Le(0.5)] = Field(
        validation_alias=AliasChoices("poissons_ratio", "poissonsRatio"))
    breakage_e0_times_d: NonNegative | None = Field(
        None, validation_alias=AliasChoices("breakage_e0_times_d", "breakageE0timesD"))
    breakage_probability_param: NonNegative | None = Field(
        None, validation_alias=AliasChoices("breakage_probability_param",
                                            "breakageProbabilityParam"))
    breakage_size_param: Annotated[Float, annotated_types.Ge(0), annotated_types.Le(100)] | None \
        = Field(None, validation_alias=AliasChoices("breakage_size_param", "breakageSizeParam"))
    energy_dissipation_coeff: Annotated[Float, annotated_types.Gt(0), annotated_types.Le(1)] \
        | None = Field(None, validation_alias=AliasChoices("energy_dissipation_coeff",
                                                           "energyDissipationCoeff"))
    # the energy basis of the criterion (materials.py): absolute (seed document) or per unit
    # mass (Vogel and Peukert), with its threshold x d [J m/kg] and f_Mat [kg/(J m)]; not
    # given: absolute
    breakage_energy_basis: Literal[ENERGY_BASES] | None = None  # type: ignore[valid-type]
    breakage_min_specific_energy_times_d: NonNegative | None = None
    breakage_fmat: NonNegative | None = None


# [[interactions]]: the two materials, then every pair parameter the sub-models declare
# (restitution and friction required; the others where a chosen sub-model reads them, which
# _cross_check makes sure of)
InteractionSection = pydantic.create_model(
    "InteractionSection", __base__=_Section,
    materials=(Annotated[list[Name], annotated_types.Len(2, 2)], ...),
    **{name: (_declared_type(parameter, name in ("restitution", "friction")),
              _declared_field(parameter, name in ("restitution", "friction")))
       for name, parameter in PAIR_PARAMETERS.items()})


# -- wall motions (fragdem.motion): one table type per motion, chosen by its `type` key ----------
class ConstantVelocityMotion(_Section):
    """x(t) = x0 + velocity t [m/s]."""

    type: Literal["constant_velocity"]
    velocity: Vector3
    # the motion runs from start_time [s] (from where the wall is then) until end_time [s]
    start_time: NonNegative | None = None
    end_time: Positive | None = None


class RotationMotion(_Section):
    """Rotation about the axis through ``point`` along ``axis`` (right-hand rule) with
    ``angular_velocity`` [rad/s] or ``rpm`` [1/min] (exactly one; omega = rpm 2 pi / 60)."""

    type: Literal["rotation"]
    point: Vector3
    axis: Vector3
    angular_velocity: Float | None = None
    rpm: Float | None = None
    # the motion runs from start_time [s] (from where the wall is then) until end_time [s]
    start_time: NonNegative | None = None
    end_time: Positive | None = None


class VibrationMotion(_Section):
    """x(t) = x0 + amplitude (sin(2 pi frequency t + phase) - sin(phase)) [m, Hz, rad]."""

    type: Literal["vibration"]
    amplitude: Vector3
    frequency: Positive
    phase: Annotated[Float, annotated_types.Ge(-PHASE_LIMIT), annotated_types.Le(PHASE_LIMIT)] \
        = 0.0
    # the motion runs from start_time [s] (from where the wall is then) until end_time [s]
    start_time: NonNegative | None = None
    end_time: Positive | None = None


# the `type` key picks the table (errors then name the keys of that motion type)
MotionTable = Annotated[ConstantVelocityMotion | RotationMotion | VibrationMotion,
                          Field(discriminator="type")]
MOTION_TYPES = tuple(MOTION_KEYS)   # the keys of each table are those of fragdem.motion


def _motion(path: str, section):
    """The fragdem.motion object of a motion table (None for None); errors name ``path``."""
    if section is None:
        return None
    with _context(path):
        return motion_from_spec(section.model_dump(exclude_none=True), where=path)


WALL_KEYS = {"plane": ("type", "material", "point", "normal", "velocity", "motion", "name"),
             "box": ("type", "material", "lower", "upper", "open_top", "motion"),
             "cylinder": ("type", "material", "axis", "radius", "point", "side",
                          "angular_velocity", "axial_velocity", "name")}
WALL_REQUIRED = {"plane": ("point", "normal"), "box": ("lower", "upper"),
                 "cylinder": ("axis", "radius", "point")}


class WallSection(_Section):
    """``type = "plane"`` (point, normal, optional velocity or motion, and name) or
    ``type = "box"`` (lower, upper, optional open_top and motion): five or six planes bounding
    the box from inside (with a motion, all of them move together). Planes cannot rotate.
    ``type = "cylinder"`` (axis, radius, point on the axis, optional side, angular_velocity,
    axial_velocity and name): an infinite cylinder (LIGGGHTS primitive x/y/zcylinder)."""

    type: Literal["plane", "box", "cylinder"]
    axis: Literal["x", "y", "z"] | None = None
    radius: Positive | None = None
    side: Literal["both", "inside", "outside"] | None = None
    angular_velocity: Float | None = None
    axial_velocity: Float | None = None
    material: Name
    point: Vector3 | None = None
    normal: Vector3 | None = None
    velocity: Vector3 | None = None
    motion: MotionTable | None = None
    name: Annotated[str, Strict()] | None = None
    lower: Vector3 | None = None
    upper: Vector3 | None = None
    open_top: Bool | None = None


class MeshSection(_Section):
    """A triangle-mesh wall (fragdem.mesh.MeshWall) read from ``file`` (STL binary or ASCII,
    OBJ, or another format trimesh reads; relative to the case file's folder). ``scale``
    multiplies the file's coordinates (1e-3 for a file in mm); ``name`` defaults to the file
    name without its suffix; ``max_contacts`` is the number of simultaneous contacts of a
    sphere with this mesh (history slots); contacts whose normals have a cosine above
    ``merge_cosine`` are one contact."""

    file: Name
    material: Name
    name: Annotated[str, Strict()] | None = None
    scale: Positive = 1.0
    max_contacts: Annotated[Int, annotated_types.Ge(1), annotated_types.Le(32)] = 4
    merge_cosine: Annotated[Float, annotated_types.Gt(0), annotated_types.Lt(1)] = \
        DEFAULT_MERGE_COSINE
    motion: MotionTable | None = None
    # placement at load, after scale, in the order given ({move = [..]}, {scale = f},
    # {rotate = {axis = [..], angle_degrees = a}}; fragdem.mesh.apply_transforms)
    transforms: list[dict[str, Any]] = []
    # a conveyor belt: the surface moves at this velocity [m/s], the geometry stays
    surface_velocity: Vector3 = [0.0, 0.0, 0.0]
    # the time [s] from which the mesh is a wall (before it: it moves and is written, and
    # touches nothing)
    contacts_from: NonNegative = 0.0


REGION_KEYS = {"box": ("type", "lower", "upper"),
               "cylinder": ("type", "base_center", "axis", "radius", "height")}


class RegionSection(_Section):
    type: Literal["box", "cylinder"]
    lower: Vector3 | None = None
    upper: Vector3 | None = None
    base_center: Vector3 | None = None
    axis: Literal["x", "y", "z"] | None = None
    radius: Positive | None = None
    height: Positive | None = None


class InsertSection(_Section):
    region: RegionSection
    distribution: dict[str, Any]
    count: Annotated[Int, annotated_types.Ge(0), annotated_types.Le(MAX_PARTICLES)] | None = None
    volume_fraction: Annotated[Float, annotated_types.Gt(0), annotated_types.Lt(0.6)] | None = None
    seed: Annotated[Int, annotated_types.Ge(0)] = 0
    max_attempts: Annotated[Int, annotated_types.Ge(1), annotated_types.Le(1_000_000)] = 200
    # the spheres share count x max_attempts tries (LIGGGHTS maxattempt; fill_region)
    pooled_attempts: Bool = False
    # where the region cannot take them all: "error" (refuse the case) or "warn" (insert what
    # fits and say how many, as LIGGGHTS does)
    on_shortfall: Literal["error", "warn"] = "error"


class FaceSection(_Section):
    """The insertion face of a stream feed (LIGGGHTS insertion_face): a planar triangle mesh
    from ``file`` (relative to the case file's folder, ``scale`` as for [[meshes]]) or given
    by ``vertices`` [m] and ``triangles`` (vertex indices)."""

    file: Name | None = None
    scale: Positive | None = None
    vertices: list[Vector3] | None = None
    triangles: list[Annotated[list[Int], annotated_types.Len(3, 3)]] | None = None


FEED_MODES = ("region", "stream")
# keys of one mode only (the others are common to both)
FEED_MODE_KEYS = {"region": ("region", "top_up_count", "pooled_attempts"),
                  "stream": ("face", "extrude_length", "all_in")}


class FeedSection(_Section):
    """Continuous insertion during the run: ``mode = "region"`` (default) inserts into
    ``region`` every ``every`` steps (fragdem.feed.Feed); ``mode = "stream"`` is a stream
    through ``face`` as LIGGGHTS fix insert/stream (fragdem.stream.StreamFeed). At mass_rate
    [kg/s] or particle_rate [1/s], or (region mode) topping the region up to top_up_count
    particles at each packet; max_mass [kg] / max_count cap the total."""

    mode: Literal["region", "stream"] = "region"
    material: Name
    region: RegionSection | None = None
    face: FaceSection | None = None
    # the spheres' sizes, or (region mode) the shape of rigid clumps to feed instead
    distribution: dict[str, Any] | None = None
    clump: "ClumpShapeSection | None" = None
    mass_rate: Positive | None = None
    particle_rate: Positive | None = None
    top_up_count: Annotated[Int, annotated_types.Ge(1),
                            annotated_types.Le(MAX_PARTICLES)] | None = None
    pooled_attempts: Bool = False
    velocity: Vector3 = (0.0, 0.0, 0.0)
    every: Annotated[Int, annotated_types.Ge(1)] | None = None   # region mode: 100
    extrude_length: Positive | None = None
    max_mass: Positive | None = None
    max_count: Annotated[Int, annotated_types.Ge(1)] | None = None
    all_in: Bool = False
    seed: Annotated[Int, annotated_types.Ge(0)] = 0
    start_time: Annotated[Float, annotated_types.Ge(0)] = 0.0
    end_time: Positive | None = None
    max_attempts: Annotated[Int, annotated_types.Ge(1), annotated_types.Le(1_000_000)] = 200


PARTICLE_KINDS = ("file", "positions", "insert")


class ParticleGroupSection(_Section):
    """One group of particles: exactly one of ``file`` (a particle table), ``positions`` (with
    ``radius`` or ``radii``) or ``insert`` (a region filled by random sequential addition)."""

    material: Name | None = None
    file: Name | None = None
    positions: list[Vector3] | None = None
    radius: Positive | None = None
    radii: list[Positive] | None = None
    insert: InsertSection | None = None
    velocity: Vector3 | None = None
    # held: no force acts on the group's particles and no contact sees them for the whole run;
    # they keep their velocity (none given: they stay where they are). These are
    # fragdem.stream's held particles with a release time never reached; fragdem convert
    # writes it for the atoms that no fix nve/sphere of the deck integrates
    held: Bool = False


#: most clumps a case may create at the start, and most spheres a clump template may have
MAX_CLUMPS = 1_000_000
MAX_CLUMP_SPHERES = 1000
Vector4 = Annotated[list[Float], annotated_types.Len(4, 4)]


class ClumpShapeSection(_Section):
    """The shape of a rigid clump (fragdem.ClumpTemplate): sphere ``centres`` and ``radii``,
    or a closed triangle ``mesh`` file (relative to the case file; ``mesh_scale``) filled with
    inscribed spheres to ``volume_tolerance`` (fragdem.clumps.from_mesh.template_from_mesh,
    with ``grid`` and ``max_spheres``)."""

    centres: Annotated[list[Vector3], annotated_types.MinLen(1),
                       annotated_types.MaxLen(MAX_CLUMP_SPHERES)] | None = None
    radii: Annotated[list[Positive], annotated_types.MinLen(1),
                     annotated_types.MaxLen(MAX_CLUMP_SPHERES)] | None = None
    mesh: Name | None = None
    mesh_scale: Positive = 1.0
    volume_tolerance: Annotated[Float, annotated_types.Gt(0), annotated_types.Le(0.5)] = 0.05
    grid: Annotated[Int, annotated_types.Ge(4), annotated_types.Le(200)] = 40
    max_spheres: Annotated[Int, annotated_types.Ge(1),
                           annotated_types.Le(MAX_CLUMP_SPHERES)] = 400


FeedSection.model_rebuild()   # (its clump shape is declared here, after it)


class ClumpInsertSection(_Section):
    """Clumps placed in a region by random sequential addition with random orientations
    (fragdem.clumps.insertion.fill_region_with_clumps): exactly one of ``count`` and
    ``volume_fraction``."""

    region: RegionSection
    count: Annotated[Int, annotated_types.Ge(0), annotated_types.Le(MAX_CLUMPS)] | None = None
    volume_fraction: Annotated[Float, annotated_types.Gt(0), annotated_types.Lt(0.6)] | None = None
    seed: Annotated[Int, annotated_types.Ge(0)] = 0
    max_attempts: Annotated[Int, annotated_types.Ge(1), annotated_types.Le(1_000_000)] = 200
    on_shortfall: Literal["error", "warn"] = "error"


class ClumpGroupSection(ClumpShapeSection):
    """One group of rigid clumps of one shape (fragdem.clumps): the template (its sphere
    ``centres`` and ``radii`` in any frame, moved to its centre of mass and principal axes,
    or a ``mesh``: ClumpShapeSection), and either the clumps' centres of mass ``positions``
    with their ``orientations`` (unit quaternions (w, x, y, z), one per position) or
    ``random_orientations`` (a seed), or ``insert`` (a region fill, random orientations)."""

    material: Name
    positions: Annotated[list[Vector3], annotated_types.MinLen(1),
                         annotated_types.MaxLen(MAX_CLUMPS)] | None = None
    insert: ClumpInsertSection | None = None
    orientations: list[Vector4] | None = None
    random_orientations: Annotated[Int, annotated_types.Ge(0)] | None = None
    velocity: Vector3 | None = None
    angular_velocity: Vector3 | None = None


def _true_false_or_auto(value):
    """true, false or "auto" exactly (1, 0 or "yes" are refused, not converted)."""
    if isinstance(value, bool) or (isinstance(value, str) and value == "auto"):
        return value
    raise PydanticCustomError("fragdem_value", "must be {allowed}",
                              {"allowed": 'true, false or "auto"'})


class OutputSection(_Section):
    directory: Name = "fragdem_output"
    vtk_every: Annotated[Int, annotated_types.Ge(0)] = 1000
    thermo_every: Annotated[Int, annotated_types.Ge(0)] = 100
    # per-wall force/torque/power columns in thermo.csv: "auto" = when a wall moves or a mesh
    # wall exists (fragdem.mesh.walls_move_or_meshes)
    wall_loads: Annotated[Bool | Literal["auto"], BeforeValidator(_true_false_or_auto)] = "auto"
    psd_every: Annotated[Int, annotated_types.Ge(0)] | None = None   # default: thermo_every
    psd_materials: list[Name] | None = None   # only these materials in psd.csv (default: all)
    checkpoint_every: Annotated[Int, annotated_types.Ge(0)] = 10000  # 0 disables
    events: Bool = True           # breakage events table (with fragmentation)
    progress: Bool | None = None


class ConversionNoteSection(_Section):
    """One command of a converted deck that was not translated, or was translated with a
    difference (fragdem.convert): its line, its text, its kind and what it would have done."""

    line: Annotated[Int, annotated_types.Ge(0)]
    command: Annotated[str, Strict()]
    kind: Literal["untranslated", "approximated", "ignored"]
    effect: Annotated[str, Strict()]


class ConversionSection(_Section):
    """Where a case converted by ``fragdem convert`` came from, and its notes (printed by
    ``fragdem run`` at the start; they change nothing in the run)."""

    source: Name
    notes: list[ConversionNoteSection] = []


class CaseModel(_Section):
    simulation: SimulationSection
    domain: DomainSection | None = None
    contact_model: ContactModelSection = ContactModelSection()
    materials: Annotated[list[MaterialSection], annotated_types.MinLen(1)]
    interactions: list[InteractionSection] = []
    walls: list[WallSection] = []
    meshes: list[MeshSection] = []
    # (none, when [[feeds]] insert every particle: checked when the case is built)
    particles: list[ParticleGroupSection] = []
    clumps: list[ClumpGroupSection] = []
    feeds: list[FeedSection] = []
    output: OutputSection = OutputSection()
    conversion: ConversionSection | None = None


# -- the validated case -----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Case:
    """A validated case: the pydantic model plus the folder that relative paths start from.

    ``source`` is the case file it was read from (None for text or a mapping).  Attributes of
    the model are available directly (``case.simulation.timestep``).
    """

    model: CaseModel
    base_dir: Path
    source: Path | None = None

    def __getattr__(self, name):
        if name in CaseModel.model_fields:
            return getattr(self.model, name)
        raise AttributeError(name)

    @property
    def steps(self) -> int:
        """Number of steps to run: ``steps``, or ``round(duration / timestep)``."""
        return _steps(self.model.simulation)

    def resolve(self, relative: str) -> Path:
        """A path of the case (particle table) relative to the case file's folder."""
        path = Path(relative).expanduser()
        return path if path.is_absolute() else self.base_dir / path

    def with_overrides(self, *, steps: int | None = None, threads: int | None = None,
                       output_directory: str | os.PathLike | None = None) -> Case:
        """A copy with ``steps`` (replacing ``duration``), ``threads`` or the output folder
        changed, validated like the original."""
        data = self.model.model_dump()
        if steps is not None:
            data["simulation"]["steps"] = steps
            data["simulation"]["duration"] = None
        if threads is not None:
            data["simulation"]["threads"] = threads
        if output_directory is not None:
            data["output"]["directory"] = os.fspath(output_directory)
        return _validated(data, self.base_dir, self.source)

    def to_dict(self) -> dict:
        """Plain data of the whole case (canonical key names, defaults filled in, particle
        table paths absolute) that :func:`parse_case` accepts again."""
        data = self.model.model_dump(exclude_none=True)
        for group in data["particles"] + data["meshes"]:
            if "file" in group:
                group["file"] = str(self.resolve(group["file"]).absolute())
        return data

    def to_toml(self) -> str:
        """The case as TOML text (see :meth:`to_dict`)."""
        header = "# fragdem case"
        if self.source is not None:
            header += f", normalised from {self.source}"
        return header + "\n" + dump_toml(self.to_dict())


# -- loading ----------------------------------------------------------------------------------


def load_case(path: str | os.PathLike) -> Case:
    """Read and validate the TOML case file ``path``; raises ValidationError naming the file."""
    source = Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValidationError(f"case file {str(source)!r} does not exist") from None
    except OSError as error:
        raise ValidationError(f"case file {str(source)!r} cannot be read: "
                              f"{error.strerror or error}") from None
    except UnicodeDecodeError as error:
        raise ValidationError(f"case file {str(source)!r} is not UTF-8 text "
                              f"({error.reason})") from None
    try:
        return _parse(text, source.parent, source)
    except ValidationError as error:
        raise ValidationError(f"{source}: {error}") from error.__cause__


def parse_case(text_or_dict: str | Mapping, base_dir: str | os.PathLike = ".") -> Case:
    """Validate a case given as TOML text or as a mapping (the parsed TOML document).

    Relative particle table paths are resolved against ``base_dir``.
    """
    if isinstance(text_or_dict, os.PathLike):
        return load_case(text_or_dict)
    return _parse(text_or_dict, Path(base_dir), None)


def _parse(text_or_dict, base_dir: Path, source: Path | None) -> Case:
    if isinstance(text_or_dict, str):
        try:
            data = tomllib.loads(text_or_dict)
        except tomllib.TOMLDecodeError as error:
            raise ValidationError(f"invalid TOML: {error}") from None
    elif isinstance(text_or_dict, Mapping):
        data = dict(text_or_dict)
    else:
        raise ValidationError(f"case = {_show(text_or_dict)} must be TOML text or a mapping "
                              "(the parsed TOML document)")
    return _validated(data, base_dir, source)


def _validated(data, base_dir: Path, source: Path | None) -> Case:
    try:
        model = CaseModel.model_validate(data)
    except pydantic.ValidationError as error:
        raise ValidationError(_format_errors(error)) from None
    except (TypeError, ValueError, RecursionError) as error:  # pragma: no cover - defensive
        raise ValidationError(f"case cannot be read: {type(error).__name__}: {error}") from None
    case = Case(model=model, base_dir=Path(base_dir), source=source)
    _cross_check(case)
    return case


# -- pydantic errors -> messages ----------------------------------------------------------------


def _show(value, limit: int = 80) -> str:
    """repr of a value, TOML-style for booleans, shortened."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    else:
        try:
            text = repr(value)
        except Exception:  # pragma: no cover - exotic objects
            text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _unwrap(annotation):
    """(bare type, metadata) of an annotation: strips Annotated and Optional layers."""
    metadata = []
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            args = typing.get_args(annotation)
            annotation = args[0]
            metadata.extend(args[1:])
        elif origin in (typing.Union, types.UnionType):
            members = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
            if len(members) != 1:
                return annotation, metadata
            annotation = members[0]
        else:
            return annotation, metadata


def _keys_of(model: type[BaseModel]) -> dict[str, str]:
    """Every accepted key of a model (field names and aliases) -> field name."""
    keys = {}
    for name, info in model.model_fields.items():
        keys[name] = name
        alias = info.validation_alias
        if isinstance(alias, AliasChoices):
            for choice in alias.choices:
                if isinstance(choice, str):
                    keys[choice] = name
        elif isinstance(alias, str):
            keys[alias] = name
    return keys


def _tagged_members(annotation) -> dict[str, type[BaseModel]] | None:
    """{type tag: model} of a discriminated union of tables (the motions), else None."""
    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return None
    members = {}
    for member in typing.get_args(annotation):
        if not (isinstance(member, type) and issubclass(member, BaseModel)
                and "type" in member.model_fields):
            return None
        for tag in typing.get_args(member.model_fields["type"].annotation):
            members[str(tag)] = member
    return members


@dataclasses.dataclass
class _Location:
    path: str  # key path as the user wrote it: materials[0].youngsModulus
    annotation: Any  # bare type expected at the location
    metadata: list  # constraints (annotated_types) at the location
    parent: type[BaseModel] | None  # the model holding the last key, if any


def _locate(loc: tuple) -> _Location:
    """Follow a pydantic error location through the case models."""
    annotation: Any = CaseModel
    metadata: list = []
    parent = None
    path = ""
    for item in loc:
        bare, _ = _unwrap(annotation)
        members = _tagged_members(bare)
        if members is not None and str(item) in members:
            # pydantic puts the tag of a discriminated union into the location
            # (walls[0].motion.rotation.axis); the user wrote walls[0].motion.axis
            annotation, metadata = members[str(item)], []
            continue
        if isinstance(item, int):
            path += f"[{item}]"
            args = typing.get_args(bare)
            annotation = args[0] if typing.get_origin(bare) in (list, tuple) and args else Any
            metadata, parent = [], None
            continue
        path += ("." if path else "") + str(item)
        if isinstance(bare, type) and issubclass(bare, BaseModel):
            parent = bare
            field_name = _keys_of(bare).get(str(item))
            if field_name is None:
                annotation, metadata = Any, []
            else:
                info = bare.model_fields[field_name]
                annotation, metadata = info.annotation, list(info.metadata)
        else:
            parent = None
            args = typing.get_args(bare)
            annotation = args[1] if typing.get_origin(bare) is dict and len(args) == 2 else Any
            metadata = []
    bare, more = _unwrap(annotation)
    return _Location(path or "case", bare, metadata + more, parent)


def _bounds_text(metadata, integer: bool = False) -> str:
    low = high = None
    low_open = high_open = False
    for item in metadata:
        if isinstance(item, annotated_types.Gt):
            low, low_open = item.gt, True
        elif isinstance(item, annotated_types.Ge):
            low, low_open = item.ge, False
        elif isinstance(item, annotated_types.Lt):
            high, high_open = item.lt, True
        elif isinstance(item, annotated_types.Le):
            high, high_open = item.le, False
    def number(value) -> str:
        return str(value) if isinstance(value, int) else f"{value:g}"

    what = "an integer " if integer else ""
    if low is not None and high is not None:
        return (f"{what}in {'(' if low_open else '['}{number(low)}, {number(high)}"
                f"{')' if high_open else ']'}")
    if low is not None:
        return f"{what}{'>' if low_open else '>='} {number(low)}"
    if high is not None:
        return f"{what}{'<' if high_open else '<='} {number(high)}"
    return what.strip()


def _kind_text(annotation, metadata) -> str:
    """What a value at this location must be, in words."""
    if typing.get_origin(annotation) is Literal:
        return f"one of {list(typing.get_args(annotation))}"
    if annotation is bool:
        return "true or false"
    if annotation is int:
        return _bounds_text(metadata, integer=True) or "an integer"
    if annotation is float:
        bounds = _bounds_text(metadata)
        return f"a number {bounds}" if bounds else "a number"
    if annotation is str:
        return "a text string in quotes"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"a table with the keys {list(annotation.model_fields)}"
    members = _tagged_members(annotation)
    if members is not None:
        return f"a table with type = one of {list(members)}"
    if typing.get_origin(annotation) is list:
        item, _ = _unwrap(typing.get_args(annotation)[0])
        lengths = [m for m in metadata if isinstance(m, annotated_types.Len)]
        count = ""
        if lengths and lengths[0].min_length == lengths[0].max_length:
            count = f"{lengths[0].min_length} "
        if item is float:
            return f"a list of {count}numbers"
        if isinstance(item, type) and issubclass(item, BaseModel):
            return "a list of tables (one [[...]] entry each, or [{...}, ...])"
        if typing.get_origin(item) is list:
            return "a list of [x, y, z] lists"
        return f"a list of {count}items, each {_kind_text(item, [])}"
    if typing.get_origin(annotation) is dict:
        return "a table"
    return "a valid value"


def _format_error(error: dict) -> str:
    location = _locate(tuple(error["loc"]))
    path = location.path
    kind = error["type"]
    value = error.get("input")
    ctx = error.get("ctx") or {}
    allowed = _kind_text(location.annotation, location.metadata)
    if kind == "missing":
        section = path.rsplit(".", 1)[0] if "." in path else "the case"
        return f"{path} is required (missing in {section})"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        # the `type` key of a motion table is missing or names no motion type
        tags = list(_tagged_members(location.annotation) or ())
        tag = value.get("type") if isinstance(value, Mapping) else None
        if kind == "union_tag_not_found" or tag is None:
            return f"{path}.type is required: choose one of {tags}"
        return (f"{path}.type = {_show(tag)} is not allowed: choose one of {tags}"
                + validation.suggestion(str(tag), tags))
    if kind == "fragdem_value":   # raised by the validators of this module
        return f"{path} = {_show(value)} must be {ctx.get('allowed', 'a valid value')}"
    if kind == "extra_forbidden":
        key = str(error["loc"][-1])
        where = path.rsplit(".", 1)[0] if "." in path else "the case"
        if location.parent is None:
            return f"{path} is not a known key"
        keys = _keys_of(location.parent)
        canonical = list(location.parent.model_fields)
        if key in keys:  # an alias of a field that was also given under another name
            return (f"{path} is given twice: {key!r} and another name of the same key "
                    f"({keys[key]!r}); keep only one")
        return (f"{path} is not a known key in {where}: allowed keys are {canonical}"
                + validation.suggestion(key, list(keys)))
    shown = f"{path} = {_show(value)}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return f"{shown} is out of range: must be {_bounds_text(location.metadata)}"
    if kind == "literal_error":
        options = list(typing.get_args(location.annotation)) \
            if typing.get_origin(location.annotation) is Literal else []
        return (f"{shown} is not allowed: choose one of {options}"
                + validation.suggestion(str(value), [str(o) for o in options]))
    if kind == "finite_number":
        return f"{shown} must be a finite number"
    if kind in ("too_short", "too_long"):
        minimum, maximum = ctx.get("min_length"), ctx.get("max_length")
        lengths = [m for m in location.metadata if isinstance(m, annotated_types.Len)]
        if lengths:
            minimum, maximum = lengths[0].min_length, lengths[0].max_length
        if minimum is not None and minimum == maximum:
            count = f"exactly {minimum}"
        elif kind == "too_short":
            count = f"at least {minimum}"
        else:
            count = f"at most {maximum}"
        return f"{shown} has {ctx.get('actual_length', '?')} items: must have {count}"
    return f"{shown} must be {allowed}"


def _format_errors(error: pydantic.ValidationError) -> str:
    problems = []
    for item in error.errors(include_url=False):
        try:
            problems.append(_format_error(item))
        except Exception:  # never let formatting hide the problem  # pragma: no cover
            where = ".".join(str(part) for part in item.get("loc", ()))
            problems.append(f"{where}: {item.get('msg', 'invalid value')}")
    unique = list(dict.fromkeys(problems))
    if len(unique) == 1:
        return unique[0]
    shown = unique[:12]
    more = f"\n  ... and {len(unique) - len(shown)} more" if len(unique) > len(shown) else ""
    return f"{len(unique)} problems:\n  " + "\n  ".join(shown) + more


# -- cross-checks -------------------------------------------------------------------------------


def _steps(section: SimulationSection) -> int:
    if section.steps is not None:
        return section.steps
    ratio = section.duration / section.timestep
    if not math.isfinite(ratio) or ratio > 1e15:
        raise ValidationError(f"simulation.duration = {section.duration!r} is out of range: "
                              f"duration / timestep = {ratio:g} steps is too many")
    return int(round(ratio))


def _check_name(path: str, name: str, names: list[str]):
    if name not in names:
        raise ValidationError(f"{path} = {name!r} is not a defined material: defined materials "
                              f"are {names}" + validation.suggestion(name, names))


def _check_keys(path: str, given: dict, allowed, required, what: str):
    for key in given:
        if key not in allowed:
            raise ValidationError(f"{path}.{key} is not allowed for {what}: allowed keys are "
                                  f"{list(allowed)}")
    for key in required:
        if key not in given:
            raise ValidationError(f"{path}.{key} is required for {what}")


def _check_clump_shape(path: str, shape: ClumpShapeSection):
    """A clump shape is either centres and radii (one per centre) or a mesh file, and the
    mesh's settings only go with a mesh."""
    spheres = shape.centres is not None or shape.radii is not None
    if spheres == (shape.mesh is not None):
        raise ValidationError(f"{path}: give either centres and radii or mesh (a closed "
                              f"triangle mesh file); got {'both' if spheres else 'neither'}")
    if spheres:
        if shape.centres is None or shape.radii is None:
            missing = "centres" if shape.centres is None else "radii"
            raise ValidationError(f"{path}.{missing} is required with "
                                  f"{'radii' if missing == 'centres' else 'centres'}")
        if len(shape.radii) != len(shape.centres):
            raise ValidationError(f"{path}.radii has {len(shape.radii)} values: must have one "
                                  f"per centre ({len(shape.centres)})")
        for key in ("mesh_scale", "volume_tolerance", "grid", "max_spheres"):
            if key in shape.model_fields_set and getattr(shape, key) != \
                    ClumpShapeSection.model_fields[key].default:
                raise ValidationError(f"{path}.{key} is only allowed with mesh")


def _clump_template(case, path: str, shape: ClumpShapeSection):
    """The fragdem.ClumpTemplate of a clump shape (its mesh file relative to the case)."""
    from ..clumps import ClumpTemplate
    if shape.mesh is None:
        with _context(path):
            return ClumpTemplate(centres=shape.centres, radii=shape.radii)
    from ..clumps.from_mesh import template_from_mesh
    with _context(f"{path}.mesh = {shape.mesh!r}"):
        return template_from_mesh(case.resolve(shape.mesh), scale=shape.mesh_scale,
                                  volume_tolerance=shape.volume_tolerance, grid=shape.grid,
                                  max_spheres=shape.max_spheres)


def _given(section: BaseModel) -> dict:
    """Keys of a section that were given (not None)."""
    return {key: value for key, value in section if value is not None
            and key in section.model_fields_set}


def _cross_check(case: Case):
    model = case.model
    simulation = model.simulation
    if (simulation.steps is None) == (simulation.duration is None):
        if simulation.steps is None:
            raise ValidationError("simulation.steps is required: give steps (a number of time "
                                  "steps) or duration (seconds)")
        raise ValidationError(f"simulation.duration = {simulation.duration!r} and simulation.steps"
                              f" = {simulation.steps!r} are both given: give exactly one")
    _steps(simulation)
    if model.domain is not None:
        lower, upper = model.domain.lower, model.domain.upper
        if not all(high > low for low, high in zip(lower, upper)):
            raise ValidationError(f"domain.upper = {upper} is out of range: must exceed "
                                  f"domain.lower = {lower} along every axis")

    names: list[str] = []
    for index, material in enumerate(model.materials):
        if material.name in names:
            raise ValidationError(f"materials[{index}].name = {material.name!r} is already "
                                  f"defined (materials[{names.index(material.name)}])")
        names.append(material.name)
        problem = breakage_keys_problem(
            material.breakage_energy_basis or "absolute",
            {key: getattr(material, key) for key in _BREAKAGE_KEYS
             if getattr(material, key) is not None})
        if problem is not None:
            raise ValidationError(f"materials[{index}].{problem}")

    for position, name in enumerate(model.output.psd_materials or []):
        # (checked here, so that validate catches it: the PSD writer is attached by run only)
        _check_name(f"output.psd_materials[{position}]", name, names)

    # cross-field rules of the contact model (messages name contact_model.<key>)
    with _context("contact_model"):
        contact_model = ContactModel(**model.contact_model.model_dump())
    required = contact_model.required_pair_parameters()
    pairs: dict[frozenset, int] = {}
    for index, interaction in enumerate(model.interactions):
        for position, name in enumerate(interaction.materials):
            _check_name(f"interactions[{index}].materials[{position}]", name, names)
        for key, reader in required:
            if getattr(interaction, key) is None:
                raise ValidationError(
                    f"interactions[{index}].{key} is required: {reader} needs it for the pair "
                    f"{interaction.materials} ({PAIR_PARAMETERS[key].description}; LIGGGHTS "
                    f"{PAIR_PARAMETERS[key].liggghts_name})")
        key = frozenset(interaction.materials)
        if key in pairs:
            raise ValidationError(f"interactions[{index}].materials = {interaction.materials} "
                                  f"repeats interactions[{pairs[key]}]: give each pair once")
        pairs[key] = index

    used: list[str] = []
    for index, wall in enumerate(model.walls):
        path = f"walls[{index}]"
        _check_name(f"{path}.material", wall.material, names)
        _check_keys(path, _given(wall), WALL_KEYS[wall.type], WALL_REQUIRED[wall.type],
                    f"type = {wall.type!r}")
        if wall.type == "plane":
            if not any(component != 0.0 for component in wall.normal):
                raise ValidationError(f"{path}.normal = {wall.normal} must be a non-zero vector")
        elif wall.type == "cylinder":
            pass   # (its keys are checked by their types)
        elif not all(high > low for low, high in zip(wall.lower, wall.upper)):
            raise ValidationError(f"{path}.upper = {wall.upper} is out of range: must exceed "
                                  f"{path}.lower = {wall.lower} along every axis")
        if wall.motion is not None:
            if wall.motion.type == "rotation":
                # the rule of fragdem.walls.PlaneWall, with the key path of the case
                raise ValidationError(
                    f"{path}.motion.type = 'rotation' is not allowed for a plane wall (type = "
                    f"{wall.type!r}): an infinite plane cannot rotate; choose one of "
                    "['constant_velocity', 'vibration'], or use a [[meshes]] entry for rotating "
                    "geometry")
            if wall.velocity is not None and any(wall.velocity):
                raise ValidationError(f"{path}.velocity = {wall.velocity} and {path}.motion are "
                                      "both given: give one of them (velocity = v is motion = "
                                      '{type = "constant_velocity", velocity = v})')
            _motion(f"{path}.motion", wall.motion)
        used.append(wall.material)

    for index, mesh in enumerate(model.meshes):
        path = f"meshes[{index}]"
        _check_name(f"{path}.material", mesh.material, names)
        _motion(f"{path}.motion", mesh.motion)
        from ..mesh import _transform_steps
        _transform_steps(mesh.transforms, f"{path}.")
        used.append(mesh.material)

    for index, group in enumerate(model.particles):
        used.extend(_check_group(f"particles[{index}]", group, names))
    for index, group in enumerate(model.clumps):
        path = f"clumps[{index}]"
        _check_name(f"{path}.material", group.material, names)
        _check_clump_shape(path, group)
        if (group.positions is None) == (group.insert is None):
            raise ValidationError(f"{path}: give exactly one of positions and insert (a region "
                                  f"fill); got {'both' if group.insert else 'neither'}")
        if group.insert is not None:
            for key in ("orientations", "random_orientations"):
                if getattr(group, key) is not None:
                    raise ValidationError(f"{path}.{key} is not allowed with insert: a fill "
                                          "draws the orientations (random, from insert.seed)")
            insert = group.insert
            if (insert.count is None) == (insert.volume_fraction is None):
                raise ValidationError(f"{path}.insert: give exactly one of count and "
                                      "volume_fraction")
            region = insert.region
            _check_keys(f"{path}.insert.region", _given(region), REGION_KEYS[region.type],
                        REGION_KEYS[region.type][1:], f"type = {region.type!r}")
            if region.type == "box" and not all(high > low for low, high in
                                                zip(region.lower, region.upper)):
                raise ValidationError(f"{path}.insert.region.upper = {region.upper} is out of "
                                      f"range: must exceed lower = {region.lower} along every "
                                      "axis")
        if group.orientations is not None and group.random_orientations is not None:
            raise ValidationError(f"{path}: give at most one of orientations and "
                                  "random_orientations (a seed); got both")
        if group.orientations is not None and group.positions is not None \
                and len(group.orientations) != len(group.positions):
            raise ValidationError(f"{path}.orientations has {len(group.orientations)} entries: "
                                  f"must have one per position ({len(group.positions)})")
        if model.domain is not None and any(model.domain.periodic):
            raise ValidationError(f"{path}: clumps in a periodic domain are not supported yet")
        used.append(group.material)
    for index, feed in enumerate(model.feeds):
        path = f"feeds[{index}]"
        _check_name(f"{path}.material", feed.material, names)
        rates = [feed.mass_rate, feed.particle_rate, feed.top_up_count]
        if sum(rate is not None for rate in rates) != 1:
            raise ValidationError(f"{path}: give exactly one of mass_rate (kg/s), "
                                  "particle_rate (1/s) or top_up_count (region mode) (got "
                                  f"mass_rate = {feed.mass_rate!r}, particle_rate = "
                                  f"{feed.particle_rate!r}, top_up_count = "
                                  f"{feed.top_up_count!r})")
        if feed.clump is not None and feed.mode != "region":
            raise ValidationError(f"{path}.clump: clumps in a stream feed (mode = "
                                  f"{feed.mode!r}) are not supported yet: use mode = "
                                  "\"region\"")
        _check_feed_mode(path, feed)
        if (feed.distribution is None) == (feed.clump is None):
            raise ValidationError(f"{path}: give exactly one of distribution (spheres) and "
                                  f"clump (a clump shape); got "
                                  f"{'neither' if feed.clump is None else 'both'}")
        if feed.clump is not None:
            _check_clump_shape(f"{path}.clump", feed.clump)
            if model.domain is not None and any(model.domain.periodic):
                raise ValidationError(f"{path}: clumps in a periodic domain are not "
                                      "supported yet")
        else:
            _distribution(f"{path}.distribution", feed.distribution)
        used.append(feed.material)

    used = sorted(set(used), key=names.index)
    for position, name_a in enumerate(used):
        for name_b in used[position:]:
            if frozenset((name_a, name_b)) not in pairs:
                raise ValidationError(
                    f"interactions: the pair ({name_a!r}, {name_b!r}) is missing: add [["
                    f"interactions]] materials = [{json.dumps(name_a)}, {json.dumps(name_b)}], "
                    "restitution = ..., friction = ... (every pair of materials that can touch "
                    "needs one)")


class InsertionShortfallWarning(UserWarning):
    """A [[particles]] insert with on_shortfall = "warn" inserted fewer spheres than asked."""


class UnusedSettingWarning(UserWarning):
    """A case sets a key that the chosen model does not use."""


# keys of [contact_model] that only one kind of model reads
# the breakage keys of a material (both energy bases and the size parameter A)
_BREAKAGE_KEYS = BASIS_KEYS["absolute"] + BASIS_KEYS["mass_specific"] + ("breakage_size_param",)
# (as the fragmentation model declares them)
_FRAGMENTATION_KEYS = BRUCHMUELLER.settings
_RESOLVED_KEYS = BRUCHMUELLER.resolved_settings
_UNRESOLVED_KEYS = BRUCHMUELLER.unresolved_settings


def _warn_unused_settings(model):
    """Warn about settings the chosen model ignores: keys of [contact_model] set to another
    value than their default, and material properties (a value that does nothing should not
    pass unnoticed). Defaults, not the keys given, so that a normalised copy of a case, which
    writes every key, warns the same."""
    section = model.contact_model
    defaults = ContactModelSection()
    given = {key for key in ContactModelSection.model_fields
             if getattr(section, key) != getattr(defaults, key)}
    fragmentation = ContactModel(**section.model_dump()).fragmentation
    unused = []
    if not fragmentation:
        unused += [(f"contact_model.{key}", f"normal = {section.normal!r} does not fragment")
                   for key in _FRAGMENTATION_KEYS if key in given]
        unused += [(f"materials[{index}].{key}", f"normal = {section.normal!r} does not fragment")
                   for index, material in enumerate(model.materials)
                   for key in _BREAKAGE_KEYS + ("energy_dissipation_coeff",
                                                "breakage_energy_basis")
                   if getattr(material, key) is not None]
    elif section.unresolved_fragmentation:
        unused += [(f"contact_model.{key}", "the unresolved mode replaces no particle")
                   for key in _RESOLVED_KEYS if key in given]
    else:
        unused += [(f"contact_model.{key}", "it is read by the unresolved mode only")
                   for key in _UNRESOLVED_KEYS if key in given]
        unused += [(f"materials[{index}].energy_dissipation_coeff",
                    "it acts in the unresolved mode only")
                   for index, material in enumerate(model.materials)
                   if material.energy_dissipation_coeff is not None]
    # sub-model parameters that no chosen sub-model reads (from their declarations)
    read = ContactModel(**section.model_dump()).used_parameters()
    chosen = ", ".join(f"{slot} = {getattr(section, slot)!r}" for slot in _SLOTS)
    for name in GLOBAL_PARAMETERS:
        if getattr(section, name) is not None and name not in read:
            unused.append((f"contact_model.{name}", f"no chosen sub-model reads it ({chosen})"))
    for index, interaction in enumerate(model.interactions):
        for name in PAIR_PARAMETERS:
            if getattr(interaction, name) is not None and name not in read:
                unused.append((f"interactions[{index}].{name}",
                               f"no chosen sub-model reads it ({chosen})"))
    for key, reason in unused:
        warnings.warn(f"{key} has no effect: {reason}", UnusedSettingWarning, stacklevel=3)


def _check_group(path: str, group: ParticleGroupSection, names: list[str]) -> list[str]:
    """Check one particle group; returns the materials it names."""
    given = _given(group)
    kinds = [kind for kind in PARTICLE_KINDS if kind in given]
    if len(kinds) != 1:
        state = "none" if not kinds else " and ".join(kinds)
        raise ValidationError(f"{path}: give exactly one of file (a particle table), positions "
                              f"(with radius or radii) or insert (a region to fill); got {state}")
    kind = kinds[0]
    if kind != "positions":
        for key in ("radius", "radii"):
            if key in given:
                raise ValidationError(f"{path}.{key} is not allowed with {kind}: radius and "
                                      "radii belong to positions")
    if group.material is not None:
        _check_name(f"{path}.material", group.material, names)
    elif kind != "file":
        raise ValidationError(f"{path}.material is required")
    if kind == "positions":
        if ("radius" in given) == ("radii" in given):
            state = "both" if "radius" in given else "neither"
            raise ValidationError(f"{path}: give exactly one of radius (all particles) or radii "
                                  f"(one per position); got {state}")
        if group.radii is not None and len(group.radii) != len(group.positions):
            raise ValidationError(f"{path}.radii has {len(group.radii)} values: must have one per "
                                  f"position ({len(group.positions)})")
        if len(group.positions) > MAX_PARTICLES:
            raise ValidationError(f"{path}.positions has {len(group.positions)} entries: at most "
                                  f"{MAX_PARTICLES} are allowed")
    elif kind == "insert":
        insert = group.insert
        region = insert.region
        region_given = _given(region)
        _check_keys(f"{path}.insert.region", region_given, REGION_KEYS[region.type],
                    REGION_KEYS[region.type][1:], f"type = {region.type!r}")
        if region.type == "box" and not all(high > low for low, high in
                                            zip(region.lower, region.upper)):
            raise ValidationError(f"{path}.insert.region.upper = {region.upper} is out of range: "
                                  f"must exceed lower = {region.lower} along every axis")
        if (insert.count is None) == (insert.volume_fraction is None):
            state = "neither" if insert.count is None else "both"
            raise ValidationError(f"{path}.insert: give exactly one of count or volume_fraction; "
                                  f"got {state}")
        _distribution(f"{path}.insert.distribution", insert.distribution)
    return [group.material] if group.material is not None else []


@contextlib.contextmanager
def _context(path: str):
    """Turn any error raised by the library inside into a ValidationError naming ``path``."""
    try:
        yield
    except ValidationError as error:
        message = str(error)
        raise ValidationError(message if message.startswith(path) else f"{path}: {message}") \
            from error
    except SimulationError as error:
        raise ValidationError(f"{path}: {error}") from error
    except ImportError as error:
        raise ValidationError(f"{path}: a feature this case needs is not available in this "
                              f"installation ({error})") from error
    except OverflowError as error:
        raise ValidationError(f"{path}: numbers out of scale ({error}); check that positions, "
                              "sizes and the skin are in metres") from error
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, ArithmeticError,
            RecursionError, MemoryError) as error:
        raise ValidationError(f"{path}: invalid value ({type(error).__name__}: {error})") \
            from error


def _distribution(path: str, description: dict):
    from ..insertion import size_distribution_from_dict
    with _context(path):
        return size_distribution_from_dict(description)


# -- building -----------------------------------------------------------------------------------


def output_directory(case: Case, output_dir: str | os.PathLike | None = None) -> Path:
    """Folder of the outputs: ``output_dir`` if given, else ``output.directory``."""
    return Path(output_dir) if output_dir is not None else Path(case.model.output.directory)


def _as_case(case) -> Case:
    if isinstance(case, Case):
        return case
    if isinstance(case, (str, os.PathLike)) and not isinstance(case, str):
        return load_case(case)
    raise ValidationError(f"case = {_show(case)} must be a fragdem.io.case.Case (from "
                          "load_case or parse_case)")


def build_simulation(case: Case, output_dir: str | os.PathLike | None = None,
                     with_outputs: bool = True, compile_early: bool = False):
    """Create the :class:`fragdem.Simulation` of a validated case; returns ``(sim, steps)``.

    Materials, interactions, walls and particle groups are added in the order of the file
    (inserted groups avoid every particle added before them and every wall), then the initial
    state is checked (overlaps, particles behind walls, missing interactions) without running a
    step.
    With ``with_outputs`` the writers of ``[output]`` are attached (:func:`attach_outputs`).
    With ``compile_early`` (for a run that follows: ``fragdem run``), kernels missing from
    numba's cache start compiling in worker processes before the particles are inserted
    (:func:`fragdem.compile_ahead.start_early`).
    """
    case = _as_case(case)
    try:
        simulation = _build(case, compile_early)
        if with_outputs:
            attach_outputs(simulation, case, output_dir)
    except ValidationError as error:
        if case.source is not None and not str(error).startswith(str(case.source)):
            raise ValidationError(f"{case.source}: {error}") from error
        raise
    return simulation, case.steps


def _build(case: Case, compile_early: bool = False):
    from ..insertion import BoxRegion, CylinderRegion, fill_region, wall_obstacles
    from ..mesh import MeshWall
    from ..simulation import Simulation
    from ..walls import PlaneWall, box_walls

    model = case.model
    section = model.simulation
    with _context("simulation"):
        simulation = Simulation(timestep=section.timestep, gravity=section.gravity,
                                skin=section.skin, threads=section.threads,
                                on_leave=section.on_leave, sort_every=section.sort_every,
                                rebalance_threshold=section.rebalance_threshold)
        simulation.initial_overlap_tolerance = section.initial_overlap_tolerance
    if model.domain is not None:
        with _context("domain"):
            simulation.set_domain(model.domain.lower, model.domain.upper, model.domain.periodic)
    with _context("contact_model"):
        simulation.contact_model = ContactModel(**model.contact_model.model_dump())
    _warn_unused_settings(model)
    for index, material in enumerate(model.materials):
        with _context(f"materials[{index}]"):
            simulation.add_material(**material.model_dump(exclude_none=True))
    for index, interaction in enumerate(model.interactions):
        with _context(f"interactions[{index}]"):
            simulation.set_interaction(*interaction.materials, **{
                key: value for key, value in interaction.model_dump(exclude={"materials"}).items()
                if value is not None})
    for index, wall in enumerate(model.walls):
        motion = _motion(f"walls[{index}].motion", wall.motion)
        with _context(f"walls[{index}]"):
            if wall.type == "cylinder":
                simulation.add_cylinder_wall(
                    tuple(wall.point), wall.axis, wall.radius, wall.material,
                    side=wall.side or "both", angular_velocity=wall.angular_velocity or 0.0,
                    axial_velocity=wall.axial_velocity or 0.0,
                    name=wall.name or f"wall_{index}")
            elif wall.type == "plane":
                simulation.add_wall(PlaneWall(point=tuple(wall.point), normal=tuple(wall.normal),
                                              material=wall.material,
                                              velocity=tuple(wall.velocity or (0.0, 0.0, 0.0)),
                                              name=wall.name or f"wall_{index}", motion=motion))
            else:
                # the planes of a box with a motion share it (they move as one rigid box)
                for plane in box_walls(wall.lower, wall.upper, wall.material,
                                       open_top=bool(wall.open_top)):
                    simulation.add_wall(plane if motion is None else PlaneWall(
                        point=plane.point, normal=plane.normal, material=plane.material,
                        name=plane.name, motion=motion))
    for index, mesh in enumerate(model.meshes):
        path = f"meshes[{index}]"
        motion = _motion(f"{path}.motion", mesh.motion)
        options = {} if mesh.name is None else {"name": mesh.name}
        with _context(f"{path}.file = {mesh.file!r}"):
            wall = MeshWall.from_file(case.resolve(mesh.file), mesh.material, scale=mesh.scale,
                                      motion=motion, max_contacts=mesh.max_contacts,
                                      merge_cosine=mesh.merge_cosine,
                                      transforms=mesh.transforms,
                                      surface_velocity=mesh.surface_velocity,
                                      contacts_from=mesh.contacts_from, **options)
        with _context(path):
            simulation.add_mesh_wall(wall)

    placed_positions = [np.empty((0, 3))]
    placed_radii = [np.empty(0)]
    if compile_early:
        _start_compiling(simulation, any(group.insert is not None for group in model.particles))
    walls = wall_obstacles(simulation)   # inserted particles keep off planes and meshes
    total = 0
    for index, group in enumerate(model.particles):
        path = f"particles[{index}]"
        with _context(path):
            batches = _group_particles(case, path, group, placed_positions, placed_radii,
                                       BoxRegion, CylinderRegion, fill_region, walls)
            for material, positions, radii, velocities, spins in batches:
                total += positions.shape[0]
                if total > MAX_PARTICLES:
                    raise ValidationError(f"the case creates more than {MAX_PARTICLES} particles")
                if positions.shape[0] == 0:
                    continue
                _check_inside_domain(path, model.domain, positions)
                simulation.add_particles(positions, radii, material, velocities=velocities,
                                         angular_velocities=spins,
                                         release_times=math.inf if group.held else None)
                placed_positions.append(positions)
                placed_radii.append(radii)
    for index, group in enumerate(model.clumps):
        _add_clump_group(case, simulation, f"clumps[{index}]", model.domain, group)
    if simulation.particles.count == 0 and not model.feeds:
        raise ValidationError("particles: the case creates no particles and has no [[feeds]]: "
                              "give a [[particles]] or [[clumps]] entry, or a feed that "
                              "inserts them")
    for index, feed in enumerate(model.feeds):
        with _context(f"feeds[{index}]"):
            simulation.add_operation(_feed(case, feed, f"feeds[{index}]"))
    with _context("initial state"):
        # Checks the set-up exactly as the first run() would (missing interactions, periodic box
        # length, overlaps, particles behind walls) and computes the initial forces; no step runs.
        simulation._prepare()
    return simulation


def _add_clump_group(case, simulation, path: str, domain, group: ClumpGroupSection):
    """The clumps of one [[clumps]] entry (after the [[particles]]: the first run refuses
    overlaps between them)."""
    from ..clumps import random_orientations
    template = _clump_template(case, path, group)
    if group.insert is not None:
        positions, orientations = _fill_clumps(simulation, path, group.insert, template)
        if positions.shape[0] == 0:
            return
    else:
        positions = np.asarray(group.positions, dtype=np.float64)
        orientations = group.orientations
        if group.random_orientations is not None:
            orientations = random_orientations(positions.shape[0], group.random_orientations)
    with _context(path):
        simulation.add_clumps(template=template, positions=positions,
                              orientations=orientations, material=group.material,
                              velocities=group.velocity,
                              angular_velocities=group.angular_velocity)
    _check_inside_domain(path, domain, simulation.particles.positions[
        simulation.particles.clump >= 0])


def _fill_clumps(simulation, path: str, insert: ClumpInsertSection, template):
    """(positions, orientations) of the clumps of one ``insert``: off every particle placed
    before them and off the walls."""
    from ..clumps.insertion import fill_region_with_clumps
    from ..insertion import BoxRegion, CylinderRegion, InsertionError, wall_obstacles
    with _context(f"{path}.insert.region"):
        region = _region(insert.region, BoxRegion, CylinderRegion)
    particles = simulation.particles
    with _context(f"{path}.insert"):
        try:
            return fill_region_with_clumps(
                region, template, count=insert.count, volume_fraction=insert.volume_fraction,
                seed=insert.seed, existing_positions=particles.positions,
                existing_radii=particles.radii, max_attempts_per_clump=insert.max_attempts,
                walls=wall_obstacles(simulation))
        except InsertionError as error:
            if insert.on_shortfall == "error" or error.placed_count == 0:
                raise
            warnings.warn(f"{path}.insert: {error.placed_count} of the "
                          f"{error.requested_count} requested clumps fit in the region and are "
                          f"inserted (on_shortfall = 'warn'): {error}",
                          InsertionShortfallWarning, stacklevel=2)
            return error.positions, error.orientations


def _check_feed_mode(path: str, feed: FeedSection):
    """The keys of the feed's mode: region mode needs ``region``, stream mode ``face``,
    ``velocity`` and one of ``extrude_length`` / ``every``; the keys of the other mode are
    refused."""
    given = feed.model_fields_set
    for mode, keys in FEED_MODE_KEYS.items():
        if mode == feed.mode:
            continue
        for key in keys:
            # (a value equal to the default is not refused: a case written back by
            # model_dump, as `fragdem run` does, gives every key)
            if key in given and getattr(feed, key) != FeedSection.model_fields[key].default:
                raise ValidationError(f"{path}.{key} is not allowed for mode = {feed.mode!r}: "
                                      f"it belongs to mode = {mode!r}")
    if feed.mode == "region":
        if feed.region is None:
            raise ValidationError(f"{path}.region is required for mode = 'region'")
        _check_keys(f"{path}.region", _given(feed.region), REGION_KEYS[feed.region.type],
                    REGION_KEYS[feed.region.type], f"type = {feed.region.type!r}")
        return
    if feed.face is None:
        raise ValidationError(f"{path}.face is required for mode = 'stream': a planar mesh "
                              "{ file = \"face.stl\" } or { vertices = [...], triangles = [...] }")
    face = _given(feed.face)
    if ("file" in face) == ("vertices" in face or "triangles" in face):
        raise ValidationError(f"{path}.face: give either file (and scale) or vertices and "
                              f"triangles (got keys {sorted(face)})")
    if "file" not in face and not ("vertices" in face and "triangles" in face):
        raise ValidationError(f"{path}.face: vertices and triangles are given together")
    if "scale" in face and "file" not in face:
        raise ValidationError(f"{path}.face.scale is allowed only with face.file")
    if "velocity" not in given:
        raise ValidationError(f"{path}.velocity is required for mode = 'stream' [m/s]; its "
                              "component along the face normal must be non-zero")
    if (feed.extrude_length is not None) == (feed.every is not None):
        raise ValidationError(f"{path}: give exactly one of extrude_length (m) or every "
                              f"(steps) for mode = 'stream' (got extrude_length = "
                              f"{feed.extrude_length!r}, every = {feed.every!r})")


def _feed(case: Case, feed: FeedSection, name: str):
    """The feed operation of a [[feeds]] entry."""
    if feed.clump is not None:
        from ..clumps.feed import ClumpFeed
        from ..insertion import BoxRegion, CylinderRegion
        template = _clump_template(case, f"{name}.clump", feed.clump)
        return ClumpFeed(_region(feed.region, BoxRegion, CylinderRegion), template,
                         feed.material, mass_rate=feed.mass_rate,
                         particle_rate=feed.particle_rate, top_up_count=feed.top_up_count,
                         velocity=feed.velocity, every=100 if feed.every is None else feed.every,
                         seed=feed.seed, start_time=feed.start_time,
                         end_time=math.inf if feed.end_time is None else feed.end_time,
                         max_attempts_per_clump=feed.max_attempts,
                         pooled_attempts=feed.pooled_attempts, max_count=feed.max_count,
                         max_mass=feed.max_mass, name=name)
    distribution = _distribution(f"{name}.distribution", feed.distribution)
    common = dict(mass_rate=feed.mass_rate, particle_rate=feed.particle_rate,
                  velocity=feed.velocity, seed=feed.seed, start_time=feed.start_time,
                  end_time=math.inf if feed.end_time is None else feed.end_time,
                  max_count=feed.max_count, max_mass=feed.max_mass,
                  max_attempts_per_particle=feed.max_attempts, name=name)
    if feed.mode == "region":
        from ..feed import Feed
        from ..insertion import BoxRegion, CylinderRegion
        return Feed(_region(feed.region, BoxRegion, CylinderRegion), distribution,
                    feed.material, every=100 if feed.every is None else feed.every,
                    top_up_count=feed.top_up_count, pooled_attempts=feed.pooled_attempts,
                    **common)
    from ..stream import InsertionFace, StreamFeed
    if feed.face.file is not None:
        with _context(f"{name}.face.file = {feed.face.file!r}"):
            face = InsertionFace.from_file(case.resolve(feed.face.file),
                                           scale=feed.face.scale or 1.0)
    else:
        face = InsertionFace(feed.face.vertices, feed.face.triangles, name=f"{name}.face")
    return StreamFeed(face, distribution, feed.material, extrude_length=feed.extrude_length,
                      every=feed.every, all_in=feed.all_in, **common)


def _start_compiling(simulation, inserting: bool):
    """The run's kernels start compiling in workers while this process inserts the particles
    (whose kernel it compiles meanwhile, unless the cache has it)."""
    from .. import compile_ahead
    insertion = compile_ahead.KERNELS["_random_sequential_addition"]
    busy = 0.0
    if inserting and not compile_ahead.load_cached(insertion.function, insertion.arguments):
        busy = insertion.compile_seconds
    compile_ahead.start_early(simulation, busy)


def _check_inside_domain(path: str, domain: DomainSection | None, positions: np.ndarray):
    """Initial particles must lie inside the domain along its non-periodic axes."""
    if domain is None:
        return
    lower, upper = np.asarray(domain.lower), np.asarray(domain.upper)
    bounded = ~np.asarray(domain.periodic, dtype=bool)
    outside = np.any(((positions < lower) | (positions > upper)) & bounded, axis=1)
    if outside.any():
        first = int(np.flatnonzero(outside)[0])
        raise ValidationError(f"{path}: {int(outside.sum())} particles lie outside the domain "
                              f"[{domain.lower}, {domain.upper}] (first at "
                              f"{positions[first].tolist()})")


def _region(section, BoxRegion, CylinderRegion):
    if section.type == "box":
        return BoxRegion(section.lower, section.upper)
    return CylinderRegion(section.base_center, section.axis, section.radius, section.height)


def _group_particles(case, path, group, placed_positions, placed_radii, BoxRegion, CylinderRegion,
                     fill_region, walls):
    """[(material, positions, radii, velocities, angular velocities)] of one particle group
    (an inserted group keeps off the particles placed before it and off ``walls``)."""
    velocity = None if group.velocity is None else np.asarray(group.velocity, float)
    if group.positions is not None:
        positions = np.asarray(group.positions, dtype=np.float64).reshape(-1, 3)
        if group.radii is not None:
            radii = np.asarray(group.radii, dtype=np.float64)
        else:
            radii = np.full(positions.shape[0], group.radius)
        return [(group.material, positions, radii, velocity, None)]
    if group.file is not None:
        return _table_particles(case, path, group, velocity)
    insert = group.insert
    region_section = insert.region
    with _context(f"{path}.insert.region"):
        region = _region(region_section, BoxRegion, CylinderRegion)
    distribution = _distribution(f"{path}.insert.distribution", insert.distribution)
    if insert.volume_fraction is not None:
        with _context(f"{path}.insert.volume_fraction"):
            sample = distribution.sample(2000, np.random.default_rng(insert.seed))
            mean_volume = float(np.mean(np.pi / 6.0 * sample ** 3))
            estimate = insert.volume_fraction * region.volume() / mean_volume \
                if mean_volume > 0.0 else math.inf
            if not estimate <= MAX_PARTICLES:
                raise ValidationError(f"{path}.insert.volume_fraction = {insert.volume_fraction!r}"
                                      f" would need about {estimate:.3g} particles: at most "
                                      f"{MAX_PARTICLES} are allowed")
    from ..insertion import InsertionError
    with _context(f"{path}.insert"):
        try:
            positions, radii = fill_region(
                region, distribution, count=insert.count,
                volume_fraction=insert.volume_fraction, seed=insert.seed,
                existing_positions=np.concatenate(placed_positions),
                existing_radii=np.concatenate(placed_radii),
                max_attempts_per_particle=insert.max_attempts,
                pooled_attempts=insert.pooled_attempts, walls=walls)
        except InsertionError as error:
            if insert.on_shortfall == "error" or error.placed_count == 0:
                raise
            positions, radii = error.positions, error.radii
            warnings.warn(f"{path}.insert: {error.placed_count} of the {error.requested_count} "
                          f"requested spheres fit in the region and are inserted "
                          f"(on_shortfall = 'warn'): {error}", InsertionShortfallWarning,
                          stacklevel=2)
    return [(group.material, positions, radii, velocity, None)]


def _table_particles(case, path, group, velocity):
    from .particle_table import read_particle_table
    location = case.resolve(group.file)
    with _context(f"{path}.file = {group.file!r}"):
        table = read_particle_table(location)
    positions, radii = table["positions"], table["radii"]
    count = positions.shape[0]
    velocities = velocity if velocity is not None else table.get("velocities")
    spins = table.get("angular_velocities")
    names = [material.name for material in case.model.materials]
    if group.material is not None:
        materials = np.full(count, group.material, dtype=object)
        if "materials" in table:
            differ = [m for m in table["materials"] if m != group.material]
            if differ:
                raise ValidationError(f"{path}.file = {group.file!r}: column material holds "
                                      f"{differ[0]!r} but {path}.material = {group.material!r}; "
                                      "remove one of them")
    elif "materials" in table:
        materials = np.asarray(table["materials"], dtype=object)
        for name in dict.fromkeys(table["materials"]):
            _check_name(f"{path}.file = {group.file!r}: column material", name, names)
    else:
        raise ValidationError(f"{path}.material is required (the table {group.file!r} has no "
                              "material column)")
    if "masses" in table and count:
        by_name = {material.name: material.density for material in case.model.materials}
        density = np.array([by_name[name] for name in materials])
        expected = density * 4.0 / 3.0 * np.pi * radii ** 3
        bad = np.flatnonzero(np.abs(table["masses"] - expected) > 1e-6 * expected)
        if bad.size:
            row = int(bad[0])
            raise ValidationError(f"{path}.file = {group.file!r}: mass "
                                  f"{validation.as_written(table['masses'][row])} of row {row} "
                                  "disagrees with the density of its material "
                                  f"({validation.as_written(expected[row])} kg expected); masses "
                                  "follow from the density: drop the mass column or fix it")
    _check_table_pairs(case, path, materials)
    batches = []
    for name in dict.fromkeys(materials.tolist()):
        mine = materials == name
        if velocities is None or np.ndim(velocities) == 1:
            group_velocities = velocities  # None, or the group's velocity for every particle
        else:
            group_velocities = velocities[mine]
        batches.append((name, positions[mine], radii[mine], group_velocities,
                        None if spins is None else spins[mine]))
    return batches


def _check_table_pairs(case, path, materials):
    used = list(dict.fromkeys(materials.tolist()))
    used += [wall.material for wall in case.model.walls]
    used += [mesh.material for mesh in case.model.meshes]
    for group in case.model.particles:
        if group.material is not None:
            used.append(group.material)
    used = list(dict.fromkeys(used))
    pairs = {frozenset(interaction.materials) for interaction in case.model.interactions}
    for position, name_a in enumerate(used):
        for name_b in used[position:]:
            if frozenset((name_a, name_b)) not in pairs:
                raise ValidationError(f"{path}: the table uses material {name_a!r}, but the "
                                      f"interaction pair ({name_a!r}, {name_b!r}) is missing in "
                                      "interactions")


def attach_outputs(simulation, case: Case, output_dir: str | os.PathLike | None = None,
                   resume: bool = False) -> Path:
    """Attach the writers of ``[output]`` and write ``case.toml`` into the output folder.

    ``<out>/vtk/`` gets a VTK series every ``vtk_every`` steps and ``<out>/thermo.csv`` a thermo
    row every ``thermo_every`` steps (0 disables either).  Returns the output folder.
    """
    from ..outputs import CheckpointWriter, EventWriter, PSDWriter, ThermoWriter, VTKWriter

    case = _as_case(case)
    out = output_directory(case, output_dir)
    section = case.model.output
    # the copy records what runs: with the output folder actually used
    record = case if output_dir is None else case.with_overrides(output_directory=out)
    target = out / "case.toml"
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not resume and (case.source is None
                           or not (target.exists() and target.samefile(case.source))):
            target.write_text(record.to_toml(), encoding="utf-8")  # never over the case itself
    except OSError as error:
        raise ValidationError(f"output.directory = {str(out)!r} cannot be written: "
                              f"{error.strerror or error}") from None
    with _context("output"):
        if section.vtk_every > 0:
            simulation.add_operation(VTKWriter(out / "vtk", every=section.vtk_every,
                                               resume=resume))
        if section.thermo_every > 0:
            wall_loads = section.wall_loads
            if wall_loads == "auto":
                # the columns exist when walls move or mesh walls exist (the same rule as
                # Simulation.thermo(); decided on the walls of the simulation, so a resumed run
                # decides as the original did)
                from ..mesh import walls_move_or_meshes
                wall_loads = walls_move_or_meshes(simulation)
            simulation.add_operation(ThermoWriter(out / "thermo.csv", every=section.thermo_every,
                                                  resume=resume, wall_loads=wall_loads))
        if simulation.contact_model.fragmentation:
            psd_every = section.thermo_every if section.psd_every is None else section.psd_every
            if psd_every > 0:
                simulation.add_operation(PSDWriter(out / "psd.csv", every=psd_every,
                                                   resume=resume,
                                                   materials=section.psd_materials))
            if section.events:
                simulation.add_operation(EventWriter(out / "events.csv", resume=resume))
        if section.checkpoint_every > 0:
            simulation.add_operation(CheckpointWriter(out / CHECKPOINT_NAME,
                                                      every=section.checkpoint_every))
    return out


def _motion_text(motion) -> str:
    if motion is None:
        return ""
    spec = motion.to_spec()
    parts = [f"{key} {value}" for key, value in spec.items() if key != "type"]
    if spec["type"] == "rotation":   # also in revolutions per minute
        parts[-1] += f" rad/s ({motion.angular_velocity / RPM:.6g} rpm)"
    return f", motion {spec['type']}: " + ", ".join(parts)


def wall_lines(simulation) -> list[str]:
    """Lines describing the plane walls and the mesh walls of a simulation (for ``fragdem
    info``): name, geometry, material, velocity or motion; meshes with their triangle count,
    scale and file."""
    from ..mesh import mesh_walls
    planes = simulation.walls.walls
    meshes = mesh_walls(simulation)
    meshes = [] if meshes is None else meshes.meshes
    lines = [f"walls: {len(planes)} planes" + (":" if planes else "")]
    for wall in planes:
        moving = "" if not any(wall.velocity) else f", velocity {list(wall.velocity)} m/s"
        normal = (wall.unit_normal + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0
        lines.append(f"  {wall.name}: point {wall.origin.tolist()}, normal {normal}, "
                     f"material {wall.material}{moving}{_motion_text(wall.motion)}")
    lines.append(f"mesh walls: {len(meshes)}" + (":" if meshes else ""))
    for index, mesh in enumerate(meshes):
        source = "" if mesh.source is None else f", file {mesh.source}"
        scale = "" if mesh.scale == 1.0 else f", scale {mesh.scale:g}"
        lines.append(f"  {mesh.name or index}: {mesh.triangle_count} triangles, material "
                     f"{mesh.material}{scale}{source}, max_contacts {mesh.max_contacts}"
                     f"{_motion_text(mesh.motion)}")
    return lines


# -- TOML writing --------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key) -> str:
    key = str(key)
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}"
                                for k, v in value.items() if v is not None) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise ValidationError(f"value {_show(value)} cannot be written as TOML")


def dump_toml(data: Mapping) -> str:
    """TOML text of a case mapping: top-level tables and arrays of tables, inline tables below."""
    lines: list[str] = []
    scalars = {k: v for k, v in data.items() if not isinstance(v, (Mapping, list)) or
               (isinstance(v, list) and not all(isinstance(i, Mapping) for i in v))}
    for key, value in scalars.items():
        if value is not None:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for key, value in data.items():
        if key in scalars or value is None:
            continue
        if isinstance(value, Mapping):
            lines.append(f"\n[{_toml_key(key)}]")
            lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()
                         if v is not None)
        else:
            for entry in value:
                lines.append(f"\n[[{_toml_key(key)}]]")
                lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in entry.items()
                             if v is not None)
    return "\n".join(lines) + "\n"
