"""Simulation state as NumPy struct-of-arrays.

:class:`ParticleArrays` holds one growable buffer per field; the public attributes are views of
the first ``count`` rows, so kernels and users read and write the same memory. Removal keeps the
order of the survivors; appended particles go at the end. Per-(particle, wall) contact history
lives in particle fields (it moves with its particle). :class:`PairHistory` holds the history of
particle-particle contacts, aligned with the neighbour list and keyed by id pairs.
"""
from __future__ import annotations

import ctypes

import numpy as np
from numba import njit

from .fragmentation.registry import BRUCHMUELLER

# name -> (dtype, trailing shape, fill value). "W" in a shape is the number of wall contact
# columns and "K" the number of unresolved fragment size classes, both fixed when a run starts.
# "L" is the number of wall-load columns: W once wall loads are needed (mesh walls, moving walls,
# wall-load output; see ParticleArrays.enable_wall_loads), else 0, so a run with static planes
# only does not carry 4 x 24 bytes per particle and wall that it never uses.
# "I" is the number of impact columns: W while the contact model tracks impacts (fragmentation,
# see ParticleArrays.set_impact_tracking), else 0, so a plain Hertz run does not carry the
# 33 bytes per particle and wall of the impact-energy bookkeeping that it never reads.
# "H" is the number of history columns a contact keeps beyond the tangential spring: those the
# contact model's normal and rolling-friction models declare (ContactModel.
# contact_history_columns: 1 for hooke/hysteresis, 3 for the spring torque of epsd and epsd2;
# see ParticleArrays.set_contact_history), 0 for the other models.
# The W columns are: one per plane wall (in the order of Simulation.walls), then the contact slots
# of the mesh walls (max_contacts per mesh, in the order the meshes were added; see
# fragdem.mesh), so the fragmentation stage, the overlap guard and the contact count see mesh
# contacts like plane contacts.
PARTICLE_FIELDS = {
    "ids": (np.int64, (), -1),
    "positions": (np.float64, (3,), 0.0),
    "velocities": (np.float64, (3,), 0.0),
    "angular_velocities": (np.float64, (3,), 0.0),
    "forces": (np.float64, (3,), 0.0),
    "torques": (np.float64, (3,), 0.0),
    "radii": (np.float64, (), 0.0),
    "masses": (np.float64, (), 0.0),
    "material": (np.int32, (), 0),
    # the row of the particle's rigid clump in Simulation.clumps (fragdem.clumps); -1: a free
    # sphere. Pairs of two spheres of one clump are left out of the neighbour list.
    "clump": (np.int32, (), -1),
    # the fields of the fragmentation model (damage, strength, target radius, PSD, ...), as it
    # declares them (fragdem.fragmentation.registry)
    **BRUCHMUELLER.particle_fields,
    "impact_completed": (np.bool_, (), False),   # an impact of this particle completed this step
    # a particle of a stream feed (fragdem.stream) moves at its velocity, untouched by any force
    # or contact, while the force evaluations see a time before this one [s]; -inf: never held
    "release_time": (np.float64, (), -np.inf),
    # per-(particle, wall) contact history; the impact fields ("I") only while impacts are tracked
    "wall_shear": (np.float64, ("W", 3), 0.0),
    "wall_contact_history": (np.float64, ("W", "H"), 0.0),
    "wall_impact_energy": (np.float64, ("I",), 0.0),
    "wall_impact_state": (np.int8, ("I",), 0),
    "wall_previous_force": (np.float64, ("I",), 0.0),
    "wall_unloading_scale": (np.float64, ("I",), 1.0),
    "wall_completed_energy": (np.float64, ("I",), 0.0),
    "wall_overlap": (np.float64, ("W",), 0.0),
    # wall loads and mesh contact slots (fragdem.mesh): force the particle exerts on the wall and
    # the contact point (on the wall surface) at the last force evaluation; for mesh slots the
    # unit contact normal (zero: slot free), used to give a contact its slot's history; for plane
    # columns the springs the plane kernel starts from (copies of wall_shear and
    # wall_contact_history), used to evaluate each plane contact again for its load; with
    # rolling friction the torque the particle exerts on the wall besides the moment of its
    # force (the opposite of its rolling torque)
    "wall_force": (np.float64, ("L", 3), 0.0),
    "wall_torque": (np.float64, ("L", 3), 0.0),
    "wall_contact_point": (np.float64, ("L", 3), 0.0),
    "wall_contact_normal": (np.float64, ("L", 3), 0.0),
    "wall_load_shear": (np.float64, ("L", 3), 0.0),
    "wall_load_history": (np.float64, ("L", "H"), 0.0),
}


