"""VTK output for ParaView: particle frames, wall geometry and a time series (``.pvd``).

* :func:`write_particles_vtu` writes one frame as a VTK unstructured grid (``.vtu``, via meshio):
  every particle is a point with one ``vertex`` cell, and per-particle arrays (``id``,
  ``material``, ``radius``, ``velocity``, ``psd`` ...) are point data.  In ParaView, use the
  *Point Gaussian* representation (or the *Glyph* filter with scale array ``radius``) to see the
  spheres.
* :func:`write_walls_vtu` writes plane walls as finite quads (or polygons clipped to a box) and
  triangle meshes (cell type ``triangle``), with a ``wall_id`` cell array and optionally
  ``material`` and ``velocity`` (the wall velocity at each cell centre) cell arrays.
* :class:`VTKSeries` keeps a folder of frames ``<prefix>_000000.vtu`` ... and the collection file
  ``<prefix>.pvd`` that lists them with their simulation times; open the ``.pvd`` in ParaView.
  Its frames are particles (:meth:`VTKSeries.add_frame`) or walls
  (:meth:`VTKSeries.add_walls_frame`).

:class:`fragdem.outputs.VTKWriter` uses these: particles as the series ``particles.pvd``; the
static walls (plane walls without velocity or motion, mesh walls without motion) once as
``walls.vtu``; the moving walls (plane walls with a velocity or motion, mesh walls with a motion)
at every frame, at their position at the frame's time, as the series ``walls.pvd``
(``walls_000000.vtu`` ...), so that ParaView shows them moving with the particles.

All files are written atomically (:mod:`fragdem.io.atomic`).
"""
from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import meshio
import numpy as np

from .. import validation
from ..errors import ValidationError
from .atomic import atomic_path, atomic_write

__all__ = ["write_particles_vtu", "write_walls_vtu", "VTKSeries", "COMPRESSIONS"]

#: Allowed values of the ``compression`` argument (``None``: uncompressed base64 binary).
COMPRESSIONS = ("zlib", "lzma", None)

# dtypes that the VTK XML format (and meshio) can store; others are converted or refused
_VTK_KINDS = {"f", "i", "u"}


def _positions(value, name: str = "positions") -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be an array of shape (n, 3) of numbers") from None
    if array.ndim == 1 and array.size == 0:
        array = array.reshape(0, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValidationError(f"{name} has shape {array.shape}: must be (n, 3)")
    return np.ascontiguousarray(array)


def _data_array(name: str, value, count: int, what: str) -> np.ndarray:
    if not isinstance(name, str) or not name or name != name.strip():
        raise ValidationError(f"{what} name {name!r} must be a non-empty string without "
                              f"leading or trailing spaces")
    array = np.asarray(value)
    if array.dtype == np.bool_:
        array = array.astype(np.uint8)
    elif array.dtype == np.float16:
        array = array.astype(np.float32)
    if array.dtype.kind not in _VTK_KINDS:
        raise ValidationError(f"{what} {name!r} has dtype {array.dtype}: must be integer, "
                              f"float or bool")
    if array.ndim == 2 and array.shape[1] == 0 or array.ndim not in (1, 2):
        raise ValidationError(f"{what} {name!r} has shape {array.shape}: must be ({count},) or "
                              f"({count}, k) with k >= 1")
    if array.shape[0] != count:
        raise ValidationError(f"{what} {name!r} has {array.shape[0]} rows: must have {count} "
                              f"(one per {'particle' if what == 'point_data' else 'item'})")
    # the file header declares one byte order, so store every array in the native one
    return np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("="))


def _compression(value) -> str | None:
    if value not in COMPRESSIONS:
        raise ValidationError(f"compression = {value!r} is not allowed: choose one of "
                              f"{list(COMPRESSIONS)}")
    return value


