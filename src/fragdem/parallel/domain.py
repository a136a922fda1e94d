"""The per-rank state of a run on several MPI ranks, and the steps it adds to a time step.

Each rank holds the particles of its sub-domain (:mod:`.decomposition`; *owned*) and, as
*ghosts*, every particle of the other ranks within the largest pair reach (2 R_max + skin) of
its box. Its rows are kept in the particles' order of the serial run (``order_key``: the row a
particle would have in one process; the rows of a serial run are the order particles were
added in, re-ordered by the spatial sort, which is repeated here with reductions over the
ranks). The neighbour list is built on the rank's rows with the cell grids of the whole
system (:class:`GlobalExtent`), so an owned particle has the pairs of the serial run, owned by
the same particle, in the same order: the pair kernel then forms its force and torque sums
with the same operands in the same order, and the results are those of the serial run bit
for bit, for any number of ranks and threads (forces on ghosts are computed too, and not used).

Between two neighbour builds the rows do not change: after each drift the owners send their
ghosts' positions, velocities, angular velocities and displacements since the build
(:meth:`DecomposedRun.after_drift`). At a build (all ranks together, when any particle moved
more than skin / 2) the ghosts are dropped, the particles that left the box move to the
rank whose box holds them with all their fields and the history rows of their contacts, and
the ghosts are sent again (:meth:`DecomposedRun.redistribute`). At each spatial sort (every
``sort_every`` steps) the boxes are cut anew by particle count (re-balance), and at any other
build where the particles the ranks would own are out of balance (the largest count over the
mean above ``Simulation.rebalance_threshold``: a lopsided charge, fragments multiplying where
breakage happens). The boxes decide only where a particle's rows are kept, never the order of
its sums, so re-balancing changes no result.

History of a contact: the row of a pair that has an owned particle on a rank is that of the
serial run (its two particles are exact at every step, and it was exact at the build). At a
build the new pairs take those rows of the rank's last list (found by each particle's row
there, as a serial build finds them), and the pairs not found there the rows that migrating
particles brought from their old rank, by id key (:meth:`DecomposedRun.history_sources`).

Particles made inside a run (fragments, :mod:`.fragments`; fed particles, :mod:`.feeds`) are
appended to the owned rows with places in the serial order after every particle of every
rank, in the order the serial run appends them (:meth:`DecomposedRun.rows_appended`,
:meth:`DecomposedRun.particles_added`); every rank then rebuilds its list at the next step.

Periodic axes: a ghost is sent once, at its own position, to every rank that one of its
periodic images is near (the contact kernels take the minimum image). Checkpoints: rank 0
gathers the serial run's state (:meth:`DecomposedRun.gathered_state`); a state that ran before
(loaded from a checkpoint of any number of ranks) is shared out as parts of its neighbour list
(:meth:`DecomposedRun._share_loaded_list`), so that it goes on bit for bit.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from ..errors import ValidationError
from ..neighbor import transfer_rows
from ..state import PairHistory
from .communicator import allreduce_array
from .decomposition import bisection_boxes, ghost_ranks, owner_of, regular_sample
from .exchange import (append_packed, concatenate_packed, exchange, pack_history,
                       pack_particles, packed_count)
from .ghosts import GhostUpdate
from .ordering import global_ranks
from .support import refuse_unsupported


class GlobalExtent:
    """The reductions over all ranks that a neighbour build needs for the grids of the whole
    system (:meth:`fragdem.neighbor.NeighborList.build`): each particle counted once, on the
    rank that owns it (``counted``: the owned rows)."""

    def __init__(self, comm, counted: np.ndarray):
        self.comm = comm
        self.counted = counted

    def bounds(self, positions, radii):
        """(particles in all, largest radius, smallest radius, lower corner, upper corner of
        the bounding box of all particles)."""
        local = np.full(8, -np.inf)
        if positions.shape[0]:
            local[0] = radii.max()
            local[1] = -radii.min()
            local[2:5] = [positions[:, axis].max() for axis in range(3)]
            local[5:8] = [-positions[:, axis].min() for axis in range(3)]
        largest = allreduce_array(self.comm, local, "max")
        total = int(self.comm.allreduce(int(np.count_nonzero(self.counted))))
        if not total:
            return 0, 0.0, 0.0, np.zeros(3), np.zeros(3)
        return total, largest[0], -largest[1], -largest[5:8], largest[2:5]

    def members(self, level_of, levels) -> np.ndarray:
        """Particles of all ranks on each grid level."""
        return allreduce_array(self.comm, np.bincount(level_of[self.counted],
                                                      minlength=levels).astype(np.int64), "sum")

    def crowding(self, cell_of, cells) -> float:
        """sum n_c**2 / N over the cells of the grid, n_c counted over all ranks (as
        fragdem.neighbor._crowding). Each rank counts its own particles per occupied cell and
        sends each count to the rank that sums that cell (the cell's index modulo the ranks),
        which adds up its cells' squares: O(particles per rank) for every rank, where a sum
        of an integer per cell of the whole grid would be O(N). The sums are of integers, so
        the value is the same for any number of ranks."""
        del cells   # (the cells that no particle occupies add nothing)
        size = self.comm.Get_size()
        occupied, counts = np.unique(cell_of[self.counted], return_counts=True)
        summing_rank = occupied % size
        outgoing = [(occupied[summing_rank == rank], counts[summing_rank == rank])
                    for rank in range(size)]
        incoming = self.comm.alltoall(outgoing)
        cells_here = np.concatenate([item[0] for item in incoming])
        counts_here = np.concatenate([item[1] for item in incoming]).astype(np.int64)
        per_cell = np.zeros(0, np.int64)
        if cells_here.shape[0]:
            order = np.argsort(cells_here)
            ordered = cells_here[order]
            firsts = np.flatnonzero(np.concatenate([[True], ordered[1:] != ordered[:-1]]))
            per_cell = np.add.reduceat(counts_here[order], firsts)
        local = np.array([int(np.sum(per_cell * per_cell)), int(counts_here.sum())], np.int64)
        squares, total = (int(value) for value in allreduce_array(self.comm, local, "sum"))
        return float(squares) / total if total else 0.0


def imbalance(counts) -> float:
    """The largest particle count of a rank over the mean count (1: balanced; 1 without
    particles)."""
    counts = np.asarray(counts)
    total = float(counts.sum())
    return float(counts.max()) * counts.shape[0] / total if total else 1.0


def prepare(sim, decomposed):
    """At the start of every run on several ranks: refuse what is not supported yet, and at
    the first one distribute the particles (every rank built the same simulation; each
    keeps those of its box). Returns the DecomposedRun."""
    refuse_unsupported(sim)
    if decomposed is None:
        decomposed = DecomposedRun(sim)
    return decomposed


class DecomposedRun:
    """Which rows of ``sim.particles`` this rank owns, each row's place in the serial order,
    the sub-domains and the ghost exchange of the present neighbour list."""

    def __init__(self, sim):
        comm = sim.comm
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        particles = sim.particles
        loaded = sim.neighbors is not None and sim.neighbors.builds > 0
        # a loaded list goes on: a valid one, or one invalidated by fragments (each parent's
        # first fragment in its row, the others appended; the next step rebuilds it)
        if loaded and not (
                sim.pair_history.shear.shape[0] == sim.neighbors.pair_count
                and (sim.neighbors.owned_start.shape[0] - 1 == particles.count
                     if sim.neighbors.valid
                     else sim.neighbors.rows_kept(particles.ids) is not None)):
            raise ValidationError(
                "a simulation whose neighbour list was invalidated since it last ran (particles "
                f"added or edited) cannot go on on {self.size} MPI ranks: not supported on "
                "several ranks yet")
        # every rank must have built the same simulation
        signature = (particles.count, int(particles.ids.sum()) if particles.count else 0,
                     float(particles.positions.sum()) if particles.count else 0.0)
        signatures = comm.allgather(signature)
        if any(other != signature for other in signatures):
            raise ValidationError(
                f"the {self.size} MPI ranks built different simulations (particles, sum of ids, "
                f"sum of positions: {signatures}); every rank must add the same particles")
        self.boxes = bisection_boxes(particles.positions, self.size)
        owners = owner_of(particles.positions, self.boxes)
        self.send_rows: dict[int, np.ndarray] = {}
        self.receive_rows: dict[int, np.ndarray] = {}
        self._old_history = None
        # (which pairs of the last list had a particle owned here; None: no valid list)
        self._old_pairs_owned = None
        self._received_history: list[dict] = []
        self._ghost_update = None   # (GhostUpdate of the present send and receive rows)
        # (lower corner, cell size) of the last spatial sort's cells (None before the first
        # on these ranks): the boxes are cut along their faces (bisection_boxes)
        self._sort_grid = None
        # counts of this rank: builds, particles that migrated here, history rows they
        # brought, ghosts received at the last build, re-balances, breakage events of its
        # particles (fragdem.parallel.fragments); re-balances above the threshold (of the
        # rebalances: the others were at sorts); the largest and the mean owned count of a
        # rank after the last build and their ratio, the imbalance (the same on every rank)
        self.statistics = {"builds": 0, "migrated_in": 0, "history_rows_in": 0, "ghosts": 0,
                           "rebalances": 0, "breakage_events": 0, "imbalance_rebalances": 0,
                           "owned_largest": 0, "owned_mean": 0.0, "imbalance": 1.0}
        if loaded:
            self._share_loaded_list(sim, owners)
        else:
            mine = owners == self.rank
            # the serial order: the rows of the simulation every rank built
            self.order_key = np.flatnonzero(mine).astype(np.int64)
            particles.remove(~mine)
            self.owned = np.ones(particles.count, np.bool_)
            if sim.neighbors is not None:
                sim.neighbors.invalidate()
        self._install_abort_hook()

    def _share_loaded_list(self, sim, owners):
        """A simulation that ran before (loaded from a checkpoint, of any number of ranks):
        its neighbour list and history go on, so that the next steps sum in the order of its
        list. Each rank keeps its particles, as ghosts those of the others within 2 R_max + 2
        skin of its box (each particle moved less than skin / 2 since the build: every pair
        of the list with a particle of the box is there), and the pairs among these, in the
        list's order, with their history."""
        particles = sim.particles
        skin = sim.neighbors.skin
        cutoff = 2.0 * float(particles.radii.max(initial=0.0)) + 2.0 * skin
        ghosts = ghost_ranks(particles.positions, owners, self.boxes, cutoff, sim.periodic,
                             sim._box_length())
        local = (owners == self.rank) | ghosts[:, self.rank]
        rows = np.flatnonzero(local)
        # (rows appended after the list's: not in it, after all of its rows here too)
        listed = sim.neighbors.owned_start.shape[0] - 1
        part, kept = sim.neighbors.restricted_to(rows[rows < listed])
        sim.pair_history.take_rows(kept)
        sim.neighbors = part
        particles.remove(~local)
        self.order_key = rows.astype(np.int64)
        local_owners = owners[rows]
        self.owned = local_owners == self.rank
        for rank in range(self.size):
            if rank == self.rank:
                continue
            self.receive_rows[rank] = np.flatnonzero(local_owners == rank)
            self.send_rows[rank] = np.flatnonzero(self.owned & ghosts[rows, rank])
        self.statistics["ghosts"] = int(np.count_nonzero(~self.owned))

    def _install_abort_hook(self):
        """An exception that ends one rank's script ends every rank (MPI_Abort), instead of
        leaving the others waiting in a collective forever."""
        previous = sys.excepthook
        comm = self.comm

        def abort_all(kind, value, traceback):
            previous(kind, value, traceback)
            sys.stderr.flush()
            comm.Abort(1)

        if getattr(sys.excepthook, "__name__", "") != "abort_all":
            sys.excepthook = abort_all

    # -- reductions ---------------------------------------------------------------------------
    def total(self, value):
        """The sum of a number over the ranks."""
        return self.comm.allreduce(value)

    def maximum(self, value: float) -> float:
        return float(allreduce_array(self.comm, np.array([value], np.float64), "max")[0])

    def owned_count(self) -> int:
        return int(self.total(int(np.count_nonzero(self.owned))))

    def first_signal(self, name: str | None) -> str | None:
        """The signal that the lowest rank that received one received (None: none)."""
        names = self.comm.allgather(name)
        return next((other for other in names if other is not None), None)

    # -- a time step ----------------------------------------------------------------------------
    def after_drift(self, sim) -> bool:
        """After the drift of a step: whether any rank's particle moved more than skin / 2
        since the build (then every rank rebuilds); else the ghosts take the new positions,
        velocities, angular velocities, displacements since the build and radii (which the
        growth of fragments changes) of their owners (:class:`.ghosts.GhostUpdate`, made
        once per build for its rows)."""
        update = self._ghost_update
        if update is None or not update.serves(self.send_rows, self.receive_rows):
            update = self._ghost_update = GhostUpdate(self.comm, self.send_rows,
                                                      self.receive_rows)
        return update(sim.particles, sim._moved_since_build(), self.owned,
                      0.5 * sim.neighbors.skin)

    # -- a neighbour build ------------------------------------------------------------------------
    def drop_ghosts(self, sim):
        """First part of a build: hold on to the history table of the list (its pairs with an
        owned particle are exact, :meth:`history_sources`), then drop the ghost rows."""
        particles = sim.particles
        neighbors = sim.neighbors
        history = sim.pair_history
        self._old_pairs_owned = None
        # (rows appended since the build, fragments: the list's rows kept their places)
        if (neighbors is not None and neighbors.pair_count
                and history.shear.shape[0] == neighbors.pair_count
                and neighbors.owned_start.shape[0] - 1 <= particles.count
                and self.owned.shape[0] == particles.count):
            # the table itself, not a copy (the remap after the search lets it go)
            self._old_history = {"keys": neighbors.keys,
                                 **{name: getattr(history, name)
                                    for name in PairHistory.HISTORY_FIELDS}}
            self._old_pairs_owned = (self.owned[neighbors.pair_i]
                                     | self.owned[neighbors.pair_j])
        else:
            empty = np.zeros(0, np.int64)
            self._old_history = pack_history(history, empty, empty)
        particles.remove(~self.owned)
        self.order_key = self.order_key[self.owned]
        self.owned = np.ones(particles.count, np.bool_)

    def rows_appended(self, order_keys: np.ndarray):
        """Owned particles were appended to the rows (fragments,
        :mod:`fragdem.parallel.fragments`), with these places in the serial order; the next
        step rebuilds the list on every rank."""
        order_keys = np.asarray(order_keys, np.int64)
        self.order_key = np.concatenate([self.order_key, order_keys])
        self.owned = np.concatenate([self.owned, np.ones(order_keys.shape[0], np.bool_)])

    def particles_added(self, sim, count: int):
        """Inside a run every rank appended the same ``count`` particles (a feed,
        :mod:`fragdem.parallel.feeds`; collective): each keeps those in its box, after every
        particle of every rank in the serial order, in the order they were added."""
        particles = sim.particles
        largest = int(self.maximum(float(self.order_key.max(initial=-1))))
        new = np.arange(particles.count - count, particles.count)
        mine = owner_of(particles.positions[new], self.boxes) == self.rank
        self.rows_appended(largest + 1 + np.flatnonzero(mine))
        leaving = np.zeros(particles.count, np.bool_)
        leaving[new[~mine]] = True
        particles.remove(leaving)

    def redistribute(self, sim, removed, sort_due: bool) -> bool:
        """The rest of a build before the search: the particles removed on leaving the domain
        (``removed``, a mask of the rows, or None) leave the serial order too; the spatial sort
        of the serial run (``sort_due`` and enough particles in all); migration; ghosts; the
        rows in the serial order. Returns whether the sort was done."""
        particles = sim.particles
        if removed is not None:
            self.order_key = self.order_key[~removed]
        from ..simulation import SORT_MIN_PARTICLES
        sorted_now = bool(sort_due) and self.owned_count() >= SORT_MIN_PARTICLES
        owners = None
        if sorted_now:
            self._sort_keys(sim)
            # re-balance with the sort: the boxes cut anew by particle count (the results do
            # not depend on the boxes)
            self._cut_boxes(sim)
        else:
            # the counts the ranks would own after migration into the present boxes: cut
            # anew when they are out of balance
            owners = self._owners(particles.positions)
            counts = self._counts_of(owners)
            threshold = sim.rebalance_threshold
            if threshold is not None and imbalance(counts) > threshold:
                self._cut_boxes(sim)
                self.statistics["imbalance_rebalances"] += 1
                owners = None
            else:
                self._record_balance(counts)
        self._migrate(sim, owners)
        self._send_ghosts(sim)
        order = np.argsort(self.order_key, kind="stable")
        particles.reorder(order)
        self.order_key = self.order_key[order]
        self.owned = self.owned[order]
        row_of = np.empty(order.shape[0], np.int64)
        row_of[order] = np.arange(order.shape[0])
        self.send_rows = {rank: row_of[rows] for rank, rows in self.send_rows.items()}
        self.receive_rows = {rank: row_of[rows] for rank, rows in self.receive_rows.items()}
        return sorted_now

    def extent(self) -> GlobalExtent:
        return GlobalExtent(self.comm, self.owned)

    def history_sources(self, sim, transfer):
        """After the search: the history the new pairs take, made the old table of
        ``sim.pair_history``; returns (source rows, orientation changed) for its remap.
        ``transfer``: the build's own, the rows of the last list (by each particle's row
        there, :func:`fragdem.neighbor.transfer_rows_mapped`). A row of the last list counts
        only where the pair had a particle owned here (its history is exact; a pair of two
        ghosts is another rank's); the pairs not found there take the rows that migrating
        particles brought, by id key. Where the last list was not valid, every pair is
        looked up by key among the migrants' rows."""
        history = sim.pair_history
        old = self._old_history
        owned_pairs = self._old_pairs_owned
        received = (concatenate_packed(self._received_history)
                    if self._received_history else None)
        self._old_history = self._old_pairs_owned = None
        self._received_history = []
        new_keys = sim.neighbors.keys
        if owned_pairs is None:
            # (no valid last list: its table is empty, every pair is looked up below)
            source = np.full(new_keys.shape[0], -1, np.int64)
            flip = np.zeros(new_keys.shape[0], np.bool_)
        else:
            source, flip = transfer
            taken = np.flatnonzero(source >= 0)
            stale = taken[~owned_pairs[source[taken]]]
            source[stale] = -1
            flip[stale] = False
        table = old
        if received is not None and received["keys"].shape[0]:
            missing = np.flatnonzero(source < 0)
            found, flipped = transfer_rows(received["keys"], new_keys[missing])
            hit = found >= 0
            source[missing[hit]] = old["keys"].shape[0] + found[hit]
            flip[missing[hit]] = flipped[hit]
            table = concatenate_packed([old, received])
        for name in PairHistory.HISTORY_FIELDS:
            setattr(history, name, table[name])
        return source, flip

    def _sort_keys(self, sim):
        """The serial run's spatial sort (Simulation._sort_particles) of the particles of all
        ranks, as new places in the serial order: the cell of each particle in a grid of the
        largest reach from the lowest corner of all particles, the axis with the most cells
        slowest, ties in the old order."""
        particles = sim.particles
        positions = particles.positions
        reach = 2.0 * self.maximum(float(particles.radii.max(initial=-np.inf))) \
            + sim.neighbors.skin
        local_low = np.array([positions[:, axis].min(initial=np.inf) for axis in range(3)])
        low = allreduce_array(self.comm, local_low, "min")
        cells = np.floor((positions - low) / reach).astype(np.int64)
        local_counts = cells.max(axis=0) + 1 if particles.count else np.zeros(3, np.int64)
        counts = allreduce_array(self.comm, local_counts, "max")
        flat = np.zeros(particles.count, np.int64)
        for axis in np.argsort(-counts, kind="stable"):   # most cells first (slowest)
            flat = flat * counts[axis] + cells[:, axis]
        bound = int(self.maximum(float(self.order_key.max(initial=0)))) + 1
        if float(counts.prod()) * bound >= 2.0 ** 62:
            raise ValidationError(f"the spatial sort of {bound} particles in {counts.tolist()} "
                                  "cells on several ranks is out of range: set sort_every = 0")
        # (the cells' lower corner and size: the cuts of the boxes go along their faces)
        self._sort_grid = (low, reach)
        combined = flat * bound + self.order_key
        # each particle's place among all ranks' keys (a sample sort: no rank holds them all)
        self.order_key = global_ranks(self.comm, combined)

    def _owners(self, positions) -> np.ndarray:
        """The rank whose box holds each position; this rank for one that is not finite (the
        stability guard stops the run)."""
        owners = owner_of(positions, self.boxes)
        owners[owners < 0] = self.rank
        return owners

    #: the most positions a re-cut gathers: beyond it each rank gives a regular sample of its
    #: own, in proportion to its count (a gather of every position is O(N) on every rank; the
    #: cuts of a sample balance the counts to within about 1 / sqrt(sample per box), and the
    #: boxes never change a result)
    CUT_SAMPLE = 2 ** 20

    def _cut_boxes(self, sim):
        """Re-balance: the boxes cut anew by particle count (recursive coordinate bisection
        of the positions of all ranks' owned particles, or of a regular sample of them beyond
        CUT_SAMPLE in all; collective)."""
        positions = sim.particles.positions   # (every row is owned here, leavers gone)
        total = int(self.total(int(positions.shape[0])))
        if total > self.CUT_SAMPLE:
            share = math.ceil(self.CUT_SAMPLE * positions.shape[0] / total)
            positions = regular_sample(positions, share)
        everyone = np.concatenate(self.comm.allgather(positions))
        self.boxes = bisection_boxes(everyone, self.size, self._sort_grid)
        self.statistics["rebalances"] += 1
        owners = owner_of(sim.particles.positions, self.boxes)
        owners[owners < 0] = 0   # (not finite: counted somewhere, the guard stops the run)
        self._record_balance(self._counts_of(owners))

    def _counts_of(self, owners) -> np.ndarray:
        """The particles each rank would own, summed over the ranks (``owners``: the rank of
        each of this rank's rows; collective)."""
        return allreduce_array(self.comm, np.bincount(owners, minlength=self.size)
                               .astype(np.int64), "sum")

    def _record_balance(self, counts):
        """The owned counts of the ranks after this build: the largest, the mean and their
        ratio, in ``statistics``."""
        counts = np.asarray(counts, np.int64)
        self.statistics.update(owned_largest=int(counts.max()),
                               owned_mean=float(counts.sum()) / counts.shape[0],
                               imbalance=imbalance(counts))

    def _migrate(self, sim, owners=None):
        """Owned particles whose position lies in another rank's box go there, with every
        field, their place in the serial order and the history rows of their pairs
        (``owners``: the rank of each owned row in the present boxes, if known)."""
        particles = sim.particles
        if owners is None:
            owners = self._owners(particles.positions)
        leaving = owners != self.rank
        self._received_history = []
        outgoing = [None] * self.size
        old = self._old_history
        if leaving.any():
            history_owner = old["keys"] >> 32
            history_partner = old["keys"] & 0xFFFFFFFF
            for rank in np.unique(owners[leaving]):
                rows = np.flatnonzero(owners == rank)
                ids = particles.ids[rows]
                pairs = np.isin(history_owner, ids) | np.isin(history_partner, ids)
                if self._old_pairs_owned is not None:
                    pairs &= self._old_pairs_owned   # (the exact rows: a pair owned here)
                pairs = np.flatnonzero(pairs)
                outgoing[int(rank)] = (
                    pack_particles(particles, rows, {"order_key": self.order_key}),
                    {name: values[pairs] if values.shape[0] == old["keys"].shape[0]
                     else values for name, values in old.items()})
        incoming = exchange(self.comm, outgoing)
        particles.remove(leaving)
        keys = [self.order_key[~leaving]]
        for item in incoming:
            if item is None:
                continue
            packed, history_rows = item
            append_packed(particles, packed)
            keys.append(packed["order_key"])
            self._received_history.append(history_rows)
            self.statistics["migrated_in"] += packed_count(packed)
            self.statistics["history_rows_in"] += int(history_rows["keys"].shape[0])
        self.order_key = np.concatenate(keys)
        self.owned = np.ones(particles.count, np.bool_)

    def _send_ghosts(self, sim):
        """Every particle within the largest pair reach (2 R_max + skin) of another rank's box
        (or with a periodic image within it) is sent there whole, as a ghost."""
        particles = sim.particles
        largest = self.maximum(float(particles.radii.max(initial=0.0)))
        cutoff = 2.0 * largest + sim.neighbors.skin
        ghosts = ghost_ranks(particles.positions, np.full(particles.count, self.rank),
                             self.boxes, cutoff, sim.periodic, sim._box_length())
        outgoing = [None] * self.size
        self.send_rows = {}
        for rank in range(self.size):
            if rank == self.rank:
                continue
            rows = np.flatnonzero(ghosts[:, rank])
            self.send_rows[rank] = rows
            outgoing[rank] = pack_particles(particles, rows, {"order_key": self.order_key})
        owned_count = particles.count
        keys = [self.order_key]
        self.receive_rows = {}
        for rank, packed in enumerate(exchange(self.comm, outgoing)):
            if packed is None:
                continue
            appended = append_packed(particles, packed)
            self.receive_rows[rank] = np.arange(appended.start, appended.stop)
            keys.append(packed["order_key"])
        self.order_key = np.concatenate(keys)
        self.owned = np.zeros(particles.count, np.bool_)
        self.owned[:owned_count] = True
        self.statistics["builds"] += 1
        self.statistics["ghosts"] = particles.count - owned_count
        if packed_count(outgoing[self.rank] or {"ids": np.zeros(0)}):
            raise AssertionError("a rank sent ghosts to itself")

    # -- checkpoints --------------------------------------------------------------------------------
    def gathered_state(self, sim, state: dict):
        """The state dict of the serial run (``Simulation.state_dict``) on rank 0, None on the
        others (collective): ``state`` (this rank's) with the particles of all ranks in the
        serial order, and the neighbour list and contact history of the serial run, made
        of each rank's pairs that have an owned owner (their blocks are complete there), in
        the serial order of their owners and their order in the block. It loads on any
        number of ranks, one included, and goes on bit for bit."""
        from ..neighbor import _partner_lists, pair_keys
        particles = sim.particles
        neighbors = sim.neighbors
        history = sim.pair_history
        everyone = np.sort(np.concatenate(self.comm.allgather(self.order_key[self.owned])))
        serial_row = np.searchsorted(everyone, self.order_key)   # (ghosts: their owners')
        rows = np.flatnonzero(self.owned)
        piece = {"row": serial_row[rows],
                 "particles": pack_particles(particles, rows), "pairs": None}
        if neighbors is not None:
            # the list's rows: every row, or (fragments appended since the build, which
            # invalidated the list) the rows before them, as in the serial run's state
            listed = neighbors.owned_start.shape[0] - 1
            if not (listed <= particles.count and history.shear.shape[0] == neighbors.pair_count
                    and (neighbors.valid or neighbors.reference_ids is not None)):
                raise ValidationError("a checkpoint of a run on several MPI ranks whose "
                                      "neighbour list is invalid (particles edited since the "
                                      "last step): not supported on several ranks yet")
            pairs = np.flatnonzero(self.owned[neighbors.pair_i])
            piece["pairs"] = {
                "owner": serial_row[neighbors.pair_i[pairs]],
                "partner": serial_row[neighbors.pair_j[pairs]],
                "place": pairs - neighbors.owned_start[neighbors.pair_i[pairs]],
                "history": pack_history(history, neighbors.keys, pairs)}
            listed_rows = rows[rows < listed]
            piece["reference"] = (neighbors.reference_positions[listed_rows],
                                  neighbors.reference_radii[listed_rows],
                                  particles.ids[listed_rows] if neighbors.reference_ids is None
                                  else neighbors.reference_ids[listed_rows],
                                  serial_row[listed_rows])
        sums = allreduce_array(self.comm, np.array([sim.lost_mass, sim.lost_count]), "sum")
        wall_time = self.maximum(sim.wall_time)
        pieces = self.comm.gather(piece, root=0)
        if pieces is None:
            return None
        order = np.argsort(np.concatenate([item["row"] for item in pieces]), kind="stable")
        joined = concatenate_packed([item["particles"] for item in pieces])
        count = order.shape[0]
        state = dict(state)
        state["particles"] = {**state["particles"], "count": count,
                              **{name: values[order] for name, values in joined.items()}}
        state.update(lost_mass=float(sums[0]), lost_count=int(sums[1]), wall_time=wall_time,
                     checked_count=count)
        if state.get("neighbors") is not None:
            owner = np.concatenate([item["pairs"]["owner"] for item in pieces])
            partner = np.concatenate([item["pairs"]["partner"] for item in pieces])
            place = np.concatenate([item["pairs"]["place"] for item in pieces])
            rows_history = concatenate_packed([item["pairs"]["history"] for item in pieces])
            pair_order = np.lexsort((place, owner))
            pair_i, pair_j = owner[pair_order], partner[pair_order]
            # the list's rows in the serial order (the first ones: appended fragments come
            # after every particle there was at the build)
            listed_order = np.argsort(np.concatenate([item["reference"][3] for item in pieces]),
                                      kind="stable")
            reference = [np.concatenate([item["reference"][k] for item in pieces])[listed_order]
                         for k in (0, 1, 2)]
            listed = listed_order.shape[0]
            ids = reference[2]   # (the ids at the build)
            owned_start = np.zeros(listed + 1, np.int64)
            np.cumsum(np.bincount(pair_i, minlength=listed), out=owned_start[1:])
            partner_offsets, partner_pairs = _partner_lists(listed, pair_j)
            state["neighbors"] = {
                **state["neighbors"], "pair_i": pair_i, "pair_j": pair_j,
                "keys": pair_keys(pair_i, pair_j, ids), "owned_start": owned_start,
                "partner_offsets": partner_offsets, "partner_pairs": partner_pairs,
                "reference_positions": reference[0], "reference_radii": reference[1],
                "reference_ids": ids}
            state["pair_history"] = {
                **state["pair_history"],
                **{name: values[pair_order] if values.shape[0] == pair_order.shape[0]
                   else values for name, values in rows_history.items() if name != "keys"}}
        return state

    # -- what is measured -------------------------------------------------------------------------
    def kinetic_energy(self, sim) -> tuple[float, float]:
        """(translational, rotational) kinetic energy [J] of all ranks' owned particles."""
        particles = sim.particles
        rows = self.owned
        masses = particles.masses[rows]
        velocities = particles.velocities[rows]
        spins = particles.angular_velocities[rows]
        translational = 0.5 * float(np.sum(masses * np.einsum("ij,ij->i", velocities,
                                                             velocities)))
        inertia = 0.4 * masses * particles.radii[rows] ** 2
        rotational = 0.5 * float(np.sum(inertia * np.einsum("ij,ij->i", spins, spins)))
        totals = allreduce_array(self.comm, np.array([translational, rotational]), "sum")
        return float(totals[0]), float(totals[1])

    def thermo(self, sim) -> dict:
        """The thermo row of all ranks: sums over the owned particles (kinetic energy,
        particles, contacts: a pair counted on the rank of its owner), the largest overlap
        ratio and wall time, the deep contacts each rank sees, summed (a deep contact at
        a sub-domain face is seen, and counted, on both ranks), and the balance: the largest
        and the mean owned count of a rank and their ratio."""
        translational, rotational = self.kinetic_energy(sim)
        particles = sim.particles
        history = sim.pair_history
        neighbors = sim.neighbors
        contacts = int(np.count_nonzero(particles.wall_overlap[self.owned] > 0.0))
        if neighbors is not None and history.overlap.shape[0] == neighbors.pair_count:
            contacts += int(np.count_nonzero((history.overlap > 0.0)
                                             & self.owned[neighbors.pair_i]))
        local = np.array([float(np.count_nonzero(self.owned)), float(contacts),
                          float(sim.lost_mass), float(sim.lost_count)])
        totals = allreduce_array(self.comm, local, "sum")
        owned = float(local[0])
        largest = allreduce_array(self.comm, np.array([sim.max_overlap_ratio(),
                                                       sim.wall_time, owned]), "max")
        mean = float(totals[0]) / self.size
        removed = sim.inserted_and_removed()
        removed.update(removed_mass=float(totals[2]), removed_count=int(totals[3]))
        return {"step": sim.step, "time": sim.time, "particles": int(totals[0]),
                "contacts": int(totals[1]),
                "kinetic_energy_translational": translational,
                "kinetic_energy_rotational": rotational,
                "max_overlap_ratio": float(largest[0]),
                "deep_contacts": int(self.total(sim._stability.deep_contact_count(sim))),
                **removed, "wall_time": float(largest[1]),
                # the balance (the thermo table's RANK_COLUMNS): the largest owned count of a
                # rank, the mean, and their ratio
                "owned_largest": int(largest[2]), "owned_mean": mean,
                "imbalance": float(largest[2]) / mean if mean else 1.0}

    def balance(self) -> tuple[int, int, float]:
        """(fewest, most owned particles of a rank, imbalance: most / mean) over the ranks."""
        counts = self.comm.allgather(int(np.count_nonzero(self.owned)))
        mean = sum(counts) / len(counts)
        return min(counts), max(counts), (max(counts) / mean if mean else 1.0)

    def gather_rows(self, arrays: dict, root: int = 0):
        """Per-row ``arrays`` of the owned rows of all ranks on ``root``, in the serial order
        (None on the other ranks)."""
        mine = {name: np.asarray(values)[self.owned] for name, values in arrays.items()}
        pieces = self.comm.gather((self.order_key[self.owned], mine), root=root)
        if pieces is None:
            return None
        order = np.argsort(np.concatenate([keys for keys, _ in pieces]), kind="stable")
        joined = concatenate_packed([rows for _, rows in pieces])
        return {name: values[order] for name, values in joined.items()}

    def gather(self, sim, fields=("ids", "positions", "velocities", "angular_velocities"),
               root: int = 0):
        """The owned particles of all ranks on rank ``root`` (None on the others): a dict of
        the ``fields``, in ascending id."""
        particles = sim.particles
        mine = {name: particles.field(name)[self.owned] for name in fields}
        mine.setdefault("ids", particles.ids[self.owned])
        pieces = self.comm.gather(mine, root=root)
        if pieces is None:
            return None
        joined = concatenate_packed(pieces)
        order = np.argsort(joined["ids"], kind="stable")
        return {name: values[order] for name, values in joined.items()}
