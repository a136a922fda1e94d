"""Resolved fragmentation: marked spheres are replaced by fragment spheres.

For each marked parent (in id order, so the result does not depend on memory order):

* t10 = A p / 100 (seed document; t_n = mass fraction finer than d/n), fragment masses from
  :func:`resolved_fragment_masses` (at most ``max_fragments``; fines lumped or put in the ledger).
* All fragments are inserted with one common radius inside the part of the parent that no
  neighbour or wall overlaps (radius R - largest overlap), so no new overlap (and no elastic energy)
  appears at the replacement; mass-weighted centre = parent centre.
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

import numpy as np

from .placement import fragment_velocities, place_fragments
from .rng import strengths_for_ids
from .size_distribution import resolved_fragment_masses


def _largest_overlap(simulation, row) -> float:
    neighbors = simulation.neighbors
    history = simulation.pair_history
    slots = neighbors.pairs_of(row)
    largest = float(history.overlap[slots].max()) if slots.size else 0.0
    if simulation.particles.wall_count:
        largest = max(largest, float(simulation.particles.wall_overlap[row].max()))
    return largest


def replace_marked(simulation, stage):
    particles = simulation.particles
    model = stage.model
    marked_rows = np.flatnonzero(particles.marked == 1)
    marked_rows = marked_rows[np.argsort(particles.ids[marked_rows], kind="stable")]
    size_param = stage.material_arrays["size_param"]
    density = stage.material_arrays["density"]
    new_columns = []
    for row in marked_rows:
        parent_id = int(particles.ids[row])
        kind = int(particles.material[row])
        mass = float(particles.masses[row])
        diameter = 2.0 * float(particles.target_radii[row])
        probability = float(particles.breakage_probability[row])
        t10 = size_param[kind] * probability / 100.0
        sizes = resolved_fragment_masses(mass, diameter, t10, model.max_fragments, model.fines,
                                         density[kind])
        radius = float(particles.radii[row])
        free_radius = max(radius - _largest_overlap(simulation, row), 0.5 * radius)
        rng = np.random.default_rng([model.seed, parent_id])
        positions, insertion_radius = place_fragments(particles.positions[row], radius,
                                                      sizes.masses, free_radius, rng)
        # with ledger fines the fragments' mass centre moves off the parent centre only by the
        # fines' share; fragment velocities stay those of the rigid parent
        velocities, omegas = fragment_velocities(particles.velocities[row],
                                                 particles.angular_velocities[row], positions,
                                                 particles.positions[row])
        count = sizes.count
        ids = np.arange(simulation.next_id, simulation.next_id + count, dtype=np.int64)
        simulation.next_id += count
        new_columns.append({
            "ids": ids, "positions": positions, "velocities": velocities,
            "angular_velocities": omegas, "radii": np.full(count, insertion_radius),
            "target_radii": 0.5 * sizes.diameters, "masses": sizes.masses,
            "material": np.full(count, kind, np.int32),
            "generation": np.full(count, particles.generation[row] + 1, np.int32),
            "parent_ids": np.full(count, parent_id, np.int64),
            "strength": strengths_for_ids(model.seed, ids),
            "d_sauter": sizes.diameters.copy(),
        })
        if sizes.fines_mass > 0.0:
            stage.fines_mass += sizes.fines_mass
            # the fines leave with the parent's centre-of-mass velocity
            stage.fines_momentum += sizes.fines_mass * particles.velocities[row]
            stage.fines_ledger(sizes.fines_class_diameters, sizes.fines_class_masses)
        stage.events.append({
            "step": simulation.step, "time": simulation.time, "parent_id": parent_id,
            "diameter": diameter, "x": float(particles.positions[row, 0]),
            "y": float(particles.positions[row, 1]), "z": float(particles.positions[row, 2]),
            "p": probability, "damage": float(particles.damage[row]),
            "requested_t10": sizes.requested_t10, "realised_t10": sizes.realised_t10,
            "fragment_count": count, "fragment_ids": " ".join(str(i) for i in ids)})
        stage.unwritten_events += 1
    if not new_columns:
        return
    remove = np.zeros(particles.count, dtype=bool)
    remove[marked_rows] = True
    particles.remove(remove)
    merged = {name: np.concatenate([columns[name] for columns in new_columns])
              for name in new_columns[0]}
    particles.append(**merged)
    simulation.particle_set_changed()
