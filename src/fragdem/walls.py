"""Wall geometry: infinite planes of any orientation, axis-aligned boxes built from planes, and
infinite cylinders (the analytic primitives of LIGGGHTS fix wall/gran).

A :class:`PlaneWall` is one-sided: its normal points into the region where the particles are.
A :class:`CylinderWall` is touched from inside and outside (as LIGGGHTS' xcylinder, ycylinder
and zcylinder primitives: measured with LIGGGHTS 3.8), or from one side only (``side``).
Contacts with walls use the same contact model as particle pairs (LIGGGHTS fix wall/gran):
effective radius R* = R_i, effective mass m* = m_i, the wall's material for Y, nu, e and mu.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass, field, fields

import numpy as np

from . import validation
from .contact.primitives import SHAPE_COLUMNS, SIDE_BOTH, SIDE_INSIDE, SIDE_OUTSIDE
from .errors import ValidationError


class HeldWall:
    """A wall that tells the wall sets holding it when it is edited (``changed()``), so they
    rebuild what they cached of it. The references are weak: a wall keeps no simulation alive,
    and a copy of a wall (copy, pickle) belongs to none. The class sets ``_owners = []``."""

    def _held_by(self, wall_set):
        self._owners.append(weakref.ref(wall_set))

    def _tell_owners(self):
        for owner in list(self._owners):
            wall_set = owner()
            if wall_set is None:
                self._owners.remove(owner)
            else:
                wall_set.changed()

    # set by each wall class: its public fields, whose edits are checked, and an attribute
    # that exists once its construction is complete
    _EDITABLE_FIELDS: frozenset = frozenset()
    _BUILT_MARK = "_owners"

    def __setattr__(self, name, value):
        if name not in self._EDITABLE_FIELDS or self._BUILT_MARK not in self.__dict__:
            object.__setattr__(self, name, value)   # construction, or a derived field
            return
        # An edit: before, a static wall's kernel arrays were made once per run, and an edited
        # point was silently not used. Now it is checked like a new value (and refused with the
        # old value kept), and the wall sets that hold the wall rebuild their arrays and
        # candidates.
        previous = self.__dict__[name]
        object.__setattr__(self, name, value)
        try:
            self._check()
        except Exception:
            object.__setattr__(self, name, previous)
            self._check()
            raise
        self._tell_owners()

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_owners"] = []
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)


@dataclass
class PlaneWall(HeldWall):
    """Infinite plane through ``point`` with unit ``normal`` pointing to the particle side.

    ``velocity`` is a constant translation velocity of the wall [m/s] that enters the relative
    velocity of its contacts (the wall position itself moves with it). ``motion`` is a prescribed
    motion of :mod:`fragdem.motion` instead (``ConstantVelocity`` or ``Vibration``; a plane
    cannot rotate): ``point`` is then the position at time 0.

    A wall may be edited between runs or from a stage (``wall.point = (0, 0, -0.01)``): the new
    value is validated as at construction (an invalid one is refused and the wall keeps its
    old value), and every simulation that holds the wall uses it from its next force
    evaluation on.
    """

    point: tuple
    normal: tuple
    material: str
    velocity: tuple = (0.0, 0.0, 0.0)
    name: str = ""
    motion: object = None
    _point: np.ndarray = field(init=False, repr=False, compare=False)
    _normal: np.ndarray = field(init=False, repr=False, compare=False)
    # the wall sets (simulations) that hold this wall, told when it is edited
    _owners: list = field(init=False, repr=False, compare=False, default_factory=list)

    def __post_init__(self):
        self._check()

    def _check(self):
        """Validate the public fields and derive the unit normal and the point as arrays."""
        point = validation.vector3("wall point", self.point)
        normal = validation.vector3("wall normal", self.normal)
        length = float(np.linalg.norm(normal))
        if not length > 0.0:
            raise ValidationError(f"wall normal = {validation.as_written(self.normal)} must be a "
                                  "non-zero vector")
        velocity = tuple(validation.vector3("wall velocity", self.velocity))
        if not isinstance(self.material, str) or not self.material:
            raise ValidationError(f"wall material = {self.material!r} must be a material name")
        from .motion import check_motion
        motion = check_motion(f"wall {self.name or tuple(self.point)}", self.motion,
                              allow_rotation=False)
        if motion is not None and any(velocity):
            raise ValidationError(f"wall {self.name or tuple(self.point)}: velocity = "
                                  f"{velocity} and motion = {motion!r} are both given; "
                                  "give one of them (motion=ConstantVelocity(v) is velocity=v)")
        # (object.__setattr__: these are the checked values, not edits)
        object.__setattr__(self, "_point", point)
        object.__setattr__(self, "_normal", normal / length)
        object.__setattr__(self, "velocity", velocity)
        object.__setattr__(self, "motion", motion)

    @property
    def moves(self) -> bool:
        return self.motion is not None or any(self.velocity)

    def position_at(self, time: float) -> np.ndarray:
        """The point of the plane at ``time``."""
        if self.motion is not None:
            return self._point + self.motion.transform(time)[1]
        return self._point + np.asarray(self.velocity) * time

    def velocity_at(self, time: float) -> np.ndarray:
        """The (uniform) velocity of the plane at ``time``."""
        if self.motion is not None:
            return self.motion.velocity_field(time)[0]
        return np.asarray(self.velocity, dtype=np.float64)

    @property
    def unit_normal(self) -> np.ndarray:
        return self._normal.copy()

    @property
    def origin(self) -> np.ndarray:
        return self._point.copy()

    def signed_distance(self, points) -> np.ndarray:
        # einsum, not @: a BLAS call would leave BLAS threads spinning on the cores of
        # numba's threads (see fragdem._threads)
        return np.einsum("...j,j->...", np.asarray(points, float) - self._point, self._normal)

    # -- state ----------------------------------------------------------------------------------
    # (_owners: the wall sets holding the wall, which hold it again when it is added to them)
    STATE_ATTRIBUTES = frozenset({"point", "normal", "material", "velocity", "name", "motion",
                                  "_point", "_normal"})
    NOT_IN_STATE = frozenset({"_owners"})

    def state_dict(self) -> dict:
        """``point`` (the origin the kernels use), ``normal`` (as given), ``unit_normal``
        (exactly the unit normal the kernels use), ``velocity`` (float64 3-vectors),
        ``material``, ``name`` and ``motion`` (its :meth:`Motion.to_spec`, None for none;
        a motion without a spec is refused naming the wall)."""
        return {"point": self._point, "normal": np.asarray(self.normal, dtype=np.float64),
                "unit_normal": self._normal, "velocity": np.asarray(self.velocity, np.float64),
                "material": self.material, "name": self.name,
                "motion": motion_spec(self.motion, f"wall {self.name or tuple(self.point)}")}

    @classmethod
    def from_state_dict(cls, state) -> "PlaneWall":
        """The wall of a :meth:`state_dict`, checked as by the constructor, with exactly the
        stored unit normal (it must be the direction of ``normal``)."""
        from .motion import motion_from_spec
        from .state_dict import StateError, StateReader
        state = StateReader.of(state)
        vectors = {name: state.array(name, np.float64, (3,))
                   for name in ("point", "normal", "unit_normal", "velocity")}
        spec = state.json("motion", optional=True)
        try:
            motion = None if spec is None else motion_from_spec(spec, where=state.name("motion"))
        except ValidationError as error:
            raise StateError(str(error)) from None
        wall = cls(point=tuple(vectors["point"].tolist()),
                   normal=tuple(vectors["normal"].tolist()),
                   material=state.value("material", "str"),
                   velocity=tuple(vectors["velocity"].tolist()),
                   name=state.value("name", "str"), motion=motion)
        unit = vectors["unit_normal"]
        if not np.allclose(unit, wall._normal, rtol=0.0, atol=1e-12):
            raise StateError(f"{state.name('unit_normal')} = {unit.tolist()} is not the direction "
                             f"of {state.name('normal')} = {vectors['normal'].tolist()}")
        object.__setattr__(wall, "_normal", unit)   # exactly the normal the saved run used
        return wall


PlaneWall._EDITABLE_FIELDS = frozenset(f.name for f in fields(PlaneWall)
                                       if not f.name.startswith("_"))
PlaneWall._BUILT_MARK = "_normal"

CYLINDER_SIDES = {"both": SIDE_BOTH, "inside": SIDE_INSIDE, "outside": SIDE_OUTSIDE}
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


@dataclass
class CylinderWall(HeldWall):
    """Infinite cylinder of ``radius`` [m] about the axis through ``point`` along ``axis``
    ("x", "y", "z" or a direction vector): LIGGGHTS fix wall/gran primitive xcylinder,
    ycylinder, zcylinder.

    ``side`` says where particles touch it: "both" (LIGGGHTS 3.8: a particle inside and one
    outside are both pushed off the surface, measured), "inside" (a drum or a pipe: particles
    are kept inside, as by a plane's one side) or "outside" (a pillar). The distance of a
    centre to the wall is | r - radius | (r: its distance to the axis; one-sided, the signed
    distance on the particle side), the contact normal radial.

    The geometry never moves, but its surface may: ``angular_velocity`` [rad/s] turns it about
    its axis (right-hand rule about the unit axis; a drum), ``axial_velocity`` [m/s] slides it
    along the axis. The wall velocity of a contact is that of the surface at the contact
    point, omega x (contact point - axis) + axial velocity (LIGGGHTS' ``shear`` keyword on a
    cylinder, measured). Editing a field between runs is validated as for a plane.
    """

    point: tuple
    axis: object
    radius: float
    material: str
    side: str = "both"
    angular_velocity: float = 0.0
    axial_velocity: float = 0.0
    name: str = ""
    _point: np.ndarray = field(init=False, repr=False, compare=False)
    _axis: np.ndarray = field(init=False, repr=False, compare=False)
    _owners: list = field(init=False, repr=False, compare=False, default_factory=list)

    # a cylinder has no translation (its geometry is fixed); the planes' interface
    motion = None

    def __post_init__(self):
        self._check()

    def _label(self) -> str:
        return f"cylinder wall {self.name!r}" if self.name else "cylinder wall"

    def _check(self):
        label = self._label()
        point = validation.vector3(f"{label} point", self.point)
        if isinstance(self.axis, str):
            if self.axis not in _AXES:
                raise ValidationError(f"{label} axis = {self.axis!r} must be 'x', 'y', 'z' or "
                                      "a direction vector")
            axis = np.array(_AXES[self.axis])
        else:
            axis = validation.vector3(f"{label} axis", self.axis)
            length = float(np.linalg.norm(axis))
            if not length > 0.0:
                raise ValidationError(f"{label} axis = {validation.as_written(self.axis)} must "
                                      "be 'x', 'y', 'z' or a non-zero vector")
            axis = axis / length
        radius = validation.positive(f"{label} radius", self.radius)
        if not isinstance(self.material, str) or not self.material:
            raise ValidationError(f"{label} material = {self.material!r} must be a material "
                                  "name")
        validation.choice(f"{label} side", self.side, CYLINDER_SIDES)
        angular = validation.finite(f"{label} angular_velocity", self.angular_velocity)
        axial = validation.finite(f"{label} axial_velocity", self.axial_velocity)
        object.__setattr__(self, "_point", point)
        object.__setattr__(self, "_axis", axis)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "angular_velocity", angular)
        object.__setattr__(self, "axial_velocity", axial)

    @property
    def moves(self) -> bool:
        """Whether its surface moves (its geometry never does)."""
        return self.angular_velocity != 0.0 or self.axial_velocity != 0.0

    @property
    def velocity(self) -> tuple:
        return (0.0, 0.0, 0.0)   # the geometry does not translate

    @property
    def origin(self) -> np.ndarray:
        return self._point.copy()

    @property
    def unit_axis(self) -> np.ndarray:
        return self._axis.copy()

    def position_at(self, time: float) -> np.ndarray:
        return self._point.copy()

    def velocity_at(self, time: float) -> np.ndarray:
        """The velocity of the axis point along the axis (the surface's axial velocity)."""
        return self.axial_velocity * self._axis

    def angular_velocity_vector(self) -> np.ndarray:
        return self.angular_velocity * self._axis

    def shape_row(self) -> np.ndarray:
        """The row of :meth:`WallSet.shapes` (radius, side code, omega R, axial speed)."""
        return np.array([self.radius, CYLINDER_SIDES[self.side],
                         self.angular_velocity * self.radius, self.axial_velocity])

    def signed_distance(self, points) -> np.ndarray:
        """Distance of each point to the surface on the side particles touch: | r - radius |
        with side "both", radius - r inside, r - radius outside (negative: behind it)."""
        relative = np.asarray(points, float) - self._point
        along = np.einsum("...j,j->...", relative, self._axis)
        radial = relative - along[..., None] * self._axis
        distance = np.sqrt(np.einsum("...j,...j->...", radial, radial)) - self.radius
        return {"both": np.abs(distance), "outside": distance,
                "inside": -distance}[self.side]

    # -- state ----------------------------------------------------------------------------------
    STATE_ATTRIBUTES = frozenset({"point", "axis", "radius", "material", "side",
                                  "angular_velocity", "axial_velocity", "name", "_point",
                                  "_axis"})
    NOT_IN_STATE = frozenset({"_owners"})

    def state_dict(self) -> dict:
        """The columns of :meth:`PlaneWall.state_dict` (``point``: the axis point, ``normal``
        and ``unit_normal``: the unit axis the kernels use, ``velocity`` zero, ``motion``
        None) and ``kind`` "cylinder", ``axis_name`` (the axis as given when it was a letter,
        else ""), ``radius``, ``side``, ``angular_velocity``, ``axial_velocity``."""
        return {"point": self._point, "normal": self._axis, "unit_normal": self._axis,
                "velocity": np.zeros(3), "material": self.material, "name": self.name,
                "motion": None, "kind": "cylinder",
                "axis_name": self.axis if isinstance(self.axis, str) else "",
                "radius": float(self.radius), "side": self.side,
                "angular_velocity": float(self.angular_velocity),
                "axial_velocity": float(self.axial_velocity)}

    @classmethod
    def from_state_dict(cls, state) -> "CylinderWall":
        """The wall of a :meth:`state_dict` row, with exactly the stored unit axis."""
        from .state_dict import StateReader
        state = StateReader.of(state)
        point = state.array("point", np.float64, (3,))
        unit = state.array("unit_normal", np.float64, (3,))
        axis_name = state.value("axis_name", "str")
        wall = cls(point=tuple(point.tolist()), axis=axis_name or tuple(unit.tolist()),
                   radius=state.value("radius", "float"),
                   material=state.value("material", "str"), side=state.value("side", "str"),
                   angular_velocity=state.value("angular_velocity", "float"),
                   axial_velocity=state.value("axial_velocity", "float"),
                   name=state.value("name", "str"))
        object.__setattr__(wall, "_axis", unit)
        return wall


CylinderWall._EDITABLE_FIELDS = frozenset(f.name for f in fields(CylinderWall)
                                          if not f.name.startswith("_"))
CylinderWall._BUILT_MARK = "_axis"


def motion_spec(motion, where: str) -> dict | None:
    """The :meth:`Motion.to_spec` of a wall's motion (None for none), refused naming the wall
    when the motion has none (it could not be stored)."""
    if motion is None:
        return None
    try:
        return motion.to_spec()
    except NotImplementedError:
        raise ValidationError(f"{where}: motion {motion!r} cannot be stored in a checkpoint (it "
                              "has no to_spec(); use ConstantVelocity, Rotation or Vibration of "
                              "fragdem.motion)") from None


def wall_label(wall, index: int) -> str:
    """How messages name a wall: "wall 'x_lower'", or "plane wall 3" ("cylinder wall 3")
    without a name."""
    kind = "cylinder" if isinstance(wall, CylinderWall) else "plane"
    return f"wall {wall.name!r}" if wall.name else f"{kind} wall {index}"


def box_walls(lower, upper, material: str, open_top: bool = False, axis_up: int = 2):
    """Planes bounding the box [lower, upper] from inside (5 with ``open_top``)."""
    lower = validation.vector3("box lower", lower)
    upper = validation.vector3("box upper", upper)
    if not np.all(upper > lower):
        raise ValidationError(f"box upper = {tuple(upper)} must exceed lower = {tuple(lower)} "
                              "along every axis")
    walls = []
    names = "xyz"
    for axis in range(3):
        normal = np.zeros(3)
        normal[axis] = 1.0
        walls.append(PlaneWall(point=tuple(lower), normal=tuple(normal), material=material,
                               name=f"{names[axis]}_lower"))
        if open_top and axis == axis_up:
            continue
        walls.append(PlaneWall(point=tuple(upper), normal=tuple(-normal), material=material,
                               name=f"{names[axis]}_upper"))
    return walls


class WallSet:
    """Flat arrays of all plane and cylinder walls for the kernels (one column of the particle
    wall history per wall, in the order added). A cylinder's row holds its axis point as the
    point, its unit axis as the normal, a zero velocity, and its shape in :meth:`shapes`."""

    def __init__(self):
        self.walls: list[PlaneWall] = []
        self._cache = None
        self._static = False
        self.version = 0   # changes with every added or edited wall
        self._any_moving = (-1, False)   # (version, any wall moves)

    def __len__(self):
        return len(self.walls)

    def add(self, wall):
        if not isinstance(wall, (PlaneWall, CylinderWall)):
            raise ValidationError(f"wall = {wall!r} must be a fragdem.PlaneWall or "
                                  "fragdem.CylinderWall")
        self.walls.append(wall)
        wall._held_by(self)
        self.changed()

    def arrays(self, material_index, time: float):
        """(points, normals, velocities, material indices) at ``time`` (planes translate with
        their ``velocity`` or follow their ``motion``).

        Static walls are converted once and the arrays reused (call ``changed()`` after
        editing a wall)."""
        if self._cache is not None and (self._static or self.arrays_time == time):
            # (moving walls: the arrays of this time already made, e.g. for the pair kernel
            # and then the wall loads of one evaluation)
            return self._cache
        count = len(self.walls)
        points = np.zeros((count, 3))
        normals = np.zeros((count, 3))
        velocities = np.zeros((count, 3))
        materials = np.zeros(count, np.int32)
        moving = False
        for w, wall in enumerate(self.walls):
            if wall.motion is not None:
                moving = True
                points[w] = wall.position_at(time)
                velocities[w] = wall.velocity_at(time)
            else:
                velocities[w] = wall.velocity
                points[w] = wall.origin + velocities[w] * time
            normals[w] = (wall.unit_axis if isinstance(wall, CylinderWall)
                          else wall.unit_normal)
            materials[w] = material_index(wall.material)
        self._static = not (moving or np.any(velocities))
        self._cache = (points, normals, velocities, materials)
        self.arrays_time = time   # the time of the last arrays (wall loads use their velocities)
        return self._cache

    def motion_arguments(self):
        """(motion rows, points at time 0, velocities of the walls without a motion) for
        :func:`fragdem.motion.plane_motion_arrays`, with which the loop of quiet steps places
        the planes at each of its steps (the same numbers as :meth:`arrays`); None where a
        motion is not one of fragdem.motion's (it is placed by its own methods)."""
        from .motion import motion_row
        cached = getattr(self, "_motion_arguments", None)
        if cached is None or cached[0] != self.version:
            rows = [motion_row(wall.motion) for wall in self.walls]
            arguments = None
            if not any(row is None for row in rows):
                arguments = (np.ascontiguousarray(np.array(rows).reshape(-1, 12)),
                             np.array([wall.origin for wall in self.walls]).reshape(-1, 3),
                             np.array([np.zeros(3) if wall.motion is not None
                                       else np.asarray(wall.velocity, dtype=np.float64)
                                       for wall in self.walls]).reshape(-1, 3))
            cached = (self.version, arguments)
            self._motion_arguments = cached
        return cached[1]

    def changed_time(self):
        """The arrays of moving walls were placed at another time than ``arrays_time`` (by
        the loop of quiet steps): :meth:`arrays` makes them anew at its next call."""
        if not self._static:
            self._cache = None

    def static_arrays(self) -> bool:
        """Whether the last :meth:`arrays` are those of every time (no wall moves)."""
        return self._cache is not None and self._static

    def any_moving(self) -> bool:
        """Whether a wall moves (asked at every force evaluation: remembered per version)."""
        if self._any_moving[0] != self.version:
            self._any_moving = (self.version, any(wall.moves for wall in self.walls))
        return self._any_moving[1]

    def moving(self) -> np.ndarray:
        """Per wall: whether its geometry moves (prescribed motion or a velocity; a cylinder's
        geometry never does, whatever its surface does)."""
        return np.array([wall.moves and not isinstance(wall, CylinderWall)
                         for wall in self.walls], np.bool_)

    def shapes(self) -> np.ndarray:
        """(W, SHAPE_COLUMNS) float64: per wall the cylinder radius (0: a plane), the side code,
        the surface speed omega R and the axial speed (zeros for a plane). Remembered per
        version."""
        cached = getattr(self, "_shapes", None)
        if cached is None or cached[0] != self.version:
            shapes = np.zeros((len(self.walls), SHAPE_COLUMNS))
            for w, wall in enumerate(self.walls):
                if isinstance(wall, CylinderWall):
                    shapes[w] = wall.shape_row()
            cached = (self.version, shapes)
            self._shapes = cached
        return cached[1]

    def has_cylinders(self) -> bool:
        return any(isinstance(wall, CylinderWall) for wall in self.walls)

    def changed(self):
        self._cache = None
        self.version += 1

    # -- state ----------------------------------------------------------------------------------
    # the walls and the wall-load bookkeeping (track_loads, loads_tracked: fragdem.mesh;
    # arrays_time: the time of the last arrays) are state; the rest is derived from the walls
    STATE_ATTRIBUTES = frozenset({"walls", "track_loads", "loads_tracked", "arrays_time"})
    NOT_IN_STATE = frozenset({"_cache", "_static", "version", "_any_moving", "_shapes",
                              "_motion_arguments"})
    WALL_COLUMNS = ("point", "normal", "unit_normal", "velocity", "material", "name", "motion")
    # the columns added when a cylinder is among the walls (a plane's row: kind "plane")
    CYLINDER_COLUMNS = ("kind", "axis_name", "radius", "side", "angular_velocity",
                        "axial_velocity")
    _PLANE_ROW = {"kind": "plane", "axis_name": "", "radius": 0.0, "side": "both",
                  "angular_velocity": 0.0, "axial_velocity": 0.0}

    def state_dict(self) -> dict:
        """A table with a row per wall: the columns of :meth:`PlaneWall.state_dict` (vectors
        as (n, 3) float64 arrays, the others as lists), and ``track_loads``,
        ``loads_tracked``, ``arrays_time`` (None: no arrays made yet)."""
        walls = [wall.state_dict() for wall in self.walls]
        state = {}
        for name in self.WALL_COLUMNS:
            values = [wall[name] for wall in walls]
            state[name] = values if name in ("material", "name", "motion") else \
                np.array(values, dtype=np.float64).reshape(-1, 3)
        if self.has_cylinders():
            # (only then: the state of plane walls is as it was before cylinders)
            for name in self.CYLINDER_COLUMNS:
                values = [wall.get(name, self._PLANE_ROW[name]) for wall in walls]
                state[name] = values if name in ("kind", "axis_name", "side") else \
                    np.array(values, dtype=np.float64)
        state.update(track_loads=bool(getattr(self, "track_loads", False)),
                     loads_tracked=bool(getattr(self, "loads_tracked", False)),
                     arrays_time=getattr(self, "arrays_time", None))
        return state

    def load_state_dict(self, state):
        """Put the walls of a :meth:`state_dict` into this empty set (``motion``,
        ``track_loads``, ``loads_tracked`` and ``arrays_time`` may be absent: states written
        before they existed)."""
        from .state_dict import StateError, StateReader
        state = StateReader.of(state)
        if self.walls:
            raise StateError(f"{state.name()}: load_state_dict needs an empty wall set (this "
                             f"one holds {len(self.walls)} walls)")
        count = len(state.strings("material"))
        state.strings("name", count)
        for name in ("point", "normal", "unit_normal", "velocity"):
            state.array(name, np.float64, (count, 3))
        motions = state.json("motion", optional=True)
        if motions is not None and (not isinstance(motions, (list, tuple))
                                    or len(motions) != count):
            raise StateError(f"{state.name('motion', 'array')} must be a list of {count} "
                             "motion specs or None")
        kinds = state.strings("kind", count, optional=True) or ["plane"] * count
        if kinds.count("plane") != count:
            state.strings("axis_name", count)
            state.strings("side", count)
            for name in ("radius", "angular_velocity", "axial_velocity"):
                state.array(name, np.float64, (count,))
        for index, kind in enumerate(kinds):
            if kind not in ("plane", "cylinder"):
                raise StateError(f"{state.name('kind', 'array')}[{index}] = {kind!r} must be "
                                 "'plane' or 'cylinder'")
            wall_class = CylinderWall if kind == "cylinder" else PlaneWall
            self.add(wall_class.from_state_dict(state.row(index)))
        for name in ("track_loads", "loads_tracked"):
            value = state.value(name, "bool", optional=True)
            if value is not None:
                setattr(self, name, value)
        arrays_time = state.value("arrays_time", "float", optional=True)
        if arrays_time is not None:
            self.arrays_time = arrays_time
