"""Prescribed rigid motions of walls: constant velocity, rotation about an axis, vibration.

A motion maps the initial (reference) position x0 of a wall point to its position at time t,

    x(t) = rotation(t) @ x0 + translation(t),

and gives the velocity field of the wall at time t,

    v(x, t) = linear(t) + omega(t) x (x - point(t)).

Positions are computed from the initial geometry and the time (never integrated), so they are
exact, independent of the time step and of restarts. The velocity at the contact point enters the
relative velocity of every particle-wall contact; ``point`` is also the point about which the
torque on a rotating wall is reported (the origin for walls that do not rotate).

* :class:`ConstantVelocity`: x(t) = x0 + v t.
* :class:`Rotation`: rotation by the angle omega t about the axis through ``point`` along
  ``axis`` (right-hand rule; drums, mills, mixers).
* :class:`Vibration`: x(t) = x0 + A (sin(2 pi f t + phase) - sin(phase)) (LIGGGHTS
  ``move/mesh vibrate`` shifted so that the wall is at its given position at t = 0 for every
  phase); phase 0 starts with the largest velocity, phase -pi/2 at rest at the lowest point.

Every motion takes ``start_time`` and ``end_time`` [s] (defaults 0 and never): before
``start_time`` the wall rests at its given position, from there on it moves as if its clock
started then (x(t) uses t - start_time), and from ``end_time`` on it rests where the motion
left it (LIGGGHTS ``fix move/mesh`` given after a ``run`` and removed with ``unfix``).

Specs: :meth:`Motion.to_spec` gives a plain mapping (``{"type": "rotation", "point": [...],
...}``, JSON/TOML-ready) and :func:`motion_from_spec` builds the motion of such a mapping; case
files (``motion = {type = ...}`` tables) and checkpoints both go through these two, and
``motion_from_spec(m.to_spec())`` reproduces ``m`` bit for bit.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numba import njit

from . import validation
from .errors import ValidationError

__all__ = ["Motion", "ConstantVelocity", "Rotation", "Vibration", "rotation_matrix",
           "motion_from_spec", "MOTION_KEYS", "RPM"]

#: |phase| of a vibration must not exceed this [rad] (sin of larger values loses its digits)
PHASE_LIMIT = 1e6
#: rad/s per revolution per minute: omega = rpm * 2 pi / 60
RPM = 2.0 * math.pi / 60.0

_IDENTITY = np.eye(3)
_ZERO = np.zeros(3)


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues' formula)."""
    x, y, z = (float(c) for c in axis)
    c = math.cos(angle)
    s = math.sin(angle)
    t = 1.0 - c
    return np.array([[c + x * x * t, x * y * t - z * s, x * z * t + y * s],
                     [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
                     [z * x * t - y * s, z * y * t + x * s, c + z * z * t]])


def rotate_rows(points, rotation) -> np.ndarray:
    """x R^T for points x (..., 3): (x_0 R_k0 + x_1 R_k1) + x_2 R_k2 per component k, in this
    order, as the compiled motions (:func:`mesh_motion_arrays`) compute it. (Not BLAS nor
    einsum: their sums depend on the CPU's vector kernels, one of them fuses the multiply and
    add, so the loop of quiet steps could not give their bits.)"""
    points = np.asarray(points, dtype=np.float64)
    rotation = np.asarray(rotation, dtype=np.float64)
    return ((points[..., 0:1] * rotation[:, 0] + points[..., 1:2] * rotation[:, 1])
            + points[..., 2:3] * rotation[:, 2])


class Motion:
    """Base class of prescribed rigid wall motions.

    The motions of this module move between ``start_time`` and ``end_time`` (see the module
    docstring); a subclass written elsewhere may override :meth:`transform` and
    :meth:`velocity_field` directly, or implement ``_transform(elapsed)`` and
    ``_velocity_field(elapsed)`` of the time since its start and inherit the time window."""

    #: True for motions with an angular velocity (refused for infinite planes)
    rotates = False
    #: the ``type`` of the motion's spec (:func:`motion_from_spec`)
    spec_type = ""
    #: the motion starts at this time [s] from where the wall is then, and stops at end_time
    start_time = 0.0
    end_time = math.inf

    def _set_window(self, start_time, end_time):
        self.start_time = validation.non_negative("motion start_time", start_time)
        if end_time is None:
            end_time = math.inf
        if isinstance(end_time, bool) or not (isinstance(end_time, (int, float, np.floating))
                                              and float(end_time) > self.start_time):
            raise ValidationError(f"motion end_time = {end_time!r} is out of range: must be a "
                                  f"number > start_time = {self.start_time!r} [s]")
        self.end_time = float(end_time)

    def _window_spec(self) -> dict:
        """The spec keys of the time window (only those that differ from the defaults, so that
        a spec of a motion without a window is as before)."""
        spec = {}
        if self.start_time != 0.0:
            spec["start_time"] = self.start_time
        if self.end_time != math.inf:
            spec["end_time"] = self.end_time
        return spec

    def _window_text(self) -> str:
        return "".join(f", {key}={value!r}" for key, value in self._window_spec().items())

    def _elapsed(self, time: float) -> float:
        """Time the motion has run by ``time`` (0 before its start; frozen after its end)."""
        return min(float(time), self.end_time) - self.start_time

    def moving_at(self, time: float) -> bool:
        """Whether the motion runs at ``time`` (start_time <= time < end_time)."""
        return self.start_time <= time < self.end_time

    def to_spec(self) -> dict:
        """Plain mapping of this motion (``type`` plus its parameters as floats and lists of
        floats); :func:`motion_from_spec` turns it back into an identical motion."""
        raise NotImplementedError

    @property
    def windowed(self) -> bool:
        """Whether a start_time or end_time is set (without, the motion is the plain formula
        of t at every time, t < 0 included)."""
        return self.start_time != 0.0 or self.end_time != math.inf

    def transform(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """(rotation (3, 3), translation (3,)) with x(t) = rotation @ x0 + translation."""
        if not self.windowed:
            return self._transform(float(time))
        elapsed = self._elapsed(time)
        if elapsed <= 0.0:
            return _IDENTITY, _ZERO.copy()
        return self._transform(elapsed)

    def velocity_field(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(linear (3,), omega (3,), point (3,)): v(x) = linear + omega x (x - point)."""
        if not self.windowed:
            return self._velocity_field(float(time))
        if not self.moving_at(time):
            linear, omega, point = self._velocity_field(0.0)
            return _ZERO.copy(), _ZERO.copy(), point
        return self._velocity_field(self._elapsed(time))

    def _transform(self, elapsed: float):
        raise NotImplementedError

    def _velocity_field(self, elapsed: float):
        raise NotImplementedError

    def positions(self, reference_points, time: float) -> np.ndarray:
        """Positions at ``time`` of points whose initial positions are ``reference_points``."""
        rotation, translation = self.transform(time)
        points = np.asarray(reference_points, dtype=np.float64)
        if rotation is _IDENTITY:
            return points + translation
        return rotate_rows(points, rotation) + translation

    def velocity_at(self, points, time: float) -> np.ndarray:
        """Wall velocity at the (current) ``points`` at ``time``."""
        linear, omega, point = self.velocity_field(time)
        points = np.asarray(points, dtype=np.float64)
        return linear + np.cross(omega, points - point)


class ConstantVelocity(Motion):
    """Translation with constant ``velocity`` [m/s]: x(t) = x0 + velocity t."""

    spec_type = "constant_velocity"

    def __init__(self, velocity, *, start_time: float = 0.0, end_time: float = math.inf):
        self.velocity = validation.vector3("motion velocity", velocity)
        self._set_window(start_time, end_time)

    def to_spec(self):
        return {"type": self.spec_type, "velocity": self.velocity.tolist(),
                **self._window_spec()}

    def _transform(self, elapsed):
        return _IDENTITY, self.velocity * elapsed

    def _velocity_field(self, elapsed):
        return self.velocity.copy(), _ZERO.copy(), _ZERO.copy()

    def __repr__(self):
        return f"ConstantVelocity(velocity={tuple(self.velocity.tolist())}{self._window_text()})"


class Rotation(Motion):
    """Rotation about the axis through ``point`` along ``axis`` with ``angular_velocity``
    [rad/s] (positive: counter-clockwise looking against ``axis``, right-hand rule)."""

    rotates = True
    spec_type = "rotation"

    def __init__(self, point, axis, angular_velocity: float, *, start_time: float = 0.0,
                 end_time: float = math.inf):
        self._set_window(start_time, end_time)
        self.point = validation.vector3("rotation point", point)
        axis = validation.vector3("rotation axis", axis)
        length = float(np.linalg.norm(axis))
        if not length > 0.0:
            raise ValidationError(f"rotation axis = {validation.as_written(axis)} must be a "
                                  "non-zero vector")
        # an axis that is a unit vector to rounding (4 ulp) is kept as given: dividing it by its
        # norm again could change it by an ulp, and to_spec -> motion_from_spec (checkpoints)
        # must give back exactly the axis the run used
        self.axis = axis if abs(length - 1.0) <= 4.0 * np.finfo(np.float64).eps \
            else axis / length
        number = angular_velocity
        if isinstance(number, bool):
            raise ValidationError(f"angular_velocity = {number!r} must be a number [rad/s]")
        try:
            number = float(number)
        except (TypeError, ValueError):
            raise ValidationError(f"angular_velocity = {angular_velocity!r} must be a number "
                                  "[rad/s]") from None
        if not math.isfinite(number):
            raise ValidationError(f"angular_velocity = {angular_velocity!r} must be finite")
        self.angular_velocity = number

    @property
    def omega(self) -> np.ndarray:
        """Angular velocity vector [rad/s]."""
        return self.angular_velocity * self.axis

    def to_spec(self):
        return {"type": self.spec_type, "point": self.point.tolist(), "axis": self.axis.tolist(),
                "angular_velocity": self.angular_velocity, **self._window_spec()}

    def _transform(self, elapsed):
        rotation = rotation_matrix(self.axis, self.angular_velocity * elapsed)
        # point - R point, summed in the order of the compiled motions (rotate_rows), not by
        # BLAS (whose sums depend on the CPU's kernel)
        return rotation, self.point - rotate_rows(self.point[None, :], rotation)[0]

    def _velocity_field(self, elapsed):
        return _ZERO.copy(), self.omega, self.point.copy()

    def __repr__(self):
        return (f"Rotation(point={tuple(self.point.tolist())}, axis={tuple(self.axis.tolist())}, "
                f"angular_velocity={self.angular_velocity!r}{self._window_text()})")


class Vibration(Motion):
    """Sinusoidal translation x(t) = x0 + amplitude (sin(2 pi frequency t + phase) - sin(phase)):
    the wall is at its given position at t = 0 and oscillates about x0 - amplitude sin(phase).

    ``amplitude`` is a vector [m], ``frequency`` in Hz, ``phase`` in rad."""

    spec_type = "vibration"

    def __init__(self, amplitude, frequency: float, phase: float = 0.0, *,
                 start_time: float = 0.0, end_time: float = math.inf):
        self.amplitude = validation.vector3("vibration amplitude", amplitude)
        self.frequency = validation.positive("vibration frequency", frequency)
        self.phase = validation.in_range("vibration phase", phase, -PHASE_LIMIT, PHASE_LIMIT)
        self._set_window(start_time, end_time)

    def to_spec(self):
        return {"type": self.spec_type, "amplitude": self.amplitude.tolist(),
                "frequency": self.frequency, "phase": self.phase, **self._window_spec()}

    def _transform(self, elapsed):
        angle = 2.0 * math.pi * self.frequency * elapsed + self.phase
        return _IDENTITY, self.amplitude * (math.sin(angle) - math.sin(self.phase))

    def _velocity_field(self, elapsed):
        circular = 2.0 * math.pi * self.frequency
        angle = circular * elapsed + self.phase
        return self.amplitude * (circular * math.cos(angle)), _ZERO.copy(), _ZERO.copy()

    def __repr__(self):
        return (f"Vibration(amplitude={tuple(self.amplitude.tolist())}, "
                f"frequency={self.frequency!r}, phase={self.phase!r}{self._window_text()})")


def check_motion(name: str, motion, allow_rotation: bool = True):
    """``motion`` must be None or a :class:`Motion` (without rotation for infinite planes)."""
    if motion is None:
        return None
    if not isinstance(motion, Motion):
        raise ValidationError(f"{name} motion = {motion!r} must be a fragdem.motion."
                              "ConstantVelocity, Rotation or Vibration (or None)")
    if motion.rotates and not allow_rotation:
        raise ValidationError(
            f"{name} motion = {motion!r}: an infinite plane cannot rotate (its rotation is not "
            "defined far from the axis); use a mesh wall (Simulation.add_mesh_wall) for rotating "
            "geometry, or ConstantVelocity / Vibration for a plane")
    return motion


# -- specs -----------------------------------------------------------------------------------------
#: keys of each motion type's spec (``type`` first, then the required keys, then optional ones)
MOTION_KEYS = {
    "constant_velocity": ("type", "velocity", "start_time", "end_time"),
    "rotation": ("type", "point", "axis", "angular_velocity", "rpm", "start_time", "end_time"),
    "vibration": ("type", "amplitude", "frequency", "phase", "start_time", "end_time"),
}
_REQUIRED = {"constant_velocity": ("velocity",), "rotation": ("point", "axis"),
             "vibration": ("amplitude", "frequency")}


def _number(name: str, value) -> float:
    """A finite number; booleans are refused (true is not 1 rad/s)."""
    if isinstance(value, (bool, np.bool_)):
        raise ValidationError(f"{name} = {value!r} must be a number")
    return validation.finite(name, value)


def _vector(name: str, value) -> np.ndarray:
    if isinstance(value, (list, tuple)) and any(isinstance(v, (bool, np.bool_)) for v in value):
        raise ValidationError(f"{name} = {value!r} must be three numbers (x, y, z)")
    return validation.vector3(name, value)


def motion_from_spec(spec, where: str = "motion") -> Motion | None:
    """The :class:`Motion` of a spec mapping (None for None); messages name ``where.<key>``.

    * ``{type = "constant_velocity", velocity = [vx, vy, vz]}`` [m/s];
    * ``{type = "rotation", point = [..], axis = [..], angular_velocity = w}`` [rad/s, right-hand
      rule about ``axis``] or ``rpm = n`` instead of ``angular_velocity`` (exactly one of them;
      w = n 2 pi / 60);
    * ``{type = "vibration", amplitude = [..], frequency = f, phase = 0}`` [m, Hz, rad];
    * each also takes ``start_time`` and ``end_time`` [s] (the motion runs between them).
    """
    if spec is None:
        return None
    types = list(MOTION_KEYS)
    if not isinstance(spec, Mapping):
        raise ValidationError(f"{where} = {spec!r} must be a table with type = one of {types}")
    kind = spec.get("type")
    if kind is None:
        raise ValidationError(f"{where}.type is required: choose one of {types}")
    if not isinstance(kind, str) or kind not in MOTION_KEYS:
        raise ValidationError(f"{where}.type = {kind!r} is not allowed: choose one of {types}"
                              + validation.suggestion(str(kind), types))
    allowed = MOTION_KEYS[kind]
    for key in spec:
        if key not in allowed:
            raise ValidationError(f"{where}.{key} is not a known key for type = {kind!r}: "
                                  f"allowed keys are {list(allowed)}"
                                  + validation.suggestion(str(key), allowed))
    for key in _REQUIRED[kind]:
        if spec.get(key) is None:
            raise ValidationError(f"{where}.{key} is required for type = {kind!r}")
    window = {}
    for key in ("start_time", "end_time"):
        if spec.get(key) is not None:
            window[key] = _number(f"{where}.{key}", spec[key])
    start = window.get("start_time", 0.0)
    if not start >= 0.0:
        raise ValidationError(f"{where}.start_time = {spec['start_time']!r} is out of range: "
                              "must be >= 0 [s]")
    if "end_time" in window and not window["end_time"] > start:
        raise ValidationError(f"{where}.end_time = {spec['end_time']!r} is out of range: must "
                              f"be > start_time = {start!r} [s]")
    if kind == "constant_velocity":
        return ConstantVelocity(_vector(f"{where}.velocity", spec["velocity"]), **window)
    if kind == "rotation":
        point = _vector(f"{where}.point", spec["point"])
        axis = _vector(f"{where}.axis", spec["axis"])
        if not float(np.linalg.norm(axis)) > 0.0:
            raise ValidationError(f"{where}.axis = {axis.tolist()} must be a non-zero vector")
        given = {key: spec[key] for key in ("angular_velocity", "rpm") if spec.get(key) is not None}
        if len(given) != 1:
            got = "neither" if not given else " and ".join(f"{key} = {value!r}"
                                                           for key, value in given.items())
            raise ValidationError(f"{where}: give exactly one of angular_velocity [rad/s] or rpm "
                                  f"[revolutions per minute]; got {got}")
        if "rpm" in given:
            omega = _number(f"{where}.rpm", given["rpm"]) * RPM
        else:
            omega = _number(f"{where}.angular_velocity", given["angular_velocity"])
        return Rotation(point, axis, omega, **window)
    amplitude = _vector(f"{where}.amplitude", spec["amplitude"])
    frequency = _number(f"{where}.frequency", spec["frequency"])
    if not frequency > 0.0:
        raise ValidationError(f"{where}.frequency = {spec['frequency']!r} is out of range: must "
                              "be > 0 [Hz]")
    phase = 0.0 if spec.get("phase") is None else _number(f"{where}.phase", spec["phase"])
    if not abs(phase) <= PHASE_LIMIT:
        raise ValidationError(f"{where}.phase = {spec['phase']!r} is out of range: must be in "
                              f"[{-PHASE_LIMIT:g}, {PHASE_LIMIT:g}] [rad]")
    return Vibration(amplitude, frequency, phase, **window)


# -- compiled motions --------------------------------------------------------------------------
# The motions of this module as rows of numbers, evaluated by numba kernels with exactly the
# operations of their methods above (the same bits: tests/test_moving_walls.py), so that the
# mesh and plane walls can be placed at every step inside the loop of quiet steps
# (fragdem.multistep) and without Python work per step elsewhere. A row:
# [kind, start_time, end_time, windowed, a0, a1, a2, b0, b1, b2, c0, c1] with
#   constant velocity: a = velocity;
#   rotation: a = point, b = unit axis, c0 = angular velocity;
#   vibration: a = amplitude, c0 = frequency, c1 = phase.
MOTION_NONE = 0
MOTION_CONSTANT_VELOCITY = 1
MOTION_ROTATION = 2
MOTION_VIBRATION = 3
MOTION_COLUMNS = 12


def motion_row(motion) -> np.ndarray | None:
    """The compiled row of ``motion`` (kind MOTION_NONE for None), or None for a motion of
    another class (a subclass may compute its positions otherwise: it stays in Python)."""
    row = np.zeros(MOTION_COLUMNS)
    if motion is None:
        return row
    kind = type(motion)
    if kind is ConstantVelocity:
        row[0] = MOTION_CONSTANT_VELOCITY
        row[4:7] = motion.velocity
    elif kind is Rotation:
        row[0] = MOTION_ROTATION
        row[4:7] = motion.point
        row[7:10] = motion.axis
        row[10] = motion.angular_velocity
    elif kind is Vibration:
        row[0] = MOTION_VIBRATION
        row[4:7] = motion.amplitude
        row[10] = motion.frequency
        row[11] = motion.phase
    else:
        return None
    row[1] = motion.start_time
    row[2] = motion.end_time
    row[3] = 1.0 if motion.windowed else 0.0
    return row


@njit(cache=True, error_model="numpy")
def motion_transform(row, time, rotation, translation):
    """:meth:`Motion.transform` of the motion of ``row`` at ``time`` into ``rotation`` (3, 3)
    and ``translation`` (3,); returns whether the rotation may differ from the identity."""
    kind = row[0]
    for i in range(3):
        translation[i] = 0.0
        for j in range(3):
            rotation[i, j] = 1.0 if i == j else 0.0
    if kind == MOTION_NONE:
        return False
    elapsed = time
    if row[3] != 0.0:
        # the time window (Motion._elapsed): at rest before the start, frozen after the end
        elapsed = min(time, row[2]) - row[1]
        if elapsed <= 0.0:
            return False
    if kind == MOTION_CONSTANT_VELOCITY:
        for i in range(3):
            translation[i] = row[4 + i] * elapsed
        return False
    if kind == MOTION_VIBRATION:
        # amplitude (sin(2 pi f t + phase) - sin(phase)), as Vibration._transform
        angle = 2.0 * math.pi * row[10] * elapsed + row[11]
        lift = math.sin(angle) - math.sin(row[11])
        for i in range(3):
            translation[i] = row[4 + i] * lift
        return False
    # rotation about the axis through the point: Rodrigues' formula (rotation_matrix), and the
    # translation point - R point in the order of rotate_rows
    x = row[7]
    y = row[8]
    z = row[9]
    angle = row[10] * elapsed
    c = math.cos(angle)
    s = math.sin(angle)
    t = 1.0 - c
    rotation[0, 0] = c + x * x * t
    rotation[0, 1] = x * y * t - z * s
    rotation[0, 2] = x * z * t + y * s
    rotation[1, 0] = y * x * t + z * s
    rotation[1, 1] = c + y * y * t
    rotation[1, 2] = y * z * t - x * s
    rotation[2, 0] = z * x * t - y * s
    rotation[2, 1] = z * y * t + x * s
    rotation[2, 2] = c + z * z * t
    for k in range(3):
        turned = ((row[4] * rotation[k, 0] + row[5] * rotation[k, 1])
                  + row[6] * rotation[k, 2])
        translation[k] = row[4 + k] - turned
    return True


@njit(cache=True, error_model="numpy")
def motion_velocity(row, time, linear, omega, point):
    """:meth:`Motion.velocity_field` of the motion of ``row`` at ``time`` into ``linear``,
    ``omega`` and ``point`` (3,) each (zeros without a motion)."""
    kind = row[0]
    for i in range(3):
        linear[i] = 0.0
        omega[i] = 0.0
        point[i] = 0.0
    if kind == MOTION_NONE:
        return
    if kind == MOTION_ROTATION:
        for i in range(3):
            point[i] = row[4 + i]   # (also at rest, outside the window)
    elapsed = time
    if row[3] != 0.0:
        if not (row[1] <= time < row[2]):
            return
        elapsed = min(time, row[2]) - row[1]
    if kind == MOTION_CONSTANT_VELOCITY:
        for i in range(3):
            linear[i] = row[4 + i]
    elif kind == MOTION_ROTATION:
        for i in range(3):
            omega[i] = row[10] * row[7 + i]
    else:
        circular = 2.0 * math.pi * row[10]
        angle = circular * elapsed + row[11]
        rate = circular * math.cos(angle)
        for i in range(3):
            linear[i] = row[4 + i] * rate


@njit(cache=True, error_model="numpy")
def mesh_motion_arrays(rows, time, body_vertices, body_normals, body_belt, vertex_start,
                       triangle_start, vertices, normals, belt, rotation, translation, linear,
                       omega, point):
    """The world arrays of mesh walls at ``time`` (MeshWallSet._moving_arrays), in place:
    per mesh m with a motion (``rows[m]``, kind not MOTION_NONE) its rotation and translation
    (x = R x0 + d), velocity field, vertices R x0 + d (in the order of rotate_rows), and for a
    rotating one its normals and belt velocities R n0, R b0; the rows of meshes without a
    motion are left as they are (the body arrays)."""
    for m in range(rows.shape[0]):
        if rows[m, 0] == MOTION_NONE:
            continue
        turns = motion_transform(rows[m], time, rotation[m], translation[m])
        motion_velocity(rows[m], time, linear[m], omega[m], point[m])
        turns = turns or rows[m, 0] == MOTION_ROTATION
        for v in range(vertex_start[m], vertex_start[m + 1]):
            for k in range(3):
                if turns:
                    vertices[v, k] = ((body_vertices[v, 0] * rotation[m, k, 0]
                                       + body_vertices[v, 1] * rotation[m, k, 1])
                                      + body_vertices[v, 2] * rotation[m, k, 2]) \
                        + translation[m, k]
                else:
                    vertices[v, k] = body_vertices[v, k] + translation[m, k]
        if turns:
            for t in range(triangle_start[m], triangle_start[m + 1]):
                for k in range(3):
                    normals[t, k] = ((body_normals[t, 0] * rotation[m, k, 0]
                                      + body_normals[t, 1] * rotation[m, k, 1])
                                     + body_normals[t, 2] * rotation[m, k, 2])
                    belt[t, k] = ((body_belt[t, 0] * rotation[m, k, 0]
                                   + body_belt[t, 1] * rotation[m, k, 1])
                                  + body_belt[t, 2] * rotation[m, k, 2])


@njit(cache=True, error_model="numpy")
def plane_motion_arrays(rows, time, origins, constant_velocities, points, velocities):
    """The points and velocities of plane and cylinder walls at ``time`` (WallSet.arrays), in
    place: a wall with a motion (``rows[w]``) at origin + its translation (PlaneWall.position_at)
    with the motion's linear velocity, one without at origin + v t with its constant velocity."""
    rotation = np.empty((3, 3))
    translation = np.empty(3)
    omega = np.empty(3)
    point = np.empty(3)
    for w in range(rows.shape[0]):
        if rows[w, 0] == MOTION_NONE:
            for k in range(3):
                velocities[w, k] = constant_velocities[w, k]
                points[w, k] = origins[w, k] + velocities[w, k] * time
        else:
            motion_transform(rows[w], time, rotation, translation)
            motion_velocity(rows[w], time, velocities[w], omega, point)
            for k in range(3):
                points[w, k] = origins[w, k] + translation[k]
