"""Triangle-mesh walls (STL, OBJ or arrays), their contact search, and the loads on all walls.

A :class:`MeshWall` is a rigid triangle mesh with one material and an optional prescribed
motion (:mod:`fragdem.motion`). Its contacts use the contact law of plane walls (LIGGGHTS
``fix wall/gran``); how a sphere's contacts with the triangles are found, merged and given their
history is described in docs/physics.md ("Mesh walls") and in
:mod:`fragdem.contact.mesh_kernels`.

Contact history lives in the particle arrays: mesh m owns ``max_contacts`` wall columns after the
plane walls' columns (``state.PARTICLE_FIELDS``, dimension "W"), so it moves with its particle,
is seen by the fragmentation stage (impact energies, unloading scale) and by the overlap guard.

Neighbour search: the triangles of each mesh are binned once into a uniform grid in the mesh's
reference (body) frame (cell = largest diameter + skin, coarsened to at most
:data:`MAX_GRID_CELLS` cells). Every particle keeps a Verlet list of the triangles closer than
R + skin, built by querying the cells its ball touches; the lists are rebuilt when a particle
moved by more than skin/2 relative to a mesh (measured in the mesh's body frame, so a rotating
drum does not force rebuilds) or its radius grew, as for the particle neighbour list.

Wall loads (:func:`wall_loads`): the force each particle exerts on each wall is kept per
(particle, wall column) by the kernels (plane contacts are evaluated a second time with the same
inputs for this); the sums over particles are taken in a fixed order.
"""
from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass

import numpy as np

from . import validation
from .contact import mesh_kernels
from .errors import ValidationError
from .motion import Motion, check_motion, mesh_motion_arrays, motion_row, rotate_rows
from .state import PARTICLE_FIELDS
from .walls import CylinderWall, HeldWall
from .walls import motion_spec as _motion_spec

__all__ = ["MeshWall", "MeshWallSet", "apply_transforms", "belt_velocities", "WallLoad", "wall_loads", "wall_load_thermo",
           "wall_load_columns", "track_wall_loads", "MAX_GRID_CELLS"]

#: Upper bound of the number of grid cells of one mesh (the cell grows for larger meshes).
MAX_GRID_CELLS = 1 << 20
#: A contact keeps the history slot whose normal is the most parallel, if above this cosine.
MATCH_COSINE = 0.9
#: An edge/vertex point lies on another triangle when closer than this times the radius.
CONTAINMENT = 1e-6
DEFAULT_MERGE_COSINE = 1.0 - 1e-6
#: Largest |coordinate| of a scaled vertex [m] (its square must not overflow float64).
MAX_COORDINATE = 1e150


