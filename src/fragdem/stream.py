"""A stream of spheres through a planar insertion face, as LIGGGHTS' ``fix insert/stream``.

:class:`StreamFeed` is an operation with its own schedule: every ``every`` steps it places a
packet of spheres at random in the volume that the insertion face sweeps when it is extruded
upstream by ``extrude_length`` = v_n ``every`` dt (v_n: the velocity's component along the face
normal), starting one largest radius behind the face as in LIGGGHTS (measured), without overlapping the particles there (held ones included) or the walls. Each sphere
then moves at exactly ``velocity``, with no force on it (gravity, contacts, walls) and no
contact seeing it, until its centre reaches the face; from then on it is a normal particle.
This is LIGGGHTS' documented behaviour ("Until the time these particles reach the insertion
face, no other forces affect the particles (pair forces, gravity etc.)", fix insert/stream
documentation). The particles are held by a per-particle release time
(``ParticleArrays.release_time``: the insertion time + depth behind the face / v_n), which the
contact kernels test (``fragdem.contact.kernels.pair_forces``): there is no Python work per
particle and step, the held particles are in the neighbour list from their insertion (their
crossing needs no neighbour build), and they are ordinary rows of the particle arrays (dumps,
checkpoints, thread counts: nothing special).

A packet inserted at time t holds what is due by t + every dt (it crosses the face during the
coming interval), so the mass crossing the face follows the rate from the start, as in
LIGGGHTS, where the first packet is inserted at the start. ``max_count`` / ``max_mass`` cap
the total (LIGGGHTS ``nparticles`` / ``mass``).
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np
from numba import njit

from . import validation
from .errors import ValidationError
from .feed import FeedRateWarning, PacketSchedule
from .parallel.feeds import particles_near
from .insertion import SizeDistribution, _bin_existing, _cell_of, _hash_grid, _overlaps_any, \
    _touches_walls, size_distribution_from_dict, wall_obstacles


class InsertionFace:
    """A planar face of triangles (``vertices`` (V, 3) [m], ``triangles`` (T, 3) vertex
    indices), LIGGGHTS ``insertion_face`` (a planar ``fix mesh/surface``)."""

    def __init__(self, vertices, triangles, *, scale: float = 1.0, name: str = "face"):
        self.name = str(name)
        scale = validation.positive(f"{self.name} scale", scale)
        try:
            vertices = np.array(vertices, dtype=np.float64) * scale
            triangles = np.array(triangles)
        except (TypeError, ValueError):
            raise ValidationError(f"{self.name}: vertices must be numbers [m] and triangles "
                                  "integers") from None
        if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.all(np.isfinite(vertices)):
            raise ValidationError(f"{self.name} vertices has shape {vertices.shape}: must be "
                                  "(V, 3) finite numbers [m]")
        if (triangles.ndim != 2 or triangles.shape[1] != 3 or triangles.shape[0] == 0
                or not np.issubdtype(triangles.dtype, np.integer)):
            raise ValidationError(f"{self.name} triangles = {triangles.tolist()!r}: must be a "
                                  "non-empty list of [i, j, k] vertex indices")
        triangles = triangles.astype(np.int64)
        if triangles.min() < 0 or triangles.max() >= vertices.shape[0]:
            raise ValidationError(f"{self.name} triangles: vertex index "
                                  f"{int(triangles.max() if triangles.max() >= 0 else triangles.min())}"
                                  f" is out of range: must be in [0, {vertices.shape[0] - 1}]")
        corners = vertices[triangles]                          # (T, 3, 3)
        crosses = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        doubled_areas = np.linalg.norm(crosses, axis=1)
        size = float(np.ptp(vertices, axis=0).max())
        if np.any(doubled_areas <= 1e-12 * size * size):
            bad = int(np.flatnonzero(doubled_areas <= 1e-12 * size * size)[0])
            raise ValidationError(f"{self.name} triangle {bad} ({triangles[bad].tolist()}) has "
                                  "no area")
        largest = int(np.argmax(doubled_areas))
        normal = crosses[largest] / doubled_areas[largest]
        # every vertex in the plane of the largest triangle (within 1e-9 of the face's size)
        offsets = (vertices[np.unique(triangles)] - corners[largest, 0]) @ normal
        if np.abs(offsets).max() > 1e-9 * size:
            raise ValidationError(f"{self.name}: the triangles are not in one plane (a vertex "
                                  f"lies {np.abs(offsets).max():.3g} m off the plane of triangle "
                                  f"{largest}); an insertion face must be planar")
        self.vertices = vertices
        self.triangles = triangles
        self.normal = normal
        self.point = corners[largest, 0].copy()
        self.corners = np.ascontiguousarray(corners)
        self.area = 0.5 * float(doubled_areas.sum())
        self._cumulative_areas = np.cumsum(0.5 * doubled_areas)
        # the boundary: edges of one triangle only (an all_in sphere keeps its radius off them)
        edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                        triangles[:, [2, 0]]]), axis=1)
        unique, counts = np.unique(edges, axis=0, return_counts=True)
        self.boundary = np.ascontiguousarray(vertices[unique[counts == 1]])   # (E, 2, 3)

    @classmethod
    def from_file(cls, path, *, scale: float = 1.0) -> "InsertionFace":
        """Read a triangle mesh file (STL, OBJ, ... with trimesh, as mesh walls)."""
        import trimesh

        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ValidationError(f"face file {path!r} does not exist")
        try:
            mesh = trimesh.load(path, force="mesh", process=True)
        except Exception as error:   # trimesh raises many kinds of errors on bad files
            raise ValidationError(f"face file {path!r} could not be read: {error}") from None
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
        if faces.ndim != 2 or faces.shape[0] == 0:
            raise ValidationError(f"face file {path!r} holds no triangles")
        return cls(np.asarray(mesh.vertices), faces, scale=scale,
                   name=f"face {os.path.basename(path)!r}")

    def __repr__(self) -> str:
        return (f"InsertionFace({self.triangles.shape[0]} triangles, area {self.area:.6g} m^2, "
                f"normal {tuple(round(float(c), 6) for c in self.normal)})")


@njit(cache=True, error_model="numpy")
def _distance_to_segment(point, start, end):
    """Distance from ``point`` to the segment ``start``-``end``."""
    ex = end[0] - start[0]
    ey = end[1] - start[1]
    ez = end[2] - start[2]
    length_squared = ex * ex + ey * ey + ez * ez
    along = ((point[0] - start[0]) * ex + (point[1] - start[1]) * ey
             + (point[2] - start[2]) * ez) / length_squared
    along = min(max(along, 0.0), 1.0)
    dx = point[0] - start[0] - along * ex
    dy = point[1] - start[1] - along * ey
    dz = point[2] - start[2] - along * ez
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, error_model="numpy")
def _stream_sequential_addition(corners, cumulative_areas, upstream, depth_offset,
                                extrude_length, all_in, boundary, radii, existing_positions, existing_radii, grid_origin,
                                cell_size, grid_dims, max_attempts, rng, positions, depths,
                                plane_points, plane_normals, plane_shapes, mesh_vertices,
                                mesh_triangles):
    """Place spheres of ``radii`` in order in the volume swept by the face (triangles
    ``corners`` (T, 3, 3)) extruded along the unit vector ``upstream`` by ``extrude_length``,
    from ``depth_offset`` behind the face on, off each other, the ``existing`` spheres and the walls; a centre is uniform in that volume
    (triangle by area, a uniform point in it, a uniform depth). With ``all_in`` the whole
    sphere lies inside: depth in [r, L - r] and the centre's projection at least r from the
    face's ``boundary`` edges (E, 2, 3). Writes the centres to ``positions`` and their depths
    behind the face to ``depths``; returns how many were placed (stops at the first sphere that
    fails ``max_attempts`` tries)."""
    existing_start, existing_members = _bin_existing(existing_positions, existing_radii,
                                                     grid_origin, cell_size, grid_dims)
    cell_head = np.full(grid_dims[0] * grid_dims[1] * grid_dims[2], -1, dtype=np.int64)
    next_in_cell = np.full(radii.shape[0], -1, dtype=np.int64)
    candidate = np.empty(3, dtype=np.float64)
    on_face = np.empty(3, dtype=np.float64)
    total_area = cumulative_areas[cumulative_areas.shape[0] - 1]
    for index in range(radii.shape[0]):
        radius = radii[index]
        placed = False
        for _attempt in range(max_attempts):
            triangle = np.searchsorted(cumulative_areas, rng.random() * total_area)
            triangle = min(triangle, cumulative_areas.shape[0] - 1)
            # uniform in a triangle: u, v uniform, reflected into the triangle when u + v > 1
            # (the parallelogram's two halves map onto each other)
            u = rng.random()
            v = rng.random()
            if u + v > 1.0:
                u = 1.0 - u
                v = 1.0 - v
            if all_in:
                depth = depth_offset + radius + rng.random() * (extrude_length - 2.0 * radius)
            else:
                depth = depth_offset + rng.random() * extrude_length
            for axis in range(3):
                a = corners[triangle, 0, axis]
                on_face[axis] = (a + u * (corners[triangle, 1, axis] - a)
                                 + v * (corners[triangle, 2, axis] - a))
                candidate[axis] = on_face[axis] + depth * upstream[axis]
            if all_in:
                inside = True
                for edge in range(boundary.shape[0]):
                    if _distance_to_segment(on_face, boundary[edge, 0], boundary[edge, 1]) \
                            < radius:
                        inside = False
                        break
                if not inside:
                    continue
            if not _overlaps_any(candidate, radius, positions, radii, cell_head, next_in_cell,
                                 existing_positions, existing_radii, existing_start,
                                 existing_members, grid_origin, cell_size, grid_dims) and \
                    not _touches_walls(candidate, radius, plane_points, plane_normals,
                                       plane_shapes, mesh_vertices, mesh_triangles):
                positions[index, :] = candidate
                depths[index] = depth
                cell = _cell_of(candidate, grid_origin, cell_size, grid_dims)
                next_in_cell[index] = cell_head[cell]
                cell_head[cell] = index
                placed = True
                break
        if not placed:
            return index
    return radii.shape[0]


class StreamFeed(PacketSchedule):
    """A stream of spheres of ``material`` through ``face`` (:class:`InsertionFace`, or
    ``(vertices, triangles)``) at ``velocity`` [m/s], at ``mass_rate`` [kg/s] or
    ``particle_rate`` [1/s] (LIGGGHTS fix insert/stream); see the module docstring.

    Give exactly one of ``extrude_length`` [m] (then every = round(L / (v_n dt)) steps, at
    least 1) or ``every`` [steps] (then L = v_n every dt). ``max_count`` / ``max_mass`` [kg] cap
    the total inserted (the feed stops at the first sphere that would exceed ``max_mass``).
    ``all_in``: whole spheres inside the extruded volume (else only their centres)."""

    def __init__(self, face, distribution, material: str, *, velocity, mass_rate=None,
                 particle_rate=None, extrude_length=None, every=None, max_count=None,
                 max_mass=None, all_in: bool = False, seed: int = 0, start_time: float = 0.0,
                 end_time: float = math.inf, max_attempts_per_particle: int = 200,
                 name: str = "stream"):
        self.name = str(name)
        where = f"stream feed {self.name!r}"
        if not isinstance(face, InsertionFace):
            try:
                vertices, triangles = face
            except (TypeError, ValueError):
                raise ValidationError(f"{where} face = {face!r} must be an InsertionFace or "
                                      "(vertices, triangles)") from None
            face = InsertionFace(vertices, triangles, name=f"{where} face")
        if not isinstance(distribution, SizeDistribution):
            distribution = size_distribution_from_dict(distribution)
        if (mass_rate is None) == (particle_rate is None):
            raise ValidationError(f"{where} mass_rate = {mass_rate!r}, particle_rate = "
                                  f"{particle_rate!r}: give exactly one of them")
        if (extrude_length is None) == (every is None):
            raise ValidationError(f"{where} extrude_length = {extrude_length!r}, every = "
                                  f"{every!r}: give exactly one of them")
        self.face = face
        self.distribution = distribution
        self.material = material
        self.mass_rate = None if mass_rate is None else validation.positive(
            f"{where} mass_rate", mass_rate)
        self.particle_rate = None if particle_rate is None else validation.positive(
            f"{where} particle_rate", particle_rate)
        self.velocity = validation.vector3(f"{where} velocity", velocity)
        normal_speed = float(self.velocity @ face.normal)
        if not abs(normal_speed) > 1e-12 * float(np.linalg.norm(self.velocity)) or \
                normal_speed == 0.0:
            raise ValidationError(
                f"{where} velocity = {validation.as_written(velocity)} is out of range: its "
                f"component along the face normal {tuple(float(c) for c in face.normal)} is "
                f"{normal_speed:g} m/s, it must be non-zero (the particles must cross the face)")
        self.normal_speed = abs(normal_speed)
        # the unit vector from the face into the extruded volume: against the flow (LIGGGHTS
        # flips the face normal to be opposite to the velocity's normal component)
        self.upstream = -math.copysign(1.0, normal_speed) * face.normal
        self.extrude_length = None if extrude_length is None else validation.positive(
            f"{where} extrude_length", extrude_length)
        self.every_steps = None if every is None else validation.integer_at_least(
            f"{where} every", every, 1)
        self.max_count = None if max_count is None else validation.integer_at_least(
            f"{where} max_count", max_count, 1)
        self.max_mass = None if max_mass is None else validation.positive(
            f"{where} max_mass", max_mass)
        if not isinstance(all_in, (bool, np.bool_)):
            raise ValidationError(f"{where} all_in = {all_in!r} must be true or false")
        self.all_in = bool(all_in)
        self.seed = validation.integer_at_least(f"{where} seed", seed, 0)
        self.start_time = validation.non_negative(f"{where} start_time", start_time)
        self.end_time = float(end_time)
        if not self.end_time > self.start_time:
            raise ValidationError(f"{where} end_time = {end_time!r} is out of range: must be "
                                  f"after start_time = {start_time!r}")
        self.max_attempts = validation.integer_at_least(f"{where} max_attempts_per_particle",
                                                        max_attempts_per_particle, 1)
        largest = float(distribution.max_diameter())
        if self.all_in and self.extrude_length is not None and self.extrude_length < largest:
            raise ValidationError(f"{where} extrude_length = "
                                  f"{validation.as_written(extrude_length)} is out of range: "
                                  f"with all_in it must be >= the largest diameter {largest:g} m")
        self.every = 1   # (the schedule is due(): at the insertion steps only)
        # next_step: the step of the next insertion (None: not yet scheduled); shortfall:
        # particles due and not yet inserted; ended: the last insertion has run
        self._counters = {"inserted_count": 0, "inserted_mass": 0.0, "shortfall": 0,
                          "ended": False, "next_step": None}
        self._warned = False

    def state_dict(self) -> dict:
        """The feed's counters (a copy): inserted_count, inserted_mass, shortfall, ended,
        next_step (the step of the next insertion)."""
        return dict(self._counters)

    def load_state_dict(self, state: dict):
        missing = {"inserted_count", "inserted_mass", "shortfall", "ended", "next_step"} \
            - set(state)
        if missing:
            raise ValidationError(f"stream feed {self.name!r} state lacks {sorted(missing)}")
        self._counters.clear()
        self._counters.update(state)

    def attach(self, simulation):
        key = f"stream:{self.name}"
        if key in simulation.operation_state:      # resumed from a checkpoint
            self._counters = simulation.operation_state[key]
        else:
            simulation.operation_state[key] = self._counters
        simulation.materials.index(self.material)
        density = simulation.materials[self.material].density
        self._density = density
        sample = self.distribution.sample(4096, np.random.default_rng([self.seed, 0]))
        # mean particle mass of the distribution (by number), to turn a mass rate into counts
        self._mean_mass = float(np.mean(density * math.pi / 6.0 * sample ** 3))
        where = f"stream feed {self.name!r}"
        timestep = simulation.timestep
        if self.every_steps is not None:
            self._interval = self.every_steps
            self._length = self.normal_speed * self.every_steps * timestep
        else:
            # LIGGGHTS: the insertion frequency from extrude_length and v_n
            self._interval = max(1, int(round(self.extrude_length
                                              / (self.normal_speed * timestep))))
            self._length = self.extrude_length
        largest = float(self.distribution.max_diameter())
        # the volume starts one largest radius behind the face, so that no sphere pokes
        # through it at insertion (measured with LIGGGHTS 3.8: the centres of a packet lie
        # between r and extrude_length + r behind the face, for r = 0.5 and 1 mm)
        self._offset = 0.5 * largest
        if self.all_in and self._length < largest:
            raise ValidationError(f"{where}: the extruded length v_n every dt = "
                                  f"{self._length:g} m is out of range: with all_in it must be "
                                  f">= the largest diameter {largest:g} m (raise every)")
        self._check_in_domain(simulation, where)
        simulation._holds_particles = True    # the contact kernels test the release times
        if self._counters["next_step"] is None:
            # the first step at or after start_time (at the present step when it has come)
            ahead = (self.start_time - simulation.time) / timestep
            self._counters["next_step"] = simulation.step + max(0, math.ceil(ahead - 1e-9))

    def _volume_box(self):
        corners = self.face.corners.reshape(-1, 3)
        swept = np.concatenate([corners + self._offset * self.upstream,
                                corners + (self._offset + self._length) * self.upstream])
        return swept.min(axis=0), swept.max(axis=0)

    def _check_in_domain(self, simulation, where):
        if simulation.domain_lower is None:
            return
        lower, upper = self._volume_box()
        inside = simulation.periodic | ((lower >= simulation.domain_lower)
                                        & (upper <= simulation.domain_upper))
        if not inside.all():
            raise ValidationError(
                f"{where}: the extruded volume of its face ({lower.tolist()} to "
                f"{upper.tolist()} m) leaves the domain ({simulation.domain_lower.tolist()} to "
                f"{simulation.domain_upper.tolist()} m) along "
                f"{''.join('xyz'[a] for a in np.flatnonzero(~inside))}: move the face or "
                "shorten extrude_length / every")

    def __call__(self, simulation):
        counters = self._counters
        step = simulation.step
        counters["next_step"] = step + self._interval
        horizon = simulation.time + self._interval * simulation.timestep
        last = horizon >= self.end_time
        count = self.due_count(horizon)
        if self.max_count is not None:
            count = min(count, self.max_count - self.inserted_count)
        seed = int(np.random.SeedSequence([self.seed, step]).generate_state(1)[0])
        rng = np.random.default_rng(seed)
        diameters = self.distribution.sample(count, rng)
        capped = False
        if self.max_mass is not None:
            # the first sphere (in the order drawn) that would take the total above max_mass
            # ends the feed
            masses = self._density * math.pi / 6.0 * diameters ** 3
            room = self.max_mass - self.inserted_mass
            keep = int(np.searchsorted(np.cumsum(masses), room, side="right"))
            capped = keep < count
            diameters = diameters[:keep]
        radii = np.ascontiguousarray(0.5 * np.sort(diameters)[::-1])   # largest first
        placed, positions, depths = self._place(simulation, radii, rng)
        counters["shortfall"] = radii.shape[0] - placed
        if self.max_count is not None and self.inserted_count + placed >= self.max_count:
            capped = True
        if last or (capped and placed == radii.shape[0]):
            counters["ended"] = True
        if placed < radii.shape[0]:
            message = (f"stream feed {self.name!r}: at step {step} only {placed} of "
                       f"{radii.shape[0]} due particles fit in the extruded volume of its face")
            if last:
                warnings.warn(message + " and the feed ended", FeedRateWarning, stacklevel=2)
            elif not self._warned:
                self._warned = True
                warnings.warn(message + "; the rest is carried over (see StreamFeed.shortfall)",
                              FeedRateWarning, stacklevel=2)
        if placed == 0:
            return
        radii = radii[:placed]
        time = simulation.time
        simulation.add_particles(positions[:placed], radii, self.material,
                                 velocities=np.repeat(self.velocity[None, :], placed, axis=0),
                                 release_times=time + depths[:placed] / self.normal_speed)
        counters["inserted_count"] += placed
        counters["inserted_mass"] += float(np.sum(self._density * 4.0 / 3.0 * math.pi
                                                  * radii ** 3))

    def _place(self, simulation, radii, rng):
        count = radii.shape[0]
        positions = np.zeros((count, 3))
        depths = np.zeros(count)
        if count == 0:
            return 0, positions, depths
        lower, upper = self._volume_box()
        largest = float(radii[0])
        particles = simulation.particles
        if simulation._decomposition is not None:
            # several MPI ranks: those of every rank, on every rank (fragdem.parallel.feeds)
            existing_positions, existing_radii = particles_near(simulation, lower, upper,
                                                                largest, 1.0)
        else:
            reach = largest + (float(particles.radii.max()) if particles.count else 0.0)
            near = np.all((particles.positions > lower - reach)
                          & (particles.positions < upper + reach), axis=1)
            existing_positions = particles.positions[near]
            existing_radii = particles.radii[near]
        existing_positions = np.ascontiguousarray(existing_positions)
        existing_radii = np.ascontiguousarray(existing_radii)
        grid_origin, cell_size, grid_dims = _hash_grid(lower - largest, upper + largest,
                                                       2.0 * largest, count)
        walls = wall_obstacles(simulation).near(lower, upper, largest)
        placed = _stream_sequential_addition(
            self.face.corners, self.face._cumulative_areas, self.upstream, self._offset,
            self._length,
            self.all_in, self.face.boundary, radii, existing_positions, existing_radii,
            grid_origin, cell_size, grid_dims, self.max_attempts, rng, positions, depths,
            walls.plane_points, walls.plane_normals, walls.plane_shapes, walls.vertices,
            walls.triangles)
        return placed, positions, depths

    def __repr__(self) -> str:
        return (f"StreamFeed({self.name!r}, {self.face!r}, velocity "
                f"{self.velocity.tolist()!r})")
