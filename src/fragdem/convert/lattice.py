"""Translators of the atoms a deck makes itself: ``lattice``, ``create_atoms``, ``set`` and
``group``, and the ``region mesh/tet`` that ``create_atoms`` fills.

``create_atoms`` puts one atom of the given type on every lattice point inside the box (or a
region); the atoms become a particle table, as ``read_data``'s do. LIGGGHTS 3.8 gives a
granular atom diameter 1 and density 1 (LAMMPS atom_style sphere defaults) until ``set``
changes them. Measured with LIGGGHTS 3.8 (``create_atoms box`` on a 2 x 2 x 2 box, ``lattice sc
0.5``: 64 atoms whatever the boundary styles): a box keeps the points with lower <= x < upper;
a block or cylinder region keeps its faces (lower <= x <= upper, r <= R); a ``mesh/tet``
region keeps the points strictly inside one of its tetrahedra.

Groups are static, as in LIGGGHTS: ``group NAME region R`` holds the atoms inside R when it is
read (an insertion fix adds the atoms it inserts to its own group, which the case's feeds
need not know). An atom that no ``fix nve/sphere`` integrates never moves in LIGGGHTS: its
particle group in the case is ``held`` (see :mod:`fragdem.convert.assemble`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .deck import Command, DeckError
from .state import Conversion, integer, number

#: basis points of the cubic lattices, in lattice constants (LAMMPS lattice documentation)
BASES = {
    "sc": ((0.0, 0.0, 0.0),),
    "bcc": ((0.0, 0.0, 0.0), (0.5, 0.5, 0.5)),
    "fcc": ((0.0, 0.0, 0.0), (0.5, 0.5, 0.0), (0.5, 0.0, 0.5), (0.0, 0.5, 0.5)),
}
#: diameter [m] and density [kg/m^3] of an atom that create_atoms makes (LAMMPS atom_style
#: sphere: radius 0.5, density 1)
CREATED_DIAMETER = 1.0
CREATED_DENSITY = 1.0
#: a point is inside a tetrahedron when each barycentric coordinate exceeds this (a point on
#: a face is outside, as LIGGGHTS counts them; see the module docstring)
TET_INSIDE_MARGIN = 1e-12


def lattice(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 3:
        raise DeckError(f"{command.where}: lattice needs a style and a scale: {command.text!r}")
    style = words[1]
    if style not in BASES:
        conversion.lattice = {"unsupported": f"lattice style {style}", "line": command.line}
        conversion.note(command, f"lattice style {style}: fragdem converts the cubic lattices "
                        f"{', '.join(BASES)}; the atoms on it are not created")
        return
    # in units other than lj the scale is the lattice constant (LAMMPS lattice documentation)
    constant = number(conversion, words[2], command, "lattice scale")
    if not constant > 0.0:
        raise DeckError(f"{command.where}: lattice scale = {words[2]!r} must be > 0 [m]")
    origin = [0.0, 0.0, 0.0]
    rest = list(words[3:])
    while rest:
        key = rest.pop(0)
        if key == "origin" and len(rest) >= 3:
            origin = [number(conversion, rest.pop(0), command, "lattice origin")
                      for _ in range(3)]
        else:
            conversion.lattice = {"unsupported": f"lattice keyword {key}", "line": command.line}
            conversion.note(command, f"lattice keyword {key} is not translated; the atoms on "
                            "this lattice are not created")
            return
    conversion.lattice = {"basis": BASES[style], "constant": constant, "origin": origin}


def create_atoms(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 3:
        raise DeckError(f"{command.where}: create_atoms needs a type and a style: "
                        f"{command.text!r}")
    atom_type = integer(conversion, words[1], command, "create_atoms type")
    style, rest = words[2], list(words[3:])
    if style == "single":
        if len(rest) < 3:
            raise DeckError(f"{command.where}: create_atoms single needs x y z")
        point = np.array([[number(conversion, rest.pop(0), command, "create_atoms single")
                           for _ in range(3)]])
        units = _keywords(conversion, command, rest, default_units="lattice")
        if units is None:
            return
        if units == "lattice":
            if not _lattice_ready(conversion, command):
                return
            point = point * conversion.lattice["constant"]
        points = point
    elif style in ("box", "region"):
        region = None
        if style == "region":
            if not rest:
                raise DeckError(f"{command.where}: create_atoms region needs a region ID")
            region_id = rest.pop(0)
            region = conversion.regions.get(region_id)
            if region is None:
                raise DeckError(f"{command.where}: region {region_id!r} is not defined")
            if "unsupported" in region:
                conversion.note(command, f"region {region_id} is a {region['unsupported']} "
                                "region: fragdem fills block, cylinder and mesh/tet regions "
                                "with lattice points; no atoms are created")
                return
        if _keywords(conversion, command, rest, default_units="lattice") is None:
            return
        if conversion.domain is None:
            raise DeckError(f"{command.where}: create_atoms needs the box (create_box before "
                            "it)")
        if not _lattice_ready(conversion, command):
            return
        points = _points_in_box(conversion.lattice, conversion.domain)
        if region is not None:
            points = points[region_contains(region, points)]
    else:
        conversion.note(command, f"create_atoms style {style} is not translated; no atoms are "
                        "created")
        return
    if not points.shape[0]:
        conversion.note(command, "creates no atom (no lattice point is inside)", "ignored")
        return
    rows = [{"type": atom_type, "diameter": CREATED_DIAMETER, "density": CREATED_DENSITY,
             "x": float(x), "y": float(y), "z": float(z), "vx": 0.0, "vy": 0.0, "vz": 0.0,
             "wx": 0.0, "wy": 0.0, "wz": 0.0} for x, y, z in points]
    index = sum(1 for table in conversion.particle_tables if table.get("created"))
    conversion.particle_tables.append({"name": f"create_atoms_{index + 1}", "rows": rows,
                                       "line": command.line, "created": True})


def _keywords(conversion, command, rest, default_units):
    """The create_atoms keywords: returns the units (box or lattice), or None where a keyword
    is not translated (then noted)."""
    units = default_units
    while rest:
        key = rest.pop(0)
        if key == "units" and rest and rest[0] in ("box", "lattice"):
            units = rest.pop(0)
        else:
            conversion.note(command, f"create_atoms keyword {key} is not translated; no atoms "
                            "are created")
            return None
    return units


def _lattice_ready(conversion, command) -> bool:
    found = conversion.lattice
    if found is None:
        raise DeckError(f"{command.where}: create_atoms needs a lattice command before it")
    if "unsupported" in found:
        conversion.note(command, f"the lattice (line {found['line']}) is not translated "
                        f"({found['unsupported']}); no atoms are created")
        return False
    return True


def _points_in_box(found: dict, domain: dict) -> np.ndarray:
    """Every point of the lattice with lower <= x < upper on each axis."""
    constant = found["constant"]
    lower = np.asarray(domain["lower"], dtype=float)
    upper = np.asarray(domain["upper"], dtype=float)
    origin = np.asarray(found["origin"], dtype=float)
    points = []
    for basis in found["basis"]:
        offset = origin + np.asarray(basis)
        # (the cell indices i with lower <= (i + offset) constant < upper)
        first = np.ceil(lower / constant - offset - 1e-9).astype(int)
        last = np.floor(upper / constant - offset + 1e-9).astype(int)
        axes = [(np.arange(first[axis], last[axis] + 1) + offset[axis]) * constant
                for axis in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        keep = np.all((grid >= lower) & (grid < upper), axis=1)
        points.append(grid[keep])
    points = np.concatenate(points)
    # LIGGGHTS numbers the atoms it creates z-major (loops k, j, i): so does the table
    order = np.lexsort((points[:, 0], points[:, 1], points[:, 2]))
    return points[order]


def region_contains(region: dict, points: np.ndarray) -> np.ndarray:
    """Which of the points (n, 3) are inside a region of the conversion."""
    kind = region["type"]
    if kind == "box":
        lower, upper = np.asarray(region["lower"]), np.asarray(region["upper"])
        return np.all((points >= lower) & (points <= upper), axis=1)
    if kind == "cylinder":
        axis = "xyz".index(region["axis"])
        base = np.asarray(region["base_center"], dtype=float)
        along = points[:, axis] - base[axis]
        radial = points - base
        radial[:, axis] = 0.0
        return ((along >= 0.0) & (along <= region["height"])
                & (np.einsum("ij,ij->i", radial, radial) <= region["radius"] ** 2))
    if kind == "tet_mesh":
        return _inside_tetrahedra(region["vertices"], region["tetrahedra"], points)
    raise DeckError(f"region type {kind!r} cannot be filled")   # pragma: no cover


def _inside_tetrahedra(vertices: np.ndarray, tetrahedra: np.ndarray,
                       points: np.ndarray) -> np.ndarray:
    """Whether each point is strictly inside one of the tetrahedra: its barycentric
    coordinates there all exceed TET_INSIDE_MARGIN (the point's coordinates l solve
    T l = p - v0 with T's columns the edges from v0; the fourth is 1 - sum l)."""
    inside = np.zeros(points.shape[0], dtype=bool)
    corners = vertices[tetrahedra]                               # (m, 4, 3)
    lows, highs = corners.min(axis=1), corners.max(axis=1)
    for corner, low, high in zip(corners, lows, highs):
        near = np.flatnonzero(np.all((points >= low) & (points <= high), axis=1) & ~inside)
        if not near.shape[0]:
            continue
        edges = (corner[1:] - corner[0]).T
        local = np.linalg.solve(edges, (points[near] - corner[0]).T).T
        weights = np.column_stack([1.0 - local.sum(axis=1), local])
        inside[near[np.all(weights > TET_INSIDE_MARGIN, axis=1)]] = True
    return inside


def tet_mesh_region(conversion: Conversion, command: Command, region_id: str, values):
    """``region ID mesh/tet file F scale s move dx dy dz rotate ax ay az``: the keywords are
    required in this order (LIGGGHTS 3.8 refuses others). Measured with LIGGGHTS 3.8 on one
    tetrahedron: the vertices are moved, then scaled about the origin and rotated by ax about
    x, then ay about y, then az about z (degrees), p' = s Rz Ry Rx (p + d)."""
    words = list(values)
    expected = ["file", None, "scale", None, "move", None, None, None, "rotate", None, None,
                None]
    if len(words) < len(expected) or any(key is not None and words[index] != key
                                          for index, key in enumerate(expected)):
        raise DeckError(f"{command.where}: region mesh/tet needs 'file F scale s move dx dy dz "
                        f"rotate ax ay az' in this order (as LIGGGHTS 3.8): {command.text!r}")
    rest = words[len(expected):]
    while rest:
        key = rest.pop(0)
        value = rest.pop(0) if rest else ""
        if not (key == "units" and value in ("box", "lattice")) and not (
                key == "side" and value == "in"):
            conversion.regions[region_id] = {"unsupported": f"mesh/tet with {key} {value}",
                                             "line": command.line}
            return
    path = conversion.deck.parent / words[1]
    scale = number(conversion, words[3], command, "region mesh/tet scale")
    move = np.array([number(conversion, word, command, "region mesh/tet move")
                     for word in words[5:8]])
    angles = [math.radians(number(conversion, word, command, "region mesh/tet rotate"))
              for word in words[9:12]]
    vertices, tetrahedra = read_tetrahedra(path, command)
    vertices = scale * (vertices + move)
    for axis, angle in enumerate(angles):
        vertices = vertices @ _rotation(axis, angle).T
    conversion.regions[region_id] = {"type": "tet_mesh", "vertices": vertices,
                                     "tetrahedra": tetrahedra, "file": str(path),
                                     "line": command.line}


def _rotation(axis: int, angle: float) -> np.ndarray:
    """The matrix of a rotation by ``angle`` [rad] about the x, y or z axis (right hand)."""
    cosine, sine = math.cos(angle), math.sin(angle)
    matrix = np.eye(3)
    first, second = [index for index in range(3) if index != axis]
    sign = -1.0 if axis == 1 else 1.0     # (about y the cyclic order is z, x)
    matrix[first, first] = matrix[second, second] = cosine
    matrix[first, second] = -sign * sine
    matrix[second, first] = sign * sine
    return matrix


def read_tetrahedra(path: Path, command: Command) -> tuple[np.ndarray, np.ndarray]:
    """The vertices (n, 3) and tetrahedra (m, 4) of a VTK unstructured grid (meshio)."""
    import meshio
    try:
        mesh = meshio.read(path)
    except Exception as error:   # meshio raises many kinds for a file it cannot read
        raise DeckError(f"{command.where}: tetrahedral mesh {str(path)!r} cannot be read: "
                        f"{error}") from None
    blocks = [block.data for block in mesh.cells if block.type == "tetra"]
    if not blocks:
        raise DeckError(f"{command.where}: {str(path)!r} holds no tetrahedra")
    return np.asarray(mesh.points, dtype=float), np.concatenate(blocks).astype(np.int64)


def set_(conversion: Conversion, command: Command):
    """``set group|region|type|atom ID keyword value ...`` on the atoms of the particle tables:
    ``density``, ``diameter`` and ``type``; other keywords are listed."""
    words = command.words
    if len(words) < 5:
        raise DeckError(f"{command.where}: set needs a style, an ID and keyword values: "
                        f"{command.text!r}")
    members = _selection(conversion, command, words[1], words[2])
    if members is None:
        return
    rest = list(words[3:])
    changes = []
    while rest:
        key = rest.pop(0)
        if key in ("density", "diameter", "type") and rest:
            value = number(conversion, rest.pop(0), command, f"set {key}")
            if key == "type":
                value = int(value)
            elif not value > 0.0:
                raise DeckError(f"{command.where}: set {key} = {value!r} must be > 0")
            changes.append((key, value))
        else:
            conversion.note(command, f"set keyword {key} (and what follows) is not translated")
            break
    for table_index, row_index in members:
        row = conversion.particle_tables[table_index]["rows"][row_index]
        for key, value in changes:
            row[key] = value


def _selection(conversion, command, style, identifier):
    """The (table, row) indices that a set or group command selects; None where the style is
    not translated (noted)."""
    every = [(table_index, row_index)
             for table_index, table in enumerate(conversion.particle_tables)
             for row_index in range(len(table["rows"]))]
    if style == "group":
        if identifier == "all":
            return every
        if identifier not in conversion.groups:
            raise DeckError(f"{command.where}: group {identifier!r} is not defined")
        return sorted(conversion.groups[identifier])
    if style == "type":
        wanted = integer(conversion, identifier, command, "type")
        return [(t, r) for t, r in every
                if conversion.particle_tables[t]["rows"][r]["type"] == wanted]
    if style == "region":
        region = conversion.regions.get(identifier)
        if region is None:
            raise DeckError(f"{command.where}: region {identifier!r} is not defined")
        if "unsupported" in region:
            conversion.note(command, f"region {identifier} is a {region['unsupported']} "
                            "region: the atoms in it are not known to the conversion")
            return None
        if not every:
            return []
        points = np.array([[conversion.particle_tables[t]["rows"][r][key] for key in "xyz"]
                           for t, r in every])
        return [member for member, inside in zip(every, region_contains(region, points))
                if inside]
    conversion.note(command, f"{command.name} style {style} is not translated")
    return None


def group(conversion: Conversion, command: Command):
    """``group NAME region R`` or ``group NAME type T ...``: the atoms of the tables that are
    in it now (static, as in LIGGGHTS). Other styles are listed."""
    words = command.words
    if len(words) < 3:
        raise DeckError(f"{command.where}: group needs an ID and a style: {command.text!r}")
    name, style = words[1], words[2]
    if style in ("region", "type") and len(words) == 4:
        members = _selection(conversion, command, style, words[3])
    elif style == "type" and len(words) > 4:
        members = []
        for word in words[3:]:
            members.extend(_selection(conversion, command, "type", word))
    else:
        conversion.note(command, f"group style {style} is not translated; every fragdem fix "
                        "acts on all particles", "approximated")
        return
    if members is None:
        return
    conversion.groups.setdefault(name, set()).update(members)


def integrated_rows(conversion: Conversion) -> set | None:
    """The (table, row) indices that some ``fix nve/sphere`` integrates; None where one acts
    on all atoms, where no table exists, or where the deck has no fix nve/sphere at all (then
    the case integrates every particle, as fragdem always does: a deck without an integrator
    moves nothing in LIGGGHTS, and assemble notes the difference)."""
    groups = conversion.integration_groups
    if not groups or "all" in groups or not conversion.particle_tables:
        return None
    rows = set()
    for name in groups:
        rows |= conversion.groups.get(name, set())
    return rows