def _write_mesh(path, mesh: meshio.Mesh, compression: str | None, empty: bool) -> Path:
    target = Path(path)
    if target.suffix != ".vtu":
        raise ValidationError(f"path = {str(path)!r} must end with '.vtu'")
    # meshio's compressed writer emits a malformed block header for zero-length arrays, so an
    # empty frame is written as plain (uncompressed) base64 binary, which VTK reads fine.
    with atomic_path(target, ".vtu") as temporary:
        meshio.write(temporary, mesh, file_format="vtu", binary=True,
                     compression=None if empty else compression)
    return target


def write_particles_vtu(path: str | os.PathLike, positions,
                        point_data: Mapping[str, np.ndarray] | None = None, *,
                        compression: str | None = "zlib") -> Path:
    """Write one particle frame to ``path`` (``.vtu``) atomically and return the path.

    ``positions`` has shape (n, 3); ``point_data`` maps names to arrays of shape (n,), (n, 3) or
    (n, k) (integer, float or bool; bool is stored as uint8).  Each particle is one ``vertex``
    cell, so ParaView shows it in every representation.  n = 0 gives a valid empty frame.
    """
    points = _positions(positions)
    count = points.shape[0]
    data = {name: _data_array(name, value, count, "point_data")
            for name, value in (point_data or {}).items()}
    cells = [meshio.CellBlock("vertex", np.arange(count, dtype=np.int64).reshape(count, 1))]
    mesh = meshio.Mesh(points, cells, point_data=data)
    return _write_mesh(path, mesh, _compression(compression), empty=count == 0)


# ----------------------------------------------------------------------------------------------
# walls


