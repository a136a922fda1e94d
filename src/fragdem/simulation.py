"""The :class:`Simulation` owns the state and runs the stages of each time step in a fixed order.

Order within one step (documented in docs/architecture.md):

1. ``initial_integrate``: half kick of v and omega with F(t), drift of x (velocity Verlet).
2. Neighbour list: rebuilt when max displacement + radius growth exceeds skin/2 (periodic
   images wrapped, particles that left the domain handled, and, at the first rebuild
   ``sort_every`` steps after the last sort, the particle rows re-ordered by cell so that
   neighbours are near in memory); pair history remapped by id pairs.
3. Forces: each particle's thread evaluates the pairs it owns (m g + owned contacts), then adds
   its share of the pairs where it is the partner, then its plane-wall contacts.
4. ``final_integrate``: second half kick with F(t + dt). When nothing looks at the particles
   before the next step (no stage, no operation due, no guard check, no fragment replacement
   or growth, not the last step of ``run``), this kick is done at the start of the next step,
   in the same pass as its half kick and drift: the same operations in the same order, so the
   results are bit-identical, with one pass over the particle arrays less.
5. ``step`` and ``time`` advance.
6. Stages (in order of registration): the fragmentation stage (criterion from the impacts that
   completed in step 3, replacement of marked particles, growth of fragments), then operations
   such as writers, each with its own trigger "every N steps".
"""
from __future__ import annotations

import math
import signal
import threading
import time as wallclock
import warnings
from dataclasses import dataclass

import numpy as np

from . import compile_ahead, diagnostics, multistep, validation
from ._threads import configure_threads
from .clumps import step as clump_step
from .clumps.arrays import ClumpArrays
from .contact.forces import ForceCompute
from .contact.hertz import hertz_contact_time, hertz_max_overlap, hooke_contact_time, \
    hooke_max_overlap, hooke_spring, rayleigh_time
from .contact.model import ContactModel
from .errors import SimulationError, SimulationInterrupted, ValidationError
from .integrate import final_integrate, initial_integrate, initial_integrate_and_displacement
from .materials import Material, MaterialTable
from .neighbor import NeighborList
from .operation import Operation
from .stability import StabilityGuard
from .state import PairHistory, ParticleArrays
from .walls import CylinderWall, PlaneWall, WallSet, box_walls, wall_label


_UNIT_BOX = np.ones(3)   # box lengths without a domain (never written)
_NO_RELEASE = np.zeros(0)   # the release times where nobody is held (never read)

#: Spatial sorting pays only when the particle data exceed the CPU caches.
SORT_MIN_PARTICLES = 5000

#: The most steps of one call of the compiled loop (fragdem.multistep): a signal (SIGINT,
#: SIGTERM) is answered after at most this many steps.
QUIET_STEPS_MAX = 1000

#: On several MPI ranks, the steps between two exchanges of "a signal was received" (each is a
#: wait for every rank).
SIGNAL_STEPS_ON_RANKS = 100


class TimestepWarning(UserWarning):
    """The time step is large compared with the Rayleigh time."""


@dataclass
class TimestepReport:
    timestep: float
    rayleigh_time: float
    contact_time: float
    impact_speed: float
    max_overlap_at_speed: float
    # how impact_speed was chosen, for the message ("" when the caller gave it)
    speed_basis: str = ""
    # the normal law of contact_time and max_overlap_at_speed: "Hertz", or "linear spring" (of
    # model hooke at its characteristic velocity)
    contact_law: str = "Hertz"

    @property
    def fraction_of_rayleigh(self) -> float:
        return self.timestep / self.rayleigh_time if self.rayleigh_time > 0 else math.inf

    @property
    def steps_per_contact(self) -> float:
        return self.contact_time / self.timestep

    def __str__(self):
        return (f"time step {self.timestep:.4g} s = {100 * self.fraction_of_rayleigh:.1f} % of the "
                f"Rayleigh time {self.rayleigh_time:.4g} s; {self.contact_law} contact time of "
                f"two of the smallest spheres meeting at {self.impact_speed:.3g} m/s"
                f"{f' ({self.speed_basis})' if self.speed_basis else ''}: "
                f"{self.contact_time:.4g} s "
                f"({self.steps_per_contact:.0f} steps), max overlap "
                f"{self.max_overlap_at_speed:.3g} m")


# several MPI ranks: the imbalance (largest owned count / mean) above which a neighbour build
# cuts the sub-domains anew (Simulation.rebalance_threshold)
REBALANCE_THRESHOLD = 1.1


def _rebalance_threshold(name: str, value) -> float | None:
    """None, or a finite number >= 1 (an imbalance: the largest owned count over the mean)."""
    if value is None:
        return None
    number = validation.finite(name, value)
    if not number >= 1.0:
        raise ValidationError(f"{name} = {validation.as_written(value)} is out of range: must "
                              "be a number >= 1 (the largest particle count of a rank over "
                              "the mean), or None (re-balance only at the spatial sorts)")
    return number


class _Setting:
    """A setting of the simulation that is checked whenever it is set, in the constructor and
    after it (an invalid value is refused, naming it, and the old one kept); stored as
    ``_name``."""

    def __init__(self, check, doc: str):
        self.check = check
        self.__doc__ = doc

    def __set_name__(self, owner, name):
        self.name, self.slot = name, "_" + name

    def __get__(self, instance, owner=None):
        return self if instance is None else instance.__dict__[self.slot]

    def __set__(self, instance, value):
        instance.__dict__[self.slot] = self.check(self.name, value)


