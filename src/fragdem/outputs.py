"""Writer operations: each runs after a step whenever ``step % every == 0``.

* :class:`VTKWriter`: particles as one ``.vtu`` per frame plus a ``.pvd`` series (ParaView), and
  the walls as geometry (``walls.vtu``).
* :class:`ThermoWriter`: the thermo table (CSV) of :meth:`Simulation.thermo`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .io.thermo import DEFAULT_COLUMNS, ThermoTable
from .io.vtk import VTKSeries, write_walls_vtu
from .simulation import Operation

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
    """Particles every ``every`` steps into ``directory/prefix_NNNNNN.vtu`` + ``prefix.pvd``."""

    def __init__(self, directory, every: int = 1000, prefix: str = "particles",
                 resume: bool = False, wall_extent: float | None = None):
        self.directory = Path(directory)
        self.every = every
        self.prefix = prefix
        self.resume = resume
        self.wall_extent = wall_extent
        self.series: VTKSeries | None = None

    def attach(self, simulation):
        self.directory.mkdir(parents=True, exist_ok=True)
        self.series = VTKSeries(self.directory, self.prefix, resume=self.resume)
        if self.resume:
            self.series.truncate_after(simulation.time, inclusive=False)
        self.write_walls(simulation)

    def write_walls(self, simulation):
        if not len(simulation.walls):
            return
        particles = simulation.particles
        if self.wall_extent is not None:
            half = self.wall_extent
        elif particles.count:
            extent = particles.positions.max(axis=0) - particles.positions.min(axis=0)
            half = 0.75 * float(extent.max()) + 4.0 * float(particles.radii.max())
        else:
            half = 1.0
        if simulation.domain_lower is not None:
            bounds = (tuple(simulation.domain_lower), tuple(simulation.domain_upper))
            walls = [(wall.origin, wall.unit_normal, bounds) for wall in simulation.walls.walls]
        else:
            walls = [(wall.origin, wall.unit_normal, half) for wall in simulation.walls.walls]
        write_walls_vtu(self.directory / "walls.vtu", walls)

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
        return data

    def __call__(self, simulation):
        if self.series.last_time is not None and simulation.time <= self.series.last_time:
            return
        self.series.add_frame(simulation.time, simulation.particles.positions.copy(),
                              self.point_data(simulation))


class ThermoWriter(Operation):
    """One row of :meth:`Simulation.thermo` every ``every`` steps (CSV, flushed each row)."""

    def __init__(self, path, every: int = 1000, resume: bool = False,
                 extra_columns: tuple[str, ...] = ()):
        self.path = Path(path)
        self.every = every
        self.resume = resume
        self.extra_columns = tuple(extra_columns)
        self.table: ThermoTable | None = None

    def attach(self, simulation):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.table = ThermoTable(self.path, DEFAULT_COLUMNS, self.extra_columns,
                                 resume=self.resume,
                                 resume_step=simulation.step if self.resume else None)

    def row(self, simulation) -> dict:
        row = simulation.thermo()
        for name in self.extra_columns:
            row.setdefault(name, float("nan"))
        return {name: row[name] for name in self.table.columns}

    def __call__(self, simulation):
        self.table.append(self.row(simulation))

    def close(self, simulation):
        pass
