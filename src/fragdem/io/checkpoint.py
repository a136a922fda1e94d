"""Checkpoints: the complete state of a :class:`~fragdem.Simulation` in one HDF5 file.

``save_checkpoint(sim, path)`` followed by ``load_checkpoint(path)`` gives a simulation whose
next steps are bit-identical to those of the original: every array the next step reads is
stored exactly as it is in memory (float64 stays float64, the neighbour list keeps its pair order
and so the order of the force sums), nothing is recomputed on load.

Layout (format ``"fragdem-checkpoint"``, :data:`FORMAT_VERSION` 2; version 1 files, without
wall motions and mesh walls, load as before)::

    /                      attributes: format, format_version, fragdem_version, step, time,
                           timestep, gravity, skin (absent: not chosen yet), on_leave, next_id,
                           lost_mass, lost_count, wall_time, domain_lower/domain_upper (absent:
                           no domain), periodic, forces_current, initial_output_done,
                           checked_count, max_overlap_fraction, check_every, sort_every,
                           initial_overlap_tolerance (optional: absent, 0.01), last_sort_step, time_origin_step/time_origin (the step and time
                           from which the present time step counts; absent: 0, 0.0),
                           operation_state (JSON object of the operations' counters)
    /materials             attribute count
    /materials/<i>         attributes: every Material field in order (None: absent)
    /interactions          datasets name_a, name_b (strings), restitution, friction, and one
                           per pair parameter of the other contact sub-models (NaN: not
                           given; optional)
    /walls                 datasets point, normal (as given), unit_normal, velocity (n, 3),
                           material, name (strings), motion (strings: JSON of the motion's
                           Motion.to_spec(), "" for none; optional); attributes track_loads,
                           loads_tracked, arrays_time (optional: the wall-load bookkeeping)
    /mesh_walls            only with mesh walls: attributes count, plane_count (plane columns in
                           front of the mesh slots), force_time, overflow_count,
                           candidate_builds, warned_overflow
    /mesh_walls/<m>        datasets vertices (V, 3) float64 (time-0 positions, scale applied),
                           triangles (T, 3) int64, normals (T, 3) float64; attributes material,
                           name, scale (already applied, for the record), max_contacts,
                           merge_cosine, removed_triangles, motion (JSON spec or ""), source
                           (the file it was read from; optional)
    /contact_model         attributes: every ContactModel field (None: absent)
    /particles             attributes count, W, K, L, I, R; one dataset per PARTICLE_FIELDS
                           entry (live rows only, the dtype of the field); I, the columns of
                           the wall impact fields, is W or 0 (impacts not tracked; files
                           without the attribute have W)
    /pair_history          one dataset per PairHistory array (the impact fields have a row
                           per pair or, when impacts are not tracked, none); attribute
                           track_impacts (optional: files without it have the impact rows
                           tracked where they have as many rows as the others)
    /neighbors             attributes present (false: no list, nothing else), skin, builds,
                           valid, multilevel ("auto", "on", "off"; optional); the NeighborList
                           arrays
                           (reference_ids, the ids at the last build, only after a build)
    /fragmentation         only when the fragmentation stage exists: attributes
                           unwritten_events, fines_mass, growing; datasets fines_momentum,
                           fines_class_diameters, fines_class_masses; attribute extra (JSON
                           object of the stage's other scalar attributes, e.g. feed_diameter);
                           group events (attributes count, layout) with one dataset per event
                           column (layout "table", attribute columns: JSON list of [name,
                           kind]) or, when the events do not share one set of keys, one JSON
                           string per event (layout "rows")
    /clumps                only with rigid clumps: attributes count, next_id,
                           fragmentation_warned; one dataset per per-clump array
                           (fragdem.clumps.arrays.CLUMP_FIELDS) and member_start, member_ids,
                           member_body; group templates (attribute count) with one numbered
                           group per ClumpTemplate (its body-frame spheres and computed mass
                           properties, stored as they are)

Not stored: the thread count (results do not depend on it; pass ``threads`` to
:func:`load_checkpoint`), the operations (writers: re-attach them with ``resume=True``), the
extra ``sim.stages`` callables, and what is derived from stored data (material pair table,
wall arrays, the stage's material arrays, the mesh walls' flat arrays, triangle grids and
per-particle candidate triangle lists). The candidate lists are rebuilt at the first force
evaluation after loading; this does not change any result: a list holds every triangle closer
than R + skin, so the rebuilt list and the one the original run was using both contain every
triangle a sphere touches, in ascending order, and the mesh kernel's result depends only on the
touching triangles and their order (docs/architecture.md). The per-particle mesh contact history
(slots) lives in the particle arrays (dimension W) and is stored with them.

The layout is the state dict of the simulation (:meth:`Simulation.state_dict`, see
:mod:`fragdem.state_dict`), written as it is: a dict is a group, an array a dataset, a list of
strings a string dataset, a scalar an attribute, None nothing. The exceptions: the material
table's two entries are the groups /materials and /interactions; a list of dicts (the
materials, the meshes of /mesh_walls) is a group of numbered groups with the attribute count;
the 3-vectors of the root are attributes; the motions, operation_state and the stage's extra
are JSON strings; /neighbors has the attribute present (false: no list); the events are
columns.
Each object checks what it takes back (its load_state_dict or from_state_dict); this module
only converts, and names the dataset or attribute at fault in their messages.

Non-empty numeric datasets carry a Fletcher-32 checksum and the file is written with the HDF5
1.10 object format, whose metadata is checksummed, so damaged data is detected on load.  Files are
written to a temporary file in the same folder and moved over the target only when complete
(:func:`fragdem.io.atomic.atomic_path`): a process killed at any moment leaves the previous
checkpoint intact.  Every problem found on load (not a checkpoint, newer format, truncated or
damaged file, inconsistent arrays) raises :class:`~fragdem.errors.ValidationError` naming the file.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from ..errors import SimulationError, ValidationError
from ..state_dict import StateError, StateReader
from .atomic import atomic_path

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "load_checkpoint", "save_checkpoint"]

FORMAT_NAME = "fragdem-checkpoint"
# 2: wall motions (/walls/motion) and mesh walls (/mesh_walls); a fragdem that reads only 1
# refuses these files instead of silently running them without their motions or meshes
FORMAT_VERSION = 2

# entries of the state dict the file holds otherwise than as a group, dataset or attribute
# of the same name (see the module docstring)
ROOT_VECTORS = ("gravity", "periodic", "domain_lower", "domain_upper")   # root attributes
LIST_GROUPS = (("materials", "materials"), ("mesh_walls", "meshes"))      # numbered groups
JSON_ATTRIBUTES = (("operation_state",), ("fragmentation", "extra"))

_STRING = h5py.string_dtype("utf-8")


class _Damaged(Exception):
    """Something in the file is missing or inconsistent (turned into a ValidationError)."""


class _Refused(Exception):
    """Not a checkpoint this fragdem reads; the message is complete (becomes a ValidationError)."""


def _file_path(path: tuple) -> tuple:
    """The place in the file of the state-dict entry at ``path``."""
    if path[:2] == ("materials", "materials"):
        return ("materials",) + path[2:]
    if path[:2] == ("materials", "interactions"):
        return ("interactions",) + path[2:]
    if path[:2] == ("mesh_walls", "meshes"):
        return ("mesh_walls",) + path[2:]
    return path


def _hdf5_name(path: tuple, kind: str) -> str:
    """How messages name the node at ``path`` of the file (a StateReader's describe)."""
    where = "/" + "/".join(str(key) for key in path)
    if kind == "location":
        return where
    if kind == "value":
        parent = "/" + "/".join(str(key) for key in path[:-1])
        return f"attribute {path[-1]!r} of {parent}"
    return f"{'dataset' if kind == 'array' else 'group'} {where}"


def _state_name(path: tuple, kind: str) -> str:
    """How messages name the entry at ``path`` of the state dict read from a file."""
    return _hdf5_name(_file_path(path), kind)


# -- writing ------------------------------------------------------------------------------------
def save_checkpoint(sim, path: str | os.PathLike) -> Path:
    """Write the complete state of ``sim`` to the HDF5 file ``path`` (replaced atomically).

    Returns the path.  ``sim.last_checkpoint`` is set to it once the file is in place.

    On several MPI ranks (every rank calls it; rank 0 writes): every rank returns once the
    file is in place, and where rank 0 could not write it every rank raises (the error on rank
    0, a :class:`~fragdem.errors.SimulationError` naming it on the others), instead of the
    others waiting for rank 0 forever. A rank that dies (killed, or an error outside this)
    ends the run: the file is renamed into place only when complete
    (:func:`fragdem.io.atomic.atomic_path`), so the checkpoint at ``path`` stays the last
    complete one.
    """
    target = Path(path)
    state = sim.state_dict()   # (before the file: a motion that cannot be stored is refused)
    failure = None
    if state is not None:   # (None: a rank other than 0 of several, which gathered its part)
        try:
            with atomic_path(target) as temporary:
                with h5py.File(temporary, "w", libver="v110") as file:
                    _write(file, state)
        except Exception as error:
            if sim.comm.Get_size() == 1:
                raise
            failure = error
    if sim.comm.Get_size() > 1:
        # (rank 0 tells every rank whether the file is in place)
        written = sim.comm.bcast(None if failure is None
                                 else f"{type(failure).__name__}: {failure}", root=0)
        if failure is not None:
            raise failure
        if written is not None:
            raise SimulationError(f"step {sim.step}: rank 0 could not write the checkpoint "
                                  f"{str(target)!r} ({written}); the last complete one is "
                                  "unchanged")
    sim.last_checkpoint = str(target)
    return target


def _dataset(group, name, data):
    data = np.ascontiguousarray(data)
    if data.size:
        return group.create_dataset(name, data=data, fletcher32=True)
    return group.create_dataset(name, data=data)


def _strings(group, name, values):
    return group.create_dataset(name, data=np.array(list(values), dtype=object), dtype=_STRING)


def _write(file, state):
    import fragdem

    file.attrs["format"] = FORMAT_NAME
    file.attrs["format_version"] = np.int64(FORMAT_VERSION)
    file.attrs["fragdem_version"] = str(getattr(fragdem, "__version__", "unknown"))
    root = dict(state)
    materials = root.pop("materials")
    _write_group(file.create_group("materials"), {"materials": materials["materials"]},
                 ("materials",))
    _write_group(file.create_group("interactions"), materials["interactions"],
                 ("materials", "interactions"))
    neighbors = root.pop("neighbors")
    group = file.create_group("neighbors")
    group.attrs["present"] = neighbors is not None
    if neighbors is not None:
        _write_group(group, neighbors, ("neighbors",))
    _write_group(file, root, ())


def _write_group(group, state: dict, path: tuple):
    """Write the entries of ``state`` (the state-dict entry at ``path``) into ``group``."""
    for key, value in state.items():
        where = path + (key,)
        if value is None:
            continue   # absent
        if where in JSON_ATTRIBUTES:
            group.attrs[key] = json.dumps(value)
        elif where in LIST_GROUPS:
            # the entries as numbered groups of the group of the parent entry
            group.attrs["count"] = np.int64(len(value))
            for index, entry in enumerate(value):
                _write_group(group.create_group(str(index)), entry, where + (index,))
        elif where[:2] == ("mesh_walls", "meshes") and key == "motion":
            group.attrs[key] = json.dumps(value)
        elif where == ("walls", "motion"):
            _strings(group, key, ["" if spec is None else json.dumps(spec) for spec in value])
        elif where == ("fragmentation", "events"):
            _write_events(group.create_group(key), value)
        elif isinstance(value, dict):
            _write_group(group.create_group(key), value, where)
        elif isinstance(value, np.ndarray) and not (path == () and key in ROOT_VECTORS):
            _dataset(group, key, value)
        elif isinstance(value, list):
            if not all(isinstance(item, str) for item in value):
                raise TypeError(f"state entry {where} is a list of other things than strings")
            _strings(group, key, value)
        else:
            group.attrs[key] = value
    if path[:2] == ("mesh_walls", "meshes") and "motion" not in group.attrs:
        group.attrs["motion"] = ""   # (a mesh without motion: "")


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"event value {value!r} cannot be stored")