class Simulation:
    """A DEM simulation of spheres.

    >>> sim = Simulation(timestep=1e-6, gravity=(0, 0, -9.81))
    """

    gravity = _Setting(validation.vector3, "Gravitational acceleration [m/s^2], a 3-vector.")
    on_leave = _Setting(lambda name, value: validation.choice(name, value, ("remove", "error")),
                        "Particles that leave a non-periodic domain: removed and counted "
                        "(lost_mass, lost_count), or the run stops ('error').")
    max_overlap_fraction = _Setting(
        lambda name, value: validation.in_range(name, value, 0.0, 1.0, low_open=True),
        "Instability guard: an overlap above this fraction of the smaller radius stops the run "
        "where the time step does not resolve the contact, else is warned about and counted "
        "(fragdem.stability).")
    initial_overlap_tolerance = _Setting(
        lambda name, value: validation.in_range(name, value, 0.0, 1.0, low_open=True,
                                                high_open=True),
        "Particles that are about to take their first step (the initial ones, and those added "
        "between runs) may overlap each other and the walls by up to this fraction of the "
        "smaller radius; more is refused with the pairs named (0.01 by default; LIGGGHTS "
        "starts from any overlap).")
    check_every = _Setting(lambda name, value: validation.integer_at_least(name, value, 1),
                           "Steps between two checks of the instability guard.")
    sort_every = _Setting(
        lambda name, value: validation.integer_at_least(name, value, 0),
        "Spatial sort of the particle rows (as LAMMPS atom_modify sort, every 1000 steps by "
        "default): at the first neighbour rebuild at least sort_every steps after the last "
        "sort, for SORT_MIN_PARTICLES particles or more; 0 = never. Rows (not ids) change.")

    rebalance_threshold = _Setting(
        _rebalance_threshold,
        "Several MPI ranks: at a neighbour build, when the largest number of particles a rank "
        "owns over the mean number exceeds this (a number >= 1), the sub-domains are cut anew "
        "by particle count (recursive coordinate bisection) and the particles migrate; None: "
        "only at the spatial sorts. The results do not depend on it; a serial run ignores it.")

    def __init__(self, timestep: float, gravity=(0.0, 0.0, 0.0), skin: float | None = None,
                 threads: int | None = None, on_leave: str = "remove",
                 max_overlap_fraction: float = 0.5, check_every: int = 100,
                 sort_every: int = 1000, comm=None,
                 rebalance_threshold: float | None = REBALANCE_THRESHOLD):
        """``comm``: the MPI communicator whose ranks share the run (mpi4py's
        ``MPI.COMM_WORLD``); None: the world communicator when the process was started
        under MPI (``mpirun``), else one rank (:mod:`fragdem.parallel`).
        ``rebalance_threshold``: see the attribute."""
        # t = t_0 + (step - step_0) dt: (step_0, t_0) moves to the present step and time when
        # the time step is changed, so that time goes on (moving walls, outputs) and does not
        # jump to step x new dt
        self._time_origin = (0, 0.0)
        self.timestep = timestep
        self.gravity = gravity
        self.neighbors: NeighborList | None = None
        self.skin = skin
        from .parallel import world
        from .parallel.communicator import threads_per_rank
        self.comm = world() if comm is None else comm
        self.threads = configure_threads(threads_per_rank(self.comm) if threads is None
                                         else threads)
        # on several ranks: which rows this rank owns, the ghosts (fragdem.parallel.domain);
        # made at the first run
        self._decomposition = None
        # the contact force computation: the kernels, their arguments and scratch
        self.force_compute = ForceCompute()
        # displacement + radius growth of each particle since the last neighbour build (the
        # pair kernel skips pairs whose gap at the build is larger than the sum of their two)
        self._moved = np.zeros(0)
        # whether any unloading scale may differ from 1 (set at every run's start, _prepare)
        self._unloading_scaled = True
        self._kick_pending = False   # True only inside run(), between two steps (see _advance)
        # runs of steps with nothing due in between go through one compiled loop
        # (fragdem.multistep; the same results); False: every step from Python
        self.use_compiled_steps = True
        # (settings checked whenever they are set: see the _Setting attributes of the class)
        self.on_leave = on_leave
        self.max_overlap_fraction = max_overlap_fraction
        self.initial_overlap_tolerance = 0.01
        self.check_every = check_every
        self.sort_every = sort_every
        self.rebalance_threshold = rebalance_threshold
        self._last_sort_step = 0
        self.last_checkpoint: str | None = None
        self.checkpoint_path: str | None = None   # where SIGINT/SIGTERM checkpoints go
        # counters that operations (feeds) must carry across a restart; stored in checkpoints
        self.operation_state: dict = {}
        self.materials = MaterialTable()
        self.walls = WallSet()
        self.particles = ParticleArrays()
        self.clumps = ClumpArrays()   # rigid clumps of spheres (fragdem.clumps)
        self.pair_history = PairHistory()
        self._contact_model = ContactModel()
        self.step = 0
        self.time = 0.0
        self.next_id = 1
        self.domain_lower = None
        self.domain_upper = None
        self.periodic = np.zeros(3, dtype=np.bool_)
        self.operations: list[Operation] = []
        self.stages: list = []
        self.lost_mass = 0.0
        self.lost_count = 0
        self.wall_time = 0.0
        self._forces_current = False
        self._checked_count = 0
        self._stability = StabilityGuard()   # the instability guard and its in-run warnings
        self._pair_table = None
        self._fragmentation_stage = None
        self._initial_output_done = False
        self._running = False
        # whether the contact kernels test the particles' release times (a stream feed is
        # attached or a particle is held): one kernel version for the whole run
        self._holds_particles = False
        # the latest release time of a particle (None: to be looked up), for the loop of quiet
        # steps, which runs only while no particle is held
        self._release_horizon = None

    # -- set-up ---------------------------------------------------------------------------------
    @property
    def timestep(self) -> float:
        """Time step [s]; may be changed between runs (after a TimestepWarning, say): the time
        goes on from the present one with the new step."""
        return self._timestep

    @timestep.setter
    def timestep(self, value: float):
        value = validation.positive("timestep", value)
        if "_timestep" in self.__dict__ and value != self._timestep:
            self._time_origin = (self.step, self.time)
            self._stability.time_step_changed()
        self._timestep = value

    @property
    def skin(self) -> float | None:
        """Neighbour-list skin [m] (None: 0.1 x the largest diameter, chosen at the first run).
        May be changed between runs: the list is rebuilt with it at the next step."""
        return self._skin

    @skin.setter
    def skin(self, value):
        self._skin = None if value is None else validation.positive("skin", value)
        neighbors = self.neighbors
        if neighbors is not None and self._skin is not None and neighbors.skin != self._skin:
            neighbors.skin = self._skin
            neighbors.invalidate()

    def _time_at(self, step: int) -> float:
        """The time at ``step`` (0.0 + step * dt exactly while the time step never changed)."""
        origin_step, origin_time = self._time_origin
        return origin_time + (step - origin_step) * self.timestep

    @property
    def contact_model(self) -> ContactModel:
        return self._contact_model

    @contact_model.setter
    def contact_model(self, model: ContactModel):
        if not isinstance(model, ContactModel):
            raise ValidationError(f"contact_model = {model!r} must be a fragdem.ContactModel")
        previous = self._contact_model
        self._contact_model = model
        if previous.contact_history_columns != model.contact_history_columns:
            # other columns: the contacts' history beyond the tangential spring starts afresh
            # (a model never reads the columns of another)
            self.particles.set_contact_history(0)
            self.pair_history.set_contact_history(())
        self.size_history_for_model()
        self._fragmentation_stage = None
        self._forces_current = False
        if self.particles.count:
            # a particle's strength is a function of (seed, id) drawn when it is created: the
            # particles that exist already get theirs from this model now
            self._on_particles_created(slice(0, self.particles.count))

    def size_history_for_model(self):
        """Give the contact history the columns the contact model reads: the impact energy
        (per pair and per particle and wall) when the model has fragmentation, and the
        history columns its normal and rolling-friction models declare
        (ContactModel.contact_history_columns: the largest overlap of hooke/hysteresis, the
        spring torque of epsd and epsd2); none otherwise (fresh values where
        it had none; a model never reads the columns of another)."""
        tracked = self._contact_model.fragmentation
        self.particles.set_impact_tracking(tracked)
        self.pair_history.set_impact_tracking(tracked)
        reverses = self._contact_model.contact_history_reverses
        self.particles.set_contact_history(reverses.shape[0])
        self.pair_history.set_contact_history(reverses)

    def add_material(self, name: str, density: float, youngs_modulus: float,
                     poissons_ratio: float, **breakage) -> Material:
        """Define a material; breakage properties (breakage_e0_times_d, ...) are optional."""
        allowed = ("breakage_e0_times_d", "breakage_probability_param", "breakage_size_param",
                   "energy_dissipation_coeff", "breakage_energy_basis",
                   "breakage_min_specific_energy_times_d", "breakage_fmat")
        for key in breakage:
            if key not in allowed:
                raise ValidationError(f"material {name!r}: unknown property {key!r}; allowed: "
                                      f"{list(allowed)}" + validation.suggestion(key, allowed))
        material = Material(name, density, youngs_modulus, poissons_ratio, **breakage)
        self.materials.add(material)
        self._pair_table = None
        return material

    def set_interaction(self, name_a: str, name_b: str, restitution: float, friction: float,
                        **parameters):
        """Coefficient of restitution and friction between two materials (symmetric), and the
        pair parameters of the other sub-models (``rolling_friction``,
        ``rolling_viscous_damping``, ``cohesion_energy_density``; see docs/physics.md)."""
        self.materials.set_interaction(name_a, name_b, restitution, friction, **parameters)
        self._pair_table = None

    def add_wall(self, wall: PlaneWall | CylinderWall) -> PlaneWall | CylinderWall:
        self.materials.index(wall.material)
        self.walls.add(wall)
        self.particles.set_dimension("W", len(self.walls))
        self._forces_current = False
        self._checked_count = 0
        return wall

    def add_cylinder_wall(self, point, axis, radius: float, material: str, *,
                          side: str = "both", angular_velocity: float = 0.0,
                          axial_velocity: float = 0.0, name: str = "") -> CylinderWall:
        """Add an infinite cylinder wall (:class:`fragdem.CylinderWall`; LIGGGHTS fix wall/gran
        primitive xcylinder/ycylinder/zcylinder): ``radius`` [m] about the axis through
        ``point`` along ``axis`` ("x", "y", "z" or a vector), touched from ``side`` "both"
        (as LIGGGHTS), "inside" or "outside"; ``angular_velocity`` [rad/s] turns its surface
        about the axis (a drum), ``axial_velocity`` [m/s] slides it along. Returns the wall."""
        return self.add_wall(CylinderWall(point=point, axis=axis, radius=radius,
                                          material=material, side=side,
                                          angular_velocity=angular_velocity,
                                          axial_velocity=axial_velocity, name=name))

    def add_box(self, lower, upper, material: str, open_top: bool = False):
        """Five or six plane walls bounding the box from inside."""
        return [self.add_wall(wall) for wall in box_walls(lower, upper, material, open_top)]

    def add_mesh_wall(self, mesh, material: str | None = None, *, scale: float = 1.0,
                      name: str = "", motion=None, max_contacts: int = 4, **options):
        """Add a triangle-mesh wall (:class:`fragdem.mesh.MeshWall`).

        ``mesh`` is a MeshWall, a file name (STL binary/ASCII, OBJ, ... read with trimesh;
        ``scale`` multiplies its coordinates, e.g. 1e-3 for mm) or a (vertices, triangles) pair
        of arrays. ``motion``: a :mod:`fragdem.motion` motion (ConstantVelocity, Rotation,
        Vibration) or None. Returns the MeshWall."""
        from . import mesh as meshes
        if not isinstance(mesh, meshes.MeshWall):
            if material is None:
                raise ValidationError("add_mesh_wall needs material= for a mesh given as a file "
                                      "or arrays")
            options.update(scale=scale, motion=motion, max_contacts=max_contacts)
            if name:
                options["name"] = name
            if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
                mesh = meshes.MeshWall(mesh[0], mesh[1], material, **options)
            else:
                mesh = meshes.MeshWall.from_file(mesh, material, **options)
        elif material is not None and material != mesh.material:
            raise ValidationError(f"add_mesh_wall: material = {material!r} differs from the "
                                  f"mesh's material {mesh.material!r}")
        elif scale != 1.0 or name or motion is not None or max_contacts != 4 or options:
            raise ValidationError("add_mesh_wall: give scale, name, motion and other options to "
                                  "MeshWall(...) when passing a MeshWall")
        meshes.add_mesh_wall(self, mesh)
        self._forces_current = False
        self._checked_count = 0
        return mesh

    def set_domain(self, lower, upper, periodic=(False, False, False)):
        """Simulation box. Periodic axes wrap; particles leaving a non-periodic axis are removed
        (counted in ``lost_mass``/``lost_count``) or raise, as ``on_leave`` says."""
        lower = validation.vector3("domain lower", lower)
        upper = validation.vector3("domain upper", upper)
        if not np.all(upper > lower):
            raise ValidationError(f"domain upper = {tuple(upper)} must exceed lower = "
                                  f"{tuple(lower)} along every axis")
        flags = np.asarray(periodic, dtype=object)
        if flags.shape != (3,) or not all(isinstance(flag, (bool, np.bool_)) for flag in flags):
            raise ValidationError(f"periodic = {periodic!r} must be three booleans")
        self.domain_lower, self.domain_upper = lower, upper
        self.periodic = np.array([bool(flag) for flag in flags], dtype=np.bool_)
        self._forces_current = False
        if self.neighbors is not None:
            self.neighbors.invalidate()

    def add_particles(self, positions, radii, material: str, velocities=None,
                      angular_velocities=None, release_times=None) -> np.ndarray:
        """Add spheres of one material; returns their ids. Masses follow from the density.

        ``release_times`` [s] (a number or one per particle; stream feeds, fragdem.stream):
        until then a particle moves at its velocity and no force (gravity included) and no
        contact acts on it or sees it."""
        if self._decomposition is not None and not self._running:
            # (inside a run, feeds: every rank adds the same particles, each keeps its own)
            raise ValidationError(f"add_particles after the first run on {self.comm.Get_size()}"
                                  " MPI ranks: not supported on several ranks yet (add every "
                                  "particle before the first run)")
        positions = np.array(positions, dtype=np.float64, ndmin=2)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValidationError(f"positions has shape {positions.shape}: must be (n, 3)")
        count = positions.shape[0]
        if not np.all(np.isfinite(positions)):
            raise ValidationError("positions must be finite numbers")
        radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (count,)).copy() \
            if np.ndim(radii) == 0 else np.asarray(radii, dtype=np.float64)
        if radii.shape != (count,):
            raise ValidationError(f"radii has shape {radii.shape}: must be a number or ({count},)")
        bad = ~(np.isfinite(radii) & (radii > 0.0))
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            raise ValidationError(f"radius = {validation.as_written(radii[first])} "
                                  f"(particle {first}) is out of range: must be > 0")
        material_index = self.materials.index(material)
        density = self.materials.materials[material_index].density
        columns = {
            "positions": positions,
            "radii": radii,
            "masses": density * 4.0 / 3.0 * math.pi * radii ** 3,
            "material": np.full(count, material_index, np.int32),
            "target_radii": radii,
            "d_sauter": 2.0 * radii,
        }
        for name, values in (("velocities", velocities),
                             ("angular_velocities", angular_velocities)):
            if values is not None:
                values = np.array(values, dtype=np.float64, ndmin=2)
                if values.shape == (1, 3) and count != 1:
                    values = np.repeat(values, count, axis=0)
                if values.shape != (count, 3) or not np.all(np.isfinite(values)):
                    raise ValidationError(f"{name} has shape {values.shape}: must be ({count}, 3)"
                                          " finite numbers")
                columns[name] = values
        if release_times is not None:
            release_times = np.broadcast_to(np.asarray(release_times, dtype=np.float64),
                                            (count,)).copy()
            if np.any(np.isnan(release_times)):
                raise ValidationError("release_times must be numbers (-inf: not held) [s]")
            columns["release_time"] = release_times
            self._holds_particles = True
            self._release_horizon = None
        ids = np.arange(self.next_id, self.next_id + count, dtype=np.int64)
        columns["ids"] = ids
        self.next_id += count
        self.particles.append(**columns)
        self._on_particles_created(slice(self.particles.count - count, self.particles.count))
        if not self._running:
            # between runs: forces are re-evaluated (and the new particles checked) at set-up;
            # inside a run (feeds), new particles start with zero force, as fragments do
            self._forces_current = False
        if self.neighbors is not None:
            self.neighbors.invalidate()
        if self._decomposition is not None:
            # several MPI ranks (collective): each keeps those in its box
            self._decomposition.particles_added(self, count)
        return ids

    def add_clumps(self, template, positions, orientations=None, material: str | None = None,
                   velocities=None, angular_velocities=None) -> np.ndarray:
        """Add rigid clumps of ``template`` (a :class:`fragdem.ClumpTemplate`) of one
        material; returns their ids (``sim.clumps.ids``). ``positions`` (n, 3): centres of
        mass [m]; ``orientations`` (n, 4): unit quaternions (w, x, y, z) that rotate the
        template's principal frame into the world frame (default: none); ``velocities``
        [m/s] and ``angular_velocities`` (world frame) [rad/s], (n, 3) or one 3-vector. The
        spheres of a clump are particles of ``sim.particles`` whose ``clump`` is the clump's
        row (see :mod:`fragdem.clumps`)."""
        return clump_step.add_clumps(self, template, positions, orientations, material,
                                     velocities, angular_velocities)

    def _on_particles_created(self, rows: slice):
        stage = self._stage()
        if stage is not None:
            stage.initialise_particles(self, rows)

    def add_operation(self, operation: Operation) -> Operation:
        every = validation.integer_at_least("every", getattr(operation, "every", 1), 1)
        operation.every = every
        self.operations.append(operation)
        self.operations.sort(key=lambda op: getattr(op, "order", 0))  # stable
        operation.attach(self)
        return operation

    # -- checkpoints -------------------------------------------------------------------------------
    def save_checkpoint(self, path):
        """Write everything the next step depends on to an HDF5 file (atomically). On several
        MPI ranks every rank calls it, and rank 0 writes the state of all of them, as a serial
        run's: it resumes on any number of ranks."""
        from .io.checkpoint import save_checkpoint
        return save_checkpoint(self, path)

    @classmethod
    def from_checkpoint(cls, path, threads: int | None = None) -> "Simulation":
        """A simulation that continues exactly where the checkpoint was written (operations such
        as writers are not stored: attach them again, with resume=True)."""
        from .io.checkpoint import load_checkpoint
        return load_checkpoint(path, threads=threads)

    # -- state (checkpoints: fragdem.io.checkpoint) ------------------------------------------------
    # Every attribute and what becomes of it (the tests check that every attribute of a fresh
    # simulation is listed, so new state is not forgotten).
    STATE_ATTRIBUTES = frozenset({
        "step", "time", "_timestep", "_time_origin", "_gravity", "_skin", "_on_leave", "next_id",
        "lost_mass", "lost_count", "wall_time", "domain_lower", "domain_upper", "periodic",
        "_forces_current", "_initial_output_done", "_checked_count", "_max_overlap_fraction",
        "_check_every", "_sort_every", "_last_sort_step", "operation_state",
        "_initial_overlap_tolerance",
        # the state dicts of the parts
        "materials", "walls", "particles", "pair_history", "neighbors", "_contact_model",
        "_fragmentation_stage", "mesh_walls", "clumps",
    })
    NOT_IN_STATE = frozenset({
        "threads",          # a run may resume with another thread count (same results)
        "operations",       # writers: re-attached by the caller with resume=True
        "stages",           # user callables
        "_pair_table",      # derived from the materials (recomputed lazily)
        "last_checkpoint",  # set to the file on save and on load
        "_running",         # True only inside run(); a loaded simulation is not running
        "_kick_pending",    # True only inside run(), between two steps
        "use_compiled_steps",   # how steps are run, not what they give (the same bits)
        "checkpoint_path",  # set again by the CheckpointWriter that the caller re-attaches
        # the force computation: the kernels' scratch (zero between calls) and the planes each
        # particle may touch, derived from the neighbour list's reference positions
        "force_compute",
        "_moved",           # displacements since the build, rewritten every step (inf: unknown)
        "_unloading_scaled",   # whether the kernels read the unloading scales: set by _prepare
        "_stability",       # the instability guard: its in-run warnings (once a run)
        "_holds_particles",  # set by stream feeds and at load from the particles' release times
        "_release_horizon",  # the latest release time, derived from the particles
        "comm",             # the MPI communicator of this process's run
        "_rebalance_threshold",   # how a run is shared among ranks, not what it gives (the
                                  # same bits): set again by the caller (the case file)
        "_decomposition",   # a rank's share of a run on several ranks (its checkpoints hold
                            # the serial state gathered from all ranks)
    })

    def state_dict(self) -> dict:
        """Everything the next step depends on, as plain data (:mod:`fragdem.state_dict`): the
        root scalars under their names (``time_origin_step``/``time_origin``: the step and time
        from which the present time step counts; ``skin``, ``domain_lower``/``domain_upper``:
        None when not set) and the state dicts of the parts (``neighbors``,
        ``mesh_walls`` and ``fragmentation``: None when there is none)."""
        meshes = self.__dict__.get("mesh_walls")
        stage = self._fragmentation_stage
        state = {
            "step": int(self.step), "time": float(self.time), "timestep": float(self.timestep),
            "time_origin_step": int(self._time_origin[0]),
            "time_origin": float(self._time_origin[1]),
            "gravity": np.asarray(self.gravity, dtype=np.float64),
            "skin": None if self.skin is None else float(self.skin),
            "on_leave": str(self.on_leave), "next_id": int(self.next_id),
            "lost_mass": float(self.lost_mass), "lost_count": int(self.lost_count),
            "wall_time": float(self.wall_time), "operation_state": self.operation_state,
            "domain_lower": None if self.domain_lower is None
            else np.asarray(self.domain_lower, dtype=np.float64),
            "domain_upper": None if self.domain_upper is None
            else np.asarray(self.domain_upper, dtype=np.float64),
            "periodic": np.asarray(self.periodic, dtype=np.bool_),
            "forces_current": bool(self._forces_current),
            "initial_output_done": bool(self._initial_output_done),
            "checked_count": int(self._checked_count),
            "max_overlap_fraction": float(self.max_overlap_fraction),
            "initial_overlap_tolerance": float(self.initial_overlap_tolerance),
            "check_every": int(self.check_every), "sort_every": int(self.sort_every),
            "last_sort_step": int(self._last_sort_step),
            "materials": self.materials.state_dict(), "walls": self.walls.state_dict(),
            "mesh_walls": None if meshes is None else meshes.state_dict(),
            "contact_model": self._contact_model.state_dict(),
            "particles": self.particles.state_dict(),
            "pair_history": self.pair_history.state_dict(),
            "neighbors": None if self.neighbors is None else self.neighbors.state_dict(),
            "fragmentation": None if stage is None else stage.state_dict(),
            "clumps": self.clumps.state_dict() if self.clumps.count else None,
        }
        if self._decomposition is not None:
            # several MPI ranks: the serial run's state on rank 0, None on the others
            state = self._decomposition.gathered_state(self, state)
        return state

    @classmethod
    def from_state_dict(cls, state, threads: int | None = None) -> "Simulation":
        """The simulation of a :meth:`state_dict`, whose next steps are bit-identical to
        those of the original. Settings go through the validating API (an invalid one raises
        ValidationError as there); a missing, damaged or inconsistent entry raises
        :class:`~fragdem.state_dict.StateError` naming it. ``threads`` is not stored."""
        import copy

        from .mesh import MeshWall
        from .state_dict import StateError, StateReader
        state = StateReader.of(state)
        options = {name: state.value(name, kind, optional=True)
                   for name, kind in (("max_overlap_fraction", "float"), ("check_every", "int"),
                                      ("sort_every", "int"))}
        sim = cls(timestep=state.value("timestep", "float"), gravity=state.value("gravity",
                                                                                  "vector"),
                  skin=state.value("skin", "float", optional=True), threads=threads,
                  on_leave=state.value("on_leave", "str"),
                  **{name: value for name, value in options.items() if value is not None})
        tolerance = state.value("initial_overlap_tolerance", "float", optional=True)
        if tolerance is not None:
            sim.initial_overlap_tolerance = tolerance
        sim.materials = MaterialTable.from_state_dict(state.group("materials"))
        sim.contact_model = ContactModel.from_state_dict(state.group("contact_model"))
        walls = state.group("walls")
        sim.walls.load_state_dict(walls)
        for wall in sim.walls.walls:
            sim.materials.index(wall.material)   # an unknown material raises ValidationError
        sim.particles.set_dimension("W", len(sim.walls))
        # mesh walls after the planes: their contact slots follow the plane columns
        meshes_state = state.group("mesh_walls", optional=True)
        if meshes_state is not None:
            for entry in meshes_state.groups("meshes"):
                sim.add_mesh_wall(MeshWall.from_state_dict(entry))
            if sim.__dict__.get("mesh_walls") is not None:
                # the layout the saved run had (it differs from len(walls) only when a plane
                # wall was added after the meshes and no force was computed since; the next
                # force evaluation then rearranges the columns as the saved run would have)
                sim.mesh_walls.load_state_dict(meshes_state, plane_walls=len(sim.walls))

        lower = state.value("domain_lower", "vector", optional=True)
        upper = state.value("domain_upper", "vector", optional=True)
        periodic = state.value("periodic", "flags")
        if (lower is None) != (upper is None):
            raise StateError(f"only one of {state.name('domain_lower')} and "
                             f"{state.name('domain_upper')} is present")
        if lower is not None:
            sim.set_domain(lower, upper, tuple(bool(flag) for flag in periodic))
        elif periodic.any():
            raise StateError(f"{state.name('periodic')} = {periodic.tolist()} without a domain")

        particles = state.group("particles")
        walls_stored = particles.value("W", "int")
        slots = sim.mesh_walls.slot_count if sim.__dict__.get("mesh_walls") else 0
        # W = plane columns + mesh slots; only W = planes when a plane was added after the
        # meshes and no force was computed since (the next evaluation adds the slots again)
        if walls_stored not in (len(sim.walls), len(sim.walls) + slots):
            needed = f"{len(sim.walls)} walls" if not slots else \
                f"{len(sim.walls)} plane walls + {slots} mesh contact slots"
            raise StateError(f"particle arrays for W = {walls_stored} wall columns, but the "
                             f"stored walls need {needed}")
        sim.particles.load_state_dict(particles)
        material = sim.particles.material
        if material.size and not (material.min() >= 0
                                  and material.max() < len(sim.materials.materials)):
            raise StateError(f"particle material indices ({particles.name('material', 'array')})"
                             f" must lie in [0, {len(sim.materials.materials)})")

        neighbors = state.group("neighbors", optional=True)
        if neighbors is not None:
            sim.neighbors = NeighborList.from_state_dict(neighbors)
            rows = sim.neighbors.owned_start.shape[0] - 1
            if sim.neighbors.valid and (rows != sim.particles.count
                                        or sim.neighbors.reference_positions.shape[0] != rows):
                raise StateError(f"a valid neighbour list for {rows} particles, but "
                                 f"{sim.particles.count} particles are stored")
        sim.pair_history = PairHistory.from_state_dict(
            state.group("pair_history"),
            pairs=0 if sim.neighbors is None else sim.neighbors.pair_count)
        sim.size_history_for_model()   # (states may hold impact history a model never reads)
        clumps = state.group("clumps", optional=True)
        if clumps is not None:
            clump_step.load_clumps(sim, clumps)

        sim.step = state.value("step", "int")
        sim.time = state.value("time", "float")
        origin_step = state.value("time_origin_step", "int", optional=True)
        if origin_step is not None:   # (states of earlier versions: the time step never changed)
            sim._time_origin = (origin_step, state.value("time_origin", "float"))
        sim.next_id = state.value("next_id", "int")
        sim.lost_mass = state.value("lost_mass", "float")
        sim.lost_count = state.value("lost_count", "int")
        sim.wall_time = state.value("wall_time", "float")
        operation_state = state.json("operation_state", optional=True)
        if operation_state is not None:
            if not isinstance(operation_state, dict):
                raise StateError(f"{state.name('operation_state')} is not a mapping")
            sim.operation_state = copy.deepcopy(operation_state)
        if sim.step < 0 or not math.isfinite(sim.time):
            raise StateError(f"step = {sim.step}, time = {sim.time!r} are out of range")
        ids = sim.particles.ids
        if ids.size and sim.next_id <= int(ids.max()):
            raise StateError(f"next_id = {sim.next_id} is not above the largest particle id "
                             f"{int(ids.max())}")

        stage = sim._stage()
        fragmentation = state.group("fragmentation", optional=True)
        if stage is not None:
            # material arrays and the K dimension: what the next run() would set anyway
            stage.prepare(sim)
            if fragmentation is not None:
                stage.load_state_dict(fragmentation)
        elif fragmentation is not None:
            raise StateError(f"{state.name('fragmentation', 'group')}: a fragmentation stage "
                             "is stored but the contact model has none")

        sim._forces_current = state.value("forces_current", "bool")
        sim._initial_output_done = state.value("initial_output_done", "bool")
        sim._checked_count = state.value("checked_count", "int")
        sim._last_sort_step = state.value("last_sort_step", "int", optional=True) or 0
        sim._holds_particles = bool(np.any(sim.particles.release_time > sim.time))
        return sim

    # -- derived quantities ----------------------------------------------------------------------
    def kinetic_energy(self) -> tuple[float, float]:
        """(translational, rotational) kinetic energy [J] (of every rank's particles)."""
        if self._decomposition is not None:
            return self._decomposition.kinetic_energy(self)
        if self.clumps.count:
            return clump_step.kinetic_energy(self)
        particles = self.particles
        translational = 0.5 * float(np.sum(particles.masses
                                           * np.einsum("ij,ij->i", particles.velocities,
                                                       particles.velocities)))
        inertia = 0.4 * particles.masses * particles.radii ** 2
        rotational = 0.5 * float(np.sum(inertia * np.einsum("ij,ij->i",
                                                            particles.angular_velocities,
                                                            particles.angular_velocities)))
        return translational, rotational

    def potential_energy(self) -> float:
        """Gravitational potential energy -m g.x plus the elastic Hertz energy of the contacts
        (2/5 k_n delta^2 = 8/15 Y* sqrt(R*) delta^(5/2))."""
        particles = self.particles
        gravitational = -float(np.sum(particles.masses * np.einsum(
            "ij,j->i", particles.positions, self.gravity)))   # not BLAS: see fragdem._threads
        if self.clumps.count:   # (a clump's spheres carry its mass each)
            gravitational = clump_step.gravitational_energy(self)
        table = self.pair_table()
        elastic = 0.0
        history = self.pair_history
        if self.neighbors is not None and history.overlap.shape[0] == self.neighbors.pair_count:
            touching = history.overlap > 0.0
            i = self.neighbors.pair_i[touching]
            j = self.neighbors.pair_j[touching]
            overlap = history.overlap[touching]
            youngs = table[particles.material[i], particles.material[j], 0]
            radius = particles.radii[i] * particles.radii[j] / (particles.radii[i]
                                                               + particles.radii[j])
            elastic += float(np.sum(8.0 / 15.0 * youngs * np.sqrt(radius) * overlap ** 2.5))
        overlap = particles.wall_overlap
        for column, wall_material in enumerate(self._wall_column_materials()):
            # every wall column: the plane walls, then the contact slots of the mesh walls
            touching = overlap[:, column] > 0.0
            youngs = table[particles.material[touching], wall_material, 0]
            elastic += float(np.sum(8.0 / 15.0 * youngs * np.sqrt(particles.radii[touching])
                                    * overlap[touching, column] ** 2.5))
        return gravitational + elastic

    def _wall_column_materials(self) -> list[int]:
        """The material index of each wall column of the particle arrays: one per plane wall,
        then max_contacts per mesh wall (fragdem.mesh)."""
        index = self.materials.index
        columns = [index(wall.material) for wall in self.walls.walls]
        meshes = self.__dict__.get("mesh_walls")
        for mesh in (meshes.meshes if meshes is not None else []):
            columns += [index(mesh.material)] * mesh.max_contacts
        return columns

    def gathered(self, arrays: dict) -> dict | None:
        """Per-particle ``arrays`` (rows of ``self.particles``) of every rank's own particles,
        in the serial run's order, on rank 0 (None on the others; every rank must call it);
        on one rank the arrays themselves. Used by the VTK writer."""
        if self._decomposition is None:
            return dict(arrays)
        return self._decomposition.gather_rows(arrays)

    def contact_count(self) -> int:
        pairs = int(np.count_nonzero(self.pair_history.overlap > 0.0))
        return pairs + int(np.count_nonzero(self.particles.wall_overlap > 0.0))

    def max_overlap_ratio(self, settled_only: bool = False) -> float:
        """Largest overlap / radius of the smaller sphere over all contacts.

        ``settled_only`` leaves out contacts of fragments still growing toward their target
        radius, whose overlaps are expected while their siblings push apart (used by the
        instability guard)."""
        history = self.pair_history
        particles = self.particles
        empty = np.zeros(0, np.int64)
        pair_i, pair_j, overlap = empty, empty, np.zeros(0)
        if self.neighbors is not None and history.overlap.shape[0] == self.neighbors.pair_count:
            pair_i, pair_j, overlap = self.neighbors.pair_i, self.neighbors.pair_j, history.overlap
        # every wall column, mesh slots included (a mesh-only case has no plane walls)
        wall_overlap = particles.wall_overlap
        return float(diagnostics.max_overlap_ratio(pair_i, pair_j, overlap, wall_overlap,
                                                   particles.radii, particles.target_radii,
                                                   settled_only))

    def thermo(self) -> dict:
        if self._decomposition is not None:
            return self._decomposition.thermo(self)   # (reduced over the ranks)
        translational, rotational = self.kinetic_energy()
        row = {"step": self.step, "time": self.time, "particles": self.particles.count,
               "contacts": self.contact_count(),
               "kinetic_energy_translational": translational,
               "kinetic_energy_rotational": rotational,
               "max_overlap_ratio": self.max_overlap_ratio(),
               "deep_contacts": self._stability.deep_contact_count(self),
               **self.inserted_and_removed(),
               "wall_time": self.wall_time}
        # wall loads (<wall>_fx ... _power), only when walls move or mesh walls exist
        from .mesh import wall_load_thermo
        row.update(wall_load_thermo(self))
        return row

    def inserted_and_removed(self) -> dict:
        """Cumulative mass [kg] and count of the particles the operations inserted during the
        runs (the feeds: their ``inserted_mass`` and ``inserted_count``) and of those removed
        on leaving the domain (``lost_mass``, ``lost_count``), as the thermo columns
        ``inserted_mass``, ``inserted_count``, ``removed_mass``, ``removed_count``."""
        feeds = [operation for operation in self.operations
                 if hasattr(operation, "inserted_mass") and hasattr(operation, "inserted_count")]
        return {"inserted_mass": float(sum(feed.inserted_mass for feed in feeds)),
                "inserted_count": int(sum(feed.inserted_count for feed in feeds)),
                "removed_mass": float(self.lost_mass), "removed_count": int(self.lost_count)}

    @property
    def breakage_events(self) -> list[dict]:
        """Every breakage event so far (resolved: a particle replaced by fragments; unresolved:
        a particle whose fragment distribution grew), oldest first, as dicts with the columns
        of events.csv (step, time, id, ...). A copy: editing it changes nothing. Empty without
        a fragmentation model."""
        stage = self._fragmentation_stage
        return [dict(event) for event in stage.events] if stage is not None else []

    def wall_loads(self) -> list:
        """Force [N] and torque [N m] the particles exert on each wall at the last force
        evaluation, and the power [W] each wall's drive delivers (:class:`fragdem.mesh.WallLoad`;
        plane walls in order, then mesh walls). Torques are about the rotation axis point of a
        rotating mesh, else about the origin; power = -(F . v + T . omega) (for a mill: -T . omega,
        positive on average). On several MPI ranks every rank must call it (the sums over
        each rank's own particles are added over the ranks)."""
        from .mesh import wall_loads
        return wall_loads(self)

    def pair_table(self) -> np.ndarray:
        if self._pair_table is None:
            self._pair_table = self.materials.pair_table()
        return self._pair_table

    def timestep_report(self, impact_speed: float | None = None) -> TimestepReport:
        """Rayleigh time of the smallest sphere of each material and the contact time of two of
        the smallest spheres at ``impact_speed`` (default: twice the largest particle speed, at
        least 1 m/s): a Hertz impact, or for ``hooke`` and ``hooke/hysteresis`` half a period of
        model hooke's linear spring at the characteristic velocity."""
        particles = self.particles
        smallest = list(self._smallest_radius_per_material(particles.radii)) \
            if particles.count else self._smallest_fed_radius_per_material()
        if not smallest:
            raise ValidationError("timestep_report needs particles, or feeds that insert them")
        rayleigh = math.inf
        contact = math.inf
        overlap = 0.0
        basis = ""
        if impact_speed is None:
            if particles.count:
                speed = float(np.max(np.linalg.norm(particles.velocities, axis=1)))
                basis = "twice the largest particle speed now"
            else:
                speed = max(float(np.linalg.norm(feed.velocity)) for feed in self._feeds())
                basis = "twice the largest feed velocity"
            impact_speed = max(1.0, 2.0 * speed)
            if impact_speed == 1.0:
                basis = "at least 1 m/s"
        table = self.pair_table()
        # hooke and hooke/hysteresis load on the linear spring of model hooke
        model = self.contact_model
        linear = model.normal in ("hooke", "hooke/hysteresis")
        for index, material, radius in smallest:
            rayleigh = min(rayleigh, rayleigh_time(radius, material.density,
                                                   material.youngs_modulus,
                                                   material.poissons_ratio))
            mass = material.density * 4.0 / 3.0 * math.pi * radius ** 3
            youngs = table[index, index, 0]
            if linear:
                spring = hooke_spring(0.5 * mass, 0.5 * radius, youngs,
                                      model.characteristic_velocity)
                contact = min(contact, hooke_contact_time(0.5 * mass, spring))
                overlap = max(overlap, hooke_max_overlap(0.5 * mass, spring, impact_speed))
            else:
                contact = min(contact, hertz_contact_time(0.5 * mass, 0.5 * radius, youngs,
                                                          impact_speed))
                overlap = max(overlap, hertz_max_overlap(0.5 * mass, 0.5 * radius, youngs,
                                                         impact_speed))
        return TimestepReport(self.timestep, rayleigh, contact, impact_speed, overlap, basis,
                              "linear spring (model hooke)" if linear else "Hertz")

    def _feeds(self):
        """The operations that insert particles during the run (a size distribution, a
        material and a velocity: fragdem.Feed and the like)."""
        return [operation for operation in self.operations
                if all(hasattr(operation, name) for name in ("distribution", "material",
                                                              "velocity"))]

    def _smallest_fed_radius_per_material(self):
        """(material index, Material, smallest radius the feeds of the material insert), for a
        simulation whose particles all come from feeds."""
        smallest: dict[int, float] = {}
        for feed in self._feeds():
            index = self.materials.index(feed.material)
            radius = 0.5 * float(feed.distribution.min_diameter())
            smallest[index] = min(radius, smallest.get(index, math.inf))
        return [(index, self.materials.materials[index], radius)
                for index, radius in sorted(smallest.items())]

    def _smallest_radius_per_material(self, radii):
        """(material index, Material, smallest of ``radii``) for every material present."""
        for index, material in enumerate(self.materials.materials):
            mine = self.particles.material == index
            if mine.any():
                yield index, material, float(radii[mine].min())

    def _force_time(self, update_history: bool) -> float:
        """The time of the positions a force evaluation sees: t + dt inside a step (velocity
        Verlet drifts first), t at set-up and between steps. Moving walls are placed there."""
        return self._time_at(self.step + 1) if update_history else self.time

    # -- running ---------------------------------------------------------------------------------
    def _stage(self):
        if self._contact_model.fragmentation and self._fragmentation_stage is None:
            from .fragmentation.registry import create_stage
            self._fragmentation_stage = create_stage(self._contact_model.fragmentation_model,
                                                     self._contact_model)
        return self._fragmentation_stage

    def _box_length(self):
        """Domain lengths (ones without a domain: only read on periodic axes)."""
        if self.domain_lower is None:
            return _UNIT_BOX
        return self.domain_upper - self.domain_lower

    def _particles_held_after(self, time: float) -> bool:
        """Whether a particle is held in a stream at an evaluation after ``time`` (its release
        time is later; the time of a step's evaluation only grows)."""
        if self._release_horizon is None:
            release = self.particles.release_time
            self._release_horizon = float(release.max()) if release.shape[0] else -math.inf
            if self._decomposition is not None:
                # several MPI ranks (collective: at the start of a run): of all particles
                self._release_horizon = self._decomposition.maximum(self._release_horizon)
        return self._release_horizon > time

    def _release_held_flag(self):
        """At the start of a run: once no particle is held and no stream feed inserts any
        more, the kernels stop testing the release times (the same results without the test;
        within a run the kernels keep the version they started with, so that none compiles
        in the middle of a run)."""
        from .stream import StreamFeed
        self._release_horizon = None
        if (self._holds_particles and not self._particles_held_after(self.time)
                and not any(isinstance(operation, StreamFeed)
                            and not operation.state_dict()["ended"]
                            for operation in self.operations)):
            self._holds_particles = False

    def _prepare(self):
        """Validate the set-up and compute F(t) before the first half kick (LAMMPS setup())."""
        self.size_history_for_model()   # (idempotent; the kernels index by it)
        self._release_held_flag()
        used = sorted({self.materials.names[m] for m in np.unique(self.particles.material)}
                      | {wall.material for wall in self.walls.walls})
        self.materials.check_complete(used, self._contact_model.required_pair_parameters())
        if self.skin is None:
            largest = float(self.particles.radii.max()) if self.particles.count else 1e-3
            self.skin = 0.1 * 2.0 * largest
        if self.periodic.any():
            if self.domain_lower is None:
                raise ValidationError("periodic axes need set_domain(lower, upper, periodic)")
            reach = 2.0 * float(self.particles.radii.max(initial=0.0)) + self.skin
            for axis in np.flatnonzero(self.periodic):
                if self._box_length()[axis] <= 2.0 * reach:
                    raise ValidationError(
                        f"domain length along axis {'xyz'[axis]} = {self._box_length()[axis]:g} m "
                        f"is out of range: a periodic axis must be longer than 2 x (largest "
                        f"diameter + skin) = {2 * reach:g} m")
        if self.comm.Get_size() > 1:
            # several MPI ranks: refuse what they do not support yet; at the first run each
            # rank keeps the particles of its sub-domain (after the skin is chosen: from all
            # particles)
            from .parallel.domain import prepare
            self._decomposition = prepare(self, self._decomposition)
            if self._moved.shape[0] != self.particles.count:
                # (a loaded state shared among the ranks) the ranks decide a build on the
                # largest displacement each has recorded: from here on, which asks for a build
                # at the step a serial run does (its test is on the present displacement since
                # the last build, which no particle exceeded before); no pair is skipped before
                # the next build anyway (the gaps at the last build are not stored)
                self._moved = np.zeros(self.particles.count)
        if self.neighbors is None:
            self.neighbors = NeighborList(self.skin)
        clump_step.prepare(self)
        # the first run after install: the kernels compile in parallel processes
        compile_ahead.ensure_compiled(self)
        stage = self._stage()
        if stage is not None:
            stage.prepare(self)
        # whether the pair and plane kernels must read the unloading scales: only the energy
        # dissipation of unresolved fragmentation sets them, else every one is 1 (restarts and
        # edits between runs included: the arrays are looked at once per run)
        self._unloading_scaled = bool(
            (stage is not None and stage.may_scale_unloading())
            or np.any(self.pair_history.unloading_scale != 1.0)
            or np.any(self.particles.wall_unloading_scale != 1.0))
        if self.step == 0 and self._checked_count != self.particles.count:
            self._check_time_step()
        if not self._forces_current:
            self._rebuild_neighbors()
            if self._checked_count != self.particles.count:
                self._check_initial_state(self.initial_overlap_tolerance)
            self._compute_forces(update_history=False)
            self._forces_current = True
        self._checked_count = self.particles.count

    def _check_time_step(self):
        if self.particles.count == 0:
            return
        report = self.timestep_report()
        self._stability.time_step_checked_count = self.particles.count
        if report.fraction_of_rayleigh > 0.2:
            self._stability.time_step_warned = True   # (the in-run check does not repeat it)
            warnings.warn(f"time step {self.timestep:.3g} s exceeds 20 % of the Rayleigh time "
                          f"{report.rayleigh_time:.3g} s ({100 * report.fraction_of_rayleigh:.0f} "
                          "%): the run may be unstable; reduce the time step", TimestepWarning,
                          stacklevel=3)

    def _check_initial_state(self, tolerance: float = 0.01):
        """Refuse initial overlaps above ``tolerance`` x radius and particles behind walls."""
        particles = self.particles
        neighbors = self.neighbors
        if neighbors.pair_count:
            delta = particles.positions[neighbors.pair_i] - particles.positions[neighbors.pair_j]
            if self.periodic.any():
                length = self._box_length()
                delta -= self.periodic * length * np.rint(delta / length)
            distance = np.linalg.norm(delta, axis=1)
            radius_sum = particles.radii[neighbors.pair_i] + particles.radii[neighbors.pair_j]
            smaller = np.minimum(particles.radii[neighbors.pair_i],
                                 particles.radii[neighbors.pair_j])
            overlap = (radius_sum - distance) / smaller
            bad = np.flatnonzero(overlap > tolerance)
            if bad.size:
                pairs = [(int(particles.ids[neighbors.pair_i[k]]),
                          int(particles.ids[neighbors.pair_j[k]])) for k in bad[:5]]
                raise ValidationError(
                    f"{bad.size} pairs of initial particles overlap by more than "
                    f"{100 * tolerance:g} % of the smaller radius (ids {pairs}"
                    f"{' ...' if bad.size > 5 else ''}; largest {overlap.max():.3g} R)")
        behind = []   # every wall with particles behind it, not only the first
        outside = np.zeros(particles.count, np.bool_)
        for index, wall in enumerate(self.walls.walls):
            distance = wall.signed_distance(particles.positions)
            bad = np.flatnonzero(distance < (1.0 - tolerance) * particles.radii)
            if bad.size:
                outside[bad] = True
                behind.append(f"{wall_label(wall, index)}: ids {particles.ids[bad[:5]].tolist()}"
                              f"{' ...' if bad.size > 5 else ''}")
        if behind:
            count = int(np.count_nonzero(outside))
            raise ValidationError(
                f"{count} particle{'s' if count > 1 else ''} behind a wall or too deep in it "
                f"({'; '.join(behind)}): every particle centre must be at least "
                f"{1.0 - tolerance:g} radius on the side the wall's normal points to")

    def _handle_leavers(self):
        """Remove (or refuse) the particles outside a non-periodic domain; returns the mask
        of the rows removed (None: none)."""
        if self.domain_lower is None or self.particles.count == 0:
            return None
        positions = self.particles.positions
        outside = np.zeros(self.particles.count, dtype=bool)
        for axis in range(3):
            if not self.periodic[axis]:
                outside |= (positions[:, axis] < self.domain_lower[axis]) | \
                           (positions[:, axis] > self.domain_upper[axis])
        if outside.any():
            ids = self.particles.ids[outside]
            if self.on_leave == "error":
                raise SimulationError(f"step {self.step}: {ids.size} particles left the domain "
                                      f"(ids {ids[:5].tolist()})")
            self.lost_mass += float(self.particles.masses[outside].sum())
            self.lost_count += int(outside.sum())
            self.particles.remove(outside)
            return outside
        return None

    def _wrap_periodic(self):
        if not self.periodic.any():
            return
        positions = self.particles.positions
        for axis in np.flatnonzero(self.periodic):
            low = self.domain_lower[axis]
            length = self.domain_upper[axis] - low
            positions[:, axis] = low + np.mod(positions[:, axis] - low, length)

    def _rebuild_neighbors(self):
        if not np.all(np.isfinite(self.particles.positions)):
            self.check_stability()   # raises with the step, the particles and the cause
        decomposed = self._decomposition   # (several MPI ranks: fragdem.parallel.domain)
        if decomposed is not None:
            decomposed.drop_ghosts(self)
        self._wrap_periodic()
        removed = self._handle_leavers()
        particles = self.particles
        lower = self.domain_lower if self.domain_lower is not None else np.zeros(3)
        upper = self.domain_upper if self.domain_upper is not None else np.ones(3)
        sort_due = bool(self.sort_every) and self.step - self._last_sort_step >= self.sort_every
        if decomposed is not None:
            # the serial run's sort (in the serial order it keeps), migration and ghosts
            if decomposed.redistribute(self, removed, sort_due):
                self._last_sort_step = self.step
        elif sort_due and particles.count >= SORT_MIN_PARTICLES:
            self._sort_particles()
        neighbors = self.neighbors
        transfer = neighbors.build(particles.positions, particles.radii, particles.ids, lower,
                                   upper, self.periodic,
                                   None if decomposed is None else decomposed.extent(),
                                   clump_step.groups(self))
        if decomposed is not None:
            transfer = decomposed.history_sources(self, transfer)
        history = self.pair_history
        history.remap(*transfer)   # (source rows, orientation changed)
        # pairs apart at the build may be skipped from now on: their history must be clean
        self.force_compute.reset_pairs_open_at_build(self)
        self._moved = np.zeros(particles.count)   # nothing moved since the build

    def _sort_particles(self):
        """Re-order the particle rows by cell of a grid with cells of the neighbour reach, the
        axis with the most cells slowest: the partners of a particle are then a few hundred
        rows away at most, so their data stay in cache (the pair history follows by ids)."""
        particles = self.particles
        self._last_sort_step = self.step
        positions = particles.positions
        reach = 2.0 * float(particles.radii.max()) + self.neighbors.skin
        low = positions.min(axis=0)
        # the cells axis by axis (temporaries of one column, not of the (N, 3) positions: a
        # sort comes before a neighbour build, with the old list and history alive)
        cells = [np.floor((positions[:, axis] - low[axis]) / reach).astype(np.int64)
                 for axis in range(3)]
        counts = np.array([column.max() + 1 for column in cells])
        flat = np.zeros(particles.count, np.int64)
        for axis in np.argsort(-counts, kind="stable"):   # most cells first (slowest)
            flat *= counts[axis]
            flat += cells[axis]
        del cells
        order = np.argsort(flat, kind="stable")
        del flat
        particles.reorder(order)

    def particle_set_changed(self):
        """Call after particles were added or removed inside a run (fragmentation, insertion)."""
        self.neighbors.invalidate()
        self._release_horizon = None

    def particles_edited(self):
        """Call after changing particle arrays in place between runs (``sim.particles.positions``,
        ``.velocities``, ``.angular_velocities``, ``.radii``, ``.masses``): the next run then
        rebuilds the neighbour list and computes the forces F(t) of the edited state before its
        first half kick, as LAMMPS' setup() does at every run. Without it a run starts from the
        forces of the last step, which keeps a run split in two bit-identical to one run, but
        would use the forces of the state before the edit (velocities enter the damping
        force) for the first half kick. (A run whose forces are not current rebuilds the
        neighbour list in _prepare before it evaluates them.) The same after editing the
        clumps' ``sim.clumps.positions``, ``.orientations``, ``.velocities`` or
        ``.angular_velocities``: the next run places their spheres from them
        (:mod:`fragdem.clumps.step`)."""
        self._forces_current = False

    def pair_force_arguments(self, update_history: bool) -> tuple:
        """The arguments of the pair kernel for the current state (see
        :meth:`fragdem.contact.forces.ForceCompute.pair_force_arguments`; used by the stage
        profile in ``benchmarks/``)."""
        return self.force_compute.pair_force_arguments(self, update_history)

    def _moved_since_build(self) -> np.ndarray:
        """Each particle's displacement + radius growth since the last neighbour build, as the
        last pass over the particles left it; inf (skip no pair) where not known, e.g. after a
        restart, until the next build."""
        if self._moved.shape[0] != self.particles.count:
            self._moved = np.full(self.particles.count, math.inf)
        return self._moved

    def _release_arguments(self, update_history: bool) -> tuple:
        """(release times, time of the evaluation) for the contact kernels: the particles'
        release times once a stream feed was attached or a particle was held, else an empty
        array (not None: one compiled version of each contact kernel serves both)."""
        time = self._force_time(update_history)
        return (self.particles.release_time if self._holds_particles else _NO_RELEASE), time

    def _compute_forces(self, update_history: bool):
        self.force_compute.compute(self, update_history)

    def _advance(self, last: bool = True):
        """One time step, in the order documented at the top of this module.

        The closing half kick of a step is left pending when nothing looks at the particles
        before the next step (no stage, output, guard check or fragment replacement at this
        step, and ``last`` false): the next step then does it in its first pass over the
        particles, bit-identical to doing it here (one pass over the particle arrays less).
        """
        particles = self.particles
        neighbors = self.neighbors
        pending = self._kick_pending
        self._kick_pending = False
        if self.clumps.count:
            # rigid clumps: the spheres, then the clumps, which place their spheres
            self._finish_step(clump_step.initial_integrate_step(self, pending), last)
            return
        if neighbors.valid and neighbors.reference_positions.shape[0] == particles.count:
            # (the pending kick,) the drift and the neighbour-list displacement test in one pass
            moved = initial_integrate_and_displacement(
                particles.count, particles.positions, particles.velocities,
                particles.angular_velocities, particles.forces, particles.torques,
                particles.masses, particles.radii, self.timestep,
                neighbors.reference_positions, neighbors.reference_radii, pending,
                self._moved_since_build())
            rebuild = moved > 0.5 * neighbors.skin
            if self._decomposition is not None:
                # several ranks: a build on all of them, or the ghosts' new state
                rebuild = self._decomposition.after_drift(self)
        else:
            if pending:
                self._final_kick()
            initial_integrate(particles.count, particles.positions, particles.velocities,
                              particles.angular_velocities, particles.forces, particles.torques,
                              particles.masses, particles.radii, self.timestep)
            rebuild = None
        self._finish_step(rebuild, last)

    def _finish_step(self, rebuild, last: bool):
        """The rest of a step after its drift: the neighbour build (``rebuild``: True after a
        displacement test that asks for it, None without a test), the forces, the time, the
        closing half kick (or left pending) and what runs after the step."""
        if rebuild:
            # A state that diverges (a time step too large) moves particles by more than
            # skin/2 at every step: catch it here, with the guard's message, before it
            # reaches the next check_every step (the guard reads the overlaps of the last
            # force evaluation; the particle set is the same)
            self.check_stability()
        if rebuild or rebuild is None:
            self._rebuild_neighbors()
        self._compute_forces(update_history=True)
        self.step += 1
        self.time = self._time_at(self.step)
        self._after_step(last)

    def _after_step(self, last: bool):
        """The end of a step whose forces are evaluated and counted in ``self.step``."""
        if not last and self._nothing_looks_before_next_step():
            self._kick_pending = True
        else:
            self._final_kick()
        if self._fragmentation_stage is not None:
            self._fragmentation_stage.after_step(self)
        for stage in self.stages:
            stage(self)
        for operation in self.operations:
            if operation.due(self):
                operation(self)

    def _quiet_step_count(self, remaining: int) -> int:
        """How many of the next steps the compiled loop (:mod:`fragdem.multistep`) may take:
        up to the first after which something looks at the particles (an operation due, a
        guard check) or the ``remaining`` steps of the run; 0 where it cannot take them (a
        fragmentation or user stage, no valid neighbour list, no particles)."""
        if (self.stages or self._fragmentation_stage is not None or not self.particles.count
                or self._decomposition is not None   # (ghosts are exchanged after each drift)
                or not self.neighbors.valid
                or self.neighbors.reference_positions.shape[0] != self.particles.count
                or self._moved.shape[0] != self.particles.count
                or not self.force_compute.quiet_steps_possible(self)):
            return 0
        step = self.step
        count = min(remaining, QUIET_STEPS_MAX, self.check_every - step % self.check_every)
        for operation in self.operations:
            count = min(count, operation.steps_until_due(self))
        meshes = self.__dict__.get("mesh_walls")
        if meshes is not None:
            count = min(count, meshes.steps_until_contacts_change(self))
        return count

    def _advance_quiet(self, count: int, last: bool) -> int | None:
        """Up to ``count`` steps in the compiled loop, none of them followed by anything due
        but the last (``last``: the last of the run); returns the steps done (the last of
        them complete, as after :meth:`_advance`), or None where the loop cannot take the
        walls (nothing done)."""
        walls = self.force_compute.quiet_step_arguments(self)
        if walls is None:
            return None
        plane_loads, drift, mesh_half_skin, mesh_arguments, mesh_motion, plane_motion = walls
        particles = self.particles
        neighbors = self.neighbors
        origin_step, origin_time = self._time_origin
        done, code = multistep.advance_quiet_steps(
            count, particles.count, particles.positions, particles.velocities,
            particles.angular_velocities, particles.forces, particles.torques,
            particles.masses, particles.radii, self.timestep, neighbors.reference_positions,
            neighbors.reference_radii, self._kick_pending, self._moved,
            0.5 * neighbors.skin, self.force_compute.pair_force_arguments(self, True),
            plane_loads, drift, mesh_half_skin, mesh_arguments, self.step, origin_step,
            float(origin_time), mesh_motion, plane_motion,
            clump_step.quiet_step_arguments(self))
        done = int(done)
        self._kick_pending = False   # (the loop's own flag: set again below)
        meshes = self.__dict__.get("mesh_walls")
        if plane_motion is not None:
            # the loop placed the moving planes in the arrays of the walls' last evaluation:
            # made anew at the next one in Python
            self.walls.changed_time()
        if code in (multistep.STOPPED_FOR_NEIGHBOR_BUILD, multistep.STOPPED_FOR_MESH_CANDIDATES):
            # in step done + 1, after its drift (the pending kick done): Python goes on. The
            # loop evaluates the plane loads at its last step only: a pass over every row
            # that its arguments asked for (the first tracked evaluation of these plane
            # candidates) is not made yet, and the next evaluation makes it
            self.force_compute.loads_pass_pending()
            self.step += done
            self.time = self._time_at(self.step)
            self._kick_pending = False
            self._finish_step(code == multistep.STOPPED_FOR_NEIGHBOR_BUILD,
                              last and done + 1 == count)
            return done + 1
        # `done` steps complete but for the closing kick of the last one
        self.step += done
        self.time = self._time_at(self.step)
        if plane_motion is not None:
            self.walls.arrays_time = self.time   # (as WallSet.arrays at an evaluation sets it)
        if meshes is not None:
            meshes.force_time = self.time   # (as the mesh kernel's call from Python sets it)
            if code == multistep.STOPPED_FOR_MESH_OVERFLOW:
                meshes.count_overflow(self)
        if done < count:
            # (a step in the middle, stopped for the overflow: nothing looks before the next)
            self._kick_pending = True
        else:
            self._after_step(last)
        return done

    def _final_kick(self):
        if self.clumps.count:
            clump_step.final_integrate_step(self)
            return
        particles = self.particles
        final_integrate(particles.count, particles.velocities, particles.angular_velocities,
                        particles.forces, particles.torques, particles.masses, particles.radii,
                        self.timestep)

    def _complete_step(self):
        """Do the half kick a step left pending (before anything looks at the particles)."""
        if self._kick_pending:
            self._kick_pending = False
            self._final_kick()

    def _nothing_looks_before_next_step(self) -> bool:
        """Whether nothing reads or changes the particles between this step (already counted in
        ``self.step``) and the next: no user stage, no operation due, no guard check, and no
        fragment replacement or growth (damage alone does not touch the motion)."""
        if self.stages or self.step % self.check_every == 0:
            return False
        stage = self._fragmentation_stage
        if stage is not None and stage.may_change_particles(self):
            return False
        return not any(operation.due(self) for operation in self.operations)

    def check_stability(self):
        """Stop with a clear message on a real instability (see :mod:`fragdem.stability`);
        nothing already written is touched."""
        self._stability.check(self)

    def _interrupt_checkpoint(self, signal_name: str):
        """After SIGINT/SIGTERM: checkpoint the finished step and stop with a message."""
        self._complete_step()
        path = self.checkpoint_path or "fragdem_interrupted.h5"
        self.save_checkpoint(path)
        raise SimulationInterrupted(
            f"{signal_name} received: stopped after step {self.step} (t = {self.time:.6g} s); "
            f"checkpoint written to {path}", checkpoint=str(path), signal_name=signal_name)

    def _signal_received(self, received: list, at_end: bool = False) -> str | None:
        """The name of the first signal received (None: none); on several MPI ranks, of any
        rank, asked every SIGNAL_STEPS_ON_RANKS steps and at the end of the run (``at_end``):
        the same answer on all, so that all of them stop after the same step and write the
        checkpoint together (a signal is answered within that many steps, as the compiled
        loop of a serial run answers within QUIET_STEPS_MAX)."""
        name = received[0] if received else None
        if self._decomposition is not None:
            if not (at_end or self.step % SIGNAL_STEPS_ON_RANKS == 0):
                return None
            name = self._decomposition.first_signal(name)
        return name

    def run(self, steps: int, progress: bool | None = None):
        """Advance ``steps`` time steps.

        SIGINT and SIGTERM (in the main thread) finish the current step, write a checkpoint
        (``checkpoint_path``, else ``fragdem_interrupted.h5``), close the outputs and raise
        :class:`SimulationInterrupted` naming it."""
        steps = validation.integer_at_least("steps", steps, 0)
        self._prepare()
        from .io.progress import Progress
        bar = Progress(steps, enabled=progress)
        started = wallclock.perf_counter()
        wall_at_start = self.wall_time
        received: list[str] = []
        previous_handlers = {}
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                previous_handlers[number] = signal.signal(
                    number, lambda signum, frame: received.append(signal.Signals(signum).name))
        self._running = True
        try:
            if not self._initial_output_done:
                # outputs see the initial state once (step 0, or the step a run starts at)
                self._initial_output_done = True
                for operation in self.operations:
                    if operation.due(self):
                        operation(self)
            done = 0
            while done < steps:
                signal_name = self._signal_received(received)
                if signal_name:
                    self._interrupt_checkpoint(signal_name)
                # several steps in the compiled loop while nothing is due between them, else
                # one step from Python (the same kernels in the same order: the same bits)
                quiet = self._quiet_step_count(steps - done) if self.use_compiled_steps else 0
                taken = self._advance_quiet(quiet, done + quiet == steps) if quiet else None
                if taken is None:
                    self._advance(last=done + 1 == steps or bool(received))
                    taken = 1
                before, done = done, done + taken
                self.wall_time = wall_at_start + wallclock.perf_counter() - started
                if self.step % self.check_every == 0:
                    self.check_stability()
                if done // 100 != before // 100 or done == steps:
                    bar.update(done, self.particles.count)
            signal_name = self._signal_received(received, at_end=True)
            if signal_name:
                self._interrupt_checkpoint(signal_name)
        finally:
            self._complete_step()   # (after an exception inside a step)
            for number, handler in previous_handlers.items():
                signal.signal(number, handler)
            self._running = False
            self.wall_time = wall_at_start + wallclock.perf_counter() - started
            bar.close()
            for operation in self.operations:
                operation.close(self)