#: the most stretches of rows that ParticleArrays.remove and .reorder copy as blocks (more: a
#: gather of every row)
FEW_RUNS = 64


def true_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the stretches of consecutive true entries of a boolean array."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.diff(padded)
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def move_runs_down(buffer: np.ndarray, starts: np.ndarray, ends: np.ndarray):
    """Rows [starts[k], ends[k]) of a C-contiguous buffer, one stretch after the other, to its
    first rows, in place (each lands at or before its place, so in order no stretch overwrites
    one still to move)."""
    if not buffer.size:
        return
    target = 0
    for start, end in zip(starts.tolist(), ends.tolist()):
        if start != target:
            _move_rows(buffer, start, target, end - start)
        target += end - start


def _move_rows(buffer: np.ndarray, source: int, target: int, rows: int):
    """Rows [source, source + rows) of a C-contiguous buffer to [target, target + rows), the
    two stretches possibly overlapping: C's memmove, which copies overlapping bytes in either
    direction without a temporary copy (NumPy makes one where the target lies after the
    source)."""
    row_bytes = buffer.strides[0]
    address = buffer.ctypes.data
    ctypes.memmove(address + target * row_bytes, address + source * row_bytes, rows * row_bytes)


def move_runs(buffer: np.ndarray, first: int, span: np.ndarray, run_starts: np.ndarray,
              run_ends: np.ndarray):
    """Rows first + k of a C-contiguous buffer take rows span[k] (a permutation of the rows
    first .. first + len(span) - 1), given as stretches [run_starts[j], run_ends[j]) of k
    whose sources are consecutive: every stretch but the longest is copied aside, the longest
    moved in place (:func:`_move_rows`), then the others written to their places."""
    if not buffer.size:
        return
    longest = int(np.argmax(run_ends - run_starts))
    aside = []
    for index, (start, end) in enumerate(zip(run_starts.tolist(), run_ends.tolist())):
        source = int(span[start])
        if index != longest:
            aside.append((first + start, buffer[source:source + end - start].copy()))
    start, end = int(run_starts[longest]), int(run_ends[longest])
    source, target = int(span[start]), first + start
    if source != target:
        _move_rows(buffer, source, target, end - start)
    for target, rows in aside:
        buffer[target:target + rows.shape[0]] = rows