def _column_kind(values):
    if all(isinstance(v, (bool, np.bool_)) for v in values):
        return "bool"
    if all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
           for v in values):
        if all(-(1 << 63) <= int(v) < (1 << 63) for v in values):
            return "int"
        return "json"
    if all(isinstance(v, (float, np.floating)) for v in values):
        return "float"
    if all(isinstance(v, str) for v in values):
        return "str"
    return "json"


def _write_events(group, events):
    group.attrs["count"] = np.int64(len(events))
    keys = list(events[0]) if events else []
    if all(list(event) == keys for event in events):
        group.attrs["layout"] = "table"
        columns = []
        for key in keys:
            values = [event[key] for event in events]
            kind = _column_kind(values)
            name = f"column_{len(columns)}"
            if kind == "bool":
                _dataset(group, name, np.array(values, dtype=np.bool_))
            elif kind == "int":
                _dataset(group, name, np.array([int(v) for v in values], dtype=np.int64))
            elif kind == "float":
                _dataset(group, name, np.array(values, dtype=np.float64))
            elif kind == "str":
                _strings(group, name, values)
            else:
                _strings(group, name, [json.dumps(v, default=_json_default) for v in values])
            columns.append([key, kind])
        group.attrs["columns"] = json.dumps(columns)
    else:
        group.attrs["layout"] = "rows"
        _strings(group, "rows", [json.dumps(event, default=_json_default) for event in events])


