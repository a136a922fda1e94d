"""Resolved fragmentation: marked spheres are replaced by fragment spheres.

For each marked parent (in id order, so the result does not depend on memory order; all parents
of a step at once, in two numba kernels over the parents):

* t10 = A p / 100 (seed document; t_n = mass fraction finer than d/n), fragment masses from
  :func:`resolved_fragment_masses` (at most ``max_fragments``; fines lumped or put in the ledger).
* All fragments are inserted with one common radius inside the part of the parent that no
  neighbour or wall overlaps (radius R - largest overlap), so no new overlap (and no elastic energy)
  appears at the replacement; mass-weighted centre = parent centre. The arrangement is turned
  by a random rotation that depends on (seed, parent id) only (:func:`parent_rotation`).
* Velocities of a rigid body: v_k = v_p + w_p x (x_k - x_p), w_k = w_p, so linear momentum is
  unchanged, and since the fragments' inertia about the parent centre is below the parent's, the
  kinetic energy does not rise.
* The parent's contacts disappear with it: the elastic energy stored in them (at most the energy
  of its overlaps) is released from the DEM; the fragments start free of contacts and then grow
  to their target radius at ``growth_rate`` of their volume per step, which builds the contacts
  up gradually.
* Fragments get new ids, their own strengths, zero damage, their parent's id and generation + 1.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import ValidationError
from ..validation import as_written
from .placement import arrangement_table, parent_rotation, place_into
from ..parallel.fragments import (appended_order_keys, every_rank_parents, owned_only,
                                  runs)
from .events import EVENT_FIELDS, event_columns
from .rng import strengths_for_ids
from .size_distribution import (DENSITY_TOLERANCE, FINES_CLASS_ROOM, fragment_sizes_into,
                                resolution_class_edges)


@njit(cache=True, error_model="numpy")
def fragment_sizes_of_parents(parent_masses, parent_diameters, t10s, densities, max_fragments,
                              ledger, edges, counts, masses, diameters, fines_masses,
                              fines_class_counts, fines_class_diameters, fines_class_masses,
                              realised_t10s):
    """:func:`fragment_sizes_into` for every parent p: fragments in masses[p, :counts[p]] and
    diameters[p, :counts[p]], coarse to fine; the ledger's fines classes likewise."""
    for parent in range(parent_masses.shape[0]):
        counts[parent], fines_masses[parent], fines_class_counts[parent], \
            realised_t10s[parent] = fragment_sizes_into(
                parent_masses[parent], parent_diameters[parent], t10s[parent], max_fragments,
                ledger, densities[parent], edges, masses[parent], diameters[parent],
                fines_class_diameters[parent], fines_class_masses[parent])
    return counts