def _tangents(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors u, v with u x v = normal (normal must be a unit vector)."""
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(normal)))] = 1.0
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    return u, v


def _unit_normal(name: str, value) -> np.ndarray:
    normal = validation.vector3(name, value)
    length = float(np.linalg.norm(normal))
    if not length > 0.0:
        raise ValidationError(f"{name} = {value!r} must be a non-zero vector")
    return normal / length


def _clip_polygon(polygon: list[np.ndarray], axis: int, limit: float, keep_below: bool,
                  tolerance: float) -> list[np.ndarray]:
    """Sutherland-Hodgman clip of a convex polygon by the half-space x[axis] <= / >= limit."""
    def inside_distance(p: np.ndarray) -> float:
        return (limit - p[axis]) if keep_below else (p[axis] - limit)

    result: list[np.ndarray] = []
    count = len(polygon)
    for i in range(count):
        current, following = polygon[i], polygon[(i + 1) % count]
        d_current, d_following = inside_distance(current), inside_distance(following)
        current_in, following_in = d_current >= -tolerance, d_following >= -tolerance
        if current_in:
            result.append(current)
        if current_in != following_in:
            t = d_current / (d_current - d_following)
            result.append(current + t * (following - current))
    return result


_SQUARE = ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0))


def _plane_polygon(index: int, point, normal, extent, fallback=None) -> np.ndarray:
    """Corners (k, 3), counter-clockwise about the normal, of a finite piece of a plane.

    ``fallback`` (a half size, only with bounds): the square of that half size centred on
    ``point`` where the plane does not cut the bounds in an area (instead of an error)."""
    where = f"walls[{index}]"
    centre = validation.vector3(f"{where} point", point)
    unit = _unit_normal(f"{where} normal", normal)
    u, v = _tangents(unit)
    if fallback is not None:
        fallback = validation.positive(f"{where} half_size", fallback)
    if np.ndim(extent) == 0:
        half = validation.positive(f"{where} half_size", extent)
        return np.array([centre + half * (a * u + b * v) for a, b in _SQUARE])
    try:
        bounds = np.asarray(extent, dtype=np.float64)
    except (TypeError, ValueError):
        bounds = None
    if bounds is None or bounds.shape != (2, 3) or not np.all(np.isfinite(bounds)):
        raise ValidationError(f"{where} bounds = {extent!r} must be a half size > 0 or finite "
                              f"axis-aligned bounds ((xmin, ymin, zmin), (xmax, ymax, zmax))")
    low, high = bounds
    if np.any(low > high):
        raise ValidationError(f"{where} bounds = {extent!r}: every minimum must be <= its maximum")
    box_centre = 0.5 * (low + high)
    diagonal = float(np.linalg.norm(high - low))
    # a square that covers the box section, centred on the box centre projected onto the plane
    start = box_centre - float(np.dot(box_centre - centre, unit)) * unit
    half = diagonal + 1.0 if diagonal == 0.0 else 2.0 * diagonal
    polygon = [start + half * (a * u + b * v) for a, b in _SQUARE]
    tolerance = 1e-9 * max(diagonal, float(np.max(np.abs(bounds))), 1e-300)
    for axis in range(3):
        polygon = _clip_polygon(polygon, axis, float(low[axis]), False, tolerance)
        polygon = _clip_polygon(polygon, axis, float(high[axis]), True, tolerance)
        if not polygon:
            break
    corners: list[np.ndarray] = []
    for corner in polygon:  # drop repeated corners produced by clipping through a vertex
        if not corners or np.linalg.norm(corner - corners[-1]) > tolerance:
            corners.append(corner)
    if len(corners) > 1 and np.linalg.norm(corners[0] - corners[-1]) <= tolerance:
        corners.pop()
    area = 0.0
    if len(corners) >= 3:
        for i in range(1, len(corners) - 1):
            area += 0.5 * float(np.dot(np.cross(corners[i] - corners[0],
                                                corners[i + 1] - corners[0]), unit))
    if len(corners) < 3 or not area > tolerance * max(diagonal, 1e-300):
        if fallback is not None:
            return np.array([centre + fallback * (a * u + b * v) for a, b in _SQUARE])
        raise ValidationError(f"{where}: the plane through {centre.tolist()} with normal "
                              f"{unit.tolist()} does not cut the bounds {bounds.tolist()} in an "
                              f"area")
    return np.array(corners)


def _triangle_mesh(index: int, vertices, triangles) -> tuple[np.ndarray, np.ndarray]:
    where = f"walls[{index}]"
    points = _positions(vertices, f"{where} vertices")
    if not np.all(np.isfinite(points)):
        raise ValidationError(f"{where} vertices must be finite")
    faces = np.asarray(triangles)
    if faces.size == 0:
        faces = faces.reshape(0, 3).astype(np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise ValidationError(f"{where} triangles has shape {faces.shape} and dtype {faces.dtype}:"
                              f" must be integers of shape (t, 3)")
    if faces.size and (faces.min() < 0 or faces.max() >= len(points)):
        raise ValidationError(f"{where} triangles refer to vertex indices outside "
                              f"[0, {len(points) - 1}]")
    return points, faces.astype(np.int64)


def _per_wall_integers(name: str, values, count: int) -> np.ndarray:
    try:
        array = np.asarray(values)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (count,) or (count and array.dtype.kind not in "iu"):
        raise ValidationError(f"{name} = {values!r} must be one integer per wall ({count})")
    if count and (array.min() < np.iinfo(np.int32).min or array.max() > np.iinfo(np.int32).max):
        raise ValidationError(f"{name} = {values!r} must fit 32-bit integers")
    return array.astype(np.int32)


def _velocity_fields(values, count: int) -> np.ndarray:
    """(count, 3, 3): (linear, omega, point) of every wall's rigid velocity field."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) \
            or len(values) != count:
        raise ValidationError(f"velocities = {values!r} must be a list with one entry per wall "
                              f"({count})")
    fields = np.zeros((count, 3, 3))
    for index, value in enumerate(values):
        if value is None:
            continue
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            array = None
        if array is None or array.shape not in ((3,), (3, 3)) or not np.all(np.isfinite(array)):
            raise ValidationError(f"velocities[{index}] = {value!r} must be None, a finite "
                                  f"velocity (3,) or a rigid velocity field (linear, omega, "
                                  f"point) of three finite 3-vectors")
        if array.shape == (3,):
            fields[index, 0] = array
        else:
            fields[index] = array
    return fields


def write_walls_vtu(path: str | os.PathLike, walls: Sequence, *, wall_ids=None, materials=None,
                    velocities=None, compression: str | None = "zlib") -> Path:
    """Write wall geometry to ``path`` (``.vtu``) atomically and return the path.

    Each item of ``walls`` is one of

    * ``(point, normal, half_size)``: a square of half size ``half_size`` centred on ``point``
      (a point of the plane) and perpendicular to ``normal``;
    * ``(point, normal, bounds)`` with ``bounds = ((xmin, ymin, zmin), (xmax, ymax, zmax))``: the
      part of the plane inside that axis-aligned box (a quad for axis-aligned planes, a polygon
      split into triangles otherwise);
    * ``(point, normal, bounds, half_size)``: as ``(point, normal, bounds)``, but where the plane
      does not cut the box in an area (a moving wall that left it), the square of
      ``(point, normal, half_size)`` instead of an error;
    * ``(vertices, triangles)``: a triangle mesh, ``vertices`` (m, 3) and ``triangles`` (t, 3)
      integer indices into ``vertices``; its triangles are written in their order.

    Plane pieces are oriented counter-clockwise about their normal, so the VTK cell normal is the
    wall normal.  Cell arrays: ``wall_id``, the index of the item in ``walls`` or
    ``wall_ids[item]``; with ``materials`` (one integer per item), ``material``; with
    ``velocities`` (one per item: None for zero, a velocity (3,), or a rigid velocity field
    ``(linear, omega, point)`` meaning v(x) = linear + omega x (x - point)), ``velocity``: that
    velocity at the centre (mean of the corners) of each cell.
    """
    point_blocks: list[np.ndarray] = []
    quads: list[np.ndarray] = []
    quad_owner: list[int] = []
    triangle_blocks: list[np.ndarray] = []
    triangle_owner: list[np.ndarray] = []
    offset = 0
    if isinstance(walls, (str, bytes)) or not isinstance(walls, Sequence):
        raise ValidationError(f"walls = {walls!r} must be a list of walls")
    count = len(walls)
    ids = np.arange(count, dtype=np.int32) if wall_ids is None \
        else _per_wall_integers("wall_ids", wall_ids, count)
    material_ids = None if materials is None else _per_wall_integers("materials", materials,
                                                                     count)
    fields = None if velocities is None else _velocity_fields(velocities, count)
    for index, wall in enumerate(walls):
        if not isinstance(wall, Sequence) or isinstance(wall, (str, bytes)) \
                or len(wall) not in (2, 3, 4):
            raise ValidationError(f"walls[{index}] = {wall!r} must be (point, normal, half_size),"
                                  f" (point, normal, bounds), (point, normal, bounds, half_size)"
                                  f" or (vertices, triangles)")
        if len(wall) >= 3:
            corners = _plane_polygon(index, *wall)
            point_blocks.append(corners)
            k = len(corners)
            if k == 4:
                quads.append(offset + np.arange(4))
                quad_owner.append(index)
            else:
                fan = np.arange(1, k - 1)
                triangle_blocks.append(offset + np.stack([np.zeros_like(fan), fan, fan + 1],
                                                         axis=1))
                triangle_owner.append(np.full(k - 2, index))
            offset += k
        else:
            points, faces = _triangle_mesh(index, *wall)
            point_blocks.append(points)
            triangle_blocks.append(offset + faces)
            triangle_owner.append(np.full(len(faces), index))
            offset += len(points)
    points = np.concatenate(point_blocks) if point_blocks else np.zeros((0, 3))
    blocks = []   # (cell type, connectivity, owning item of each cell)
    if quads:
        blocks.append(("quad", np.array(quads, dtype=np.int64),
                       np.array(quad_owner, dtype=np.int64)))
    if triangle_blocks or not quads:
        connectivity = np.concatenate(triangle_blocks) if triangle_blocks \
            else np.zeros((0, 3), np.int64)
        owner = np.concatenate(triangle_owner) if triangle_owner else np.zeros(0, np.int64)
        blocks.append(("triangle", connectivity.astype(np.int64).reshape(-1, 3),
                       owner.astype(np.int64)))
    cells = [meshio.CellBlock(kind, connectivity) for kind, connectivity, _ in blocks]
    cell_data = {"wall_id": [ids[owner] for _, _, owner in blocks]}
    if material_ids is not None:
        cell_data["material"] = [material_ids[owner] for _, _, owner in blocks]
    if fields is not None:
        cell_data["velocity"] = []
        for _, connectivity, owner in blocks:
            centres = points[connectivity].mean(axis=1) if len(connectivity) \
                else np.zeros((0, 3))
            linear, omega, point = fields[owner, 0], fields[owner, 1], fields[owner, 2]
            cell_data["velocity"].append(np.ascontiguousarray(
                linear + np.cross(omega, centres - point)).reshape(-1, 3))
    mesh = meshio.Mesh(points, cells, cell_data=cell_data)
    return _write_mesh(path, mesh, _compression(compression), empty=len(points) == 0)


# ----------------------------------------------------------------------------------------------
# time series


_PREFIX_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class VTKSeries:
    """A folder of frames ``<prefix>_NNNNNN.vtu`` and their collection ``<prefix>.pvd``.

    ``add_frame`` (particles) or ``add_walls_frame`` (wall geometry) writes the next frame and
    then rewrites the ``.pvd`` (atomically), so the collection is valid at every moment and lists
    only complete frames.  Frame times must increase strictly.

    With ``resume=False`` a new, empty collection is written at once: an old ``.pvd`` of the same
    name is replaced and the old frame files of this prefix are removed (a shorter new run would
    otherwise leave frames of the old one beside its own, which a file-series reader mixes).  With
    ``resume=True`` an existing ``.pvd`` is read and new frames continue after its last frame
    number and time; call :meth:`truncate_after` first if the run restarts from an earlier time.
    """

    def __init__(self, directory: str | os.PathLike, prefix: str = "particles", *,
                 resume: bool = False, compression: str | None = "zlib",
                 digits: int = 6) -> None:
        if not isinstance(prefix, str) or not _PREFIX_PATTERN.match(prefix):
            raise ValidationError(f"prefix = {prefix!r} must be a non-empty file name made of "
                                  f"letters, digits, '_', '-' and '.'")
        self._directory = Path(directory)
        self._prefix = prefix
        self._compression = _compression(compression)
        self._digits = validation.integer_at_least("digits", digits, 1)
        self._frame_pattern = re.compile(rf"^{re.escape(prefix)}_(\d+)\.vtu$")
        self._frames: list[tuple[float, str]] = []
        self._next_index = 0
        self._directory.mkdir(parents=True, exist_ok=True)
        if resume and self.pvd_path.exists():
            self._frames = self._read_pvd()
            self._next_index = self._index_after(self._frames)
        else:
            self._write_pvd()
            for stale in self._directory.iterdir():
                if self._frame_pattern.match(stale.name):
                    stale.unlink()

    # -- properties ----------------------------------------------------------------------------

    @property
    def directory(self) -> Path:
        return self._directory

    @property
    def prefix(self) -> str:
        return self._prefix

    @property
    def pvd_path(self) -> Path:
        """The collection file ``<directory>/<prefix>.pvd``."""
        return self._directory / f"{self._prefix}.pvd"

    @property
    def frames(self) -> list[tuple[float, str]]:
        """(simulation time, file name relative to :attr:`directory`) of every listed frame."""
        return list(self._frames)

    @property
    def next_index(self) -> int:
        """Number of the next frame file."""
        return self._next_index

    @property
    def last_time(self) -> float | None:
        """Time of the last listed frame, or None when there is none."""
        return self._frames[-1][0] if self._frames else None

    def __len__(self) -> int:
        return len(self._frames)

    # -- writing -------------------------------------------------------------------------------

    def frame_name(self, index: int) -> str:
        """File name of frame number ``index``."""
        return f"{self._prefix}_{index:0{self._digits}d}.vtu"

    def add_frame(self, time: float, positions,
                  point_data: Mapping[str, np.ndarray] | None = None) -> Path:
        """Write the next frame at simulation ``time``, update the ``.pvd`` and return the path."""
        return self._add(time, lambda path: write_particles_vtu(
            path, positions, point_data, compression=self._compression))

    def add_walls_frame(self, time: float, walls: Sequence, **options) -> Path:
        """Write the next frame as wall geometry at simulation ``time`` (``walls`` and the
        keywords ``wall_ids``, ``materials``, ``velocities`` as for :func:`write_walls_vtu`),
        update the ``.pvd`` and return the path."""
        if "compression" in options:
            raise ValidationError("give compression to VTKSeries(...), not to add_walls_frame")
        return self._add(time, lambda path: write_walls_vtu(
            path, walls, compression=self._compression, **options))

    def _add(self, time: float, write) -> Path:
        time = validation.finite("time", time)
        last = self.last_time
        if last is not None and not time > last:
            raise ValidationError(f"time = {time!r} is out of range: must be > {last!r}, the "
                                  f"time of the last frame (call truncate_after to rewrite the "
                                  f"series from an earlier time)")
        name = self.frame_name(self._next_index)
        path = write(self._directory / name)
        self._frames.append((time, name))
        self._next_index += 1
        self._write_pvd()
        return path

    def truncate_after(self, time: float, *, inclusive: bool = True,
                       remove_files: bool = True) -> int:
        """Drop the frames at ``time`` and later (only later ones if ``inclusive=False``).

        Use this when a run resumes from a checkpoint taken at ``time``: frames the killed run
        wrote after the checkpoint are removed from the ``.pvd`` (rewritten atomically) and, with
        ``remove_files``, their ``.vtu`` files are deleted.  Numbering continues after the last
        kept frame.  Returns the number of frames dropped.
        """
        time = validation.finite("time", time)
        keep = [(t, f) for t, f in self._frames if (t < time if inclusive else t <= time)]
        dropped = [f for t, f in self._frames if (t >= time if inclusive else t > time)]
        if not dropped:
            return 0
        self._frames = keep
        self._next_index = self._index_after(keep)
        self._write_pvd()
        if remove_files:
            for name in dropped:
                try:
                    (self._directory / name).unlink()
                except FileNotFoundError:
                    pass
        return len(dropped)

    # -- the collection file -------------------------------------------------------------------

    def _index_after(self, frames: list[tuple[float, str]]) -> int:
        indices = [int(m.group(1)) for _, f in frames if (m := self._frame_pattern.match(f))]
        return max(indices) + 1 if indices else len(frames)

    def _write_pvd(self) -> None:
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        collection = ET.SubElement(root, "Collection")
        for time, name in self._frames:
            ET.SubElement(collection, "DataSet", timestep=repr(time), group="", part="0",
                          file=name)
        ET.indent(root)
        with atomic_write(self.pvd_path, "wb") as handle:
            ET.ElementTree(root).write(handle, encoding="utf-8", xml_declaration=True)
            handle.write(b"\n")

    def _read_pvd(self) -> list[tuple[float, str]]:
        path = self.pvd_path
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as error:
            raise ValidationError(f"cannot resume: {str(path)!r} is not valid XML ({error})") \
                from None
        collection = root.find("Collection")
        if root.tag != "VTKFile" or root.get("type") != "Collection" or collection is None:
            raise ValidationError(f"cannot resume: {str(path)!r} is not a VTK collection (.pvd)")
        frames = []
        for number, entry in enumerate(collection.findall("DataSet")):
            name, stamp = entry.get("file"), entry.get("timestep")
            try:
                time = float(stamp)
            except (TypeError, ValueError):
                time = math.nan
            if not name or not math.isfinite(time):
                raise ValidationError(f"cannot resume: DataSet {number} of {str(path)!r} needs a "
                                      f"file and a finite timestep, got file={name!r}, "
                                      f"timestep={stamp!r}")
            frames.append((time, name))
        frames.sort(key=lambda frame: frame[0])
        for (t0, _), (t1, name) in zip(frames, frames[1:]):
            if t1 == t0:
                raise ValidationError(f"cannot resume: {str(path)!r} lists two frames at time "
                                      f"{t0!r} ({name!r})")
        return frames