# -- reading ------------------------------------------------------------------------------------
def load_checkpoint(path: str | os.PathLike, *, threads: int | None = None):
    """Rebuild the :class:`~fragdem.Simulation` stored by :func:`save_checkpoint`.

    ``threads`` is the thread count of the new simulation (not stored: results do not depend on
    it).  Operations (writers) are not restored; attach them again with ``resume=True``.
    """
    from ..simulation import Simulation

    target = Path(path)
    where = f"checkpoint {str(target)!r}"
    if not target.exists():
        raise ValidationError(f"{where} does not exist")
    if not target.is_file():
        raise ValidationError(f"{where} is not a file")
    try:
        file = h5py.File(target, "r")
    except OSError as error:
        raise ValidationError(f"{where} cannot be read: it is not an HDF5 file or it is truncated "
                              f"or damaged ({error})") from error
    try:
        with file:
            _check_format(file, where)
            state = _read_state(file)
        sim = Simulation.from_state_dict(StateReader(state, describe=_state_name),
                                         threads=threads)
    except _Refused as error:
        raise ValidationError(str(error)) from None
    except (_Damaged, StateError) as error:
        raise ValidationError(f"{where} is damaged or incomplete: {error}") from error
    except ValidationError as error:
        raise ValidationError(f"{where} holds an invalid setting: {error}") from error
    except (OSError, KeyError, ValueError, TypeError, IndexError, AttributeError, OverflowError,
            RuntimeError) as error:
        raise ValidationError(f"{where} is damaged or incomplete ({type(error).__name__}: "
                              f"{error})") from error
    sim.last_checkpoint = str(target)
    return sim


