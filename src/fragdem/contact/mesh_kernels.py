"""Numba kernels of triangle-mesh walls and of wall loads.

The contact law is the one of plane walls (:func:`fragdem.contact.law.contact_law` and
:func:`fragdem.contact.kernels._impact_update`, LIGGGHTS ``fix wall/gran``: R* = R_i, m* = m_i,
the wall's material). What is particular to meshes is which contacts a sphere has
(docs/physics.md, "Mesh walls"):

1. every candidate triangle gives its closest point q to the centre x (face, edge or vertex);
   it touches when |x - q| < R;
2. an edge or vertex contact is dropped when another candidate triangle that contains its
   point q (within ``containment * R``) comes closer to x: q is then not a local minimum of the
   distance over the surface (the distance over a flat triangle is convex), so a sphere on a
   triangulated plane sees only the face it is over, a sphere over a convex edge one contact;
3. contacts whose normals are nearly parallel (n_a . n_b > ``merge_cosine``) are one contact
   (the same point reached from two triangles): the face contact is kept before edge before
   vertex contacts, then the deeper one, then the lower triangle index;
4. at most ``C`` contacts per (particle, mesh) are kept (the deepest; the rest is counted);
5. each contact takes the history slot whose stored normal is the most parallel to its normal
   (n . n_slot > ``match_cosine``, best pairs first), so the spring and the impact accumulator
   follow a contact from triangle to triangle; contacts without a slot take the lowest free one,
   slots without a contact are reset.

The side of a triangle is the side the centre is on (two-sided walls): the normal points from q
to x. With a stable time step the overlap stays far below R, so the centre never reaches the
surface and cannot pass it.

All kernels run one thread per particle; a particle writes only its own rows (its candidate
rows of the scratch arrays and its wall columns) and sums in a fixed order (meshes in order,
slots in order), so results do not depend on the number of threads.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .fastmath import CONTACT_FASTMATH
from .kernel_cache import drop_stale
from .kernels import (ALL_WALLS, IMPACT_DONE, IMPACT_NONE, _impact_update, store_wall_springs,
                      wall_history)
from .law import CODE_ROLLING, ROLLING_OFF, clear_history, contact_law, kernel_model
from .primitives import SHAPE_AXIAL_SPEED, SHAPE_RADIUS, SHAPE_SIDE, SHAPE_SURFACE_SPEED, \
    cylinder_contact

FEATURE_FACE = 0
FEATURE_EDGE = 1
FEATURE_VERTEX = 2

# candidate states inside the force kernel
_FAR = 0
_TOUCHING = 1
_NOT_MINIMUM = 2
_MERGED = 3
_OVERFLOW = 4


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def closest_point_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).

    Returns (qx, qy, qz, feature) with feature 0 (face), 1 (edge) or 2 (vertex)."""
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, FEATURE_VERTEX
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, FEATURE_VERTEX
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, FEATURE_EDGE
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, FEATURE_VERTEX
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, FEATURE_EDGE
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), FEATURE_EDGE
    denominator = 1.0 / (va + vb + vc)
    v = vb * denominator
    w = vc * denominator
    return (ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w,
            FEATURE_FACE)


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def _distance_squared_to_triangle(px, py, pz, vertices, triangles, t):
    a = triangles[t, 0]
    b = triangles[t, 1]
    c = triangles[t, 2]
    qx, qy, qz, _ = closest_point_on_triangle(
        px, py, pz, vertices[a, 0], vertices[a, 1], vertices[a, 2], vertices[b, 0],
        vertices[b, 1], vertices[b, 2], vertices[c, 0], vertices[c, 1], vertices[c, 2])
    dx = px - qx
    dy = py - qy
    dz = pz - qz
    return dx * dx + dy * dy + dz * dz


#: public name (insertion keeps new particles off mesh walls with it)
distance_squared_to_triangle = _distance_squared_to_triangle