@njit(cache=True, error_model="numpy")
def place_fragments_of_parents(parent_rows, parent_ids, seed, positions, velocities,
                               angular_velocities, radii, owned_start, partner_offsets,
                               partner_pairs, pair_overlap, wall_overlap, counts, first_fragment,
                               fragment_masses, arrangement_start, arrangement_points,
                               fragment_positions, fragment_velocities,
                               fragment_angular_velocities, insertion_radii):
    """Positions, velocities and insertion radius of the fragments of every parent; parent p's
    fragments go to rows first_fragment[p] .. first_fragment[p] + counts[p]. (Serial, as the
    sizes kernel: a few microseconds per parent, and a parallel version takes seconds longer
    to compile on the first run.)"""
    rotation_room = np.empty((parent_rows.shape[0], 3, 3))
    for parent in range(parent_rows.shape[0]):
        row = parent_rows[parent]
        # the part of the parent that no neighbour or wall overlaps: radius R - largest overlap
        largest = 0.0
        for pair in range(owned_start[row], owned_start[row + 1]):
            largest = max(largest, pair_overlap[pair])
        for slot in range(partner_offsets[row], partner_offsets[row + 1]):
            largest = max(largest, pair_overlap[partner_pairs[slot]])
        for wall in range(wall_overlap.shape[1]):
            largest = max(largest, wall_overlap[row, wall])
        radius = radii[row]
        free_radius = max(radius - largest, 0.5 * radius)
        rotation = parent_rotation(seed, parent_ids[parent], rotation_room[parent])
        count = counts[parent]
        start = first_fragment[parent]
        points = arrangement_points[arrangement_start[count]:arrangement_start[count] + count]
        insertion_radius = place_into(positions[row], radius, fragment_masses[parent, :count],
                                      free_radius, rotation, points,
                                      fragment_positions[start:start + count])
        spin = angular_velocities[row]
        for k in range(start, start + count):
            insertion_radii[k] = insertion_radius
            # rigid-body velocities v_k = v_p + w_p x (x_k - x_p), w_k = w_p (placement.py)
            dx = fragment_positions[k, 0] - positions[row, 0]
            dy = fragment_positions[k, 1] - positions[row, 1]
            dz = fragment_positions[k, 2] - positions[row, 2]
            fragment_velocities[k, 0] = velocities[row, 0] + spin[1] * dz - spin[2] * dy
            fragment_velocities[k, 1] = velocities[row, 1] + spin[2] * dx - spin[0] * dz
            fragment_velocities[k, 2] = velocities[row, 2] + spin[0] * dy - spin[1] * dx
            for axis in range(3):
                fragment_angular_velocities[k, axis] = spin[axis]
    return insertion_radii


# the per-parent values the fragments are drawn from, besides those of its event
PARENT_FIELDS = ("material", "masses", "velocities", "generation")