def _check_format(file, where):
    name = file.attrs.get("format")
    if isinstance(name, bytes):
        name = name.decode("utf-8", "replace")
    if not isinstance(name, str) or name != FORMAT_NAME:
        found = "" if name is None else f"; found {name!r}"
        raise _Refused(f"{where} is not a fragdem checkpoint (an HDF5 file without the root "
                       f"attribute format = {FORMAT_NAME!r}{found})")
    version = file.attrs.get("format_version")
    if not isinstance(version, (int, np.integer)) or isinstance(version, (bool, np.bool_)) \
            or version < 1:
        raise _Refused(f"{where}: format_version = {version!r} is not valid: must be an "
                       f"integer from 1 to {FORMAT_VERSION}")
    if version > FORMAT_VERSION:
        written = file.attrs.get("fragdem_version", "?")
        raise _Refused(f"{where} has format_version {int(version)} (written by fragdem "
                       f"{written}), newer than this fragdem reads (up to {FORMAT_VERSION}); "
                       "upgrade fragdem to load it")


def _read_node(group) -> dict:
    """A group as a dict: its attributes, its datasets (string datasets as lists of
    strings) and its groups (as dicts), by name."""
    entries = {name: value for name, value in group.attrs.items()}
    for name, node in group.items():
        if isinstance(node, h5py.Group):
            entries[name] = _read_node(node)
        elif h5py.check_string_dtype(node.dtype) is not None and len(node.shape) == 1:
            entries[name] = [str(value) for value in node.asstr()[()]]
        else:
            entries[name] = node[()]
    return entries


