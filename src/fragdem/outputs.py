"""Writer operations: each runs after a step whenever ``step % every == 0``.

* :class:`VTKWriter`: particles as one ``.vtu`` per frame plus a ``.pvd`` series (ParaView), and
  the walls as geometry (static ones in ``walls.vtu``, moving ones as the series ``walls.pvd``).
* :class:`ThermoWriter`: the thermo table (CSV) of :meth:`Simulation.thermo`.
* :class:`EventWriter`: the breakage events of the fragmentation stage (CSV).
* :class:`PSDWriter`: the population size distribution over time (CSV, log-spaced classes).
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from .errors import ValidationError
from .io.atomic import atomic_write
from .io.plots import PSDTable
from .io.thermo import DEFAULT_COLUMNS, ThermoTable
from .io.vtk import VTKSeries, write_walls_vtu
from .walls import CylinderWall
from .operation import Operation
from .parallel.whole_system import whole_system

CORE_FIELDS = {
    "id": "ids",
    "material": "material",
    "radius": "radii",
    "mass": "masses",
    "velocity": "velocities",
    "angular_velocity": "angular_velocities",
    "force": "forces",
}
FRAGMENTATION_FIELDS = {
    "damage": "damage",
    "breakage_probability": "breakage_probability",
    "strength": "strength",
    "generation": "generation",
    "parent_id": "parent_ids",
    "target_radius": "target_radii",
}
UNRESOLVED_FIELDS = {
    "fragmented": "fragmented",
    "d_sauter": "d_sauter",
}


class VTKWriter(Operation):
    """Particles every ``every`` steps into ``directory/prefix_NNNNNN.vtu`` + ``prefix.pvd``,
    and the walls as geometry (:mod:`fragdem.io.vtk`).

    Static walls (plane walls without velocity or motion, mesh walls without motion) are written
    once, into ``directory/<wall_prefix>.vtu`` (``walls.vtu``); moving walls (plane walls with a
    velocity or motion, mesh walls with a motion) with every particle frame, at their position at
    the frame's time, into the series ``<wall_prefix>_NNNNNN.vtu`` + ``<wall_prefix>.pvd``.
    Mesh walls are their triangles; an (infinite) plane wall is drawn as its part inside the
    domain box when the simulation has one (a moving plane that left the box: a square), else as
    a square of half size ``wall_extent`` (default: from the particles' extent when the walls are
    first written), centred on the plane's current point. Cell arrays: ``wall_id`` (plane walls
    0 ... P-1 in the order added, then mesh walls P, P+1 ...: the order of
    :meth:`Simulation.wall_loads`), ``material`` (material index) and ``velocity`` (the wall
    velocity at the cell centre at the frame's time; zero in the static file). Walls added after
    the writer are written from its next frame on."""

    def __init__(self, directory, every: int = 1000, prefix: str = "particles",
                 resume: bool = False, wall_extent: float | None = None,
                 wall_prefix: str = "walls"):
        self.directory = Path(directory)
        self.every = every
        self.prefix = prefix
        self.resume = resume
        self.wall_extent = wall_extent
        self.wall_prefix = wall_prefix
        self.series: VTKSeries | None = None
        self.wall_series: VTKSeries | None = None
        self._wall_layout = None
        self._wall_half = 1.0

    def attach(self, simulation):
        if simulation.comm.Get_rank() != 0:
            return   # several MPI ranks: rank 0 writes the particles of all (Simulation.gathered)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.series = VTKSeries(self.directory, self.prefix, resume=self.resume)
        if self.resume:
            self.series.truncate_after(simulation.time, inclusive=False)
        self.wall_series = None
        self.write_walls(simulation)

    @staticmethod
    def _wall_objects(simulation):
        from .mesh import mesh_walls
        meshes = mesh_walls(simulation)
        return list(simulation.walls.walls), list(meshes.meshes) if meshes is not None else []

    def _wall_items(self, simulation, planes, meshes, time, moving: bool):
        """(items, wall ids, material indices, velocities) of the static (``moving=False``) or
        moving walls at ``time``, for write_walls_vtu."""
        bounds = None
        if simulation.domain_lower is not None:
            bounds = (tuple(simulation.domain_lower), tuple(simulation.domain_upper))
        index = simulation.materials.index
        items, ids, materials, velocities = [], [], [], []
        for w, wall in enumerate(planes):
            if wall.moves != moving:
                continue
            if isinstance(wall, CylinderWall):
                # a cylinder: its surface as triangles (it has no unit normal), its velocity
                # the turning and sliding of the surface
                items.append(_cylinder_surface(wall, bounds, self._wall_half))
                velocities.append((wall.velocity_at(time), wall.angular_velocity_vector(),
                                   wall.origin) if moving else None)
            elif moving:
                point = wall.position_at(time)
                items.append((point, wall.unit_normal, bounds, self._wall_half)
                             if bounds is not None else (point, wall.unit_normal,
                                                         self._wall_half))
                velocities.append(wall.velocity_at(time))
            else:
                items.append((wall.origin, wall.unit_normal,
                              bounds if bounds is not None else self._wall_half))
                velocities.append(None)
            ids.append(w)
            materials.append(index(wall.material))
        for m, mesh in enumerate(meshes):
            if mesh.moves != moving:
                continue
            items.append((mesh.vertices_at(time) if moving else mesh.vertices, mesh.triangles))
            ids.append(len(planes) + m)
            materials.append(index(mesh.material))
            velocities.append(np.array(mesh.velocity_field(time)) if moving else None)
        return items, ids, materials, velocities

    def write_walls(self, simulation):
        """Write the static walls (``walls.vtu``) and start the series of the moving ones."""
        planes, meshes = self._wall_objects(simulation)
        self._wall_layout = (len(planes), len(meshes))
        if not planes and not meshes:
            return
        particles = simulation.particles
        if self.wall_extent is not None:
            self._wall_half = self.wall_extent
        elif particles.count:
            extent = particles.positions.max(axis=0) - particles.positions.min(axis=0)
            self._wall_half = 0.75 * float(extent.max()) + 4.0 * float(particles.radii.max())
        else:
            self._wall_half = 1.0
        items, ids, materials, velocities = self._wall_items(simulation, planes, meshes,
                                                             simulation.time, moving=False)
        if items:
            write_walls_vtu(self.directory / f"{self.wall_prefix}.vtu", items, wall_ids=ids,
                            materials=materials, velocities=velocities)
        if self.wall_series is None and (any(wall.moves for wall in planes)
                                         or any(mesh.moves for mesh in meshes)):
            if self.wall_prefix == self.prefix:
                from .errors import ValidationError
                raise ValidationError(f"VTKWriter: wall_prefix = {self.wall_prefix!r} must "
                                      f"differ from prefix = {self.prefix!r} (both name a "
                                      f"series)")
            self.wall_series = VTKSeries(self.directory, self.wall_prefix, resume=self.resume)
            if self.resume:
                self.wall_series.truncate_after(simulation.time, inclusive=False)

    def write_moving_walls(self, simulation):
        """The next frame of the moving walls, at the simulation's time."""
        series = self.wall_series
        if series is None or (series.last_time is not None
                              and simulation.time <= series.last_time):
            return
        planes, meshes = self._wall_objects(simulation)
        items, ids, materials, velocities = self._wall_items(simulation, planes, meshes,
                                                             simulation.time, moving=True)
        series.add_walls_frame(simulation.time, items, wall_ids=ids, materials=materials,
                               velocities=velocities)

    def point_data(self, simulation) -> dict[str, np.ndarray]:
        particles = simulation.particles
        fields = dict(CORE_FIELDS)
        model = simulation.contact_model
        if model.fragmentation:
            fields.update(FRAGMENTATION_FIELDS)
            if model.unresolved_fragmentation:
                fields.update(UNRESOLVED_FIELDS)
        data = {name: particles.field(source).copy() for name, source in fields.items()}
        if model.fragmentation and model.unresolved_fragmentation:
            classes = model.psd_output_classes or model.fragment_size_classes
            data["psd"] = particles.psd[:, :classes].copy()
        if simulation.clumps.count:
            from .clumps.step import vtk_point_data
            data.update(vtk_point_data(simulation))
        return data

    def __call__(self, simulation):
        # (on several MPI ranks: the rows of all in the serial order on rank 0, None elsewhere)
        frame = simulation.gathered({"positions": simulation.particles.positions,
                                     **self.point_data(simulation)})
        if self.series is None:   # (a rank other than 0)
            return
        planes, meshes = self._wall_objects(simulation)
        if (len(planes), len(meshes)) != self._wall_layout:
            self.write_walls(simulation)
        if self.series.last_time is None or simulation.time > self.series.last_time:
            positions = frame.pop("positions")
            self.series.add_frame(simulation.time, positions.copy(), frame)
        self.write_moving_walls(simulation)


#: thermo columns of a run on several MPI ranks (after every other): the largest number of
#: particles a rank owns, the mean number, and their ratio, the imbalance
RANK_COLUMNS = ("owned_largest", "owned_mean", "imbalance")
#: thermo columns added in later versions (a resumed table from before keeps its header)
LATER_COLUMNS = ("deep_contacts", "inserted_mass", "inserted_count", "removed_mass",
                 "removed_count")


class ThermoWriter(Operation):
    """One row of :meth:`Simulation.thermo` every ``every`` steps (CSV, flushed each row).

    ``wall_loads=True`` appends the loads on every wall (``<wall>_fx/fy/fz/tx/ty/tz/power``,
    :meth:`Simulation.wall_loads`) after the ``extra_columns``; the walls must be added before
    the writer is attached. On several MPI ranks the :data:`RANK_COLUMNS` (the balance of the
    ranks' particle counts) come last; a serial table does not have them."""

    def __init__(self, path, every: int = 1000, resume: bool = False,
                 extra_columns: tuple[str, ...] = (), wall_loads: bool = False):
        self.path = Path(path)
        self.every = every
        self.resume = resume
        self.extra_columns = tuple(extra_columns)
        self.wall_loads = bool(wall_loads)
        self.table: ThermoTable | None = None

    def attach(self, simulation):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        extra = self.extra_columns
        if self.wall_loads:
            from .mesh import track_wall_loads, wall_load_columns
            track_wall_loads(simulation)
            extra = extra + tuple(name for name in wall_load_columns(simulation)
                                  if name not in extra)
        if simulation.comm.Get_rank() != 0:
            return   # several MPI ranks: every rank computes the reduced row, rank 0 writes it
        columns = DEFAULT_COLUMNS
        # several ranks: the balance at the end (a serial table has the same columns without)
        ranks = RANK_COLUMNS if simulation.comm.Get_size() > 1 else ()
        if self.resume and self.path.exists():
            # a table written before the deep_contacts or the inserted/removed columns existed
            # goes on without them; one written on another number of ranks with the balance
            # columns it has (a serial run writes nan there)
            with open(self.path, encoding="utf-8") as existing:
                header = existing.readline().rstrip("\n").split(",")
            columns = tuple(name for name in DEFAULT_COLUMNS
                            if name in header or name not in LATER_COLUMNS)
            ranks = tuple(name for name in RANK_COLUMNS if name in header)
        extra = extra + tuple(name for name in ranks if name not in extra)
        self.table = ThermoTable(self.path, columns, extra,
                                 resume=self.resume,
                                 resume_step=simulation.step if self.resume else None)

    def row(self, simulation) -> dict:
        row = simulation.thermo()
        if self.wall_loads:
            from .mesh import wall_load_thermo
            for name, value in wall_load_thermo(simulation, always=True).items():
                row.setdefault(name, value)
        for name in self.table.columns:
            if name not in DEFAULT_COLUMNS:
                row.setdefault(name, float("nan"))
        return {name: row[name] for name in self.table.columns}

    def __call__(self, simulation):
        if self.table is None:   # (a rank other than 0: the reductions only)
            simulation.thermo()
            if self.wall_loads:
                from .mesh import wall_load_thermo
                wall_load_thermo(simulation, always=True)
            return
        self.table.append(self.row(simulation))

    def close(self, simulation):
        pass


EVENT_COLUMNS = ("step", "time", "parent_id", "diameter", "x", "y", "z", "p", "damage",
                 "requested_t10", "realised_t10", "fragment_count", "fragment_ids")


class EventWriter(Operation):
    """Breakage events of the fragmentation stage as CSV (one row per broken particle; in the
    unresolved mode one row per particle that becomes fragmented)."""

    def __init__(self, path, resume: bool = False):
        self.path = Path(path)
        self.every = 1
        self.resume = resume
        self.writes = True
        self.columns = EVENT_COLUMNS

    def attach(self, simulation):
        from .clumps import tables
        self.writes = simulation.comm.Get_rank() == 0   # (several MPI ranks: rank 0 writes)
        if not self.writes:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # with clumps: a last column, the row's kind (fragdem.clumps.tables)
        self.columns = EVENT_COLUMNS + ((tables.KIND_COLUMN,)
                                        if tables.clumps_expected(simulation) else ())
        rows = []
        if self.resume and self.path.exists():
            # keep the events up to the resumed step: later ones are written again
            with open(self.path, newline="") as handle:
                table = list(csv.reader(handle))
            rows = [row for row in table[1:] if len(row) == len(self.columns)
                    and row[0].isdigit() and int(row[0]) <= simulation.step
                    and row[-1] != tables.FRAGMENTATION_OFF]
        with atomic_write(self.path, newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            writer.writerows(rows)

    def close(self, simulation):
        """With clumps (and a fragmentation model): the row that says that fragmentation is
        off, for the end of this run (it replaces the one of an earlier run)."""
        from .clumps import tables
        if (simulation._fragmentation_stage is None or not simulation.clumps.count
                or self.columns[-1] != tables.KIND_COLUMN):
            return
        with open(self.path, newline="") as handle:
            table = list(csv.reader(handle))
        rows = [row for row in table[1:] if row and row[-1] != tables.FRAGMENTATION_OFF]
        rows.append(tables.fragmentation_off_row(simulation, self.columns))
        with atomic_write(self.path, newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            writer.writerows(rows)

    def __call__(self, simulation):
        stage = simulation._fragmentation_stage
        if stage is None:
            return
        # (several MPI ranks: every rank holds every event, fragdem.parallel.fragments)
        events = stage.take_unwritten_events()
        if not events or not self.writes:
            return
        with open(self.path, "a", newline="") as handle:
            writer = csv.writer(handle)
            for event in events:
                row = [event[name] if isinstance(event[name], str) else repr(event[name])
                       for name in EVENT_COLUMNS]
                if len(self.columns) > len(EVENT_COLUMNS):
                    row.append("breakage")   # (the kind column of a run with clumps)
                writer.writerow(row)
            handle.flush()
            os.fsync(handle.fileno())


def material_rows(simulation, materials) -> np.ndarray:
    """Boolean mask of the particles whose material is in ``materials`` (None: all)."""
    particles = simulation.particles
    if materials is None:
        return np.ones(particles.count, dtype=bool)
    names = [materials] if isinstance(materials, str) else list(materials)
    unknown = [name for name in names if name not in simulation.materials.names]
    if unknown:
        raise ValidationError(f"materials = {names!r}: {unknown} are not materials of the "
                              f"simulation (known: {list(simulation.materials.names)})")
    indices = [simulation.materials.index(name) for name in names]
    return np.isin(particles.material, indices)


def population_mass_per_class(simulation, edges, materials=None) -> np.ndarray:
    """Mass-weighted PSD of the population in the classes ``edges`` [kg per class].

    Resolved particles count at their (target) diameter; the fines ledger at its class sizes;
    unresolved fragmented particles contribute the mass of each fragment class of their PSD
    (mass fraction of class k = n_k (d_k/d)^3), unfragmented ones their own size.
    ``materials``: only particles of these materials (e.g. the ore of a mill, not its grinding
    balls); the fines ledger always counts (fines come only from breaking particles).
    """
    particles = simulation.particles
    selected = material_rows(simulation, materials)
    clumps = simulation.clumps
    if clumps.count:
        # a clump counts once, at the diameter of the sphere of its volume, with its mass
        # (its spheres carry the clump's mass each: fragdem.clumps.arrays)
        selected &= particles.clump < 0
    diameters = [2.0 * particles.target_radii[selected]]
    masses = [particles.masses[selected]]
    model = simulation.contact_model
    stage = simulation._fragmentation_stage
    if model.fragmentation and model.unresolved_fragmentation:
        fragmented = (particles.fragmented == 1) & selected
        whole = (particles.fragmented != 1) & selected
        classes = model.fragment_size_classes
        size = 2.0 * particles.target_radii[fragmented]
        ratio = 2.0 ** -np.arange(1, classes + 1, dtype=np.float64)
        class_fraction = particles.psd[fragmented] * ratio ** 3
        diameters = [2.0 * particles.target_radii[whole],
                     (size[:, None] * ratio).ravel()]
        masses = [particles.masses[whole],
                  (particles.masses[fragmented][:, None] * class_fraction).ravel()]
    if stage is not None and stage.fines_class_masses:
        diameters.append(np.asarray(stage.fines_class_diameters))
        masses.append(np.asarray(stage.fines_class_masses))
    if clumps.count:
        chosen = _clump_rows(simulation, materials)
        diameters.append(clumps.size_diameters[chosen])
        masses.append(clumps.masses[chosen])
    diameters = np.concatenate(diameters)
    masses = np.concatenate(masses)
    index = np.clip(np.searchsorted(edges, diameters, side="right") - 1, 0, len(edges) - 2)
    return np.bincount(index, weights=masses, minlength=len(edges) - 1)


def _clump_rows(simulation, materials=None) -> np.ndarray:
    """Boolean mask of the clumps whose material is in ``materials`` (None: all)."""
    clumps = simulation.clumps
    if materials is None:
        return np.ones(clumps.count, dtype=bool)
    names = [materials] if isinstance(materials, str) else list(materials)
    return np.isin(clumps.material, [simulation.materials.index(name) for name in names])


def default_psd_edges(simulation, classes: int = 40, materials=None) -> np.ndarray:
    """Log-spaced diameter classes from d_max/2^(K+1) (unresolved) or d_max/1000 to d_max
    (largest particle of ``materials``, None: of all); the first class also holds everything
    finer (lower edge 0)."""
    particles = simulation.particles
    selected = material_rows(simulation, materials)
    largest = 2.0 * float(particles.target_radii[selected].max()) if selected.any() else 1.0
    if simulation.clumps.count and _clump_rows(simulation, materials).any():
        largest = max(largest, float(simulation.clumps.size_diameters[
            _clump_rows(simulation, materials)].max()))
    model = simulation.contact_model
    finest = largest / 2.0 ** (model.fragment_size_classes + 1) \
        if model.unresolved_fragmentation else largest / 1000.0
    edges = np.geomspace(finest, largest * 1.0001, classes)
    return np.concatenate([[0.0], edges])


class PSDWriter(Operation):
    """Population size distribution (mass fractions per class) every ``every`` steps."""

    def __init__(self, path, every: int = 1000, edges=None, resume: bool = False,
                 materials=None):
        self.path = Path(path)
        self.every = every
        self.edges = None if edges is None else np.asarray(edges, float)
        self.resume = resume
        self.materials = materials   # None: every material; else only these (names)
        self.table = None

    def attach(self, simulation):
        material_rows(simulation, self.materials)   # unknown names are refused here
        if self.edges is None:
            # (several MPI ranks: from every rank's particles, on rank 0, sent to all)
            system = whole_system(simulation)
            edges = None if system is None else default_psd_edges(system,
                                                                   materials=self.materials)
            self.edges = simulation.comm.bcast(edges, root=0)
        from .clumps import tables
        # with clumps: a last column that says whether fragmentation is off
        # (fragdem.clumps.tables)
        self.extra_columns = ((tables.PSD_COLUMN,) if tables.clumps_expected(simulation)
                              else ())
        if simulation.comm.Get_rank() != 0:
            return   # several MPI ranks: every rank takes part in the gather, rank 0 writes
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.table = PSDTable(self.path, self.edges, resume=self.resume,
                              resume_step=simulation.step if self.resume else None,
                              extra_columns=self.extra_columns)

    def __call__(self, simulation):
        system = whole_system(simulation)   # (several MPI ranks: collective; rank 0's)
        if system is None:
            return
        from .clumps import tables
        self.table.append(simulation.step, simulation.time,
                          population_mass_per_class(system, self.edges, self.materials),
                          extra=tables.psd_extra(simulation) if self.extra_columns else None)


class CheckpointWriter(Operation):
    """An HDF5 checkpoint every ``every`` steps, always to the same path (written atomically, so
    the last complete checkpoint survives a crash at any moment). Runs after all other
    operations of the step; SIGINT/SIGTERM checkpoints go to the same path."""

    order = 100

    def __init__(self, path, every: int = 10000):
        self.path = Path(path)
        self.every = every

    def attach(self, simulation):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        simulation.checkpoint_path = str(self.path)
        # a process killed during an earlier save may have left a temporary file behind
        for stale in self.path.parent.glob(f".{self.path.name}.*.tmp*"):
            stale.unlink(missing_ok=True)

    def __call__(self, simulation):
        simulation.save_checkpoint(self.path)


# segments around a cylinder wall's circumference in the wall VTK output
CYLINDER_SEGMENTS = 48


def _cylinder_surface(wall, bounds, half_length: float):
    """(vertices, triangles) of a cylinder wall's surface for write_walls_vtu: along its axis
    over the domain's extent (its corners projected onto the axis) or, without a domain,
    half_length either side of its point; CYLINDER_SEGMENTS segments around."""
    point, axis = wall.origin, wall.unit_axis
    if bounds is not None:
        corners = np.array([[x, y, z] for x in (bounds[0][0], bounds[1][0])
                            for y in (bounds[0][1], bounds[1][1])
                            for z in (bounds[0][2], bounds[1][2])])
        along = (corners - point) @ axis
        low, high = float(along.min()), float(along.max())
    else:
        low, high = -half_length, half_length
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(axis, helper)
    first /= np.linalg.norm(first)
    second = np.cross(axis, first)
    angles = 2.0 * np.pi * np.arange(CYLINDER_SEGMENTS) / CYLINDER_SEGMENTS
    ring = wall.radius * (np.cos(angles)[:, None] * first + np.sin(angles)[:, None] * second)
    vertices = np.concatenate([point + low * axis + ring, point + high * axis + ring])
    here = np.arange(CYLINDER_SEGMENTS)
    after = (here + 1) % CYLINDER_SEGMENTS
    top = here + CYLINDER_SEGMENTS
    triangles = np.concatenate([np.stack([here, after, after + CYLINDER_SEGMENTS], axis=1),
                                np.stack([here, after + CYLINDER_SEGMENTS, top], axis=1)])
    return vertices, triangles