# -- triangle grid (body frame, built once per mesh) ---------------------------------------------
@njit(cache=True, error_model="numpy")
def bin_triangles(vertices, triangles, first, last, lower, cell, dims, counts_only, cell_start,
                  cell_cursor, cell_triangles):
    """Put triangles first..last-1 into the cells of a uniform grid (cells of their bounding
    box whose centre lies within a half cell diagonal of the triangle's plane).

    With ``counts_only`` the number of triangles per cell is added to ``cell_start[c + 1]``;
    otherwise triangle indices are written at ``cell_cursor[c]`` (ascending per cell)."""
    half_diagonal = 0.5 * math.sqrt(3.0) * cell * (1.0 + 1e-9)
    for t in range(first, last):
        a = triangles[t, 0]
        b = triangles[t, 1]
        c = triangles[t, 2]
        lo = np.empty(3, np.int64)
        hi = np.empty(3, np.int64)
        for axis in range(3):
            low = min(vertices[a, axis], vertices[b, axis], vertices[c, axis])
            high = max(vertices[a, axis], vertices[b, axis], vertices[c, axis])
            lo[axis] = min(max(int(math.floor((low - lower[axis]) / cell)), 0), dims[axis] - 1)
            hi[axis] = min(max(int(math.floor((high - lower[axis]) / cell)), 0), dims[axis] - 1)
        ux = vertices[b, 0] - vertices[a, 0]
        uy = vertices[b, 1] - vertices[a, 1]
        uz = vertices[b, 2] - vertices[a, 2]
        vx = vertices[c, 0] - vertices[a, 0]
        vy = vertices[c, 1] - vertices[a, 1]
        vz = vertices[c, 2] - vertices[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        length = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx /= length
        ny /= length
        nz /= length
        for ix in range(lo[0], hi[0] + 1):
            for iy in range(lo[1], hi[1] + 1):
                for iz in range(lo[2], hi[2] + 1):
                    centre_x = lower[0] + (ix + 0.5) * cell
                    centre_y = lower[1] + (iy + 0.5) * cell
                    centre_z = lower[2] + (iz + 0.5) * cell
                    distance = ((centre_x - vertices[a, 0]) * nx + (centre_y - vertices[a, 1]) * ny
                                + (centre_z - vertices[a, 2]) * nz)
                    if abs(distance) > half_diagonal:
                        continue
                    index = (ix * dims[1] + iy) * dims[2] + iz
                    if counts_only:
                        cell_start[index + 1] += 1
                    else:
                        cell_triangles[cell_cursor[index]] = t
                        cell_cursor[index] += 1


# -- candidate triangles per particle (Verlet lists) ---------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _body_position(a, m, positions, body_rotation, body_translation):
    """R^T (x - d): the particle centre in the mesh's reference (body) frame."""
    dx = positions[a, 0] - body_translation[m, 0]
    dy = positions[a, 1] - body_translation[m, 1]
    dz = positions[a, 2] - body_translation[m, 2]
    bx = body_rotation[m, 0, 0] * dx + body_rotation[m, 1, 0] * dy + body_rotation[m, 2, 0] * dz
    by = body_rotation[m, 0, 1] * dx + body_rotation[m, 1, 1] * dy + body_rotation[m, 2, 1] * dz
    bz = body_rotation[m, 0, 2] * dx + body_rotation[m, 1, 2] * dy + body_rotation[m, 2, 2] * dz
    return bx, by, bz


@njit(cache=True, error_model="numpy")
def _query(a, positions, radii, reach, body_rotation, body_translation, grid_lower, grid_cell,
           grid_dims, grid_base, cell_start, cell_triangles, body_vertices, triangles, output,
           offset, write):
    """Candidate triangles of particle a (with repeats, unsorted): triangles in the grid cells
    that the ball of radius R + reach touches and whose distance is below R + reach."""
    found = 0
    radius = radii[a] + reach
    for m in range(grid_lower.shape[0]):
        bx, by, bz = _body_position(a, m, positions, body_rotation, body_translation)
        cell = grid_cell[m]
        lo0 = int(math.floor((bx - radius - grid_lower[m, 0]) / cell))
        hi0 = int(math.floor((bx + radius - grid_lower[m, 0]) / cell))
        lo1 = int(math.floor((by - radius - grid_lower[m, 1]) / cell))
        hi1 = int(math.floor((by + radius - grid_lower[m, 1]) / cell))
        lo2 = int(math.floor((bz - radius - grid_lower[m, 2]) / cell))
        hi2 = int(math.floor((bz + radius - grid_lower[m, 2]) / cell))
        lo0 = max(lo0, 0)
        lo1 = max(lo1, 0)
        lo2 = max(lo2, 0)
        hi0 = min(hi0, grid_dims[m, 0] - 1)
        hi1 = min(hi1, grid_dims[m, 1] - 1)
        hi2 = min(hi2, grid_dims[m, 2] - 1)
        radius_squared = radius * radius
        for ix in range(lo0, hi0 + 1):
            for iy in range(lo1, hi1 + 1):
                for iz in range(lo2, hi2 + 1):
                    index = grid_base[m] + (ix * grid_dims[m, 1] + iy) * grid_dims[m, 2] + iz
                    for entry in range(cell_start[index], cell_start[index + 1]):
                        t = cell_triangles[entry]
                        if _distance_squared_to_triangle(bx, by, bz, body_vertices, triangles,
                                                         t) < radius_squared:
                            if write:
                                output[offset + found] = t
                            found += 1
    return found


@njit(parallel=True, cache=True, error_model="numpy")
def count_candidates(count, positions, radii, reach, body_rotation, body_translation, grid_lower,
                     grid_cell, grid_dims, grid_base, cell_start, cell_triangles, body_vertices,
                     triangles, raw_counts):
    dummy = np.zeros(1, np.int64)
    for a in prange(count):
        raw_counts[a] = _query(a, positions, radii, reach, body_rotation, body_translation,
                               grid_lower, grid_cell, grid_dims, grid_base, cell_start,
                               cell_triangles, body_vertices, triangles, dummy, 0, False)


@njit(parallel=True, cache=True, error_model="numpy")
def fill_candidates(count, positions, radii, reach, body_rotation, body_translation, grid_lower,
                    grid_cell, grid_dims, grid_base, cell_start, cell_triangles, body_vertices,
                    triangles, raw_offsets, raw, unique_counts, reference_body, reference_radii,
                    reference_ids, ids):
    """Fill each particle's raw candidates, sort them (insertion sort) and drop repeats; also
    record the body-frame positions, radii and ids the list was built for."""
    for a in prange(count):
        start = raw_offsets[a]
        found = _query(a, positions, radii, reach, body_rotation, body_translation, grid_lower,
                       grid_cell, grid_dims, grid_base, cell_start, cell_triangles,
                       body_vertices, triangles, raw, start, True)
        for k in range(start + 1, start + found):
            value = raw[k]
            j = k - 1
            while j >= start and raw[j] > value:
                raw[j + 1] = raw[j]
                j -= 1
            raw[j + 1] = value
        unique = 0
        for k in range(start, start + found):
            if unique == 0 or raw[start + unique - 1] != raw[k]:
                raw[start + unique] = raw[k]
                unique += 1
        unique_counts[a] = unique
        for m in range(body_rotation.shape[0]):
            bx, by, bz = _body_position(a, m, positions, body_rotation, body_translation)
            reference_body[a, m, 0] = bx
            reference_body[a, m, 1] = by
            reference_body[a, m, 2] = bz
        reference_radii[a] = radii[a]
        reference_ids[a] = ids[a]


@njit(parallel=True, cache=True, error_model="numpy")
def compact_candidates(count, raw_offsets, raw, offsets, candidates):
    for a in prange(count):
        start = offsets[a]
        for k in range(offsets[a + 1] - start):
            candidates[start + k] = raw[raw_offsets[a] + k]


#: below this many particles :func:`candidate_drift` runs serially: a parallel launch (about
#: 1.3 us) costs more than the work of a few hundred particles (as
#: fragdem.integrate.SERIAL_BELOW; here, in this file, so that numba's cache of this file
#: sees a change of it)
DRIFT_SERIAL_BELOW = 512


@njit(cache=True, error_model="numpy")
def candidate_drift(count, positions, radii, ids, body_rotation, body_translation,
                    reference_body, reference_radii, reference_ids, drift):
    """Per particle: largest body-frame displacement over the meshes plus radius growth since
    the candidate lists were built (infinite when the particle in this row changed). Serial
    below :data:`DRIFT_SERIAL_BELOW` particles, else parallel: the same numbers."""
    if count < DRIFT_SERIAL_BELOW:
        for a in range(count):
            _drift_of(a, positions, radii, ids, body_rotation, body_translation,
                      reference_body, reference_radii, reference_ids, drift)
    else:
        _candidate_drift_parallel(count, positions, radii, ids, body_rotation,
                                  body_translation, reference_body, reference_radii,
                                  reference_ids, drift)


@njit(parallel=True, cache=True, error_model="numpy")
def _candidate_drift_parallel(count, positions, radii, ids, body_rotation, body_translation,
                              reference_body, reference_radii, reference_ids, drift):
    for a in prange(count):
        _drift_of(a, positions, radii, ids, body_rotation, body_translation, reference_body,
                  reference_radii, reference_ids, drift)


@njit(inline="always", error_model="numpy")
def _drift_of(a, positions, radii, ids, body_rotation, body_translation, reference_body,
              reference_radii, reference_ids, drift):
    if ids[a] != reference_ids[a]:
        drift[a] = np.inf
        return
    largest = 0.0
    for m in range(body_rotation.shape[0]):
        bx, by, bz = _body_position(a, m, positions, body_rotation, body_translation)
        dx = bx - reference_body[a, m, 0]
        dy = by - reference_body[a, m, 1]
        dz = bz - reference_body[a, m, 2]
        largest = max(largest, math.sqrt(dx * dx + dy * dy + dz * dz))
    drift[a] = largest + max(radii[a] - reference_radii[a], 0.0)


# -- contact forces -----------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def _triangle_contact(px, py, pz, vertices, triangles, face_normals, t):
    """(closest point q (3), unit normal from q to the centre p (3), distance, feature) of
    triangle t (step 1 of the module docstring)."""
    i0 = triangles[t, 0]
    i1 = triangles[t, 1]
    i2 = triangles[t, 2]
    qx, qy, qz, feature = closest_point_on_triangle(
        px, py, pz, vertices[i0, 0], vertices[i0, 1], vertices[i0, 2],
        vertices[i1, 0], vertices[i1, 1], vertices[i1, 2], vertices[i2, 0],
        vertices[i2, 1], vertices[i2, 2])
    fnx = face_normals[t, 0]
    fny = face_normals[t, 1]
    fnz = face_normals[t, 2]
    if feature == FEATURE_FACE:
        # like a plane wall: distance along the face normal, normal to the centre's side
        signed = ((px - vertices[i0, 0]) * fnx + (py - vertices[i0, 1]) * fny
                  + (pz - vertices[i0, 2]) * fnz)
        distance = abs(signed)
        if signed < 0.0:
            fnx = -fnx
            fny = -fny
            fnz = -fnz
        return qx, qy, qz, fnx, fny, fnz, distance, feature
    dx = px - qx
    dy = py - qy
    dz = pz - qz
    distance = math.sqrt(dx * dx + dy * dy + dz * dz)
    if distance > 0.0:
        return qx, qy, qz, dx / distance, dy / distance, dz / distance, distance, feature
    return qx, qy, qz, fnx, fny, fnz, distance, feature


@njit(cache=True, inline="always", error_model="numpy")
def _preferred(k, j, feature, distance):
    """True when candidate j is kept before k among merged contacts (face before edge before
    vertex, then the deeper, then the lower index)."""
    if feature[j] != feature[k]:
        return feature[j] < feature[k]
    if distance[j] != distance[k]:
        return distance[j] < distance[k]
    return j < k


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def _reset_slot(a, column, shear, contact_history, impact_energy, impact_state,
                unloading_scale, wall_overlap, completed_energy, contact_normal, wall_force,
                wall_torque, contact_point, track_impacts):
    """Free a slot whose contact ended (written only where not reset yet; the impact fields
    have columns only with ``track_impacts``, the contact history the columns its models
    declare)."""
    if shear[a, column, 0] != 0.0 or shear[a, column, 1] != 0.0 or shear[a, column, 2] != 0.0:
        shear[a, column, 0] = 0.0
        shear[a, column, 1] = 0.0
        shear[a, column, 2] = 0.0
    clear_history(contact_history[a, column])
    if track_impacts and (impact_state[a, column] != IMPACT_NONE
                          or unloading_scale[a, column] != 1.0
                          or impact_energy[a, column] != 0.0):
        impact_state[a, column] = IMPACT_NONE
        impact_energy[a, column] = 0.0
        unloading_scale[a, column] = 1.0
    if wall_overlap[a, column] != 0.0:
        wall_overlap[a, column] = 0.0
    if track_impacts and completed_energy[a, column] != 0.0:
        completed_energy[a, column] = 0.0
    if (contact_normal[a, column, 0] != 0.0 or contact_normal[a, column, 1] != 0.0
            or contact_normal[a, column, 2] != 0.0):
        for axis in range(3):
            contact_normal[a, column, axis] = 0.0
            wall_force[a, column, axis] = 0.0
            wall_torque[a, column, axis] = 0.0
            contact_point[a, column, axis] = 0.0


@njit(parallel=True, cache=True, error_model="numpy", fastmath=CONTACT_FASTMATH)
def mesh_wall_forces(count, positions, velocities, angular_velocities, radii, masses, material,
                     candidate_offsets, candidates, candidate_rows, vertices, triangles,
                     face_normals, triangle_mesh, mesh_material, mesh_slot_start,
                     mesh_linear_velocity, mesh_angular_velocity, mesh_point,
                     triangle_surface_velocity, pair_table,
                     model_codes, model_constants, mesh_merge_cosine, match_cosine,
                     containment, scratch_point, scratch_normal, scratch_distance,
                     scratch_feature, scratch_state, scratch_slot, shear, contact_history,
                     impact_energy,
                     impact_state, previous_force, unloading_scale, timestep, limit_force,
                     tangential_damping, track_impacts, update_history, wall_overlap,
                     completed_energy, contact_normal, wall_force, wall_torque, contact_point,
                     forces,
                     torques, overflow, impact_completed, release_time, force_time,
                     reset_free_slots):
    """Add the forces of all mesh walls to ``forces``/``torques`` (see the module docstring).

    Candidates of particle a are candidates[candidate_offsets[a]:candidate_offsets[a + 1]],
    ascending global triangle indices (so grouped by mesh); ``candidate_rows`` are the
    particles that have candidates, ascending; mesh m owns the wall columns
    mesh_slot_start[m]..mesh_slot_start[m + 1]-1. ``triangle_surface_velocity`` (one row per
    triangle) is the velocity of a belt surface, added to the mesh's rigid velocity at the
    contact (the geometry does not move). ``overflow[a]`` counts contacts beyond the
    slots. ``impact_completed[a]`` is set when an impact of a with a mesh completed. A particle
    held in a stream (``release_time[a] > force_time``, see
    :func:`fragdem.contact.kernels.pair_forces`; empty: none is) touches no mesh.

    ``reset_free_slots``: also free the slots of the (particle, mesh) pairs without
    candidates, as at the first evaluation after the candidate lists were built. Until the
    next build nothing writes those slots again (a sphere without candidate triangles touches
    none), so the later evaluations pass over ``candidate_rows`` only: the same results,
    without the 4 tests per slot and the force and torque sums of every particle far from the
    meshes (most of a bed; 2/3 of this kernel's time on the settled bed of 500 spheres on a
    mesh floor, then half of what was left)."""
    spring_timestep = timestep if update_history else 0.0
    mesh_count = mesh_slot_start.shape[0] - 1
    model = kernel_model(model_codes, model_constants)
    rolling = model[CODE_ROLLING] != ROLLING_OFF
    options = (limit_force, tangential_damping)
    rows = count if reset_free_slots else candidate_rows.shape[0]
    holding = release_time.shape[0] > 0   # (an empty array, not None: one compiled version)
    for near in prange(rows):
        a = np.int64(near) if reset_free_slots else np.int64(candidate_rows[near])
        if holding and release_time[a] > force_time:
            overflow[a] = 0
            continue
        px = positions[a, 0]
        py = positions[a, 1]
        pz = positions[a, 2]
        radius = radii[a]
        end = candidate_offsets[a + 1]
        entry = candidate_offsets[a]
        lost = 0
        force_x = 0.0
        force_y = 0.0
        force_z = 0.0
        torque_x = 0.0
        torque_y = 0.0
        torque_z = 0.0
        for m in range(mesh_count):
            first = entry
            while entry < end and triangle_mesh[candidates[entry]] == m:
                entry += 1
            last = entry
            if first == last and not reset_free_slots:
                continue   # no candidate on this mesh: its slots were freed after the build
            slot_first = mesh_slot_start[m]
            slots = mesh_slot_start[m + 1] - slot_first
            # One candidate triangle (a sphere on a face of a mesh floor, most of a bed): steps
            # 1 to 5 for one contact, in registers, without the scratch rows; the same slot as
            # below (the best match above match_cosine, else the lowest free one, slot 0), the
            # same freeing of the other slots and the same law (step 6). 92 of the 102 spheres
            # with candidates of the settled bed of 500 spheres on a mesh floor
            # (docs/performance.md).
            single = last - first == 1
            single_q = (0.0, 0.0, 0.0)
            single_n = (0.0, 0.0, 0.0)
            single_distance = 0.0
            matched = 0
            if single:
                qx, qy, qz, nx, ny, nz, single_distance, _ = _triangle_contact(
                    px, py, pz, vertices, triangles, face_normals, candidates[first])
                single_q = (qx, qy, qz)
                single_n = (nx, ny, nz)
                if single_distance < radius:
                    best = match_cosine
                    best_s = 0
                    for s in range(slots):
                        column = slot_first + s
                        cosine = (nx * contact_normal[a, column, 0]
                                  + ny * contact_normal[a, column, 1]
                                  + nz * contact_normal[a, column, 2])
                        if cosine > best:
                            best = cosine
                            best_s = s
                    matched = 1 << best_s
            # 1. closest points of the candidate triangles
            touching = 0
            for k in range(first, 0 if single else last):
                qx, qy, qz, nx, ny, nz, distance, feature = _triangle_contact(
                    px, py, pz, vertices, triangles, face_normals, candidates[k])
                scratch_point[k, 0] = qx
                scratch_point[k, 1] = qy
                scratch_point[k, 2] = qz
                scratch_normal[k, 0] = nx
                scratch_normal[k, 1] = ny
                scratch_normal[k, 2] = nz
                scratch_distance[k] = distance
                scratch_feature[k] = feature
                scratch_slot[k] = -1
                if distance < radius:
                    scratch_state[k] = _TOUCHING
                    touching += 1
                else:
                    scratch_state[k] = _FAR
            if touching > 1:
                # 2. edge/vertex points that are not local minima of the distance over the mesh
                tolerance_squared = (containment * radius) ** 2
                for k in range(first, last):
                    if scratch_state[k] != _TOUCHING or scratch_feature[k] == FEATURE_FACE:
                        continue
                    for j in range(first, last):
                        if j == k or not scratch_distance[j] < scratch_distance[k]:
                            continue
                        if _distance_squared_to_triangle(scratch_point[k, 0], scratch_point[k, 1],
                                                         scratch_point[k, 2], vertices,
                                                         triangles, candidates[j]) \
                                <= tolerance_squared:
                            scratch_state[k] = _NOT_MINIMUM
                            break
                # 3. one contact per direction (order independent: every survivor of 2 decides)
                for k in range(first, last):
                    if scratch_state[k] != _TOUCHING:
                        continue
                    for j in range(first, last):
                        if j == k or not (scratch_state[j] == _TOUCHING
                                          or scratch_state[j] == _MERGED):
                            continue
                        cosine = (scratch_normal[k, 0] * scratch_normal[j, 0]
                                  + scratch_normal[k, 1] * scratch_normal[j, 1]
                                  + scratch_normal[k, 2] * scratch_normal[j, 2])
                        if cosine > mesh_merge_cosine[m] and _preferred(k, j, scratch_feature,
                                                                scratch_distance):
                            scratch_state[k] = _MERGED
                            break
                # 4. at most `slots` contacts: the deepest
                kept = 0
                for k in range(first, last):
                    if scratch_state[k] == _TOUCHING:
                        kept += 1
                if kept > slots:
                    lost += kept - slots
                    for k in range(first, last):
                        if scratch_state[k] != _TOUCHING:
                            continue
                        better = 0
                        for j in range(first, last):
                            if j != k and (scratch_state[j] == _TOUCHING
                                           or scratch_state[j] == _OVERFLOW) and (
                                    scratch_distance[j] < scratch_distance[k]
                                    or (scratch_distance[j] == scratch_distance[k] and j < k)):
                                better += 1
                        if better >= slots:
                            scratch_state[k] = _OVERFLOW
            # 5. history slots: best-matching normals first
            if touching > 0:
                while True:
                    best = match_cosine
                    best_k = -1
                    best_s = -1
                    for k in range(first, last):
                        if scratch_state[k] != _TOUCHING or scratch_slot[k] >= 0:
                            continue
                        for s in range(slots):
                            if (matched >> s) & 1:
                                continue
                            column = slot_first + s
                            cosine = (scratch_normal[k, 0] * contact_normal[a, column, 0]
                                      + scratch_normal[k, 1] * contact_normal[a, column, 1]
                                      + scratch_normal[k, 2] * contact_normal[a, column, 2])
                            if cosine > best:
                                best = cosine
                                best_k = k
                                best_s = s
                    if best_k < 0:
                        break
                    scratch_slot[best_k] = best_s
                    matched |= 1 << best_s
            # slots without a contact are freed
            for s in range(slots):
                if not (matched >> s) & 1:
                    _reset_slot(a, slot_first + s, shear, contact_history, impact_energy,
                                impact_state,
                                unloading_scale, wall_overlap, completed_energy, contact_normal,
                                wall_force, wall_torque, contact_point, track_impacts)
            if touching > 0:
                # new contacts take the lowest free slots
                for k in range(first, last):
                    if scratch_state[k] != _TOUCHING or scratch_slot[k] >= 0:
                        continue
                    for s in range(slots):
                        if not (matched >> s) & 1:
                            scratch_slot[k] = s
                            matched |= 1 << s
                            break
            # 6. the contact law, slot by slot
            for s in range(slots):
                if not (matched >> s) & 1:
                    continue
                k = first
                if single:
                    distance = single_distance
                    nx, ny, nz = single_n
                    qx, qy, qz = single_q
                else:
                    while scratch_slot[k] != s or scratch_state[k] != _TOUCHING:
                        k += 1
                    distance = scratch_distance[k]
                    nx = scratch_normal[k, 0]
                    ny = scratch_normal[k, 1]
                    nz = scratch_normal[k, 2]
                    qx = scratch_point[k, 0]
                    qy = scratch_point[k, 1]
                    qz = scratch_point[k, 2]
                column = slot_first + s
                overlap = radius - distance
                # wall velocity at the contact point: linear + omega x (q - point)
                rx = qx - mesh_point[m, 0]
                ry = qy - mesh_point[m, 1]
                rz = qz - mesh_point[m, 2]
                wall_vx = mesh_linear_velocity[m, 0] + (mesh_angular_velocity[m, 1] * rz
                                                        - mesh_angular_velocity[m, 2] * ry)
                wall_vy = mesh_linear_velocity[m, 1] + (mesh_angular_velocity[m, 2] * rx
                                                        - mesh_angular_velocity[m, 0] * rz)
                wall_vz = mesh_linear_velocity[m, 2] + (mesh_angular_velocity[m, 0] * ry
                                                        - mesh_angular_velocity[m, 1] * rx)
                # plus the belt velocity of the contact's triangle (LIGGGHTS surface_vel)
                belt = candidates[k]
                wall_vx += triangle_surface_velocity[belt, 0]
                wall_vy += triangle_surface_velocity[belt, 1]
                wall_vz += triangle_surface_velocity[belt, 2]
                lever = radius - 0.5 * overlap
                type_a = material[a]
                type_w = mesh_material[m]
                scale = unloading_scale[a, column] if track_impacts else 1.0
                history_now = wall_history(contact_history, a, column, model)
                result = contact_law(
                    model, pair_table, type_a, type_w, (nx, ny, nz), overlap, distance,
                    radius, 0.0, masses[a], 0.0, True,
                    (velocities[a, 0] - wall_vx, velocities[a, 1] - wall_vy,
                     velocities[a, 2] - wall_vz),
                    (lever * angular_velocities[a, 0], lever * angular_velocities[a, 1],
                     lever * angular_velocities[a, 2]),
                    (angular_velocities[a, 0], angular_velocities[a, 1],
                     angular_velocities[a, 2]), radius, masses[a],
                    (shear[a, column, 0], shear[a, column, 1], shear[a, column, 2]),
                    history_now, spring_timestep, timestep, options,
                    (scale * scale, scale))
                force_x += result[0]
                force_y += result[1]
                force_z += result[2]
                torque_x -= lever * result[3]
                torque_y -= lever * result[4]
                torque_z -= lever * result[5]
                if rolling:
                    torque_x += result[6]
                    torque_y += result[7]
                    torque_z += result[8]
                wall_overlap[a, column] = overlap
                contact_normal[a, column, 0] = nx
                contact_normal[a, column, 1] = ny
                contact_normal[a, column, 2] = nz
                contact_point[a, column, 0] = qx
                contact_point[a, column, 1] = qy
                contact_point[a, column, 2] = qz
                wall_force[a, column, 0] = -result[0]
                wall_force[a, column, 1] = -result[1]
                wall_force[a, column, 2] = -result[2]
                if rolling:
                    # the wall takes the opposite of the rolling torque (wall loads, power)
                    wall_torque[a, column, 0] = -result[6]
                    wall_torque[a, column, 1] = -result[7]
                    wall_torque[a, column, 2] = -result[8]
                if not update_history:
                    continue
                store_wall_springs(shear, contact_history, a, column, model, result)
                if track_impacts and impact_state[a, column] != IMPACT_DONE:
                    # (as for pairs: a finished impact's rows are not touched, and state 3 -> 2
                    # clears the energy published at the last step)
                    state, energy, force, completed = _impact_update(
                        impact_state[a, column], impact_energy[a, column],
                        previous_force[a, column], result[15], result[16], timestep)
                    impact_state[a, column] = state
                    impact_energy[a, column] = energy
                    previous_force[a, column] = force
                    completed_energy[a, column] = completed
                    if completed > 0.0:
                        impact_completed[a] = True
        forces[a, 0] += force_x
        forces[a, 1] += force_y
        forces[a, 2] += force_z
        torques[a, 0] += torque_x
        torques[a, 1] += torque_y
        torques[a, 2] += torque_z
        overflow[a] = lost


# -- loads on plane walls -----------------------------------------------------------------------
@njit(parallel=True, cache=True, error_model="numpy", fastmath=CONTACT_FASTMATH)
def plane_wall_loads(count, positions, velocities, angular_velocities, radii, masses, material,
                     wall_points, wall_normals, wall_velocities, wall_shapes, wall_material,
                     pair_table, model_codes, model_constants, load_shear, load_history,
                     contact_history, unloading_scale,
                     timestep, limit_force, tangential_damping,
                     track_impacts, update_history, wall_overlap, shear, wall_force,
                     wall_torque, contact_point, wall_rows, wall_masks, every_row):
    """Force (``wall_force``) and rolling torque (``wall_torque``, beside the moment of the
    force) each particle exerts on each plane wall, evaluated again with exactly the inputs
    that :func:`fragdem.contact.kernels.pair_forces` used for the planes: ``load_shear`` is the
    tangential spring and ``load_history`` the other contact history (the rolling spring of
    epsd/epsd2, the largest overlap of hooke/hysteresis) it started from; then they take the
    new ones (``shear``, ``contact_history``, as pair_forces left them) for the next evaluation.

    The contact point is the point of the plane closest to the centre, x - n (R - delta); for
    a cylinder (``wall_shapes``) the normal and the surface velocity are those of
    :func:`fragdem.contact.primitives.cylinder_contact`, as in the pair kernel.

    ``every_row``: every particle and plane, as at the first evaluation after the pair
    kernel's plane candidates (``wall_rows``, ``wall_masks``:
    :func:`fragdem.contact.kernels.plane_wall_candidates`) were made; else only those. A
    contact that is no candidate has a clean history at the build and the pair kernel does not
    touch it until the next, so after that first pass its force, point and spring copy are
    those of a clean contact and stay so: the same results (measured: this kernel 2-3x
    faster on a settled bed of 500 spheres in a box)."""
    model = kernel_model(model_codes, model_constants)
    rolling = model[CODE_ROLLING] != ROLLING_OFF
    wall_count = wall_points.shape[0]
    spring_timestep = timestep if update_history else 0.0
    rows = count if every_row else wall_rows.shape[0]
    for near in prange(rows):
        a = np.int64(near) if every_row else np.int64(wall_rows[near])
        mask = np.int64(ALL_WALLS) if every_row else np.int64(wall_masks[near])
        for w in range(wall_count):
            if mask != ALL_WALLS and (mask >> w) & 1 == 0:
                continue
            overlap = wall_overlap[a, w]
            if overlap <= 0.0:
                if wall_force[a, w, 0] != 0.0 or wall_force[a, w, 1] != 0.0 \
                        or wall_force[a, w, 2] != 0.0:
                    for axis in range(3):
                        wall_force[a, w, axis] = 0.0
                        wall_torque[a, w, axis] = 0.0
                        contact_point[a, w, axis] = 0.0
            else:
                lever = radii[a] - 0.5 * overlap
                type_a = material[a]
                type_w = wall_material[w]
                scale = unloading_scale[a, w] if track_impacts else 1.0
                normal_x = wall_normals[w, 0]
                normal_y = wall_normals[w, 1]
                normal_z = wall_normals[w, 2]
                surface_vx = wall_velocities[w, 0]
                surface_vy = wall_velocities[w, 1]
                surface_vz = wall_velocities[w, 2]
                if wall_shapes[w, SHAPE_RADIUS] != 0.0:
                    (_, normal_x, normal_y, normal_z, surface_vx, surface_vy,
                     surface_vz) = cylinder_contact(
                        positions[a, 0], positions[a, 1], positions[a, 2], wall_points[w, 0],
                        wall_points[w, 1], wall_points[w, 2], wall_normals[w, 0],
                        wall_normals[w, 1], wall_normals[w, 2], wall_shapes[w, SHAPE_RADIUS],
                        wall_shapes[w, SHAPE_SIDE], wall_shapes[w, SHAPE_SURFACE_SPEED],
                        wall_shapes[w, SHAPE_AXIAL_SPEED])
                result = contact_law(
                    model, pair_table, type_a, type_w, (normal_x, normal_y, normal_z), overlap,
                    radii[a] - overlap, radii[a], 0.0, masses[a], 0.0, True,
                    (velocities[a, 0] - surface_vx,
                     velocities[a, 1] - surface_vy,
                     velocities[a, 2] - surface_vz),
                    (lever * angular_velocities[a, 0], lever * angular_velocities[a, 1],
                     lever * angular_velocities[a, 2]),
                    (angular_velocities[a, 0], angular_velocities[a, 1],
                     angular_velocities[a, 2]), radii[a], masses[a],
                    (load_shear[a, w, 0], load_shear[a, w, 1], load_shear[a, w, 2]),
                    wall_history(load_history, a, w, model), spring_timestep, timestep,
                    (limit_force, tangential_damping),
                    (scale * scale, scale))
                distance = radii[a] - overlap
                wall_force[a, w, 0] = -result[0]
                wall_force[a, w, 1] = -result[1]
                wall_force[a, w, 2] = -result[2]
                if rolling:
                    # the wall takes the opposite of the particle's rolling torque
                    wall_torque[a, w, 0] = -result[6]
                    wall_torque[a, w, 1] = -result[7]
                    wall_torque[a, w, 2] = -result[8]
                contact_point[a, w, 0] = positions[a, 0] - distance * normal_x
                contact_point[a, w, 1] = positions[a, 1] - distance * normal_y
                contact_point[a, w, 2] = positions[a, 2] - distance * normal_z
            for axis in range(3):
                if load_shear[a, w, axis] != shear[a, w, axis]:
                    load_shear[a, w, axis] = shear[a, w, axis]
            for column in range(load_history.shape[2]):
                if load_history[a, w, column] != contact_history[a, w, column]:
                    load_history[a, w, column] = contact_history[a, w, column]


# the kernels above inline the composed law from other modules: see kernel_cache
drop_stale("mesh_kernels", mesh_wall_forces)