class ParticleArrays:
    """Growable struct-of-arrays of spheres. Attributes are views of the live rows."""

    # bytes per row that :meth:`reorder` copies at a time (three float64 columns)
    REORDER_BYTES = 24

    def __init__(self, capacity: int = 16, wall_count: int = 0, size_classes: int = 1):
        self._count = 0
        self._dims = {"W": int(wall_count), "K": int(size_classes), "L": 0, "I": 0, "H": 0}
        self._buffers = {name: self._allocate(name, max(int(capacity), 1))
                         for name in PARTICLE_FIELDS}
        self._refresh_views()

    def _refresh_views(self):
        """Store the views of the live rows as attributes (read many times per step, where a
        view made on every access would cost its creation each time). Called after every
        change of the row count or of a buffer."""
        for name, buffer in self._buffers.items():
            self.__dict__[name] = buffer[: self._count]

    # -- layout -------------------------------------------------------------------------------
    def _shape(self, name, rows):
        _, trailing, _ = PARTICLE_FIELDS[name]
        return (rows,) + tuple(self._dims[d] if isinstance(d, str) else d for d in trailing)

    def _allocate(self, name, rows):
        dtype, _, fill = PARTICLE_FIELDS[name]
        return np.full(self._shape(name, rows), fill, dtype=dtype)

    @property
    def count(self) -> int:
        return self._count

    def __len__(self) -> int:
        return self._count

    @property
    def capacity(self) -> int:
        return self._buffers["ids"].shape[0]

    @property
    def wall_count(self) -> int:
        return self._dims["W"]

    @property
    def size_classes(self) -> int:
        return self._dims["K"]

    def __getstate__(self):
        # the views are derived from the buffers: a copy makes them again (a copied view would
        # no longer share memory with its buffer)
        return {name: value for name, value in self.__dict__.items()
                if name not in PARTICLE_FIELDS}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._refresh_views()

    def field(self, name) -> np.ndarray:
        return self._buffers[name][: self._count]

    @property
    def wall_loads_enabled(self) -> bool:
        """Whether the wall-load fields have a column per wall ("L" = "W")."""
        return self._dims["L"] == self._dims["W"] and (self._dims["W"] > 0
                                                       or self.__dict__.get("_loads", False))

    def enable_wall_loads(self):
        """Give the wall-load fields (wall_force, wall_torque, wall_contact_point,
        wall_contact_normal, wall_load_shear, wall_load_history) a column per wall from now on
        (zeros: no contact recorded yet)."""
        self._loads = True
        self.set_dimension("L", self._dims["W"])

    @property
    def impacts_tracked(self) -> bool:
        """Whether the wall impact fields have a column per wall ("I" = "W")."""
        return self.__dict__.get("_impacts", False)

    def set_impact_tracking(self, tracked: bool):
        """Give the wall impact fields (wall_impact_energy, wall_impact_state,
        wall_previous_force, wall_unloading_scale, wall_completed_energy) a column per wall
        while ``tracked`` (fresh values where they had none), none otherwise."""
        self._impacts = bool(tracked)
        self.set_dimension("I", self._dims["W"] if tracked else 0)

    @property
    def contact_history_size(self) -> int:
        return self._dims["H"]

    def set_contact_history(self, size: int):
        """Give each wall contact ``size`` columns of history beyond the tangential spring
        (ContactModel.contact_history_columns; fresh values where it had none)."""
        self.set_dimension("H", size)

    def set_dimension(self, dimension: str, size: int):
        """Change the number of walls ("W"), size classes ("K"), wall-load columns ("L") or
        impact columns ("I"); existing columns are kept. Once wall loads are enabled, "L"
        follows "W"; while impacts are tracked, "I" does."""
        size = int(size)
        if dimension == "W" and self.__dict__.get("_loads", False):
            self.set_dimension("L", size)
        if dimension == "W" and self.__dict__.get("_impacts", False):
            self.set_dimension("I", size)
        if self._dims[dimension] == size:
            return
        old = self._buffers
        self._dims[dimension] = size
        for name, (_, trailing, _) in PARTICLE_FIELDS.items():
            if dimension in trailing:
                fresh = self._allocate(name, self.capacity)
                common = tuple(slice(0, min(before, after))
                               for before, after in zip(old[name].shape, fresh.shape))
                fresh[common] = old[name][common]
                self._buffers[name] = fresh
        self._refresh_views()

    def reset_columns(self, dimension: str, start: int, stop: int | None = None):
        """Set the columns [start, stop) of every field with ``dimension`` to their fill value
        (fresh contacts), e.g. when the meaning of wall columns changed."""
        dimensions = {dimension, "L", "I"} if dimension == "W" else {dimension}
        for name, (_, trailing, fill) in PARTICLE_FIELDS.items():
            if dimensions & set(trailing):
                self._buffers[name][:, start:stop] = fill

    def _reserve(self, rows):
        if rows <= self.capacity:
            return
        capacity = max(rows, int(self.capacity * 1.5) + 16)
        for name in PARTICLE_FIELDS:
            fresh = self._allocate(name, capacity)
            fresh[: self._count] = self._buffers[name][: self._count]
            self._buffers[name] = fresh
        self._refresh_views()

    # -- changes to the particle set -----------------------------------------------------------
    def append(self, **columns) -> slice:
        """Append rows; ``columns`` maps field names to arrays of equal length. Returns the slice."""
        unknown = set(columns) - set(PARTICLE_FIELDS)
        if unknown:
            raise ValueError(f"unknown particle fields {sorted(unknown)}")
        lengths = {np.shape(values)[0] for values in columns.values()}
        if len(lengths) != 1:
            raise ValueError(f"columns of different lengths: {lengths}")
        rows = lengths.pop()
        start = self._count
        self._reserve(start + rows)
        for name in PARTICLE_FIELDS:
            fill = PARTICLE_FIELDS[name][2]
            target = self._buffers[name][start: start + rows]
            target[...] = columns[name] if name in columns else fill
        self._count = start + rows
        self._refresh_views()
        return slice(start, start + rows)

    def replace(self, rows: np.ndarray, **columns) -> np.ndarray:
        """Put the first ``len(rows)`` entries of ``columns`` into ``rows`` (their particles
        are gone; every field not in ``columns`` gets its fill value there) and append the
        others. The other rows keep their place, so nothing moves. Returns the rows written,
        in the order of ``columns``."""
        rows = np.asarray(rows, dtype=np.int64)
        unknown = set(columns) - set(PARTICLE_FIELDS)
        if unknown:
            raise ValueError(f"unknown particle fields {sorted(unknown)}")
        lengths = {np.shape(values)[0] for values in columns.values()}
        if len(lengths) != 1 or lengths.pop() < rows.size:
            raise ValueError(f"columns of lengths {lengths} for {rows.size} rows to replace")
        replaced = rows.size
        for name in PARTICLE_FIELDS:
            fill = PARTICLE_FIELDS[name][2]
            self._buffers[name][rows] = columns[name][:replaced] if name in columns else fill
        appended = self.append(**{name: values[replaced:] for name, values in columns.items()})
        return np.concatenate([rows, np.arange(appended.start, appended.stop)])

    def _contiguous(self) -> bool:
        """Whether every buffer is C-contiguous (those of a loaded state may not be), as the
        moves of whole stretches of rows in place need."""
        return all(buffer.flags.c_contiguous for buffer in self._buffers.values())

    def remove(self, remove_mask: np.ndarray):
        """Remove the rows where ``remove_mask`` is true, keeping the survivors' order.

        Where the survivors lie in few stretches (ghosts and leaving particles at a build on
        several MPI ranks, particles leaving the domain), each stretch is moved down in place,
        a memmove of its bytes (:data:`FEW_RUNS` at most); otherwise each field is gathered."""
        keep = ~np.asarray(remove_mask, dtype=bool)
        survivors = int(keep.sum())
        if survivors == self._count:
            return
        starts, ends = true_runs(keep)
        if starts.shape[0] <= FEW_RUNS and self._contiguous():
            for name in PARTICLE_FIELDS:
                move_runs_down(self._buffers[name], starts, ends)
        else:
            for name in PARTICLE_FIELDS:
                buffer = self._buffers[name]
                buffer[:survivors] = buffer[: self._count][keep]
        self._count = survivors
        self._refresh_views()

    def reorder(self, order: np.ndarray):
        """Put row ``order[k]`` at row k (a permutation of the live rows).

        Only the rows that move are copied: the span from the first to the last k with
        order[k] != k (the rows of a rank at a build on several MPI ranks mostly keep their
        places). A few columns of a field at a time (REORDER_BYTES per row), so that the copy
        is not a whole field: the plane-wall springs alone are 120 bytes per particle with
        five planes, and a whole copy of them was the peak of a settled bed's memory, at each
        spatial sort (docs/performance.md, "Memory"). Where the span is made of few stretches
        of consecutive rows (:data:`FEW_RUNS` at most), they are copied as blocks, else
        gathered row by row."""
        order = np.asarray(order, dtype=np.int64)
        if order.shape != (self._count,):
            raise ValueError(f"order has shape {order.shape}, expected ({self._count},)")
        count = self._count
        moved = np.flatnonzero(order != np.arange(count))
        if moved.shape[0] == 0:
            return
        first, last = int(moved[0]), int(moved[-1]) + 1
        span = order[first:last]   # (a permutation of first..last - 1)
        breaks = np.flatnonzero(np.diff(span) != 1) + 1
        run_starts = np.concatenate([[0], breaks])
        run_ends = np.concatenate([breaks, [span.shape[0]]])
        lengths = run_ends - run_starts
        if (run_starts.shape[0] <= FEW_RUNS and 4 * (span.shape[0] - lengths.max()) <= span.shape[0]
                and self._contiguous()):
            # few stretches, the longest three quarters of the span or more: in place, with
            # a copy of the other stretches only
            for name in PARTICLE_FIELDS:
                move_runs(self._buffers[name], first, span, run_starts, run_ends)
            return
        for name in PARTICLE_FIELDS:
            live = self._buffers[name][:count]
            columns = live.size // count if count else 0
            if not columns:
                continue
            # the live rows as rows of columns (setting the shape of a view refuses to copy:
            # the buffers are C-contiguous)
            rows = live.view()
            rows.shape = (count, columns)
            step = max(1, self.REORDER_BYTES // rows.itemsize)
            for column in range(0, columns, step):
                part = rows[:, column:column + step]
                part[first:last] = part[span]

    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of every field (used by checkpoints and tests)."""
        return {name: self.field(name).copy() for name in PARTICLE_FIELDS}

    # -- state ----------------------------------------------------------------------------------
    # the buffers' live rows and the dimensions are state (capacity is not: the rows beyond
    # count hold nothing); the views are the fields' live rows; _loads and _impacts follow
    # from L and I
    STATE_ATTRIBUTES = frozenset({"_count", "_dims", "_buffers", "_loads", "_impacts"})
    NOT_IN_STATE = frozenset(PARTICLE_FIELDS)
    # fields a state may lack (states written before they existed): zeros
    # (wall_load_history: the copy of wall_contact_history that it is between steps)
    OPTIONAL_FIELDS = ("wall_contact_history", "wall_torque", "release_time", "clump",
                       "wall_load_history")
    # names of states written before the history was generic: the rolling spring's columns,
    # "R" and wall_rolling_history, are the whole contact history of those models ("H")
    LEGACY_NAMES = {"R": "H", "wall_rolling_history": "wall_contact_history"}

    def state_dict(self) -> dict:
        """``count`` and the dimensions ``W``, ``K``, ``L``, ``I``, ``H`` (see
        PARTICLE_FIELDS), and the live rows of every field (the arrays themselves)."""
        state = {"count": self._count, **{name: int(size) for name, size in self._dims.items()}}
        state.update((name, self.field(name)) for name in PARTICLE_FIELDS)
        return state

    def load_state_dict(self, state):
        """Replace the particles by those of a :meth:`state_dict`. ``L`` and ``I`` are 0 or W
        (absent: W, states written before they existed), ``H`` from 0 to
        MAX_CONTACT_HISTORY (absent: 0; states written before it have ``R`` and
        ``wall_rolling_history`` instead, which load as ``H`` and ``wall_contact_history``)."""
        from .contact.submodels.registry import MAX_CONTACT_HISTORY
        from .state_dict import StateError, StateReader
        state = StateReader.of(_renamed(state, self.LEGACY_NAMES))
        count = state.value("count", "int")
        walls = state.value("W", "int")
        classes = state.value("K", "int")
        if count < 0 or walls < 0 or classes < 1:
            raise StateError(f"particle count {count} / walls W = {walls} / size classes K = "
                             f"{classes} out of range")
        dims = {"W": walls, "K": classes}
        for name, kind in (("L", "wall-load"), ("I", "impact")):
            columns = state.value(name, "int", optional=True)
            if columns is None:
                columns = walls
            if columns not in (0, walls):
                raise StateError(f"particle arrays with {name} = {columns} {kind} columns; "
                                 f"allowed: 0 or W = {walls}")
            dims[name] = columns
        dims["H"] = state.value("H", "int", optional=True) or 0
        if not 0 <= dims["H"] <= MAX_CONTACT_HISTORY:
            raise StateError(f"particle attribute H = {dims['H']} is out of range: contact "
                             f"history columns from 0 to {MAX_CONTACT_HISTORY}")
        state.refuse_unknown(set(PARTICLE_FIELDS) | {"count", *dims}, "particle fields")
        columns = {}
        for name, (dtype, trailing, fill) in PARTICLE_FIELDS.items():
            shape = (count,) + tuple(dims[d] if isinstance(d, str) else d for d in trailing)
            if name == "wall_load_history" and name not in state and dims["L"]:
                columns[name] = columns["wall_contact_history"].copy()
                continue
            if name in self.OPTIONAL_FIELDS and name not in state:
                columns[name] = np.full(shape, fill, dtype=dtype)
                continue
            columns[name] = state.array(name, dtype, shape)
        self.remove(np.ones(self._count, np.bool_))
        self.set_dimension("W", walls)
        self.set_dimension("K", classes)
        self.set_dimension("I", dims["I"])   # (a simulation then sets it as its model needs)
        self._impacts = bool(dims["I"]) or self.impacts_tracked
        self.set_contact_history(dims["H"])
        if dims["L"]:
            self.enable_wall_loads()
        self.append(**columns)


def _renamed(state, names: dict[str, str]):
    """A reader of ``state`` (a dict or a StateReader) in which the keys of ``names`` that it
    has, and not their new names, are read under their new names (states of earlier
    versions)."""
    from .state_dict import StateReader
    reader = StateReader.of(state)
    found = {old: new for old, new in names.items() if old in reader and new not in reader}
    if not found:
        return reader
    renamed = {found.get(key, key): reader.state[key] for key in reader.state}
    return StateReader(renamed, reader.path, reader.describe)


# force on the owner (3), n x F_t (3), R_j - delta/2 (0 when not touching), impact completed
# (1 or 0), rolling torque on the owner (3; written only with a rolling-friction model)
PARTNER_ROW_WIDTH = 11


class PairHistory:
    """History of particle-particle contacts, one row per candidate pair of the neighbour list.

    The impact fields (impact_energy, impact_state, previous_force, unloading_scale,
    completed_energy) have a row per pair only while impacts are tracked
    (:meth:`set_impact_tracking`, the contact model has fragmentation), else none: a plain
    Hertz run does not carry their 33 bytes per pair."""

    IMPACT_FIELDS = ("impact_energy", "impact_state", "previous_force", "unloading_scale",
                     "completed_energy")

    def __init__(self, track_impacts: bool = False, contact_history_size: int = 0):
        self.track_impacts = bool(track_impacts)
        # columns of history beyond the tangential spring (ContactModel.
        # contact_history_columns), and whether each changes sign with the pair's orientation
        # (all do until set_contact_history says otherwise: the rolling spring, the only
        # history of states written before the columns were generic)
        self.contact_history_size = int(contact_history_size)
        self.contact_history_reverses = np.ones(self.contact_history_size, np.bool_)
        self.resize(0)

    def resize(self, pairs: int, initialised: bool = True):
        """``pairs`` rows of fresh history, or of uninitialised memory for a caller that
        writes every row (``initialised`` false)."""
        make = np.zeros if initialised else np.empty
        self.shear = make((pairs, 3))
        self.contact_history = make((pairs, self.contact_history_size))
        self.overlap = make(pairs)
        self._fresh_impact_fields(pairs if self.track_impacts else 0, initialised)
        # scratch of the pair kernel with several threads, allocated when first needed
        self.partner_rows = np.zeros((0, PARTNER_ROW_WIDTH))

    def _fresh_impact_fields(self, rows: int, initialised: bool = True):
        make = np.zeros if initialised else np.empty
        self.impact_energy = make(rows)
        self.impact_state = make(rows, np.int8)
        self.previous_force = make(rows)
        self.unloading_scale = np.ones(rows) if initialised else np.empty(rows)
        self.completed_energy = make(rows)

    def set_impact_tracking(self, tracked: bool):
        """Give the impact fields a row per pair (fresh values where they had none) while
        ``tracked``, none otherwise."""
        self.track_impacts = bool(tracked)
        rows = self.shear.shape[0] if self.track_impacts else 0
        if self.impact_energy.shape[0] != rows:
            self._fresh_impact_fields(rows)

    def set_contact_history(self, reverses):
        """Give each pair a column of history beyond the tangential spring per entry of
        ``reverses`` (ContactModel.contact_history_reverses: whether the column changes sign
        with the pair's orientation); fresh values where it had none."""
        reverses = np.asarray(reverses, np.bool_).reshape(-1)
        size = reverses.shape[0]
        self.contact_history_reverses = reverses.copy()
        if size != self.contact_history_size:
            self.contact_history_size = size
            fresh = np.zeros((self.shear.shape[0], size))
            keep = min(size, self.contact_history.shape[1])
            fresh[:, :keep] = self.contact_history[:, :keep]
            self.contact_history = fresh

    # -- state ----------------------------------------------------------------------------------
    # the history of every candidate pair, row by row in the neighbour list's order
    HISTORY_FIELDS = ("shear", "impact_energy", "impact_state", "previous_force",
                      "unloading_scale", "completed_energy", "overlap", "contact_history")
    # fields a state may lack (states written before rolling friction): no columns
    OPTIONAL_FIELDS = ("contact_history",)
    # states written before the history was generic hold the rolling spring, then the whole
    # contact history of their models, as rolling_history
    LEGACY_NAMES = {"rolling_history": "contact_history"}
    STATE_ATTRIBUTES = frozenset(HISTORY_FIELDS) | {"track_impacts"}
    # contact_history_size / _reverses: the columns of contact_history, set by the contact
    # model (Simulation.size_history_for_model); partner_rows: scratch rows of the pair
    # kernel, written and read within one force evaluation
    NOT_IN_STATE = frozenset({"contact_history_size", "contact_history_reverses",
                              "partner_rows"})

    def state_dict(self) -> dict:
        """Every history array (the arrays themselves; the impact fields have a row per pair
        or, when impacts are not tracked, none) and ``track_impacts``."""
        state = {name: getattr(self, name) for name in self.HISTORY_FIELDS}
        state["track_impacts"] = bool(self.track_impacts)
        return state

    @classmethod
    def from_state_dict(cls, state, pairs: int | None = None) -> "PairHistory":
        """The history of a :meth:`state_dict`: ``pairs`` rows (any number when None, the same
        for every field; the impact fields may have none), ``contact_history`` 0 to
        MAX_CONTACT_HISTORY columns (absent: 0; ``rolling_history`` in states written before
        it). ``track_impacts`` absent (states written before it was stored): whether the
        impact fields have the rows of the others."""
        from .contact.submodels.registry import MAX_CONTACT_HISTORY
        from .state_dict import StateError
        state = _renamed(state, cls.LEGACY_NAMES)
        template = cls(track_impacts=True)
        values = {}
        for name in cls.HISTORY_FIELDS:
            like = getattr(template, name)
            rows = pairs
            if name in cls.IMPACT_FIELDS and name in state \
                    and np.shape(state.state[name])[:1] == (0,):
                rows = 0    # impacts were not tracked
            if name in cls.OPTIONAL_FIELDS:
                if name not in state:
                    continue
                values[name] = state.array(name, like.dtype, (rows, None))
                if values[name].shape[1] > MAX_CONTACT_HISTORY:
                    raise StateError(f"{state.name(name, 'array')} has "
                                     f"{values[name].shape[1]} columns, expected 0 to "
                                     f"{MAX_CONTACT_HISTORY}")
                continue
            values[name] = state.array(name, like.dtype, (rows,) + like.shape[1:])
        lengths = {values[name].shape[0] for name in values if name not in cls.IMPACT_FIELDS}
        impact_lengths = {values[name].shape[0] for name in cls.IMPACT_FIELDS}
        if len(lengths) != 1 or len(impact_lengths) != 1 or not impact_lengths <= lengths | {0}:
            expected = "the same length" if pairs is None else pairs
            raise StateError(f"pair history arrays have lengths "
                             f"{sorted(lengths | impact_lengths)}, expected {expected} (or 0 "
                             "for the impact fields)")
        rows = lengths.pop()
        values.setdefault("contact_history", np.zeros((rows, 0)))
        tracked = state.value("track_impacts", "bool", optional=True)
        if tracked is None:
            tracked = rows > 0 and impact_lengths == {rows}
        history = cls(track_impacts=tracked,
                      contact_history_size=values["contact_history"].shape[1])
        for name, array in values.items():
            setattr(history, name, array)
        return history

    def take_rows(self, rows: np.ndarray):
        """Keep only the history ``rows``, in that order (the pairs of a part of the neighbour
        list, :meth:`fragdem.neighbor.NeighborList.restricted_to`)."""
        rows = np.asarray(rows, dtype=np.int64)
        pairs = self.shear.shape[0]
        for name in self.HISTORY_FIELDS:
            values = getattr(self, name)
            if values.shape[0] == pairs:   # (the impact fields have no rows when untracked)
                setattr(self, name, values[rows])

    def partner_rows_for(self, rows: int) -> np.ndarray:
        """``rows`` rows for the partner shares of the particles that two threads' chunks
        share (:func:`fragdem.neighbor._partner_split`), written and read within one force
        evaluation (not history, not checkpointed)."""
        if self.partner_rows.shape[0] < rows:
            self.partner_rows = np.zeros((max(rows, 2 * self.partner_rows.shape[0]),
                                          PARTNER_ROW_WIDTH))
        return self.partner_rows

    def remap(self, source_rows: np.ndarray, flipped: np.ndarray | None = None):
        """New rows take the history of ``source_rows`` of the old table (-1: fresh contact).
        Where ``flipped``, the pair's orientation (owner, partner) changed: the tangential
        spring, the displacement of the owner relative to the partner, changes sign, and so
        do the contact history columns that say so (``contact_history_reverses``).

        One field after the other, each old array let go as soon as its new one is written,
        so that the peak of a neighbour build holds the old history and one new field, not
        two whole tables (docs/performance.md, "Memory")."""
        pairs = source_rows.shape[0]
        if flipped is None:
            flipped = np.zeros(pairs, np.bool_)
        springs = (("shear", _SHEAR_REVERSES), ("overlap", _OVERLAP_REVERSES),
                   ("contact_history", self.contact_history_reverses))
        for name, reverses in springs:
            old = getattr(self, name)
            setattr(self, name, None)   # (``old`` is then its only reference here)
            # uninitialised: every row is written, taken over or fresh (np.zeros would map
            # fresh zero pages, one fault per 4 KiB written, and the rows taken over would be
            # written twice)
            new = np.empty((pairs,) + old.shape[1:])
            _take_spring_rows(source_rows, flipped, reverses, _as_rows(old), _as_rows(new))
            setattr(self, name, new)
            del old
        old_impacts = tuple(getattr(self, name) for name in
                            ("impact_energy", "impact_state", "unloading_scale",
                             "previous_force"))
        self._fresh_impact_fields(pairs if self.track_impacts else 0, initialised=False)
        if self.track_impacts:   # (the impact fields have no rows otherwise)
            _take_impact_rows(source_rows, *old_impacts, self.impact_energy,
                              self.impact_state, self.unloading_scale, self.previous_force,
                              self.completed_energy)
        # scratch of the pair kernel with several threads, allocated when first needed
        self.partner_rows = np.zeros((0, PARTNER_ROW_WIDTH))


# which columns of a field change sign with a pair's orientation (PairHistory.remap): the
# tangential spring's three, the overlap's one not
_SHEAR_REVERSES = np.ones(3, np.bool_)
_OVERLAP_REVERSES = np.zeros(1, np.bool_)


def _as_rows(values: np.ndarray) -> np.ndarray:
    """A field of the pair history as rows of columns: itself, or a 1-D field as an (n, 1)
    view."""
    return values if values.ndim == 2 else values.reshape(values.shape[0], 1)


@njit(cache=True, error_model="numpy")
def _take_spring_rows(source_rows, flipped, reverses, old, new):
    """Row k of ``new``: row source_rows[k] of ``old`` (negated in the columns that
    ``reverses`` where ``flipped``: the tangential displacement and the rolling torque are those
    of the owner relative to the partner), or the fresh history of a new contact, zeros, where
    it is -1 (the values of :meth:`PairHistory.resize`). One field of the pair history, as rows
    of columns (a field of one column as an (n, 1) view)."""
    columns = new.shape[1]
    for k in range(source_rows.shape[0]):
        row = source_rows[k]
        for column in range(columns):
            if row < 0:
                new[k, column] = 0.0
            elif flipped[k] and reverses[column]:
                new[k, column] = -old[row, column]
            else:
                new[k, column] = old[row, column]


@njit(cache=True, error_model="numpy")
def _take_impact_rows(source_rows, old_energy, old_state, old_scale, old_previous, energy,
                      state, scale, previous, completed):
    """The impact fields of row k: those of row source_rows[k] of the old history, or a fresh
    contact's where it is -1 (the values of :meth:`PairHistory.resize`: no impact under way,
    the unloading scale 1). The completed impact energy is fresh in every row (it is
    published and read within one step)."""
    for k in range(source_rows.shape[0]):
        row = source_rows[k]
        if row < 0:
            energy[k] = 0.0
            state[k] = 0
            scale[k] = 1.0
            previous[k] = 0.0
        else:
            energy[k] = old_energy[row]
            state[k] = old_state[row]
            scale[k] = old_scale[row]
            previous[k] = old_previous[row]
        completed[k] = 0.0