def replace_marked(simulation, stage) -> tuple[int, int]:
    """Replace every marked particle by its fragments (module docstring); log one event each.
    Returns (parents, fragments) of all ranks.

    On several MPI ranks (collective): each rank's marked owned particles, with the parents
    of every other rank, in id order (:func:`fragdem.parallel.fragments.every_rank_parents`):
    every rank draws the sizes, ids, fines and events of all of them as the serial run does,
    and places the fragments of its own."""
    particles = simulation.particles
    model = stage.model
    decomposed = simulation._decomposition
    marked_rows = np.flatnonzero(owned_only(decomposed, particles.marked == 1))
    if decomposed is None and not marked_rows.size:
        return 0, 0
    rows = marked_rows[np.argsort(particles.ids[marked_rows], kind="stable")]
    parents = event_columns(particles, rows, EVENT_FIELDS + PARENT_FIELDS)
    local = np.arange(rows.size)
    if decomposed is not None:
        parents, local, largest_key = every_rank_parents(decomposed, parents)
        if not parents["ids"].size:
            return 0, 0
    parent_ids = parents["ids"]
    kind = parents["material"]
    parent_masses = parents["masses"]
    parent_diameters = 2.0 * parents["target_radii"]
    probability = parents["breakage_probability"]
    # seed document: t10 = A p (A in percent here)
    t10 = stage.material_arrays["size_param"][kind] * probability / 100.0
    density = stage.material_arrays["density"][kind]
    implied = parent_masses / (math.pi / 6.0 * parent_diameters ** 3)
    off = np.abs(density - implied) > DENSITY_TOLERANCE * implied
    if off.any():
        first = int(np.argmax(off))
        raise ValidationError(
            f"particle id {int(parent_ids[first])}: mass {as_written(parent_masses[first])} kg "
            f"and diameter {as_written(parent_diameters[first])} m give a density of "
            f"{as_written(implied[first])} kg/m^3, but its material's density = "
            f"{as_written(density[first])}: they must agree to a relative {DENSITY_TOLERANCE} "
            "for the fragments to be smaller than the parent")

    parent_count = parent_ids.size
    room = model.max_fragments
    counts = np.empty(parent_count, np.int64)
    masses = np.empty((parent_count, room))
    diameters = np.empty((parent_count, room))
    fines_masses = np.empty(parent_count)
    fines_class_counts = np.empty(parent_count, np.int64)
    fines_class_diameters = np.empty((parent_count, FINES_CLASS_ROOM))
    fines_class_masses = np.empty((parent_count, FINES_CLASS_ROOM))
    realised_t10 = np.empty(parent_count)
    fragment_sizes_of_parents(parent_masses, parent_diameters, t10, density, room,
                              model.fines == "ledger", resolution_class_edges(), counts, masses,
                              diameters, fines_masses, fines_class_counts, fines_class_diameters,
                              fines_class_masses, realised_t10)

    first_fragment = np.zeros(parent_count + 1, np.int64)
    np.cumsum(counts, out=first_fragment[1:])
    total = int(first_fragment[-1])
    all_ids = np.arange(simulation.next_id, simulation.next_id + total, dtype=np.int64)
    simulation.next_id += total
    broke_fines = fines_masses > 0.0
    if broke_fines.any():
        stage.fines_mass += float(fines_masses.sum())
        # the fines leave with the parent's centre-of-mass velocity
        stage.fines_momentum += (fines_masses[:, None] * parents["velocities"]).sum(axis=0)
        classes = np.arange(FINES_CLASS_ROOM) < fines_class_counts[:, None]
        stage.fines_ledger(fines_class_diameters[classes], fines_class_masses[classes])
    stage.log_events(simulation, parents, t10, realised_t10, counts,
                     all_ids[first_fragment[:-1]])

    # the fragments of this rank's parents (serial: all)
    mine = counts[local]
    first_mine = np.zeros(local.size + 1, np.int64)
    np.cumsum(mine, out=first_mine[1:])
    placed = int(first_mine[-1])
    arrangement_start, arrangement_points = arrangement_table(mine)
    positions = np.empty((placed, 3))
    velocities = np.empty((placed, 3))
    angular_velocities = np.empty((placed, 3))
    insertion_radii = np.empty(placed)
    neighbors = simulation.neighbors
    place_fragments_of_parents(
        rows, parent_ids[local], model.seed, particles.positions, particles.velocities,
        particles.angular_velocities, particles.radii, neighbors.owned_start,
        neighbors.partner_offsets, neighbors.partner_pairs, simulation.pair_history.overlap,
        particles.wall_overlap, mine, first_mine, masses[local], arrangement_start,
        arrangement_points, positions, velocities, angular_velocities, insertion_radii)

    taken = np.arange(room) < mine[:, None]          # parent-major, coarse to fine
    fragment_diameters = diameters[local][taken]
    ids = all_ids[runs(first_fragment[local], mine)]
    columns = {
        "ids": ids, "positions": positions, "velocities": velocities,
        "angular_velocities": angular_velocities, "radii": insertion_radii,
        "target_radii": 0.5 * fragment_diameters, "masses": masses[local][taken],
        "material": np.repeat(kind[local], mine).astype(np.int32),
        "generation": np.repeat(parents["generation"][local] + 1, mine).astype(np.int32),
        "parent_ids": np.repeat(parent_ids[local], mine),
        "strength": strengths_for_ids(model.seed, ids),
        "d_sauter": fragment_diameters.copy(),
    }

    # each parent's first (largest) fragment takes the parent's row, the others are appended:
    # no other particle moves, so the contact history of the rest is found by row at the next
    # build (NeighborList.build)
    order = np.concatenate([first_mine[:-1], np.delete(np.arange(placed), first_mine[:-1])])
    particles.replace(rows, **{name: values[order] for name, values in columns.items()})
    if decomposed is not None:
        # the appended fragments' places in the serial order (every rank rebuilds its list)
        decomposed.rows_appended(appended_order_keys(largest_key, first_fragment, local,
                                                     counts))
    simulation.particle_set_changed()
    return parent_count, total