def _read_state(file) -> dict:
    """The simulation's state dict as the file holds it (Simulation.from_state_dict checks
    it); what the file encodes otherwise (module docstring) decoded."""
    root = _read_node(file)
    for name in ("format", "format_version", "fragdem_version"):
        root.pop(name, None)
    raw = StateReader(root, describe=_hdf5_name)
    materials = raw.group("materials")
    root["materials"] = {"materials": _numbered(materials),
                         "interactions": root.pop("interactions", None)}
    neighbors = raw.group("neighbors")
    if not neighbors.value("present", "bool"):
        root["neighbors"] = None
    else:
        root["neighbors"].pop("present")
    if "mesh_walls" in raw:
        meshes = raw.group("mesh_walls")
        entries = _numbered(meshes)
        for index, entry in enumerate(entries):
            entry["motion"] = _json_text(StateReader(entry, meshes.path + (str(index),),
                                                     _hdf5_name), "motion")
        root["mesh_walls"] = {name: value for name, value in root["mesh_walls"].items()
                              if name != "count" and not name.isdigit()}
        root["mesh_walls"]["meshes"] = entries
    walls = raw.group("walls")
    if "motion" in walls:   # (format 1 has no motions)
        texts = walls.strings("motion")
        root["walls"]["motion"] = [_decoded(text, f"{walls.name('motion', 'array')}[{w}]")
                                   for w, text in enumerate(texts)]
    for path in JSON_ATTRIBUTES:
        reader = raw if len(path) == 1 else raw.group(path[0], optional=True)
        if reader is not None and path[-1] in reader:
            reader.state[path[-1]] = _json_text(reader, path[-1], empty=False)
    if "fragmentation" in raw:
        stage = raw.group("fragmentation")
        stage.state["events"] = _read_events(stage.group("events"))
    return root


def _numbered(group: StateReader) -> list:
    """The numbered groups 0 .. count - 1 of a list group, as a list of dicts."""
    count = group.value("count", "int")
    numbered = {name for name in group.keys() if isinstance(group.state[name], dict)}
    expected = {str(index) for index in range(max(count, 0))}
    if count < 0 or numbered != expected:
        raise _Damaged(f"{group.name()} holds the entries {sorted(numbered)}, expected "
                       f"{sorted(expected, key=int)} (count = {count})")
    return [group.state[str(index)] for index in range(count)]


def _decoded(text: str, label: str, empty: bool = True):
    """The value of a JSON string ("" for None where ``empty``)."""
    if empty and text == "":
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        raise _Damaged(f"{label} = {text[:80]!r} is not valid JSON") from None


def _json_text(reader: StateReader, key, empty: bool = True):
    return _decoded(reader.value(key, "str"), reader.name(key), empty)


def _read_events(group: StateReader) -> list:
    count = group.value("count", "int")
    layout = group.value("layout", "str")
    if layout == "rows":
        events = [_decoded(row, f"{group.name('rows', 'array')}[{k}]", empty=False)
                  for k, row in enumerate(group.strings("rows", count))]
        if not all(isinstance(event, dict) for event in events):
            raise _Damaged(f"{group.name('rows', 'array')} must hold one JSON object per event")
        return events
    if layout != "table":
        raise _Damaged(f"events layout = {layout!r} is unknown")
    columns = _decoded(group.value("columns", "str"), group.name("columns"), empty=False)
    if not isinstance(columns, list) or not all(
            isinstance(c, list) and len(c) == 2 and all(isinstance(s, str) for s in c)
            for c in columns):
        raise _Damaged(f"{group.name()} columns attribute is not a list of [name, kind]")
    values = {}
    for position, (key, kind) in enumerate(columns):
        name = f"column_{position}"
        if kind == "bool":
            values[key] = [bool(v) for v in group.array(name, np.bool_, (count,))]
        elif kind == "int":
            values[key] = [int(v) for v in group.array(name, np.int64, (count,))]
        elif kind == "float":
            values[key] = [float(v) for v in group.array(name, np.float64, (count,))]
        elif kind == "str":
            values[key] = group.strings(name, count)
        elif kind == "json":
            values[key] = [_decoded(v, f"{group.name(name, 'array')}[{k}]", empty=False)
                           for k, v in enumerate(group.strings(name, count))]
        else:
            raise _Damaged(f"event column {key!r} has unknown kind {kind!r}")
    return [{key: values[key][row] for key, _ in columns} for row in range(count)]
