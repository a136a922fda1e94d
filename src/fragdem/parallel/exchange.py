"""Packing of particles and contact-history rows, and their exchange between ranks.

A particle travels with every field of :data:`fragdem.state.PARTICLE_FIELDS`, taken by name (a
field added there travels without an edit here), plus the per-particle arrays the decomposed
run keeps beside them (``extra``: its place in the serial order). A contact's history travels
as its row of every :attr:`fragdem.state.PairHistory.HISTORY_FIELDS` array with its oriented
key (id_owner << 32 | id_partner, :func:`fragdem.neighbor.pair_keys`).
"""
from __future__ import annotations

import numpy as np

from ..state import PARTICLE_FIELDS, PairHistory


def pack_particles(particles, rows, extra: dict | None = None) -> dict:
    """Copies of ``rows`` of every particle field (and of each array of ``extra``, aligned
    with the particle rows), by name."""
    rows = np.asarray(rows, dtype=np.int64)
    packed = {name: particles.field(name)[rows] for name in PARTICLE_FIELDS}
    for name, values in (extra or {}).items():
        packed[name] = np.asarray(values)[rows]
    return packed


def packed_count(packed: dict) -> int:
    return int(packed["ids"].shape[0])


def concatenate_packed(pieces: list[dict]) -> dict:
    """One pack of the rows of several (the same names in each)."""
    names = pieces[0].keys()
    return {name: np.concatenate([piece[name] for piece in pieces]) for name in names}


def append_packed(particles, packed: dict) -> slice:
    """Append the particles of a pack (its particle fields; the other entries are the caller's);
    returns their rows."""
    return particles.append(**{name: packed[name] for name in PARTICLE_FIELDS})


def pack_history(history: PairHistory, keys: np.ndarray, rows) -> dict:
    """Copies of the history ``rows`` with their oriented ``keys``: ``keys`` and every history
    field (the impact fields with no rows while impacts are not tracked)."""
    rows = np.asarray(rows, dtype=np.int64)
    packed = {"keys": np.asarray(keys, np.int64)[rows]}
    for name in PairHistory.HISTORY_FIELDS:
        values = getattr(history, name)
        packed[name] = values[rows] if values.shape[0] == keys.shape[0] else values[:0]
    return packed


def exchange(comm, outgoing: list) -> list:
    """outgoing[r] goes to rank r (None: nothing); returns what each rank sent here, by rank
    (mpi4py's alltoall of Python objects)."""
    return comm.alltoall(outgoing)