class MeshWall(HeldWall):
    """A rigid triangle-mesh wall.

    ``vertices`` (V, 3) are the positions at time 0 [m] after multiplying by ``scale``;
    ``triangles`` (T, 3) index them. Contacts are two-sided (the side the sphere centre is on).
    ``motion`` is a :class:`fragdem.motion.Motion` (ConstantVelocity, Rotation, Vibration) or
    None. ``max_contacts`` is the number of simultaneous contacts a sphere can have with this
    mesh (history slots; more are counted and the shallowest dropped, with a warning).
    ``merge_cosine``: contacts whose normals have a larger cosine are one contact.
    Triangles of zero area (collinear vertices) are removed (``removed_triangles`` says how many).

    ``transforms`` places the geometry at load, after ``scale``: a list of steps applied in
    its order (as LIGGGHTS ``fix mesh/surface`` applies its ``move``, ``rotate`` and ``scale``
    keywords in the order written), each a mapping with one key: ``{"move": [dx, dy, dz]}``
    [m], ``{"rotate": {"axis": [ax, ay, az], "angle_degrees": a}}`` (about the axis through the
    origin, right-hand rule) or ``{"scale": f}`` (:func:`apply_transforms`).

    ``surface_velocity`` [m/s] makes the mesh a conveyor belt: its surface moves, its geometry
    stays (LIGGGHTS ``surface_vel``). Each triangle moves along its own plane with the
    magnitude of ``surface_velocity``, in the direction of its projection onto the plane (so a
    curved belt works too; a triangle normal to it does not move). With a motion, the belt
    velocity turns with the mesh. The velocity adds to the motion's velocity in the contacts;
    the ``_power`` column of the wall loads is that of the motion alone.

    ``contacts_from`` [s]: the time from which the mesh is a wall (default 0). Before it the
    mesh moves and is written to the output but touches nothing, and inserted particles do not
    keep off it (LIGGGHTS: a ``fix mesh/surface`` that a ``fix wall/gran`` names only later in
    the deck); ``math.inf``: never a wall. It holds at the force evaluations of positions at
    times t >= contacts_from (to half a time step).

    ``material``, ``motion``, ``merge_cosine`` and ``contacts_from`` may be edited between
    runs or from a stage:
    the new value is checked as at construction, and every simulation that holds the mesh uses
    it from its next force evaluation on. ``max_contacts`` fixes the history slots and cannot
    be changed once the mesh is built (make a new MeshWall).
    """

    def __init__(self, vertices, triangles, material: str, *, name: str = "",
                 motion: Motion | None = None, scale: float = 1.0, max_contacts: int = 4,
                 merge_cosine: float = DEFAULT_MERGE_COSINE, transforms=(),
                 surface_velocity=(0.0, 0.0, 0.0), contacts_from: float = 0.0):
        where = f"mesh wall {name!r}" if name else "mesh wall"
        material = _checked_edit(where, "material", material)
        if not isinstance(name, str):
            raise ValidationError(f"{where}: name = {name!r} must be a string")
        scale = validation.positive(f"{where}: scale", scale)
        try:
            points = np.array(vertices, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValidationError(f"{where}: vertices must be an (n, 3) array of numbers") from None
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 3:
            raise ValidationError(f"{where}: vertices has shape {points.shape}: must be (n, 3), "
                                  "n >= 3")
        if not np.all(np.isfinite(points)):
            raise ValidationError(f"{where}: vertices must be finite numbers")
        try:
            faces = np.array(triangles)
        except (TypeError, ValueError):
            raise ValidationError(f"{where}: triangles must be an (m, 3) array of integers") \
                from None
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] < 1 \
                or faces.dtype.kind not in "iu":
            raise ValidationError(f"{where}: triangles has shape {faces.shape} and type "
                                  f"{faces.dtype}: must be an (m, 3) array of integers, m >= 1")
        faces = faces.astype(np.int64)
        if faces.min() < 0 or faces.max() >= points.shape[0]:
            raise ValidationError(f"{where}: triangles index vertices outside [0, "
                                  f"{points.shape[0]})")
        with np.errstate(over="ignore"):
            points = apply_transforms(points * scale, transforms, f"{where}: ")
        # squared lengths and cross products of coordinates must stay finite in float64
        if not np.all(np.abs(points) <= MAX_COORDINATE):
            raise ValidationError(f"{where}: scale = {scale!r} makes the vertices overflow: the "
                                  f"scaled coordinates must be at most {MAX_COORDINATE:g} m in "
                                  "magnitude")
        a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
        cross = np.cross(b - a, c - a)
        twice_area = np.linalg.norm(cross, axis=1)
        longest = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                                   np.linalg.norm(a - c, axis=1)]), axis=0)
        good = twice_area > 1e-10 * longest ** 2
        if not good.any():
            raise ValidationError(f"{where}: all {faces.shape[0]} triangles have zero area")
        self.removed_triangles = int(np.count_nonzero(~good))
        faces = faces[good]
        # keep only the vertices that are used (in their order)
        used, inverse = np.unique(faces.ravel(), return_inverse=True)
        self._vertices = np.ascontiguousarray(points[used])
        self._triangles = np.ascontiguousarray(inverse.reshape(-1, 3).astype(np.int64))
        self._normals = np.ascontiguousarray(cross[good] / twice_area[good][:, None])
        self.material = material
        self.name = name
        # what the geometry came from, for reports and checkpoints (vertices are already scaled)
        self.scale = scale
        self.source = None          # the file of from_file
        self.motion = _checked_edit(where, "motion", motion)
        self.max_contacts = validation.integer_at_least(f"{where}: max_contacts", max_contacts, 1)
        if self.max_contacts > 32:
            raise ValidationError(f"{where}: max_contacts = {max_contacts} is out of range: must "
                                  "be at most 32")
        self.merge_cosine = _checked_edit(where, "merge_cosine", merge_cosine)
        self.transforms = _transforms_record(transforms)   # (already applied to the vertices)
        self.surface_velocity = _checked_edit(where, "surface_velocity", surface_velocity)
        self.contacts_from = _checked_edit(where, "contacts_from", contacts_from)
        self._owners = []   # the mesh wall sets that hold this mesh (HeldWall)
        self._built = True

    def __setattr__(self, name, value):
        if "_built" not in self.__dict__ or name not in _MESH_EDITABLE:
            object.__setattr__(self, name, value)   # construction, or a descriptive field
            return
        # An edit of a built mesh: the wall sets cache its material, motion and merging in
        # their kernel arrays, so an edited value was silently not used before.
        where = f"mesh wall {self.name!r}" if self.name else "mesh wall"
        if name == "max_contacts":
            raise ValidationError(f"{where}: max_contacts = {self.max_contacts} cannot be changed "
                                  f"to {value!r} once the mesh is built (it fixes the history "
                                  "slots of every particle); make a new MeshWall")
        object.__setattr__(self, name, _checked_edit(where, name, value))
        self._tell_owners()

    @classmethod
    def from_file(cls, path, material: str, *, scale: float = 1.0, file_type: str | None = None,
                  **options) -> "MeshWall":
        """Read a mesh file with trimesh: STL (binary or ASCII), OBJ, PLY, OFF, ...

        ``scale`` multiplies the coordinates (1e-3 for files in mm); ``file_type`` overrides
        the suffix; other options as for :class:`MeshWall` (``name`` defaults to the file
        name). Polygons are triangulated; all objects of the file form one wall."""
        import trimesh

        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ValidationError(f"mesh file {path!r} does not exist")
        try:
            mesh = trimesh.load(path, file_type=file_type, force="mesh", process=True)
        except Exception as error:   # trimesh raises many kinds of errors on bad files
            raise ValidationError(f"mesh file {path!r} could not be read: {error}") from None
        vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
        if vertices.ndim != 2 or faces.ndim != 2 or faces.shape[0] == 0:
            raise ValidationError(f"mesh file {path!r} holds no triangles")
        options.setdefault("name", os.path.splitext(os.path.basename(path))[0])
        wall = cls(vertices, faces, material, scale=scale, **options)
        wall.source = path
        return wall

    # -- geometry -------------------------------------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        """Vertex positions at time 0 [m] (scaled)."""
        return self._vertices.copy()

    @property
    def triangles(self) -> np.ndarray:
        return self._triangles.copy()

    @property
    def normals(self) -> np.ndarray:
        """Unit triangle normals at time 0 (right-hand rule of the vertex order)."""
        return self._normals.copy()

    @property
    def triangle_count(self) -> int:
        return self._triangles.shape[0]

    @property
    def moves(self) -> bool:
        return self.motion is not None

    def transform(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """(rotation, translation) with x(time) = rotation @ x0 + translation."""
        if self.motion is None:
            return np.eye(3), np.zeros(3)
        rotation, translation = self.motion.transform(time)
        return np.asarray(rotation, dtype=np.float64), np.asarray(translation, dtype=np.float64)

    def vertices_at(self, time: float) -> np.ndarray:
        """Vertex positions at ``time`` (computed from the initial ones, not integrated)."""
        if self.motion is None:
            return self._vertices.copy()
        return self.motion.positions(self._vertices, time)

    def velocity_field(self, time: float):
        """(linear, omega, point): wall velocity v(x) = linear + omega x (x - point)."""
        if self.motion is None:
            return np.zeros(3), np.zeros(3), np.zeros(3)
        return tuple(np.asarray(v, dtype=np.float64) for v in self.motion.velocity_field(time))

    def has_contacts(self, time: float, timestep: float) -> bool:
        """Whether the mesh is a wall at a force evaluation of positions at ``time`` (from
        ``contacts_from`` on, to half of ``timestep``)."""
        return time >= self.contacts_from - 0.5 * timestep

    def torque_point(self, time: float) -> np.ndarray:
        """The point about which the torque on this wall is reported (axis point or origin)."""
        if self.motion is not None and self.motion.rotates:
            return self.velocity_field(time)[2]
        return np.zeros(3)

    def signed_distance_sign(self, points) -> np.ndarray:
        """+1/-1: the side of the closest triangle's (time-0) plane each point is on (for
        closed, outward-oriented meshes -1 means inside). Brute force over the triangles: for
        tests and set-up checks, not for the time loop."""
        points = np.atleast_2d(np.asarray(points, dtype=np.float64))
        a, b, c = (self._vertices[self._triangles[:, k]] for k in range(3))
        result = np.empty(points.shape[0])
        for row, point in enumerate(points):
            best = np.inf
            sign = 1.0
            for t in range(a.shape[0]):
                q = np.array(mesh_kernels.closest_point_on_triangle(*point, *a[t], *b[t],
                                                                    *c[t])[:3])
                distance = float(np.linalg.norm(point - q))
                if distance < best - 1e-15:
                    best = distance
                    sign = 1.0 if np.dot(point - q, self._normals[t]) >= 0.0 else -1.0
            result[row] = sign
        return result

    def __repr__(self):
        return (f"MeshWall(name={self.name!r}, triangles={self.triangle_count}, "
                f"material={self.material!r}, motion={self.motion!r})")

    # -- state ----------------------------------------------------------------------------------
    STATE_ATTRIBUTES = frozenset({"_vertices", "_triangles", "_normals", "material", "name",
                                  "scale", "source", "motion", "max_contacts", "merge_cosine",
                                  "removed_triangles", "surface_velocity", "contacts_from"})
    # (_owners: the mesh sets holding it, which hold it again when it is added; _built: set
    # at the end of the constructor; transforms: a record of how the stored vertices were
    # placed, already applied to them)
    NOT_IN_STATE = frozenset({"_owners", "_built", "transforms"})

    def state_dict(self) -> dict:
        """Exactly the arrays the kernels use (``vertices`` scaled, unused vertices and
        triangles of zero area removed; ``triangles``; ``normals``), so that a mesh made from
        them has them bit for bit; ``material``, ``name``, ``scale`` (already applied, for the
        record), ``max_contacts``, ``merge_cosine``, ``removed_triangles``, ``motion`` (its
        spec, None for none), ``source`` (the file it was read from, or None) and, for a belt,
        ``surface_velocity``, and for a mesh that becomes a wall later ``contacts_from``."""
        return {"vertices": self._vertices, "triangles": self._triangles,
                "normals": self._normals, "material": str(self.material),
                "name": str(self.name), "scale": float(self.scale),
                "max_contacts": int(self.max_contacts), "merge_cosine": float(self.merge_cosine),
                "removed_triangles": int(self.removed_triangles),
                "motion": _motion_spec(self.motion, f"mesh wall {self.name or repr(self)}"),
                "source": None if self.source is None else str(self.source),
                # (only for a belt, so that the state of a mesh without one is as before)
                **({"surface_velocity": np.array(self.surface_velocity, dtype=np.float64)}
                   if np.any(self.surface_velocity) else {}),
                **({"contacts_from": float(self.contacts_from)} if self.contacts_from else {})}

    @classmethod
    def from_state_dict(cls, state) -> "MeshWall":
        """The mesh of a :meth:`state_dict`, checked as by the constructor; its vertices,
        triangles and normals are the stored ones bit for bit (``removed_triangles`` and
        ``source`` may be absent: states written before they existed)."""
        from .motion import motion_from_spec
        from .state_dict import StateError, StateReader
        state = StateReader.of(state)
        vertices = state.array("vertices", np.float64, (None, 3))
        triangles = state.array("triangles", np.int64, (None, 3))
        normals = state.array("normals", np.float64, (triangles.shape[0], 3))
        where = state.name()
        if vertices.shape[0] < 3 or not np.all(np.isfinite(vertices)):
            raise StateError(f"{state.name('vertices', 'array')} must hold at least 3 vertices "
                             f"of finite numbers (shape {vertices.shape})")
        if triangles.shape[0] < 1 or triangles.min() < 0 \
                or triangles.max() >= vertices.shape[0]:
            raise StateError(f"{state.name('triangles', 'array')} must hold at least one "
                             f"triangle and index the {vertices.shape[0]} vertices of "
                             f"{state.describe(state.path + ('vertices',), 'location')}")
        spec = state.json("motion", optional=True)
        try:
            motion = None if spec is None else motion_from_spec(spec, where=state.name("motion"))
        except ValidationError as error:
            raise StateError(str(error)) from None
        options = dict(name=state.value("name", "str"),
                       max_contacts=state.value("max_contacts", "int"),
                       merge_cosine=state.value("merge_cosine", "float"), motion=motion)
        material = state.value("material", "str")
        scale = state.value("scale", "float")
        removed = state.value("removed_triangles", "int", optional=True)
        # (absent in states written before belts existed: no belt)
        belt = state.array("surface_velocity", np.float64, (3,), optional=True)
        if belt is not None:
            options["surface_velocity"] = belt
        # (absent: a wall from the start, as every mesh before contacts_from existed)
        contacts_from = state.value("contacts_from", "float", optional=True)
        if contacts_from is not None:
            options["contacts_from"] = contacts_from
        source = state.value("source", "str", optional=True)
        try:
            # the stored vertices are already scaled: scale 1 keeps them bit for bit
            mesh = cls(vertices, triangles, material, scale=1.0, **options)
        except ValidationError as error:
            raise StateError(f"{where}: {error}") from None
        if not (np.array_equal(mesh._vertices, vertices)
                and np.array_equal(mesh._triangles, triangles)):
            raise StateError(f"{state.name('vertices', 'array')} and "
                             f"{state.name('triangles', 'array')} are not the geometry of a "
                             "mesh wall (unused vertices or triangles of zero area)")
        if not np.allclose(normals, mesh._normals, rtol=0.0, atol=1e-12):
            raise StateError(f"{state.name('normals', 'array')} is not the normals of "
                             f"{state.describe(state.path + ('triangles',), 'location')}")
        mesh._normals = normals          # exactly the normals the saved run used
        if not (np.isfinite(scale) and scale > 0.0):
            raise StateError(f"{state.name('scale')} = {scale!r} must be > 0")
        mesh.scale = scale
        mesh.source = source
        if removed is not None:
            mesh.removed_triangles = removed
        return mesh


_MESH_EDITABLE = frozenset({"material", "motion", "merge_cosine", "max_contacts",
                            "surface_velocity", "contacts_from"})


TRANSFORM_KEYS = ("move", "rotate", "scale")


def _transform_steps(transforms, prefix: str) -> list[tuple[str, object]]:
    """The (kind, value) steps of a ``transforms`` list, checked; messages start with
    ``prefix`` (``"meshes[0]."`` or ``"mesh wall 'drum': "``)."""
    if isinstance(transforms, (str, bytes)) or not hasattr(transforms, "__iter__"):
        raise ValidationError(f"{prefix}transforms = {transforms!r} must be a list of steps, "
                              f"each a mapping with one key of {list(TRANSFORM_KEYS)}")
    steps = []
    for index, step in enumerate(transforms):
        at = f"{prefix}transforms[{index}]"
        if not hasattr(step, "keys") or len(step) != 1:
            raise ValidationError(f"{at} = {step!r} must be a mapping with exactly one key of "
                                  f"{list(TRANSFORM_KEYS)}")
        (kind, value), = step.items()
        if kind not in TRANSFORM_KEYS:
            raise ValidationError(f"{at}.{kind} is not a transform: choose one of "
                                  f"{list(TRANSFORM_KEYS)}"
                                  + validation.suggestion(str(kind), TRANSFORM_KEYS))
        if kind == "move":
            steps.append((kind, validation.vector3(f"{at}.move", value)))
        elif kind == "scale":
            steps.append((kind, validation.positive(f"{at}.scale", value)))
        else:
            if not hasattr(value, "keys") or set(value) != {"axis", "angle_degrees"}:
                raise ValidationError(f"{at}.rotate = {value!r} must be a mapping with the keys "
                                      "axis ([x, y, z]) and angle_degrees")
            axis = validation.vector3(f"{at}.rotate.axis", value["axis"])
            length = float(np.linalg.norm(axis))
            if not length > 0.0:
                raise ValidationError(f"{at}.rotate.axis = {axis.tolist()} must be a non-zero "
                                      "vector")
            angle = validation.finite(f"{at}.rotate.angle_degrees", value["angle_degrees"])
            steps.append((kind, (axis / length, angle)))
    return steps


def apply_transforms(points, transforms, prefix: str = "") -> np.ndarray:
    """``points`` (n, 3) moved, rotated and scaled by the steps of ``transforms`` in their order
    (see :class:`MeshWall`): ``move`` adds the vector, ``rotate`` turns about the axis through
    the origin by ``angle_degrees`` (right-hand rule), ``scale`` multiplies the coordinates."""
    from .motion import rotation_matrix
    points = np.array(points, dtype=np.float64)
    for kind, value in _transform_steps(transforms, prefix):
        if kind == "move":
            points = points + value
        elif kind == "scale":
            points = points * value
        else:
            axis, angle = value
            turn = rotation_matrix(axis, np.deg2rad(angle))
            points = np.einsum("ij,kj->ik", points, turn)   # x R^T, not BLAS (fragdem._threads)
    return points


def _transforms_record(transforms) -> list[dict]:
    """A plain copy of a (checked) ``transforms`` list, for reports and case files."""
    record = []
    for step in transforms:
        (kind, value), = step.items()
        if kind == "rotate":
            value = {"axis": [float(c) for c in value["axis"]],
                     "angle_degrees": float(value["angle_degrees"])}
        elif kind == "move":
            value = [float(c) for c in value]
        else:
            value = float(value)
        record.append({kind: value})
    return record


def belt_velocities(surface_velocity, normals) -> np.ndarray:
    """The velocity of each triangle of a belt (LIGGGHTS fix mesh/surface ``surface_vel``, "a
    conveyor belt surface velocity" in its documentation): each triangle's surface moves in its
    own plane, along the projection of ``surface_velocity`` onto that plane, v - (v . n) n,
    at the speed |v| (a belt running over a bend keeps its speed); zero for a triangle normal
    to v. For a flat belt in the plane of v this is v itself."""
    velocity = np.asarray(surface_velocity, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    along = velocity[None, :] - np.einsum("ij,j->i", normals, velocity)[:, None] * normals
    length = np.linalg.norm(along, axis=1)
    result = np.zeros_like(normals)
    moving = length > 0.0
    result[moving] = along[moving] * (float(np.linalg.norm(velocity)) / length[moving])[:, None]
    return result


def _checked_edit(where: str, name: str, value):
    """A mesh wall's ``material``, ``motion`` or ``merge_cosine``, checked (at construction
    and when edited)."""
    if name == "material":
        if not isinstance(value, str) or not value:
            raise ValidationError(f"{where}: material = {value!r} must be a material name")
        return value
    if name == "motion":
        return check_motion(where, value)
    if name == "surface_velocity":
        return validation.vector3(f"{where}: surface_velocity", value)
    if name == "contacts_from":
        if isinstance(value, (int, float)) and not isinstance(value, bool) \
                and value == math.inf:
            return math.inf     # (never a wall)
        return validation.non_negative(f"{where}: contacts_from", value)
    assert name == "merge_cosine", name
    return validation.in_range(f"{where}: merge_cosine", value, 0.0, 1.0, low_open=True,
                               high_open=True)


class MeshWallSet:
    """All mesh walls of a simulation: flat arrays, grids and candidate lists for the kernels."""

    def __init__(self):
        self.meshes: list[MeshWall] = []
        self.plane_count = None          # plane walls in front of the mesh columns
        self.force_time = 0.0            # time of the last force evaluation
        self.overflow_count = 0          # contacts dropped because the slots were full (total)
        self.candidate_builds = 0
        self._arrays = None
        self._grid = None
        self._candidates = None
        self._slot_start = None
        self._static_state = None
        self._grid_contacts = None       # which meshes were walls when the grid was made
        self._warned_overflow = False

    def __len__(self):
        return len(self.meshes)

    # -- state ----------------------------------------------------------------------------------
    STATE_ATTRIBUTES = frozenset({"meshes", "plane_count", "force_time", "overflow_count",
                                  "candidate_builds", "_warned_overflow"})
    # caches derived from the meshes and the particles, rebuilt at the next force evaluation
    # (see fragdem.io.checkpoint for why the rebuilt candidate lists give identical results)
    NOT_IN_STATE = frozenset({"_arrays", "_grid", "_candidates", "_slot_start",
                              "_static_state", "_grid_contacts"})

    def state_dict(self) -> dict:
        """``meshes`` (a list of :meth:`MeshWall.state_dict`), ``plane_count`` (the plane
        columns in front of the mesh slots; -1: no layout yet), ``force_time``,
        ``overflow_count``, ``candidate_builds``, ``warned_overflow``."""
        return {"meshes": [mesh.state_dict() for mesh in self.meshes],
                "plane_count": -1 if self.plane_count is None else int(self.plane_count),
                "force_time": float(self.force_time), "overflow_count": int(self.overflow_count),
                "candidate_builds": int(self.candidate_builds),
                "warned_overflow": bool(self._warned_overflow)}

    def load_state_dict(self, state, plane_walls: int | None = None):
        """Take the counters and the layout of a :meth:`state_dict`. An empty set takes its
        meshes too; a set that holds meshes already (a simulation adds them with
        ``add_mesh_wall``) must hold as many as the state. ``plane_walls``: the number of
        plane walls, which bounds ``plane_count``."""
        from .state_dict import StateError, StateReader
        state = StateReader.of(state)
        entries = state.groups("meshes")
        if not self.meshes:
            for entry in entries:
                self.add(MeshWall.from_state_dict(entry))
        elif len(self.meshes) != len(entries):
            raise StateError(f"{state.name('meshes', 'group')} holds {len(entries)} meshes, "
                             f"this set {len(self.meshes)}")
        plane_count = state.value("plane_count", "int")
        if plane_walls is not None and not 0 <= plane_count <= plane_walls:
            raise StateError(f"{state.name('plane_count')} = {plane_count} must lie in "
                             f"[0, {plane_walls}] (the stored plane walls)")
        self.plane_count = None if plane_count < 0 else plane_count
        self.force_time = state.value("force_time", "float")
        self.overflow_count = state.value("overflow_count", "int")
        self.candidate_builds = state.value("candidate_builds", "int")
        self._warned_overflow = state.value("warned_overflow", "bool")
        self._slot_start = None

    def add(self, mesh: MeshWall):
        if not isinstance(mesh, MeshWall):
            raise ValidationError(f"mesh = {mesh!r} must be a fragdem.mesh.MeshWall")
        self.meshes.append(mesh)
        mesh._held_by(self)
        self._slot_start = None
        self.changed()

    def changed(self):
        """A mesh was added or edited: its kernel arrays, grid and candidates are made anew at
        the next force evaluation."""
        self._arrays = None
        self._grid = None
        self._candidates = None
        self._static_state = None
        self._grid_contacts = None

    @property
    def slot_count(self) -> int:
        return sum(mesh.max_contacts for mesh in self.meshes)

    def slot_start(self) -> np.ndarray:
        """Wall column of the first slot of each mesh (and the end)."""
        start = 0 if self.plane_count is None else self.plane_count
        if self._slot_start is None or self._slot_start[0] != start \
                or self._slot_start.shape[0] != len(self.meshes) + 1:
            self._slot_start = start + np.concatenate(
                [[0], np.cumsum([m.max_contacts for m in self.meshes])]).astype(np.int64)
        return self._slot_start

    def columns(self, index: int) -> slice:
        start = self.slot_start()
        return slice(int(start[index]), int(start[index + 1]))

    def layout(self, particles, plane_count: int):
        """Make the particle wall columns = plane walls + mesh slots (mesh slot history is
        reset when the number of planes in front of it changed)."""
        total = plane_count + self.slot_count
        previous = self.plane_count
        particles.enable_wall_loads()   # mesh slots keep their contact normal and point there
        particles.set_dimension("W", total)
        if previous is not None and previous != plane_count:
            particles.reset_columns("W", min(previous, plane_count))
            self._candidates = None
        self.plane_count = plane_count

    # -- flat arrays ------------------------------------------------------------------------------
    def _static_arrays(self, material_index):
        if self._arrays is None:
            vertex_start = np.cumsum([0] + [m._vertices.shape[0] for m in self.meshes])
            triangle_start = np.cumsum([0] + [m.triangle_count for m in self.meshes])
            body_vertices = np.concatenate([m._vertices for m in self.meshes])
            triangles = np.concatenate([m._triangles + vertex_start[i]
                                        for i, m in enumerate(self.meshes)])
            body_normals = np.concatenate([m._normals for m in self.meshes])
            triangle_mesh = np.concatenate([np.full(m.triangle_count, i, np.int64)
                                            for i, m in enumerate(self.meshes)])
            self._arrays = dict(
                vertex_start=vertex_start.astype(np.int64),
                triangle_start=triangle_start.astype(np.int64),
                body_vertices=np.ascontiguousarray(body_vertices),
                triangles=np.ascontiguousarray(triangles),
                body_normals=np.ascontiguousarray(body_normals),
                triangle_mesh=triangle_mesh,
                material=np.array([material_index(m.material) for m in self.meshes], np.int32),
                merge_cosine=np.array([m.merge_cosine for m in self.meshes]),
                # the belt velocity of each triangle at time 0 (zero for meshes without one)
                body_belt=np.ascontiguousarray(np.concatenate(
                    [belt_velocities(m.surface_velocity, m._normals) for m in self.meshes])),
                static=all(m.motion is None for m in self.meshes))
            rows = [motion_row(m.motion) for m in self.meshes]
            # the motions as rows of fragdem.motion's compiled motions (None: one of them is
            # of another class, and is placed by its own methods)
            self._arrays["motion_rows"] = (None if any(row is None for row in rows)
                                           else np.ascontiguousarray(np.array(rows)))
        return self._arrays

    def _moving_arrays(self, arrays, time):
        """World vertices and normals, body transforms and velocity fields at ``time``."""
        if arrays["static"] and self._static_state is not None:
            return self._static_state
        count = len(self.meshes)
        rotation = np.zeros((count, 3, 3))
        rotation[:] = np.eye(3)
        translation = np.zeros((count, 3))
        linear = np.zeros((count, 3))
        omega = np.zeros((count, 3))
        point = np.zeros((count, 3))
        if arrays["static"]:
            self._static_state = (arrays["body_vertices"], arrays["body_normals"], rotation,
                                  translation, linear, omega, point, arrays["body_belt"])
            return self._static_state
        vertex_start = arrays["vertex_start"]
        triangle_start = arrays["triangle_start"]
        if arrays["motion_rows"] is not None:
            # compiled (the same operations as the motions' methods): in place, in arrays
            # made once, which the loop of quiet steps also places at each of its steps
            world = arrays.get("world")
            if world is None:
                world = (arrays["body_vertices"].copy(), arrays["body_normals"].copy(),
                         rotation, translation, linear, omega, point,
                         arrays["body_belt"].copy())
                arrays["world"] = world
            mesh_motion_arrays(arrays["motion_rows"], float(time), arrays["body_vertices"],
                               arrays["body_normals"], arrays["body_belt"], vertex_start,
                               triangle_start, world[0], world[1], world[7], world[2],
                               world[3], world[4], world[5], world[6])
            return world
        vertices = arrays["body_vertices"].copy()
        normals = arrays["body_normals"].copy()
        belt = arrays["body_belt"].copy()
        for m, mesh in enumerate(self.meshes):
            motion = mesh.motion
            if motion is None:
                continue
            turn, shift = motion.transform(time)
            linear[m], omega[m], point[m] = motion.velocity_field(time)
            translation[m] = shift
            rows = slice(vertex_start[m], vertex_start[m + 1])
            if motion.rotates:
                rotation[m] = turn
                # x R^T in the order of the compiled motions (not BLAS: fragdem._threads)
                vertices[rows] = rotate_rows(mesh._vertices, rotation[m]) + shift
                faces = slice(triangle_start[m], triangle_start[m + 1])
                normals[faces] = rotate_rows(mesh._normals, rotation[m])
                belt[faces] = rotate_rows(arrays["body_belt"][faces], rotation[m])
            else:
                vertices[rows] = mesh._vertices + shift
        return vertices, normals, rotation, translation, linear, omega, point, belt

    def motion_arguments(self):
        """The arguments of :func:`fragdem.motion.mesh_motion_arrays` after the time, for the
        loop of quiet steps to place the meshes at each of its steps (in the arrays that its
        mesh kernels are given); None where no mesh moves or a motion is not compiled."""
        arrays = self._arrays
        if arrays is None or arrays["static"] or arrays["motion_rows"] is None \
                or "world" not in arrays:
            return None
        world = arrays["world"]
        return (arrays["motion_rows"], arrays["body_vertices"], arrays["body_normals"],
                arrays["body_belt"], arrays["vertex_start"], arrays["triangle_start"], world[0],
                world[1], world[7], world[2], world[3], world[4], world[5], world[6])

    # -- which meshes are walls ------------------------------------------------------------------
    def contacts_at(self, time: float, timestep: float) -> tuple[bool, ...]:
        """Whether each mesh is a wall at a force evaluation at ``time``
        (:meth:`MeshWall.has_contacts`)."""
        return tuple(mesh.has_contacts(time, timestep) for mesh in self.meshes)

    def steps_until_contacts_change(self, sim) -> int:
        """How many of the next steps the compiled loop may take before a mesh becomes a
        wall (its force evaluation is done from Python, which makes the grid anew): n such
        that the force evaluations of steps step + 1 ... step + n see the meshes of the
        last one."""
        allowed = 1 << 62
        for mesh in self.meshes:
            if math.isinf(mesh.contacts_from) or mesh.has_contacts(self.force_time,
                                                                    sim.timestep):
                continue
            # the first step whose force evaluation sees the mesh as a wall
            first = sim.step + 1
            ahead = (mesh.contacts_from - 0.5 * sim.timestep - sim._time_at(first)) \
                / sim.timestep
            if ahead > 0.0:
                first += math.ceil(ahead - 1e-9)
            while not mesh.has_contacts(sim._time_at(first), sim.timestep):
                first += 1
            allowed = min(allowed, first - 1 - sim.step)
        return max(allowed, 0)

    # -- neighbour search ---------------------------------------------------------------------
    def _build_grid(self, arrays, largest_radius, skin, contacts):
        """The triangle grids of the meshes; the triangles of a mesh that is no wall yet
        (``contacts``) are in no cell, so no particle finds them."""
        lowers, cells, dims, bases = [], [], [], [0]
        counts_total = 0
        target = 2.0 * largest_radius + skin
        for m, mesh in enumerate(self.meshes):
            low = mesh._vertices.min(axis=0)
            high = mesh._vertices.max(axis=0)
            extent = high - low
            cell = target
            while True:
                shape = np.maximum(1, np.ceil(extent / cell).astype(np.int64) + 1)
                if int(np.prod(shape)) <= MAX_GRID_CELLS:
                    break
                cell *= (np.prod(shape) / MAX_GRID_CELLS) ** (1.0 / 3.0) * 1.01
            lower = low - 0.5 * (shape * cell - extent)
            lowers.append(lower)
            cells.append(cell)
            dims.append(shape)
            counts_total += int(np.prod(shape))
            bases.append(counts_total)
        grid_lower = np.array(lowers)
        grid_cell = np.array(cells)
        grid_dims = np.array(dims, dtype=np.int64)
        grid_base = np.array(bases, dtype=np.int64)
        cell_start = np.zeros(counts_total + 1, np.int64)
        dummy = np.zeros(1, np.int64)
        triangle_start = arrays["triangle_start"]
        for m in range(len(self.meshes)):
            local = np.zeros(int(grid_base[m + 1] - grid_base[m]) + 1, np.int64)
            if not contacts[m]:
                continue
            mesh_kernels.bin_triangles(arrays["body_vertices"], arrays["triangles"],
                                       triangle_start[m], triangle_start[m + 1], grid_lower[m],
                                       grid_cell[m], grid_dims[m], True, local, dummy, dummy)
            cell_start[grid_base[m] + 1: grid_base[m + 1] + 1] = local[1:]
        cell_start = np.cumsum(cell_start)
        cell_triangles = np.zeros(int(cell_start[-1]), np.int64)
        for m in range(len(self.meshes)):
            if not contacts[m]:
                continue
            cursor = cell_start[grid_base[m]: grid_base[m + 1]].copy()
            mesh_kernels.bin_triangles(arrays["body_vertices"], arrays["triangles"],
                                       triangle_start[m], triangle_start[m + 1], grid_lower[m],
                                       grid_cell[m], grid_dims[m], False, dummy, cursor,
                                       cell_triangles)
        self._grid = dict(lower=grid_lower, cell=grid_cell, dims=grid_dims, base=grid_base,
                          cell_start=cell_start, cell_triangles=cell_triangles)
        self._grid_contacts = contacts

    def _build_candidates(self, particles, arrays, rotation, translation, skin):
        count = particles.count
        grid = self._grid
        meshes = len(self.meshes)
        raw_counts = np.zeros(count, np.int64)
        mesh_kernels.count_candidates(count, particles.positions, particles.radii, skin, rotation,
                                      translation, grid["lower"], grid["cell"], grid["dims"],
                                      grid["base"], grid["cell_start"], grid["cell_triangles"],
                                      arrays["body_vertices"], arrays["triangles"], raw_counts)
        raw_offsets = np.zeros(count + 1, np.int64)
        np.cumsum(raw_counts, out=raw_offsets[1:])
        raw = np.zeros(max(int(raw_offsets[-1]), 1), np.int64)
        unique = np.zeros(count, np.int64)
        reference_body = np.zeros((count, meshes, 3))
        reference_radii = np.zeros(count)
        reference_ids = np.zeros(count, np.int64)
        mesh_kernels.fill_candidates(count, particles.positions, particles.radii, skin, rotation,
                                     translation, grid["lower"], grid["cell"], grid["dims"],
                                     grid["base"], grid["cell_start"], grid["cell_triangles"],
                                     arrays["body_vertices"], arrays["triangles"], raw_offsets,
                                     raw, unique, reference_body, reference_radii,
                                     reference_ids, particles.ids)
        offsets = np.zeros(count + 1, np.int64)
        np.cumsum(unique, out=offsets[1:])
        total = int(offsets[-1])
        candidates = np.zeros(total, np.int64)
        mesh_kernels.compact_candidates(count, raw_offsets, raw, offsets, candidates)
        self._candidates = dict(
            offsets=offsets, candidates=candidates, rows=np.flatnonzero(unique),
            reference_body=reference_body,
            reference_radii=reference_radii, reference_ids=reference_ids,
            drift=np.zeros(count), overflow=np.zeros(count, np.int64),
            impact_completed=np.zeros(count, np.bool_),
            point=np.zeros((total, 3)), normal=np.zeros((total, 3)), distance=np.zeros(total),
            feature=np.zeros(total, np.int8), state=np.zeros(total, np.int8),
            slot=np.zeros(total, np.int64), free_slots_pending=True, neighbor_build=-1,
            on_neighbor_references=False)
        self.candidate_builds += 1

    def _needs_rebuild(self, particles, rotation, translation, skin) -> bool:
        lists = self._candidates
        if lists is None or lists["reference_ids"].shape[0] != particles.count:
            return True
        if particles.count == 0:
            return False
        mesh_kernels.candidate_drift(particles.count, particles.positions, particles.radii,
                                     particles.ids, rotation, translation,
                                     lists["reference_body"], lists["reference_radii"],
                                     lists["reference_ids"], lists["drift"])
        return bool(lists["drift"].max() > 0.5 * skin)

    # -- forces -------------------------------------------------------------------------------
    def add_forces(self, sim, update_history: bool):
        """Add the mesh contacts to the particles' forces at the time of this evaluation."""
        particles = sim.particles
        self.layout(particles, len(sim.walls))
        # positions are at t + dt when the forces of a step are computed (time advances later)
        time = sim._force_time(update_history)
        self.force_time = time
        if particles.count == 0:
            return
        arrays = self._static_arrays(sim.materials.index)
        moving = self._moving_arrays(arrays, time)
        rotation, translation = moving[2], moving[3]
        skin = float(sim.skin)
        contacts = self.contacts_at(time, sim.timestep)
        if self._grid is not None and contacts != self._grid_contacts:
            # a mesh became a wall (or stopped being one): its triangles enter the grid
            self._grid = None
            self._candidates = None
        if self._grid is None:
            self._build_grid(arrays, float(particles.radii.max()), skin, contacts)
        neighbors = sim.neighbors
        lists = self._candidates
        # static meshes: the lists are built anew after every neighbour build, on its reference
        # positions, so that the neighbour list's test (made before every evaluation) is
        # theirs too: |x - x_build| + max(R - R_build, 0) > skin / 2, in the frame of a mesh
        # that does not move (the loop relies on this too, quiet_step_arguments)
        after_neighbor_build = (arrays["static"] and lists is not None
                                and lists["neighbor_build"] != neighbors.builds)
        on_neighbor_references = (lists is not None and lists["on_neighbor_references"]
                                  and not after_neighbor_build
                                  and lists["reference_ids"].shape[0] == particles.count)
        if (not update_history or after_neighbor_build
                or (not on_neighbor_references
                    and self._needs_rebuild(particles, rotation, translation, skin))):
            self._build_candidates(particles, arrays, rotation, translation, skin)
            self._candidates["neighbor_build"] = neighbors.builds
            self._candidates["on_neighbor_references"] = bool(
                arrays["static"] and skin == neighbors.skin
                and neighbors.reference_positions.shape == particles.positions.shape
                and np.array_equal(neighbors.reference_positions, particles.positions)
                and np.array_equal(neighbors.reference_radii, particles.radii))
        mesh_kernels.mesh_wall_forces(*self._force_arguments(sim, arrays, moving,
                                                             update_history))
        self._candidates["free_slots_pending"] = False
        self.count_overflow(sim)

    def _force_arguments(self, sim, arrays, moving, update_history: bool) -> tuple:
        """The arguments of :func:`fragdem.contact.mesh_kernels.mesh_wall_forces` (the
        candidate lists built)."""
        particles = sim.particles
        vertices, normals, rotation, translation, linear, omega, point, belt = moving
        lists = self._candidates
        model = sim.contact_model
        return (
            particles.count, particles.positions, particles.velocities,
            particles.angular_velocities, particles.radii, particles.masses, particles.material,
            lists["offsets"], lists["candidates"], lists["rows"], vertices, arrays["triangles"],
            normals,
            arrays["triangle_mesh"], arrays["material"], self.slot_start(), linear, omega, point,
            belt, sim.pair_table(), *model.kernel_arguments, arrays["merge_cosine"],
            MATCH_COSINE, CONTAINMENT, lists["point"], lists["normal"], lists["distance"],
            lists["feature"], lists["state"], lists["slot"], particles.wall_shear,
            particles.wall_contact_history, particles.wall_impact_energy,
            particles.wall_impact_state,
            particles.wall_previous_force, particles.wall_unloading_scale, sim.timestep,
            model.limit_force, model.tangential_damping, model.fragmentation, update_history,
            particles.wall_overlap, particles.wall_completed_energy,
            particles.wall_contact_normal, particles.wall_force, particles.wall_torque,
            particles.wall_contact_point,
            particles.forces, particles.torques, lists["overflow"],
            particles.field("impact_completed") if "impact_completed" in PARTICLE_FIELDS
            else lists["impact_completed"], *sim._release_arguments(update_history),
            # (the first evaluation of these lists frees the slots of the particles without
            # candidates, the others skip them)
            lists["free_slots_pending"] or not update_history)

    def quiet_step_arguments(self, sim):
        """(candidate_drift arguments, skin / 2, mesh_wall_forces arguments, mesh motion
        arguments) of a step of the compiled loop (fragdem.multistep), with the state of the
        last force evaluation; the motion arguments (:meth:`motion_arguments`) are None where
        no mesh moves, and so are the drift arguments (the neighbour list's test is theirs).
        None where the loop cannot take the meshes: a motion is not compiled, or the candidate
        lists or the column layout are not those of these particles and walls."""
        particles = sim.particles
        lists = self._candidates
        arrays = self._arrays
        if arrays is None:
            return None
        motion = None
        if arrays["static"]:
            moving = self._static_state
        else:
            motion = self.motion_arguments()
            moving = None if motion is None else arrays["world"]
        if (moving is None or self._grid is None or lists is None or particles.count == 0
                or lists["reference_ids"].shape[0] != particles.count
                or self.plane_count != len(sim.walls)
                or particles.wall_count != len(sim.walls) + self.slot_count):
            return None
        if arrays["static"]:
            # built on the neighbour list's reference positions (add_forces), the lists' test
            # (candidate_drift: |x - x_build| + max(R - R_build, 0) > skin / 2, in the frame of
            # a mesh that does not move) is the neighbour list's, which the loop makes first:
            # not made again. Otherwise (lists built between neighbour builds: after a restart,
            # a mesh that became a wall) the steps go through Python until the next build.
            if not (lists["on_neighbor_references"]
                    and lists["neighbor_build"] == sim.neighbors.builds):
                return None
            drift = None
        else:
            drift = (particles.count, particles.positions, particles.radii, particles.ids,
                     moving[2], moving[3], lists["reference_body"], lists["reference_radii"],
                     lists["reference_ids"], lists["drift"])
        return (drift, 0.5 * float(sim.skin), self._force_arguments(sim, arrays, moving, True),
                motion)

    def count_overflow(self, sim):
        """Count the mesh contacts the last evaluation dropped (slots full), warn once."""
        lost = int(self._candidates["overflow"].sum())
        if lost:
            self.overflow_count += lost
            if not self._warned_overflow:
                self._warned_overflow = True
                warnings.warn(f"step {sim.step}: {lost} mesh contacts were dropped because a "
                              "sphere touched more separate parts of one mesh than its "
                              "max_contacts; raise max_contacts of the mesh wall",
                              RuntimeWarning, stacklevel=5)

    def check_initial_state(self, sim, tolerance: float = 0.01):
        """Refuse initial overlaps with a mesh above ``tolerance`` x radius."""
        particles = sim.particles
        if not particles.count or not self.meshes:
            return
        for index, mesh in enumerate(self.meshes):
            overlap = particles.wall_overlap[:, self.columns(index)].max(axis=1)
            bad = np.flatnonzero(overlap > tolerance * particles.radii)
            if bad.size:
                raise ValidationError(
                    f"{bad.size} particles overlap mesh wall {mesh.name or index} by more than "
                    f"{100 * tolerance:g} % of their radius (ids "
                    f"{particles.ids[bad[:5]].tolist()}{' ...' if bad.size > 5 else ''}); "
                    "move them away from the mesh")


def mesh_walls(sim) -> MeshWallSet | None:
    """The simulation's mesh walls (None before the first add_mesh_wall)."""
    return sim.__dict__.get("mesh_walls")


def add_mesh_wall(sim, mesh: MeshWall) -> MeshWall:
    """Implementation of :meth:`Simulation.add_mesh_wall` for a built :class:`MeshWall`."""
    sim.materials.index(mesh.material)
    meshes = mesh_walls(sim)
    if meshes is None:
        meshes = MeshWallSet()
        sim.mesh_walls = meshes
    meshes.add(mesh)
    meshes.layout(sim.particles, len(sim.walls))
    return mesh


def track_wall_loads(sim):
    """Evaluate the loads on the plane walls from the next step on (they are otherwise only
    evaluated when a wall moves or a mesh wall exists, as the second evaluation of each plane
    contact costs time). Called by ThermoWriter(wall_loads=True) and by wall_loads()."""
    walls = sim.walls
    sim.particles.enable_wall_loads()
    if not getattr(walls, "track_loads", False):
        walls.track_loads = True
        # the springs the plane kernel starts from at the next evaluation
        copy_plane_springs(sim.particles)


def copy_plane_springs(particles):
    """The tangential springs and the other contact history of the wall contacts into their
    load copies (wall_load_shear, wall_load_history), the state plane_wall_loads starts from
    (wall loads enabled)."""
    np.copyto(particles.wall_load_shear, particles.wall_shear)
    np.copyto(particles.wall_load_history, particles.wall_contact_history)


def _plane_loads(sim, update_history: bool, stored_springs: bool = False):
    sim.particles.enable_wall_loads()
    mesh_kernels.plane_wall_loads(*plane_load_arguments(sim, update_history, stored_springs))


def plane_load_arguments(sim, update_history: bool, stored_springs: bool = False) -> tuple:
    """The arguments of :func:`fragdem.contact.mesh_kernels.plane_wall_loads` (the wall-load
    arrays enabled): the evaluation starts from the load copies of the springs
    (wall_load_shear, wall_load_history), or with ``stored_springs`` from the stored springs
    themselves (wall_shear, wall_contact_history: an evaluation between steps)."""
    particles = sim.particles
    if stored_springs:
        load_shear, load_history = particles.wall_shear, particles.wall_contact_history
    else:
        load_shear, load_history = particles.wall_load_shear, particles.wall_load_history
    points, normals, velocities, materials = sim.walls.arrays(sim.materials.index,
                                                             sim._force_time(update_history))
    model = sim.contact_model
    return (particles.count, particles.positions, particles.velocities,
            particles.angular_velocities, particles.radii, particles.masses, particles.material,
            points, normals, velocities, sim.walls.shapes(), materials, sim.pair_table(),
            *model.kernel_arguments,
            load_shear, load_history, particles.wall_contact_history,
            particles.wall_unloading_scale, sim.timestep, model.limit_force,
            model.tangential_damping, model.fragmentation, update_history,
            particles.wall_overlap, particles.wall_shear, particles.wall_force,
            particles.wall_torque, particles.wall_contact_point,
            *sim.force_compute.plane_load_rows(sim, update_history))


def after_plane_walls(sim, update_history: bool):
    """The block at the end of Simulation._compute_forces: loads on the plane walls (when
    tracked), then the mesh walls' contacts."""
    particles = sim.particles
    walls = sim.walls
    tracked = plane_loads_tracked(sim)
    if tracked and particles.count:
        particles.enable_wall_loads()
        if not update_history:
            # at set-up the plane kernel used the stored springs unchanged (so loads tracked
            # from a set-up on are exact; track_wall_loads() makes the copy between steps)
            copy_plane_springs(particles)
        _plane_loads(sim, update_history)
    walls.loads_tracked = tracked
    meshes = mesh_walls(sim)
    if meshes is None or not meshes.meshes:
        return
    if not update_history:
        used = sorted({sim.materials.names[m] for m in np.unique(particles.material)}
                      | {wall.material for wall in sim.walls.walls}
                      | {mesh.material for mesh in meshes.meshes})
        sim.materials.check_complete(used, sim.contact_model.required_pair_parameters())
    meshes.add_forces(sim, update_history)
    if not update_history and sim._checked_count != particles.count:
        meshes.check_initial_state(sim, sim.initial_overlap_tolerance)


# -- wall loads ------------------------------------------------------------------------------------
@dataclass
class WallLoad:
    """Load the particles put on one wall at the last force evaluation.

    ``force`` [N] is the sum of the contact forces the particles exert on the wall, ``torque``
    [N m] their moment about ``point`` (the rotation axis point of a rotating mesh, else the
    origin), ``power`` [W] the power the wall's drive delivers to the particles,
    -(F . v(point) + T . omega) = sum of (force on the particle) . (wall velocity at the contact
    point); for a rotating wall it is -T . omega (positive when the drive works against the
    particles' resisting torque, as in a mill). ``contacts`` counts the touching contacts."""

    name: str
    kind: str
    index: int
    force: np.ndarray
    torque: np.ndarray
    point: np.ndarray
    power: float
    contacts: int
    velocity: np.ndarray
    angular_velocity: np.ndarray


def _sum_loads(particles, columns, point, rows=slice(None)):
    """(force, torque about ``point``, contacts) of the wall ``columns`` summed over the
    particle ``rows`` (several MPI ranks: the owned ones)."""
    force = particles.wall_force[rows, columns]
    touching = particles.wall_overlap[rows, columns] > 0.0
    arm = particles.wall_contact_point[rows, columns] - point
    # the moment of the contact forces, and the rolling torques on a mesh wall
    torque = np.cross(arm, force) + particles.wall_torque[rows, columns]
    total_force = force.reshape(-1, 3).sum(axis=0)
    total_torque = torque.reshape(-1, 3).sum(axis=0)
    return total_force, total_torque, int(np.count_nonzero(touching))


def _summed_over_ranks(decomposed, force, torque, contacts):
    """(force, torque, contacts) added over the MPI ranks (one rank: as given)."""
    if decomposed is None:
        return force, torque, contacts
    from .parallel.communicator import allreduce_array
    total = allreduce_array(decomposed.comm, np.concatenate([force, torque, [contacts]]),
                            "sum")
    return total[0:3], total[3:6], int(total[6])


def wall_loads(sim) -> list[WallLoad]:
    """Loads on every plane wall (in order) and then every mesh wall (in order).

    On several MPI ranks (collective): each rank sums its own particles' contacts, and the
    sums are added over the ranks (in another order than a serial run: equal to about 1e-15
    relative)."""
    decomposed = sim.__dict__.get("_decomposition")
    rows = slice(None) if decomposed is None else decomposed.owned
    particles = sim.particles
    particles.enable_wall_loads()
    loads = []
    if len(sim.walls) and (particles.count or decomposed is not None) \
            and not getattr(sim.walls, "loads_tracked", False):
        # not tracked at the last force evaluation: evaluate the plane contacts now with the
        # stored springs and the current velocities (exact for contacts at rest), and track them
        # from the next step on (several ranks: every rank, with particles or not)
        if particles.count:
            _plane_loads(sim, False, stored_springs=True)
        track_wall_loads(sim)
    plane_time = getattr(sim.walls, "arrays_time", sim.time)
    for w, wall in enumerate(sim.walls.walls):
        # a plane: the torque about the origin; a cylinder: about its axis point, and its drive
        # turns it (omega) and slides it along its axis (velocity)
        cylinder = isinstance(wall, CylinderWall)
        point = wall.origin if cylinder else np.zeros(3)
        omega = wall.angular_velocity_vector() if cylinder else np.zeros(3)
        velocity = np.asarray(wall.velocity_at(plane_time), dtype=np.float64)
        if particles.count and particles.wall_count > w:
            force, torque, contacts = _sum_loads(particles, slice(w, w + 1), point, rows)
        else:
            force, torque, contacts = np.zeros(3), np.zeros(3), 0
        force, torque, contacts = _summed_over_ranks(decomposed, force, torque, contacts)
        power = -float(np.dot(force, velocity) + np.dot(torque, omega))
        loads.append(WallLoad(wall.name or f"{w}", "cylinder" if cylinder else "plane", w,
                              force, torque, point, power, contacts, velocity, omega))
    meshes = mesh_walls(sim)
    if meshes is not None:
        time = meshes.force_time
        for m, mesh in enumerate(meshes.meshes):
            point = mesh.torque_point(time)
            linear, omega, field_point = mesh.velocity_field(time)
            velocity = linear + np.cross(omega, point - field_point)
            columns = meshes.columns(m)
            if particles.count and meshes.plane_count is not None \
                    and particles.wall_count >= columns.stop:
                force, torque, contacts = _sum_loads(particles, columns, point, rows)
            else:
                force, torque, contacts = np.zeros(3), np.zeros(3), 0
            force, torque, contacts = _summed_over_ranks(decomposed, force, torque, contacts)
            power = -float(np.dot(force, velocity) + np.dot(torque, omega))
            loads.append(WallLoad(mesh.name or f"{m}", "mesh", m, force, torque, point, power,
                                  contacts, velocity, omega))
    return loads


def _labels(loads) -> list[str]:
    labels, seen = [], set()
    for load in loads:
        base = re.sub(r"[^A-Za-z0-9_]", "_", f"{'mesh' if load.kind == 'mesh' else 'wall'}_"
                                             f"{load.name}")
        label = base if base not in seen else f"{base}_{load.index}"
        seen.add(label)
        labels.append(label)
    return labels


_SUFFIXES = ("fx", "fy", "fz", "tx", "ty", "tz", "power")


def wall_load_columns(sim) -> tuple[str, ...]:
    """Thermo column names of the wall loads: <label>_fx/fy/fz/tx/ty/tz/power per wall."""
    return tuple(f"{label}_{suffix}" for label in _labels(wall_loads(sim))
                 for suffix in _SUFFIXES)


def plane_loads_tracked(sim) -> bool:
    """Whether the loads on the plane walls are evaluated at each step (plane_wall_loads):
    there are planes, and they move, a mesh exists or loads were asked for."""
    walls = sim.walls
    return bool(len(walls) and (getattr(walls, "track_loads", False)
                                or walls_move_or_meshes(sim)))


def walls_move_or_meshes(sim) -> bool:
    meshes = mesh_walls(sim)
    if meshes is not None and meshes.meshes:
        return True
    return sim.walls.any_moving()


def wall_load_thermo(sim, always: bool = False) -> dict:
    """Thermo columns of the wall loads; empty unless walls move or meshes exist (or
    ``always``)."""
    if not always and not walls_move_or_meshes(sim):
        return {}
    loads = wall_loads(sim)
    row = {}
    for label, load in zip(_labels(loads), loads):
        values = (*load.force.tolist(), *load.torque.tolist(), load.power)
        for suffix, value in zip(_SUFFIXES, values):
            row[f"{label}_{suffix}"] = float(value)
    return row
