"""Numba kernels of the contact law: one thread per contact, flat arrays, no shared writes.

Every physical parameter arrives as an argument (numba's on-disk cache does not see module
constants). Results do not depend on the number of threads: each contact is evaluated once by
the thread of its owner particle and writes only its own rows; every per-particle sum runs in a
fixed order (owned pairs, then partner pairs, then walls).

Impact-energy bookkeeping for the Bruchmueller criterion (seed document): while a contact is
approaching, E_impact += |F_n| v_n dt; at the first step where the normal velocity changes sign
the impact is complete and its energy is published once in ``completed_energy``, for that step:
the contact's next evaluation sets it back to 0 (state 3 -> 2), so a finished contact of a
settled bed writes nothing at all. |F_n| is taken
as the mean of this and the previous step's force (trapezoidal rule: with velocity Verlet the
displacement of a step is exactly v_n dt, so the sum is then the discrete work of the contact
force, which equals 1/2 m* v^2 within 0.03 % at 50 steps of compression, where the one-sided sum
is 2.4 % high). Impact states:
0 = new/not touching, 1 = accumulating, 3 = impact completed at the last evaluation (its energy is
in ``completed_energy``), 2 = impact complete (no further impacts in this contact).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..neighbor import minimum_image_factors
from .fastmath import CONTACT_FASTMATH
from .kernel_cache import drop_stale
from .law import (CODE_ROLLING, ROLLING_OFF, clear_history, contact_law, kernel_model,
                  load_history, store_history)
from .prefetch import prefetch
from .primitives import SHAPE_AXIAL_SPEED, SHAPE_RADIUS, SHAPE_SIDE, SHAPE_SURFACE_SPEED, \
    cylinder_contact

# (every jitted function these kernels call is inline="always": see contact/fastmath.py)

IMPACT_NONE = 0
IMPACT_LOADING = 1
IMPACT_DONE = 2
IMPACT_PUBLISHED = 3


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def _impact_update(state, energy, previous_force, normal_force, normal_speed, timestep):
    """Advance the impact-energy state machine of one touching contact.

    Returns (state, energy, |F_n| of this step, completed_energy): completed_energy > 0 only at
    the step the impact completes (seed document: sum F_n v_n dt until v_n changes sign). The
    state is then IMPACT_PUBLISHED for one step, so that the caller, which writes the returned
    completed_energy for every state but IMPACT_DONE, clears the published energy at the next.
    """
    approach_speed = -normal_speed
    force = abs(normal_force)
    completed = 0.0
    if state == IMPACT_NONE:
        if approach_speed > 0.0:
            state = IMPACT_LOADING
            energy = 0.5 * force * approach_speed * timestep   # force was 0 before the contact
        else:
            state = IMPACT_DONE
    elif state == IMPACT_LOADING:
        if approach_speed > 0.0:
            energy += 0.5 * (force + previous_force) * approach_speed * timestep
        else:
            state = IMPACT_PUBLISHED
            completed = energy
    elif state == IMPACT_PUBLISHED:
        state = IMPACT_DONE
    return state, energy, force, completed


@njit(cache=True, inline="always", error_model="numpy")
def _reset_pair_contact(k, shear, contact_history, impact_energy, impact_state, previous_force,
                        unloading_scale, pair_overlap, completed_energy, track_impacts):
    """Clean history for pair row k, whose contact opened (the impact fields have rows only
    with ``track_impacts``, the contact history the columns its models declare)."""
    shear[k, 0] = 0.0
    shear[k, 1] = 0.0
    shear[k, 2] = 0.0
    clear_history(contact_history[k])
    pair_overlap[k] = 0.0
    if track_impacts:
        impact_state[k] = IMPACT_NONE
        impact_energy[k] = 0.0
        previous_force[k] = 0.0
        unloading_scale[k] = 1.0
        completed_energy[k] = 0.0


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def _pair_contact(k, i, j, positions, velocities, angular_velocities, radii, masses, material,
                  pair_table, model, box_length, image_inverse, any_periodic, shear,
                  contact_history, impact_energy, impact_state, previous_force,
                  unloading_scale, timestep, spring_timestep, options, track_impacts,
                  unloading_scaled, update_history, pair_overlap, completed_energy):
    """Contact of candidate pair k = (i, j): writes the pair's history rows, returns the force
    on i, n x F_t, the rolling torque on i, the overlap (all 0 when not touching) and whether
    its impact completed."""
    dx = positions[i, 0] - positions[j, 0]
    dy = positions[i, 1] - positions[j, 1]
    dz = positions[i, 2] - positions[j, 2]
    if any_periodic:
        # minimum image; image_inverse is 1/L on periodic axes and 0 on the others
        dx -= box_length[0] * np.rint(dx * image_inverse[0])
        dy -= box_length[1] * np.rint(dy * image_inverse[1])
        dz -= box_length[2] * np.rint(dz * image_inverse[2])
    distance_squared = dx * dx + dy * dy + dz * dz
    radius_sum = radii[i] + radii[j]
    if distance_squared >= radius_sum * radius_sum:
        # Not touching. Invariant: a row with overlap 0 has clean history, so only a contact
        # that was touching at the last evaluation is reset (the spring is zeroed when a contact
        # opens, also at set-up).
        if pair_overlap[k] != 0.0:
            _reset_pair_contact(k, shear, contact_history, impact_energy, impact_state,
                                previous_force, unloading_scale, pair_overlap,
                                completed_energy, track_impacts)
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False
    distance = math.sqrt(distance_squared)
    overlap = radius_sum - distance
    inverse_distance = 1.0 / distance
    normal_x = dx * inverse_distance
    normal_y = dy * inverse_distance
    normal_z = dz * inverse_distance
    lever_i = radii[i] - 0.5 * overlap
    lever_j = radii[j] - 0.5 * overlap
    type_i = np.uint64(material[i])
    type_j = np.uint64(material[j])
    # (the impact fields, the unloading scale among them, have rows only with track_impacts;
    # every scale is 1 unless ``unloading_scaled``, and is then not read)
    scale = unloading_scale[k] if track_impacts and unloading_scaled else 1.0
    result = contact_law(
        model, pair_table, type_i, type_j, (normal_x, normal_y, normal_z), overlap, distance,
        radii[i], radii[j], masses[i], masses[j], False,
        (velocities[i, 0] - velocities[j, 0], velocities[i, 1] - velocities[j, 1],
         velocities[i, 2] - velocities[j, 2]),
        (lever_i * angular_velocities[i, 0] + lever_j * angular_velocities[j, 0],
         lever_i * angular_velocities[i, 1] + lever_j * angular_velocities[j, 1],
         lever_i * angular_velocities[i, 2] + lever_j * angular_velocities[j, 2]),
        (angular_velocities[i, 0] - angular_velocities[j, 0],
         angular_velocities[i, 1] - angular_velocities[j, 1],
         angular_velocities[i, 2] - angular_velocities[j, 2]),
        radii[i] * radii[j] / radius_sum, masses[i] * masses[j] / (masses[i] + masses[j]),
        (shear[k, 0], shear[k, 1], shear[k, 2]), load_history(contact_history, (k,), model),
        spring_timestep, timestep, options, (scale * scale, scale))
    pair_overlap[k] = overlap
    completed = 0.0
    if update_history:
        shear[k, 0] = result[9]
        shear[k, 1] = result[10]
        shear[k, 2] = result[11]
        store_history(contact_history, (k,), model, result)
        if track_impacts and impact_state[k] != IMPACT_DONE:
            # (a finished impact stays finished while the contact lasts, and its energy and
            # force are read no more: a settled bed's contacts skip these rows. The energy
            # published at the step before is cleared here, state 3 -> 2: without impact
            # tracking completed_energy has no rows)
            state, energy, force, completed = _impact_update(
                impact_state[k], impact_energy[k], previous_force[k], result[15], result[16],
                timestep)
            impact_state[k] = state
            impact_energy[k] = energy
            previous_force[k] = force
            completed_energy[k] = completed
    return (result[0], result[1], result[2], result[3], result[4], result[5], result[6],
            result[7], result[8], overlap, completed > 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def wall_history(contact_history, a, column, model):
    """The history beyond the tangential spring of particle a's wall contact ``column`` for
    :func:`fragdem.contact.law.contact_law` (zeros where the models keep none)."""
    return load_history(contact_history, (a, column), model)


@njit(cache=True, inline="always", error_model="numpy")
def store_wall_springs(shear, contact_history, a, column, model, law):
    """Write the new tangential spring and the other history that
    :func:`fragdem.contact.law.contact_law` returned (``law``) into particle a's wall contact
    ``column``."""
    shear[a, column, 0] = law[9]
    shear[a, column, 1] = law[10]
    shear[a, column, 2] = law[11]
    store_history(contact_history, (a, column), model, law)


@njit(cache=True, inline="always", error_model="numpy")
def _take_partner_sum(j, partner_sums, partner_completed):
    """Particle j's partner sum (force, torque, impact completed), and its rows cleared (the
    pair kernel keeps them zero between calls). Written out, without a loop: numba does not
    inline a function with a loop into a parallel loop."""
    share = (partner_sums[j, 0], partner_sums[j, 1], partner_sums[j, 2], partner_sums[j, 3],
             partner_sums[j, 4], partner_sums[j, 5], partner_completed[j])
    partner_sums[j, 0] = 0.0
    partner_sums[j, 1] = 0.0
    partner_sums[j, 2] = 0.0
    partner_sums[j, 3] = 0.0
    partner_sums[j, 4] = 0.0
    partner_sums[j, 5] = 0.0
    partner_completed[j] = False
    return share


@njit(parallel=True, cache=True, error_model="numpy", fastmath=CONTACT_FASTMATH)
def pair_forces(count, chunk_start, owned_start, touching_end, build_gap, moved, pair_j,
                positions, velocities, angular_velocities, radii, masses, material, pair_table,
                model_codes, model_constants, gravity, box_length, periodic, shear,
                contact_history, impact_energy, impact_state,
                previous_force, unloading_scale, timestep, limit_force, tangential_damping,
                track_impacts, unloading_scaled, update_history, pair_overlap, completed_energy,
                partner_offsets, partner_pairs, shared_start, shared_rows, partner_early,
                late_partners, partner_sums, partner_completed, wall_rows, wall_masks,
                wall_points, wall_normals, wall_velocities, wall_shapes, wall_material,
                wall_shear, wall_contact_history, wall_impact_energy, wall_impact_state, wall_previous_force,
                wall_unloading_scale, wall_overlap, wall_completed_energy, forces, torques,
                impact_completed, release_time, force_time):
    """Forces and torques of all candidate pairs, each contact evaluated once by its owner,
    and of the plane walls.

    ``release_time`` (empty: no particle is held, and no release time is read) holds back
    the particles of a stream feed (fragdem.stream, LIGGGHTS fix
    insert/stream): while ``release_time[i] > force_time`` (the time of the positions this
    evaluation sees) particle i gets no force at all, not even m g, and its pairs and walls are
    skipped as pairs that cannot touch (no force on either side, history untouched): it moves
    at its velocity and no contact sees it until it crosses the insertion face.

    The owners are cut into chunks of consecutive rows (``chunk_start``, from
    :meth:`fragdem.neighbor.NeighborList.partner_split`); one thread takes a chunk and walks
    its owners i in order, each over the pairs it owns (rows owned_start[i] to
    owned_start[i+1]). It writes the pair's history rows, sets forces/torques of i to m g plus
    the owned contacts, and hands the partner j its share (-F, -(R_j - delta/2) n x F_t):
    * when all pairs of which j is the partner lie in this chunk (j's block of shared rows,
      ``shared_start[j]`` to ``shared_start[j+1]``, is empty; or ``partner_pairs`` is empty,
      as with one thread, where nothing is shared: then no block is read at all), the share
      is added to ``partner_sums[j]`` at once (nobody else writes that row);
    * otherwise j is shared between chunks, and the share goes to a row of ``shared_rows``
      (force on i, n x F_t, R_j - delta/2, impact completed; zeros when not touching): j's
      block has a row per pair of which j is the partner, in their order in j's partner list
      (``partner_pairs[partner_offsets[j]:partner_offsets[j+1]]``, ascending), where the
      thread looks k up. Only the few particles at the borders of the chunks are shared, so
      the lookup is rare; a row index per pair, read for every pair, cost 8 bytes per pair
      of the kernel's memory traffic.
    A particle whose partner sum is complete when its own turn as an owner comes (every pair
    of which it is the partner has an earlier owner in the same chunk, ``partner_early``: 99 %
    of the partners in a settled bed) gets it added there, as its own sum plus its partner
    sum. A last pass does the same for the other partners of a pair (``late_partners``), with
    their shared rows subtracted (as a pass over every particle it cost 5 % of this kernel
    with one thread, 10 % with two and 20 % in a sparse packing). Either way the sum is
    cleared after use: ``partner_sums`` and ``partner_completed`` must be zero (False) on
    entry and are again on return (clearing them in a first pass cost 6 % with two threads).
    Either way the
    partner shares of j are summed from zero in ascending pair order, whatever the chunks:
    the results are bit-identical for every chunk and thread count (tested).

    A pair that did not touch at the last neighbour build (rows touching_end[i] to
    owned_start[i+1]) is skipped while its gap at the build, ``build_gap``, exceeds
    moved[i] + moved[j], the largest displacements plus radius growths of its particles since
    the build: its gap cannot have closed at any step since (the Verlet-list argument, per
    pair), so its history is still the clean one of the build
    (:func:`reset_pairs_open_at_build`). The largest, not the present values: once evaluated,
    a pair stays evaluated until the next build, and the step at which its contact opens
    cleans its history. Skipping changes no result, only the work: in a bed at rest nearly
    every pair apart at the build is skipped.

    The plane walls (``wall_*``; ``wall_rows`` and ``wall_masks`` empty without planes) come
    last, for the particles that may touch a plane (``wall_rows``) and the planes in their bit
    masks. Each particle's sum is thus m g, its owned pairs, its partner shares, then its
    planes in order.

    With ``track_impacts``, ``impact_completed`` flags the owner and the partner of every pair
    whose impact completed in this step (the fragmentation stage evaluates damage only for
    flagged particles). ``completed_energy`` holds the energy of such an impact for this step
    only; a finished contact's rows are not touched. ``unloading_scaled`` false says that every
    unloading scale (pairs and planes) is 1: the scales are then not read (the same numbers,
    fewer bytes per contact). With ``update_history`` false (force evaluation at set-up, as
    LAMMPS does in setup()) the springs are used as stored and no history is changed.
    """
    spring_timestep = timestep if update_history else 0.0
    image_inverse, any_periodic = minimum_image_factors(box_length, periodic)
    wall_count = wall_points.shape[0]
    # a rolling-friction model: rolling torques to add (cdt keeps no spring, so the test is
    # on the model, not on the history's columns)
    model = kernel_model(model_codes, model_constants)
    rolling = model[CODE_ROLLING] != ROLLING_OFF
    options = (limit_force, tangential_damping)
    pair_end = owned_start[count]
    # Empty arrays rather than None for "nothing shared" and "nobody held": one compiled
    # version serves all runs (None gave each its own, 35-70 s of compiling each), and the
    # tests on these two flags are loop-invariant branches.
    sharing = partner_pairs.shape[0] > 0
    holding = release_time.shape[0] > 0
    for chunk in prange(chunk_start.shape[0] - 1):
        for i in range(chunk_start[chunk], chunk_start[chunk + 1]):
            held = holding and release_time[i] > force_time
            weight = 0.0 if held else masses[i]
            force_x = weight * gravity[0]
            force_y = weight * gravity[1]
            force_z = weight * gravity[2]
            torque_x = 0.0
            torque_y = 0.0
            torque_z = 0.0
            completed_any = False
            first_open = touching_end[i]
            own_moved = moved[i]
            for pair_row in range(owned_start[i], owned_start[i + 1]):
                # unsigned rows: numba then drops the negative-index wraparound of each of
                # the ~30 array accesses of a contact (-5 % on this kernel)
                k = np.uint64(pair_row)
                j = np.uint64(pair_j[k])
                if track_impacts and update_history:
                    # The impact rows of a contact still loading (or with an energy to clear)
                    # are written at scattered rows, 2.7 % of the contacts of a settled bed:
                    # ask for them IMPACT_PREFETCH_AHEAD rows ahead (the 20k bed, one and two
                    # threads: the tracking overhead of this kernel 9.4 -> 6.6 % and
                    # 12.3 -> 8.7 %). Only a hint: no value changes.
                    ahead_row = pair_row + IMPACT_PREFETCH_AHEAD
                    if ahead_row < pair_end:
                        ahead = np.uint64(ahead_row)
                        if impact_state[ahead] & 1:   # IMPACT_LOADING or IMPACT_PUBLISHED
                            prefetch(impact_energy, ahead, 0)
                            prefetch(previous_force, ahead, 0)
                            prefetch(completed_energy, ahead, 0)
                row = -1
                if sharing:   # (nothing shared, e.g. one chunk: no block to read)
                    first_row = shared_start[j]
                    if shared_start[j + 1] > first_row:
                        # j is shared: k's row in j's block, by k's place in j's partner list
                        first_slot = partner_offsets[j]
                        slot_of_k = first_slot
                        while partner_pairs[np.uint64(slot_of_k)] != pair_row:
                            slot_of_k += 1
                        row = first_row + slot_of_k - first_slot
                if (pair_row >= first_open and build_gap[k] > own_moved + moved[j]) or (
                        holding and (held or release_time[j] > force_time)):
                    # cannot touch yet (or one of the two is held in a stream): no force,
                    # clean history, a zero row if shared
                    if row >= 0:
                        slot = np.uint64(row)
                        for c in range(shared_rows.shape[1]):
                            shared_rows[slot, c] = 0.0
                    continue
                fx, fy, fz, ax, ay, az, rx, ry, rz, overlap, completed = _pair_contact(
                    k, np.uint64(i), j, positions, velocities, angular_velocities, radii,
                    masses, material, pair_table, model, box_length, image_inverse,
                    any_periodic, shear, contact_history, impact_energy, impact_state,
                    previous_force, unloading_scale, timestep, spring_timestep, options,
                    track_impacts, unloading_scaled, update_history, pair_overlap,
                    completed_energy)
                if row >= 0:
                    # j's share for the last pass; zeros when not touching, which it subtracts
                    # as an exact no-op (x - (+0.0) == x, signed zeros included)
                    slot = np.uint64(row)
                    shared_rows[slot, 0] = fx
                    shared_rows[slot, 1] = fy
                    shared_rows[slot, 2] = fz
                    shared_rows[slot, 3] = ax
                    shared_rows[slot, 4] = ay
                    shared_rows[slot, 5] = az
                    shared_rows[slot, 6] = radii[j] - 0.5 * overlap if overlap > 0.0 else 0.0
                    shared_rows[slot, 7] = 1.0 if completed else 0.0
                    if rolling:
                        # the rolling torque on i (j takes its opposite)
                        shared_rows[slot, 8] = rx
                        shared_rows[slot, 9] = ry
                        shared_rows[slot, 10] = rz
                if overlap > 0.0:
                    lever = radii[i] - 0.5 * overlap
                    force_x += fx
                    force_y += fy
                    force_z += fz
                    torque_x -= lever * ax
                    torque_y -= lever * ay
                    torque_z -= lever * az
                    if rolling:
                        torque_x += rx
                        torque_y += ry
                        torque_z += rz
                    if completed:
                        completed_any = True
                    if row < 0:
                        # the partner: -F and -(R_j - delta/2) n x F_t
                        partner_lever = radii[j] - 0.5 * overlap
                        partner_sums[j, 0] -= fx
                        partner_sums[j, 1] -= fy
                        partner_sums[j, 2] -= fz
                        partner_sums[j, 3] -= partner_lever * ax
                        partner_sums[j, 4] -= partner_lever * ay
                        partner_sums[j, 5] -= partner_lever * az
                        if rolling:
                            partner_sums[j, 3] -= rx
                            partner_sums[j, 4] -= ry
                            partner_sums[j, 5] -= rz
                        if completed:
                            partner_completed[j] = True
            if partner_early[i]:
                # i's partner sum is complete (every pair of which i is the partner has an
                # earlier owner in this chunk): added here as the last pass would, then cleared
                share = _take_partner_sum(np.uint64(i), partner_sums, partner_completed)
                force_x += share[0]
                force_y += share[1]
                force_z += share[2]
                torque_x += share[3]
                torque_y += share[4]
                torque_z += share[5]
                completed_any |= share[6]
            forces[i, 0] = force_x
            forces[i, 1] = force_y
            forces[i, 2] = force_z
            torques[i, 0] = torque_x
            torques[i, 1] = torque_y
            torques[i, 2] = torque_z
            if track_impacts:
                impact_completed[i] = completed_any
    if late_partners.shape[0] > 0:
        # (a parallel loop costs its launch, about 1 us, even without work: none with one
        # thread, where every partner sum is taken in the owner loop)
        for late in prange(late_partners.shape[0]):
            # the partner shares: summed at once (partner_sums) or from j's shared rows, never
            # both; partner_sums and partner_completed are left cleared for the next call
            j = np.uint64(late_partners[late])
            (force_x, force_y, force_z, torque_x, torque_y, torque_z,
             completed_any) = _take_partner_sum(j, partner_sums, partner_completed)
            if sharing:
                for shared_slot in range(shared_start[j], shared_start[j + 1]):
                    slot = np.uint64(shared_slot)
                    force_x -= shared_rows[slot, 0]
                    force_y -= shared_rows[slot, 1]
                    force_z -= shared_rows[slot, 2]
                    lever = shared_rows[slot, 6]
                    torque_x -= lever * shared_rows[slot, 3]
                    torque_y -= lever * shared_rows[slot, 4]
                    torque_z -= lever * shared_rows[slot, 5]
                    if rolling:
                        torque_x -= shared_rows[slot, 8]
                        torque_y -= shared_rows[slot, 9]
                        torque_z -= shared_rows[slot, 10]
                    completed_any |= shared_rows[slot, 7] > 0.0
            forces[j, 0] += force_x
            forces[j, 1] += force_y
            forces[j, 2] += force_z
            torques[j, 0] += torque_x
            torques[j, 1] += torque_y
            torques[j, 2] += torque_z
            if track_impacts and completed_any:
                impact_completed[j] = True

    # the plane walls (LIGGGHTS fix wall/gran: R* = R_i, m* = m_i), for the particles that
    # may touch one (wall_rows, ascending) and the planes in their bit masks
    # (plane_wall_candidates; ALL_WALLS: every plane), added to their complete pair sums.
    # A plane is one-sided: its unit normal points to the side where particles live; a
    # particle touches it when its signed distance is below its radius. History arrays
    # are (N, W, ...). As a loop inside the owner loop this cost 2x more (numba then
    # allocates the registers of the pair loop worse): 5 % of this kernel at 100,000
    # spheres in a bed, 12 % in a sparse packing.
    near_count = wall_rows.shape[0]
    last_plane = np.uint64(max(wall_count - 1, 0))
    # (no launch of the parallel loop without candidates: it costs about 1 us)
    if near_count > 0:
        for near in prange(near_count):
            a = np.uint64(wall_rows[near])
            if holding and release_time[a] > force_time:
                continue   # held in a stream: no wall sees it
            mask = wall_masks[near]
            if near + PLANE_PREFETCH_AHEAD < near_count:
                # The rows of the particles near a plane are scattered, and the hardware
                # prefetchers do not guess them: ask for the wall history and the sums of the
                # particle PLANE_PREFETCH_AHEAD rows ahead (a row of the (N, W) history spans
                # up to three lines; the first and the last plane's columns are asked for).
                # No change to any result (docs/performance.md for the time it saves).
                ahead = np.uint64(wall_rows[near + PLANE_PREFETCH_AHEAD])
                first_plane = np.uint64(0)
                prefetch(wall_shear, ahead, first_plane)
                prefetch(wall_shear, ahead, last_plane)
                prefetch(wall_overlap, ahead, first_plane)
                prefetch(wall_overlap, ahead, last_plane)
                prefetch(forces, ahead, first_plane)
                prefetch(torques, ahead, first_plane)
                if track_impacts:
                    if unloading_scaled:
                        prefetch(wall_unloading_scale, ahead, last_plane)
                    prefetch(wall_completed_energy, ahead, last_plane)
                    prefetch(wall_impact_energy, ahead, last_plane)
                    prefetch(wall_previous_force, ahead, last_plane)
                    prefetch(wall_impact_state, ahead, last_plane)
            force_x = forces[a, 0]
            force_y = forces[a, 1]
            force_z = forces[a, 2]
            torque_x = torques[a, 0]
            torque_y = torques[a, 1]
            torque_z = torques[a, 2]
            completed_any = False
            for w in range(wall_count):
                if mask != ALL_WALLS and (mask >> w) & 1 == 0:
                    continue
                cylinder_radius = wall_shapes[w, SHAPE_RADIUS]
                if cylinder_radius == 0.0:
                    # a plane: its normal and its velocity
                    signed_distance = (
                        (positions[a, 0] - wall_points[w, 0]) * wall_normals[w, 0]
                        + (positions[a, 1] - wall_points[w, 1]) * wall_normals[w, 1]
                        + (positions[a, 2] - wall_points[w, 2]) * wall_normals[w, 2])
                    contact_nx = wall_normals[w, 0]
                    contact_ny = wall_normals[w, 1]
                    contact_nz = wall_normals[w, 2]
                    surface_vx = wall_velocities[w, 0]
                    surface_vy = wall_velocities[w, 1]
                    surface_vz = wall_velocities[w, 2]
                else:
                    # a cylinder (point: on its axis, normal: its axis): the radial normal
                    # and the velocity of its surface at the contact point
                    (signed_distance, contact_nx, contact_ny, contact_nz, surface_vx,
                     surface_vy, surface_vz) = cylinder_contact(
                        positions[a, 0], positions[a, 1], positions[a, 2], wall_points[w, 0],
                        wall_points[w, 1], wall_points[w, 2], wall_normals[w, 0],
                        wall_normals[w, 1], wall_normals[w, 2], cylinder_radius,
                        wall_shapes[w, SHAPE_SIDE], wall_shapes[w, SHAPE_SURFACE_SPEED],
                        wall_shapes[w, SHAPE_AXIAL_SPEED])
                wall_gap_overlap = radii[a] - signed_distance
                if wall_gap_overlap <= 0.0:
                    # not touching; as for pairs, only a contact that just opened is reset
                    if wall_overlap[a, w] != 0.0:
                        _reset_wall_contact(a, w, wall_shear, wall_contact_history,
                                            wall_impact_energy,
                                            wall_impact_state, wall_previous_force,
                                            wall_unloading_scale, wall_overlap,
                                            wall_completed_energy, track_impacts)
                    continue
                wall_lever = radii[a] - 0.5 * wall_gap_overlap
                type_w = np.uint64(wall_material[w])
                type_a = np.uint64(material[a])
                wall_scale = (wall_unloading_scale[a, w] if track_impacts and unloading_scaled
                              else 1.0)
                wall_held = wall_history(wall_contact_history, a, w, model)
                law = contact_law(
                    model, pair_table, type_a, type_w,
                    (contact_nx, contact_ny, contact_nz),
                    wall_gap_overlap, signed_distance, radii[a], 0.0, masses[a], 0.0, True,
                    (velocities[a, 0] - surface_vx,
                     velocities[a, 1] - surface_vy,
                     velocities[a, 2] - surface_vz),
                    (wall_lever * angular_velocities[a, 0],
                     wall_lever * angular_velocities[a, 1],
                     wall_lever * angular_velocities[a, 2]),
                    (angular_velocities[a, 0], angular_velocities[a, 1],
                     angular_velocities[a, 2]), radii[a], masses[a],
                    (wall_shear[a, w, 0], wall_shear[a, w, 1], wall_shear[a, w, 2]),
                    wall_held, spring_timestep, timestep, options,
                    (wall_scale * wall_scale, wall_scale))
                force_x += law[0]
                force_y += law[1]
                force_z += law[2]
                torque_x -= wall_lever * law[3]
                torque_y -= wall_lever * law[4]
                torque_z -= wall_lever * law[5]
                if rolling:
                    torque_x += law[6]
                    torque_y += law[7]
                    torque_z += law[8]
                wall_overlap[a, w] = wall_gap_overlap
                if not update_history:
                    continue
                store_wall_springs(wall_shear, wall_contact_history, a, w, model, law)
                if track_impacts and wall_impact_state[a, w] != IMPACT_DONE:
                    # (as for pairs: state 3 -> 2 clears the energy published at the last step)
                    wall_state, wall_energy, wall_force, wall_completed = _impact_update(
                        wall_impact_state[a, w], wall_impact_energy[a, w],
                        wall_previous_force[a, w], law[15], law[16], timestep)
                    wall_impact_state[a, w] = wall_state
                    wall_impact_energy[a, w] = wall_energy
                    wall_previous_force[a, w] = wall_force
                    wall_completed_energy[a, w] = wall_completed
                    if wall_completed > 0.0:
                        completed_any = True
            forces[a, 0] = force_x
            forces[a, 1] = force_y
            forces[a, 2] = force_z
            torques[a, 0] = torque_x
            torques[a, 1] = torque_y
            torques[a, 2] = torque_z
            if track_impacts and completed_any:
                impact_completed[a] = True


@njit(parallel=True, cache=True, error_model="numpy")
def reset_pairs_open_at_build(owned_start, touching_end, build_gap, shear, contact_history,
                              impact_energy, impact_state, previous_force, unloading_scale,
                              pair_overlap, completed_energy, track_impacts):
    """Clean the history of every pair that does not touch at a neighbour build but touched at
    the last force evaluation (its rows were moved over from the old list): the pair kernel may
    skip such a pair from now on, and would otherwise have reset it at its next evaluation."""
    for i in prange(owned_start.shape[0] - 1):
        for pair_row in range(touching_end[i], owned_start[i + 1]):
            k = np.uint64(pair_row)
            if build_gap[k] > 0.0 and pair_overlap[k] != 0.0:
                _reset_pair_contact(k, shear, contact_history, impact_energy, impact_state,
                                    previous_force, unloading_scale, pair_overlap,
                                    completed_energy, track_impacts)


@njit(cache=True, inline="always", error_model="numpy")
def _reset_wall_contact(a, w, shear, contact_history, impact_energy, impact_state,
                        previous_force, unloading_scale, wall_overlap, completed_energy,
                        track_impacts):
    """Clean history for the (particle, plane) contact that opened (the impact fields have
    columns only with ``track_impacts``, the contact history the columns its models
    declare)."""
    shear[a, w, 0] = 0.0
    shear[a, w, 1] = 0.0
    shear[a, w, 2] = 0.0
    clear_history(contact_history[a, w])
    wall_overlap[a, w] = 0.0
    if track_impacts:
        impact_state[a, w] = IMPACT_NONE
        impact_energy[a, w] = 0.0
        previous_force[a, w] = 0.0
        unloading_scale[a, w] = 1.0
        completed_energy[a, w] = 0.0


# rows ahead in the plane pass of pair_forces whose wall history is prefetched
PLANE_PREFETCH_AHEAD = 8
# pair rows ahead in the pair loop of pair_forces whose impact rows are prefetched
IMPACT_PREFETCH_AHEAD = 16

# planes a particle may touch, one bit per plane; with more planes than bits, all are checked
WALL_MASK_BITS = 62
ALL_WALLS = -1


@njit(parallel=True, cache=True, error_model="numpy")
def plane_wall_candidates(reference_positions, reference_radii, wall_points, wall_normals,
                          wall_shapes, wall_moves, skin, shear, contact_history, impact_energy, impact_state,
                          previous_force, unloading_scale, wall_overlap, completed_energy,
                          track_impacts, masks):
    """Which planes each particle may touch until the next neighbour build (a bit per plane
    in ``masks``): those whose gap at the build, signed distance - R, is below the skin, and
    every moving plane. A particle then moves (and grows) less than skin / 2 before the next
    build, so a plane beyond the skin at the build cannot be touched (the argument of the
    Verlet list, with one moving partner; a cylinder's gap is its distance on the side it is
    touched from, minus R). A contact that is no candidate has clean history;
    one that was touching at the last evaluation is reset here (as the force kernel would)."""
    wall_count = wall_points.shape[0]
    for a in prange(reference_positions.shape[0]):
        mask = 0
        for w in range(wall_count):
            if wall_shapes[w, SHAPE_RADIUS] == 0.0:
                signed_distance = ((reference_positions[a, 0] - wall_points[w, 0])
                                   * wall_normals[w, 0]
                                   + (reference_positions[a, 1] - wall_points[w, 1])
                                   * wall_normals[w, 1]
                                   + (reference_positions[a, 2] - wall_points[w, 2])
                                   * wall_normals[w, 2])
            else:
                signed_distance = cylinder_contact(
                    reference_positions[a, 0], reference_positions[a, 1],
                    reference_positions[a, 2], wall_points[w, 0], wall_points[w, 1],
                    wall_points[w, 2], wall_normals[w, 0], wall_normals[w, 1],
                    wall_normals[w, 2], wall_shapes[w, SHAPE_RADIUS], wall_shapes[w, SHAPE_SIDE],
                    0.0, 0.0)[0]
            if wall_moves[w] or signed_distance - reference_radii[a] < skin:
                mask |= 1 << w
            elif wall_overlap[a, w] != 0.0:
                _reset_wall_contact(a, w, shear, contact_history, impact_energy, impact_state,
                                    previous_force, unloading_scale, wall_overlap,
                                    completed_energy, track_impacts)
        masks[a] = mask


# the kernels above inline the composed law from other modules: see kernel_cache
drop_stale("kernels", pair_forces)
