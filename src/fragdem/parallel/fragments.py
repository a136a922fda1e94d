"""Fragmentation on several MPI ranks: the same breakage events, fragment ids, strengths and
placements as the serial run, for every number of ranks.

The serial stage (:mod:`fragdem.fragmentation`) decides breakage per particle from its own
impacts, so each rank decides it for the particles it owns (their pairs are complete there;
ghosts are never damaged or broken: :func:`owned_only`). What one rank cannot know alone is
where a particle's fragments go in the serial order of ids and rows:

* resolved mode: the serial run replaces the marked particles of a step in ascending parent
  id, the fragments of parent k taking the ids ``next_id + (fragments of the parents before
  it) ...``. Here every rank sends the others the per-parent values the fragment sizes are
  drawn from (:func:`every_rank_parents`), so that every rank computes the sizes, ids, fines
  ledger and events of all parents in that order, exactly as the serial run does; the owner
  of each parent then places its fragments (placement reads the parent's contacts). Every
  random draw is already keyed by (seed, id) (:mod:`fragdem.fragmentation.rng`: the parent's
  rotation by its id, each fragment's strength by its new id), so the same parents give the
  same numbers on every rank count.
* the rows: the serial run puts each parent's largest fragment in its row and appends the
  others, parent after parent. Here the first fragment takes the parent's place in the serial
  order (``order_key``) and the others get places after every particle of every rank, in the
  serial append order (:func:`appended_order_keys`).
* unresolved mode: the particles that become fragmented in a step are logged in the serial
  run in row order; each rank logs its own, and :func:`merge_step_events` joins them in the
  serial order on every rank.
"""
from __future__ import annotations

import numpy as np

from .exchange import concatenate_packed


def owned_only(decomposed, flags: np.ndarray) -> np.ndarray:
    """``flags`` (one per row) with the ghost rows cleared: a ghost's contacts are not all on
    this rank, so its owner alone decides its damage and breakage (serial: ``flags``)."""
    if decomposed is None:
        return flags
    return flags & decomposed.owned


def every_rank_parents(decomposed, parents: dict) -> tuple[dict, np.ndarray, int]:
    """The breaking parents of all ranks (collective): ``parents`` (this rank's, per-parent
    arrays in ascending id) joined with every other rank's, in ascending id, the indices of
    this rank's parents among them (ascending), and the largest place in the serial order of
    any particle of any rank (for the appended fragments)."""
    largest_key = int(decomposed.order_key.max(initial=-1))
    pieces = decomposed.comm.allgather((parents, largest_key))
    joined = concatenate_packed([piece for piece, _ in pieces])
    rank_of = np.concatenate([np.full(piece["ids"].shape[0], rank, np.int64)
                              for rank, (piece, _) in enumerate(pieces)])
    order = np.argsort(joined["ids"], kind="stable")
    joined = {name: values[order] for name, values in joined.items()}
    local = np.flatnonzero(rank_of[order] == decomposed.rank)
    decomposed.statistics["breakage_events"] += int(local.size)
    return joined, local, max(key for _, key in pieces)


def appended_order_keys(largest_key: int, first_fragment: np.ndarray, local: np.ndarray,
                        counts: np.ndarray) -> np.ndarray:
    """Places in the serial order of the fragments that this rank appends (all but the first
    of each of its parents ``local``, parent after parent): the serial run appends the
    non-first fragments of all parents in parent order, parent g's from index
    first_fragment[g] - g of that list on; they follow every particle there is."""
    return largest_key + 1 + runs(first_fragment[local] - local, counts[local] - 1)


def runs(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The integers starts[k], starts[k] + 1, ..., starts[k] + lengths[k] - 1, one run after
    the other (int64)."""
    starts = np.asarray(starts, np.int64)
    lengths = np.asarray(lengths, np.int64)
    offsets = np.zeros(lengths.shape[0] + 1, np.int64)
    np.cumsum(lengths, out=offsets[1:])
    within = np.arange(offsets[-1], dtype=np.int64) - np.repeat(offsets[:-1], lengths)
    return np.repeat(starts, lengths) + within


def merge_step_events(simulation, stage, first: int):
    """Unresolved mode (collective, every step): the events this rank logged from index
    ``first`` of ``stage.events`` on, joined with every other rank's of the same step in the
    serial order (the serial row order of their particles), on every rank."""
    decomposed = simulation._decomposition
    mine = stage.events[first:]
    decomposed.statistics["breakage_events"] += len(mine)
    keys = np.zeros(0, np.int64)
    if mine:
        particles = simulation.particles
        owned = np.flatnonzero(decomposed.owned)
        ids = particles.ids[owned]
        sorter = np.argsort(ids)
        wanted = np.array([event["parent_id"] for event in mine], np.int64)
        keys = decomposed.order_key[owned[sorter[np.searchsorted(ids, wanted, sorter=sorter)]]]
    pieces = decomposed.comm.allgather((keys, mine))
    if not any(events for _, events in pieces):
        return
    all_keys = np.concatenate([piece_keys for piece_keys, _ in pieces])
    all_events = [event for _, events in pieces for event in events]
    merged = [all_events[k] for k in np.argsort(all_keys, kind="stable").tolist()]
    del stage.events[first:]
    stage.events.extend(merged)
    stage.unwritten_events += len(merged) - len(mine)
