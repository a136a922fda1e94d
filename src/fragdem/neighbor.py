"""Verlet neighbour list built on a cell list, with id-keyed transfer of contact history.

A pair (a, b) is a candidate when |x_a - x_b| < R_a + R_b + skin at build time. The list is
rebuilt when max displacement + max radius growth since the build exceeds skin/2 (then no
contact can have been missed: the gap of a pair shrinks by at most twice that).

Each pair is stored once, in the row block of its owner ``pair_i`` (blocks in particle order,
so the pairs a particle owns are contiguous; a CSR lists the pairs where it is the partner).
Inside a block the pairs that touch at the build come first, the others after them.
The owner is the particle that finds the pair in a half stencil: its own cell (partners later
in the cell) and the 13 neighbouring cells that follow it. (A periodic axis with fewer than 3
cells falls back to the full 27-cell stencil, where the lower id owns the pair.) When the cells
of one grid sized for the largest particle are crowded (a wide size distribution, as after
breakage), each particle goes to a grid of its size class, and a pair of two size classes is
owned by the smaller particle, which looks for it in the coarser grid. A pair can
therefore change its orientation from one build to the next. Its history key is
(id_owner << 32) | id_partner; history is matched on the orientation-free key
(id_low << 32) | id_high, and the tangential spring, the only oriented history (it is the
displacement of i relative to j), changes sign when the orientation changes. So history
survives rebuilds, re-ordering and removal of particles.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from .errors import ValidationError

MAX_ID = (1 << 31) - 1
# cells of a grid along one axis at most (products of three stay far below 2**63)
MAX_CELLS_PER_AXIS = 1 << 20
# an id-to-row table is used up to this many entries per particle (ids of removed particles
# are not reused, so the ids of a long breakage run spread out)
ID_TABLE_FACTOR = 4
# most grids of the multi-level cell list (cells of 2**-(MAX_LEVELS - 1) of the largest reach)
MAX_LEVELS = 6
# particles a particle meets per cell of the one grid (the mean occupancy weighted by the
# particles, sum n_c**2 / N) above which a build uses one grid per size class: below it the
# one grid builds faster (its cell lists stay in the cache), above it the grids per size class
# do (far fewer candidates per particle); measured on two-size random packings, see
# docs/performance.md, "Neighbour builds of mixed sizes"
CROWDED = 24.0
# relative margin on the gaps stored at a build (rounding of the force kernel's own evaluation
# of the same distance, with fused multiply-adds, is ~1e-16)
GAP_MARGIN = 1e-9


@njit(cache=True, inline="always", error_model="numpy")
def _axis_range(coordinate, cells, periodic):
    """First and last neighbouring cell coordinate along one axis (unwrapped; wrap with %).

    A periodic axis with fewer than 3 cells visits each of its cells once, so no pair is found
    twice through two images of the same cell.
    """
    if periodic:
        if cells < 3:
            return 0, cells - 1
        return coordinate - 1, coordinate + 1
    return max(coordinate - 1, 0), min(coordinate + 1, cells - 1)


@njit(cache=True, inline="always", error_model="numpy")
def minimum_image_factors(box_length, periodic):
    """(1/L on periodic axes and 0 on the others, whether any axis is periodic): the minimum
    image of a difference d is then d - L rint(d / L) behind one flag, without a branch per
    axis and pair."""
    image_inverse = np.zeros(3)
    any_periodic = False
    for axis in range(3):
        if periodic[axis]:
            image_inverse[axis] = 1.0 / box_length[axis]
            any_periodic = True
    return image_inverse, any_periodic


@njit(cache=True, inline="always", error_model="numpy")
def _wrap(coordinate, cells):
    """coordinate mod cells for coordinate in [-1, cells] (no integer division: the stencil
    loop runs 27 times per particle)."""
    if coordinate < 0:
        return coordinate + cells
    if coordinate >= cells:
        return coordinate - cells
    return coordinate


@njit(cache=True, inline="always", error_model="numpy")
def _place_pair(a, b, distance_squared, contact_distance, start, touching_written, back,
                pair_i, pair_j, build_gap):
    """Write the pair (a, b) into a's block (rows start..): the pairs touching at the build
    from the front, the others from the back (``back`` is the first row of those). The force
    kernel's touching test then sees runs of the same outcome, which the branch predictor gets
    right (contacts persist over the steps between builds): -10 % on the pair kernel in a
    settled bed. ``build_gap`` gets the gap |x_a - x_b| - (R_a + R_b), less a margin of
    GAP_MARGIN (R_a + R_b) for the rounding of another evaluation of the same positions.
    Returns the new (touching_written, back)."""
    if distance_squared < contact_distance * contact_distance:
        row = start + touching_written
        touching_written += 1
    else:
        back -= 1
        row = back
    pair_i[row] = a
    pair_j[row] = b
    build_gap[row] = (math.sqrt(distance_squared) - contact_distance
                      - GAP_MARGIN * contact_distance)
    return touching_written, back


@njit(cache=True, inline="always", error_model="numpy")
def _cell_coordinate(coordinate, lower, size, cells, periodic):
    """Cell of a coordinate along one axis of a grid (wrapped on a periodic axis, clamped to the
    grid on the others)."""
    cell = int(np.floor((coordinate - lower) / size))
    if periodic:
        return cell % cells
    return min(max(cell, 0), cells - 1)


def _crowding(cell_start, count) -> float:
    """Mean number of particles in a particle's cell, sum n_c**2 / N (CROWDED). In integers:
    a float dot product would go to BLAS, whose threads then spin for a while after the call
    and take the cores from the numba threads (two threads ran at half speed for the steps
    after each build)."""
    occupancy = np.diff(cell_start)
    return float(np.sum(occupancy * occupancy)) / count


@njit(cache=True, inline="always", error_model="numpy")
def _reach_offsets(coordinate, half_width, lower, size):
    """Lowest and highest cell offset (-1, 0 or 1) along one axis of a grid whose cells are at
    least ``half_width``, that the interval coordinate +- half_width overlaps."""
    cell = np.floor((coordinate - lower) / size)
    low = int(np.floor((coordinate - half_width - lower) / size) - cell)
    high = int(np.floor((coordinate + half_width - lower) / size) - cell)
    return max(low, -1), min(high, 1)


# _reach_box and _level_cell are called by the search, not inlined into it: numba's passes
# over the search's parallel loop take longer with every inlined copy, on every first run
# after install


@njit(cache=True, error_model="numpy")
def _reach_box(x, y, z, half_width, level_lower, level_size, level):
    """(low_x, high_x, low_y, high_y, low_z, high_z): the cell offsets (-1, 0 or 1) along
    each axis of grid ``level`` that the interval position +- half_width overlaps."""
    low_x, high_x = _reach_offsets(x, half_width, level_lower[level, 0], level_size[level, 0])
    low_y, high_y = _reach_offsets(y, half_width, level_lower[level, 1], level_size[level, 1])
    low_z, high_z = _reach_offsets(z, half_width, level_lower[level, 2], level_size[level, 2])
    return low_x, high_x, low_y, high_y, low_z, high_z


@njit(cache=True, error_model="numpy")
def _level_cell(x, y, z, level_lower, level_size, level_cells, level, periodic):
    """The cell (cx, cy, cz) of a position on grid ``level``."""
    return (_cell_coordinate(x, level_lower[level, 0], level_size[level, 0],
                             level_cells[level, 0], periodic[0]),
            _cell_coordinate(y, level_lower[level, 1], level_size[level, 1],
                             level_cells[level, 1], periodic[1]),
            _cell_coordinate(z, level_lower[level, 2], level_size[level, 2],
                             level_cells[level, 2], periodic[2]))


@njit(cache=True, error_model="numpy")
def _bin_particles(positions, level_of, level_lower, level_size, level_cells, level_offset,
                   periodic):
    """Counting sort of the particles by (level, cell): particle a lies in cell ``cell_of[a]``
    of all levels' cells (level l's cells are level_offset[l] to level_offset[l + 1], in
    row-major order), whose particles are sorted_particles[cell_start[c]:cell_start[c + 1]] in
    ascending index; ``slot_of[a]`` is a's place there."""
    count = positions.shape[0]
    cell_of = np.empty(count, np.int64)
    for a in range(count):
        level = level_of[a]
        flat = 0
        for axis in range(3):
            flat = flat * level_cells[level, axis] + _cell_coordinate(
                positions[a, axis], level_lower[level, axis], level_size[level, axis],
                level_cells[level, axis], periodic[axis])
        cell_of[a] = level_offset[level] + flat
    total = level_offset[-1]
    cell_start = np.zeros(total + 1, np.int64)
    for a in range(count):
        cell_start[cell_of[a] + 1] += 1
    for c in range(total):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    sorted_particles = np.empty(count, np.int64)
    slot_of = np.empty(count, np.int64)
    for a in range(count):  # stable counting sort: ascending index inside each cell
        sorted_particles[fill[cell_of[a]]] = a
        slot_of[a] = fill[cell_of[a]]
        fill[cell_of[a]] += 1
    return cell_of, cell_start, sorted_particles, slot_of


@njit(parallel=True, cache=True, error_model="numpy")
def _find_pairs(positions, radii, ids, skin, lower, cell_size, cells, periodic, box_length,
                cell_of, cell_start, sorted_particles, sorted_positions, sorted_radii,
                sorted_ids, counts, pair_i, pair_j, build_gap, touching_end, fill):
    """Full 27-cell stencil, each pair owned by the lower id. Two passes (fill=False counts,
    fill=True writes)."""
    count = positions.shape[0]
    for a in prange(count):
        flat = cell_of[a]
        cz = flat % cells[2]
        cy = (flat // cells[2]) % cells[1]
        cx = flat // (cells[1] * cells[2])
        low_x, high_x = _axis_range(cx, cells[0], periodic[0])
        low_y, high_y = _axis_range(cy, cells[1], periodic[1])
        low_z, high_z = _axis_range(cz, cells[2], periodic[2])
        written = 0
        start = 0
        back = 0   # fill: the first row of the pairs not touching (written from the back)
        if fill:
            start = counts[a]
            back = counts[a + 1]
        own_id = ids[a]
        own_x = positions[a, 0]
        own_y = positions[a, 1]
        own_z = positions[a, 2]
        own_radius = radii[a]
        own_reach = own_radius + skin
        for ix in range(low_x, high_x + 1):
            nx = _wrap(ix, cells[0])
            for iy in range(low_y, high_y + 1):
                ny = _wrap(iy, cells[1])
                row = (nx * cells[1] + ny) * cells[2]
                for iz in range(low_z, high_z + 1):
                    cell = row + _wrap(iz, cells[2])
                    for slot in range(cell_start[cell], cell_start[cell + 1]):
                        # cell-ordered copies: the particles of a cell are contiguous in memory
                        if sorted_ids[slot] <= own_id:
                            continue  # each pair once, owned by the lower id
                        dx = own_x - sorted_positions[slot, 0]
                        dy = own_y - sorted_positions[slot, 1]
                        dz = own_z - sorted_positions[slot, 2]
                        if periodic[0]:
                            dx -= box_length[0] * np.rint(dx / box_length[0])
                        if periodic[1]:
                            dy -= box_length[1] * np.rint(dy / box_length[1])
                        if periodic[2]:
                            dz -= box_length[2] * np.rint(dz / box_length[2])
                        reach = own_reach + sorted_radii[slot]
                        distance_squared = dx * dx + dy * dy + dz * dz
                        if distance_squared < reach * reach:
                            if fill:
                                written, back = _place_pair(
                                    a, sorted_particles[slot], distance_squared,
                                    own_radius + sorted_radii[slot], start, written, back,
                                    pair_i, pair_j, build_gap)
                            else:
                                written += 1
        if fill:
            touching_end[a] = start + written
        else:
            counts[a] = written


# the half width of the interval of cells a particle's reach is looked for in, relative to
# the reach itself: 1e-6 more, far above the rounding of coordinate +- half width (so a pair
# within reach is never in a cell left out, for coordinates up to 1e9 reaches from the grid's
# corner) and far below a cell, so the cells left out are the same
REACH_MARGIN = 1.0 + 1e-6

# pairs of one owner the one-pass search holds before placing them (grown when exceeded)
FOUND_SCRATCH = 64

# the estimated share of the half-stencil candidates that are pairs above which the search
# keeps candidates without a branch (between the 0.03 of fragments on one grid, where the
# branch is faster, and the 0.155 of one size, where it is slower; see _find_pairs_half)
BRANCH_FREE_HIT_RATE = 0.08
# the volume of a half sphere of radius c over that of 13.5 cubes of side c (the own cell
# counts half): the share of the candidates of the half stencil within a reach of one cell c
HALF_STENCIL_HIT_RATE = (2.0 * math.pi / 3.0) / 13.5


def search_hit_rate(radii, skin, grid) -> float:
    """Estimated share of the half-stencil candidates that are pairs: for particle a in cells
    of side c_a (its grid level), about HALF_STENCIL_HIT_RATE ((2 R_a + skin) / c_a)^3 (the
    reach of a pair of a's size over the cell), averaged over the particles. 0.155 for spheres
    of one size in cells of their reach, whatever the packing density."""
    if radii.shape[0] == 0:
        return 0.0
    level_of, level_size = grid[0], grid[2]
    cell = level_size.max(axis=1)
    ratio = 2.0 * radii + skin
    ratio /= cell[0] if cell.shape[0] == 1 else cell[level_of]
    # sum of cubes by einsum (no temporary per power, and no BLAS, whose threads would spin)
    return HALF_STENCIL_HIT_RATE * float(np.einsum("i,i,i->", ratio, ratio, ratio)) / ratio.size


@njit(parallel=True, cache=True, error_model="numpy")
def _find_pairs_half(positions, radii, skin, periodic, box_length, level_of, level_lower,
                     level_size, level_cells, level_offset, level_largest, cell_of, slot_of,
                     cell_start,
                     sorted_particles, sorted_positions, sorted_radii, chunk_start,
                     chunk_list, capacity_start, pair_i, pair_j, build_gap, counts,
                     touching_counts,
                     found_partner, found_distance_squared, found_contact_distance, used,
                     branch_free):
    """Half stencil on a hierarchy of grids (needs >= 3 cells on every periodic axis of every
    level). Particle a, at level l (the finest grid whose cells are at least 2 R_a + skin),
    checks the particles after it in its own cell and all particles of the 13 neighbour cells
    of its level whose offset (dx, dy, dz) is lexicographically positive, then in every coarser
    level the cells around it that its reach R_a + R_max + skin overlaps (R_max: the largest
    radius there, ``level_largest``): every pair is found once, by its owner a (the smaller
    particle of a pair across levels). On its own level too, a particle smaller than that
    level's largest visits only the cells its reach R_a + R_max + skin overlaps (fragments in
    cells of the largest reach: 53.5 instead of 92.9 candidates each in the breakage-heavy
    state).

    One pass: the owners are cut into chunks (``chunk_start``), and task t searches chunk
    ``chunk_list[t]`` (all chunks, or the ones to search again). It writes the blocks of the
    chunk's owners one after the other into its own stretch of the pair arrays (rows
    capacity_start[t] to capacity_start[t + 1]), each block ordered by :func:`_place_pair`.
    ``counts`` and ``touching_counts`` get each owner's pairs and touching pairs, ``used[t]``
    the rows the chunk wrote, or -1 when its pairs did not fit and -2 when an owner had more
    pairs than a row of the ``found_*`` scratch (tasks x S: the pairs of one owner in the
    order found, before they are placed); the caller then searches that chunk again with
    more room. Counting first in a pass of its own, as
    :func:`_find_pairs` does, costs a second search of the stencil.

    ``branch_free``: keep a candidate by counting it instead of branching on the distance test
    (:func:`search_hit_rate`). The lists are the same either way. Where about 1 candidate in 6
    is a pair (spheres of one size) the test is hard to predict, and the branch makes the
    search slower; where 1 in 50 is (fragments of many sizes on one grid) the branch is
    predicted and the writes of every candidate cost more (docs/performance.md)."""
    image_inverse, any_periodic = minimum_image_factors(box_length, periodic)
    levels = level_cells.shape[0]
    for task in prange(chunk_list.shape[0]):
        chunk = chunk_list[task]
        cursor = capacity_start[task]
        limit = capacity_start[task + 1]
        scratch = found_partner.shape[1]
        status = 0
        for a in range(chunk_start[chunk], chunk_start[chunk + 1]):
            level = level_of[a]
            cells_x = level_cells[level, 0]
            cells_y = level_cells[level, 1]
            cells_z = level_cells[level, 2]
            flat = cell_of[a] - level_offset[level]
            cz = flat % cells_z
            cy = (flat // cells_z) % cells_y
            cx = flat // (cells_y * cells_z)
            found = 0
            own_x = positions[a, 0]
            own_y = positions[a, 1]
            own_z = positions[a, 2]
            own_radius = radii[a]
            own_reach = own_radius + skin
            low_x = low_y = low_z = -1
            high_x = high_y = high_z = 1
            coarse_runs = False
            if own_radius < level_largest[level]:
                # a's pairs on its own level reach at most R_a + R_max + skin (R_max: the
                # largest radius there), less than a cell for fines in cells of the largest
                # reach: only the cells that this interval overlaps along each axis can hold
                # a partner (the others' candidates would all fail the distance test, so the
                # list is the same, in the same order)
                low_x, high_x, low_y, high_y, low_z, high_z = _reach_box(
                    own_x, own_y, own_z, (own_reach + level_largest[level]) * REACH_MARGIN,
                    level_lower, level_size, level)
            # The cells of a's own level first: the offsets 13..26 of the 27 ((0,0,0) and the
            # later half), in that order. The cells of one (x, y) row are consecutive along z,
            # so these are five runs of slots: (0,0,0) from after a and (0,0,1); then the rows
            # (0,1), (1,-1), (1,0) and (1,1) from z-1 to z+1 (the same candidates in the same
            # order as the 14 cells one by one, with 5 instead of 14 cell look-ups). Not where
            # such a run would wrap around a periodic z axis (a in its first or last z cell):
            # there the 14 cells one by one. Then, on each coarser level, the cells that a's
            # reach overlaps, each row (ox, oy) as one run along z where it does not wrap (27
            # visits per level, of which only the first in range of each row looks cells up).
            z_runs = not periodic[2] or (cz > 0 and cz < cells_z - 1)
            same_level_visits = 5 if z_runs else 14
            for visit in range(same_level_visits + 27 * (levels - 1 - level_of[a])):
                if visit < same_level_visits and z_runs:
                    # a's own grid as runs: (0,0) from after a, then (0,1), (1,-1), (1,0), (1,1)
                    run = True
                    ox = 0 if visit < 2 else 1
                    oy = 0 if visit == 0 else (1 if visit == 1 else visit - 3)
                    if ox > high_x or oy < low_y or oy > high_y:
                        continue
                else:
                    if visit < same_level_visits:
                        offset = 13 + visit
                    else:
                        offset = (visit - same_level_visits) % 27
                        if offset == 0:   # the next coarser level: a's cell there
                            level += 1
                            cells_x = level_cells[level, 0]
                            cells_y = level_cells[level, 1]
                            cells_z = level_cells[level, 2]
                            cx, cy, cz = _level_cell(own_x, own_y, own_z, level_lower,
                                                     level_size, level_cells, level, periodic)
                            # the offsets (-1, 0 or 1 per axis) of the cells that a's reach
                            # there overlaps
                            low_x, high_x, low_y, high_y, low_z, high_z = _reach_box(
                                own_x, own_y, own_z,
                                (own_reach + level_largest[level]) * REACH_MARGIN,
                                level_lower, level_size, level)
                            # each row (ox, oy) of these cells as one run of consecutive
                            # cells along z, unless it would wrap around a periodic z axis
                            coarse_runs = not periodic[2] or (cz + low_z >= 0
                                                              and cz + high_z < cells_z)
                    ox = offset // 9 - 1
                    oy = (offset // 3) % 3 - 1
                    oz = offset % 3 - 1
                    if (ox < low_x or ox > high_x or oy < low_y or oy > high_y
                            or oz < low_z or oz > high_z):
                        continue
                    # a coarser level's row as one run: at its lowest cell, the others skipped
                    run = visit >= same_level_visits and coarse_runs
                    if run and oz != low_z:
                        continue
                nx = cx + ox
                ny = cy + oy
                if periodic[0]:
                    nx = _wrap(nx, cells_x)
                elif nx < 0 or nx >= cells_x:
                    continue
                if periodic[1]:
                    ny = _wrap(ny, cells_y)
                elif ny < 0 or ny >= cells_y:
                    continue
                row = level_offset[level] + (nx * cells_y + ny) * cells_z
                if run:
                    first = cell_start[row + max(cz + low_z, 0)]
                    last = cell_start[row + min(cz + high_z, cells_z - 1) + 1]
                else:
                    nz = cz + oz
                    if periodic[2]:
                        nz = _wrap(nz, cells_z)
                    elif nz < 0 or nz >= cells_z:
                        continue
                    first = cell_start[row + nz]
                    last = cell_start[row + nz + 1]
                if visit == 0:
                    first = slot_of[a] + 1   # own cell: only the particles after a
                for cell_slot in range(first, last):
                    slot = np.uint64(cell_slot)   # unsigned: no negative-index wraparound
                    dx = own_x - sorted_positions[slot, 0]
                    dy = own_y - sorted_positions[slot, 1]
                    dz = own_z - sorted_positions[slot, 2]
                    if any_periodic:
                        dx -= box_length[0] * np.rint(dx * image_inverse[0])
                        dy -= box_length[1] * np.rint(dy * image_inverse[1])
                        dz -= box_length[2] * np.rint(dz * image_inverse[2])
                    reach = own_reach + sorted_radii[slot]
                    distance_squared = dx * dx + dy * dy + dz * dz
                    within = distance_squared < reach * reach
                    # branch-free: every candidate is written at the next free place and kept
                    # by counting it when it is within reach (see branch_free above)
                    if branch_free or within:
                        if found < scratch:
                            found_partner[task, found] = sorted_particles[slot]
                            found_distance_squared[task, found] = distance_squared
                            found_contact_distance[task, found] = (own_radius
                                                                   + sorted_radii[slot])
                        found += 1 if within else 0
            if found > scratch:
                status = -2
                break
            if cursor + found > limit:
                status = -1
                break
            written = 0
            back = cursor + found
            for t in range(found):
                written, back = _place_pair(a, found_partner[task, t],
                                            found_distance_squared[task, t],
                                            found_contact_distance[task, t], cursor, written,
                                            back, pair_i, pair_j, build_gap)
            counts[a] = found
            touching_counts[a] = written
            cursor += found
        used[task] = cursor - capacity_start[task] if status == 0 else status


@njit(cache=True, error_model="numpy")
def _partner_lists(count, pair_j):
    """CSR of the pairs in which each particle is the partner j, in ascending pair order."""
    pairs = pair_j.shape[0]
    offsets = np.zeros(count + 1, np.int64)
    for k in range(pairs):
        offsets[pair_j[k] + 1] += 1
    for a in range(count):
        offsets[a + 1] += offsets[a]
    fill = offsets[:-1].copy()
    index = np.empty(pairs, np.int64)
    for k in range(pairs):
        index[fill[pair_j[k]]] = k
        fill[pair_j[k]] += 1
    return offsets, index


@njit(cache=True, error_model="numpy")
def _partner_split(count, chunks, owned_start, pair_i, partner_offsets, partner_pairs):
    """Split of the owners into ``chunks`` runs of consecutive rows with about equal pair
    counts (chunk_start, chunks + 1 rows), and which partners are shared between chunks.

    A particle j is shared when the pairs of which it is the partner have owners in more than
    one chunk: two threads would then add to its partner sum. Its partner shares get rows of
    their own instead, one block per shared particle in ascending pair order (shared_start,
    count + 1 rows; empty blocks for the others): the share of the pair in slot s of j's
    partner list (partner_pairs[partner_offsets[j] + s]) has row shared_start[j] + s. The
    particles are sorted in space and pairs are local, so only the particles at the borders
    of the chunks are shared.

    ``partner_early[j]``: every pair of which j is the partner has its owner in j's chunk and
    before j, so the thread has j's partner sum complete when it comes to j as an owner and
    adds it there. The kernel's last pass visits only the others that are partners of a pair,
    ``late_partners`` (ascending rows). The owner of a pair is the particle that finds it in
    the half stencil, mostly the one in the lower cell, i.e. the lower row after the spatial
    sort: 99 % of the partners are early in a settled bed.
    """
    pairs = owned_start[count]
    chunk_start = np.empty(chunks + 1, np.int64)
    chunk_start[0] = 0
    for chunk in range(1, chunks):
        # the first owner whose block starts at or after the chunk's share of the pairs
        chunk_start[chunk] = max(chunk_start[chunk - 1],
                                 np.searchsorted(owned_start[:count + 1],
                                                 (pairs * chunk) // chunks))
    chunk_start[chunks] = count
    # each row's chunk: a load instead of a binary search of chunk_start per particle
    chunk_of = np.empty(count, np.int64)
    for chunk in range(chunks):
        chunk_of[chunk_start[chunk]:chunk_start[chunk + 1]] = chunk
    shared_start = np.zeros(count + 1, np.int64)
    partner_early = np.zeros(count, np.bool_)
    late = 0
    for j in range(count):
        first = partner_offsets[j]
        last = partner_offsets[j + 1]
        shared = False
        if last > first:
            # partner pairs are in ascending order, so are their owners and the owners' chunks
            low_owner = pair_i[partner_pairs[first]]
            high_owner = pair_i[partner_pairs[last - 1]]
            boundary = chunk_of[low_owner] + 1   # (searchsorted of chunk_start, side right)
            shared = boundary < chunks and high_owner >= chunk_start[boundary]
            # boundary - 1: the owners' chunk (all of them when not shared)
            partner_early[j] = not shared and high_owner < j < chunk_start[boundary]
            if not partner_early[j]:
                late += 1
        shared_start[j + 1] = shared_start[j] + (last - first if shared else 0)
    late_partners = np.empty(late, np.int64)
    late = 0
    for j in range(count):
        if partner_offsets[j + 1] > partner_offsets[j] and not partner_early[j]:
            late_partners[late] = j
            late += 1
    return chunk_start, shared_start, partner_early, late_partners


@njit(cache=True, error_model="numpy")
def drop_pairs_within_groups(owned_start, pair_i, pair_j, build_gap, touching_end, groups):
    """The pair list without the pairs of two particles of one group (``groups[a] >= 0``
    equal): the rows kept in their order, so each owner's block keeps its touching pairs
    first. Returns (owned_start, pair_i, pair_j, build_gap, touching_end) anew."""
    count = owned_start.shape[0] - 1
    keep = np.empty(pair_i.shape[0], np.bool_)
    kept = 0
    for k in range(pair_i.shape[0]):
        group = groups[pair_i[k]]
        keep[k] = group < 0 or group != groups[pair_j[k]]
        kept += keep[k]
    starts = np.zeros(count + 1, np.int64)
    ends = np.empty(count, np.int64)
    new_i = np.empty(kept, np.int64)
    new_j = np.empty(kept, np.int64)
    gaps = np.empty(kept)
    row = 0
    for a in range(count):
        starts[a] = row
        for k in range(owned_start[a], owned_start[a + 1]):
            if k == touching_end[a]:
                ends[a] = row
            if keep[k]:
                new_i[row] = pair_i[k]
                new_j[row] = pair_j[k]
                gaps[row] = build_gap[k]
                row += 1
        if touching_end[a] >= owned_start[a + 1]:
            ends[a] = row
    starts[count] = row
    return starts, new_i, new_j, gaps, ends


@njit(cache=True, error_model="numpy")
def pair_keys(pair_i, pair_j, ids):
    keys = np.empty(pair_i.shape[0], np.int64)
    for k in range(pair_i.shape[0]):
        keys[k] = (ids[pair_i[k]] << 32) | ids[pair_j[k]]
    return keys


def _unoriented(keys):
    """(id_low << 32 | id_high, whether the key is (high, low)) of oriented pair keys
    (id_owner << 32 | id_partner, :func:`pair_keys`)."""
    owner = keys >> 32
    partner = keys & 0xFFFFFFFF
    flipped = owner > partner
    return np.where(flipped, (partner << 32) | owner, keys), flipped


def transfer_rows(old_keys, new_keys):
    """For each new key the row of the same pair among the old ones (-1: new pair), and whether
    the pair's orientation changed (then the tangential spring changes sign).

    NumPy, not numba: a sort and a binary search of whole arrays, which NumPy does as fast,
    while numba would compile its merge sort on the first run after install, seconds of every
    start-up (docs/performance.md). This path runs only
    when particles changed rows where no table from id to row maps them
    (:meth:`NeighborList._old_rows`: ids too sparse for a table, and the first build after
    loading a checkpoint written without the ids of the last build)."""
    old_plain, old_flipped = _unoriented(np.asarray(old_keys, dtype=np.int64))
    new_plain, new_flipped = _unoriented(np.asarray(new_keys, dtype=np.int64))
    source = np.full(new_plain.shape[0], -1, np.int64)
    flip = np.zeros(new_plain.shape[0], np.bool_)
    if old_plain.shape[0] == 0:
        return source, flip
    # NumPy's default sort (its vectorised quicksort on x86-64: 175,000 keys 3.8 ms against
    # 19.9 ms stable, on the EPYC host); equal keys (a pair's row from two ranks at a build on
    # several MPI ranks) then put back in their order of rows, as a stable sort leaves them:
    # the first row of a pair is the one taken
    order = np.argsort(old_plain)
    sorted_keys = old_plain[order]
    equal = np.flatnonzero(sorted_keys[1:] == sorted_keys[:-1])
    if equal.shape[0]:
        tied = np.union1d(equal, equal + 1)
        order[tied] = order[tied][np.lexsort((order[tied], sorted_keys[tied]))]
    # the new keys searched in ascending order: each search starts where the last one ended,
    # in cache (3.4 million keys: 1.1 s with this sort against 2.2 s without; a pair is once
    # in the new list, and the order of equal keys would not change what is found)
    new_order = np.argsort(new_plain)
    position = np.empty(new_plain.shape[0], np.int64)
    position[new_order] = np.minimum(np.searchsorted(sorted_keys, new_plain[new_order]),
                                     old_plain.shape[0] - 1)
    found = sorted_keys[position] == new_plain
    source[found] = order[position[found]]
    flip[found] = new_flipped[found] != old_flipped[source[found]]
    return source, flip


@njit(parallel=True, cache=True, error_model="numpy")
def transfer_rows_mapped(old_owned_start, old_pair_j, new_pair_i, new_pair_j, old_row):
    """:func:`transfer_rows` when the row of each particle at the last build is known
    (``old_row[row]``; -1 for a particle new since then): a pair (a, b) of old particles was
    owned by a or by b, so only those two short blocks of the last list are searched (no sort
    of the pair keys); a pair with a new particle is new. Found in b's block, the pair's
    orientation changed."""
    pairs = new_pair_i.shape[0]
    source = np.full(pairs, -1, np.int64)
    flip = np.zeros(pairs, np.bool_)
    for k in prange(pairs):
        a = old_row[new_pair_i[k]]
        b = old_row[new_pair_j[k]]
        if a < 0 or b < 0:
            continue
        for row in range(old_owned_start[a], old_owned_start[a + 1]):
            if old_pair_j[row] == b:
                source[k] = row
                break
        if source[k] < 0:
            for row in range(old_owned_start[b], old_owned_start[b + 1]):
                if old_pair_j[row] == a:
                    source[k] = row
                    flip[k] = True
                    break
    return source, flip


def _compacted(values: np.ndarray, capacity_start: np.ndarray, used: np.ndarray) -> np.ndarray:
    """The stretches [capacity_start[t], capacity_start[t] + used[t]) of ``values`` (a buffer
    that nothing else refers to), moved together in their order to its start, and the buffer
    shrunk to them in place (its memory after them freed): the concatenation of the stretches
    without a second buffer."""
    end = 0
    for start, size in zip(capacity_start[:-1].tolist(), used.tolist()):
        if start != end:
            values[end:end + size] = values[start:start + size]   # (overlap: numpy copies)
        end += size
    values.resize(end, refcheck=False)
    return values


@njit(cache=True, inline="always", error_model="numpy")
def displacement_and_growth(a, positions, reference_positions, radii, reference_radii):
    """|x - x_build| + max(R - R_build, 0) of particle a: the list stays valid while this is
    below skin / 2 for every particle."""
    dx = positions[a, 0] - reference_positions[a, 0]
    dy = positions[a, 1] - reference_positions[a, 1]
    dz = positions[a, 2] - reference_positions[a, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) + max(radii[a] - reference_radii[a], 0.0)


class NeighborList:
    """Half Verlet list of candidate pairs plus the per-particle pair lists used for gathering."""

    def __init__(self, skin: float, multilevel: bool | None = None):
        self.skin = float(skin)
        # grids per size class: None chooses at each build (when the one grid is crowded),
        # True and False force them on or off (the pairs found are the same)
        self.multilevel = multilevel
        empty = np.zeros(0, np.int64)
        self.pair_i = empty.copy()
        self.pair_j = empty.copy()
        # the pairs' keys where the ids at the build are not known (a state written without
        # them), else None: derived (see keys)
        self._keys = empty.copy()
        self.owned_start = np.zeros(1, np.int64)     # pairs owned by i: owned_start[i]..[i+1]
        # CSR of the pairs where i is the partner (see partner_offsets): made from pair_j when
        # first read after a build (None until then)
        self._partner_offsets = np.zeros(1, np.int64)
        self._partner_pairs = empty.copy()
        self.reference_positions = np.zeros((0, 3))
        self.reference_radii = np.zeros(0)
        self.reference_ids = None   # ids at the last build (None: no build yet, or unknown)
        # pairs of owner i touching at the build: owned_start[i]..touching_end[i]; build_gap:
        # gap of each pair at the build (not stored in checkpoints, see forget_build_gaps)
        self.forget_build_gaps()
        # the pair kernel's split into chunks, derived from partner_pairs when first needed
        self._split = None
        self._split_of = None
        self._split_chunks = 0
        self.builds = 0
        self.valid = False
        # room for the one-pass search of the next build (see _search_half): per particle,
        # per chunk when the chunks are the same, and per owner
        self._pairs_per_particle = 8.0
        self._chunk_room = None
        self._found_scratch = FOUND_SCRATCH

    @property
    def pair_count(self) -> int:
        return self.pair_i.shape[0]

    @property
    def keys(self) -> np.ndarray:
        """The key of each pair, id_owner << 32 | id_partner (:func:`pair_keys`) of the ids
        at the build: made from the pairs and ``reference_ids`` when asked for (the transfer
        of history by row at a build does not read them: an array per pair less), stored only
        where those ids are not known (a state written without them)."""
        if self._keys is not None:
            return self._keys
        if self.reference_ids is None or not self.pair_i.shape[0]:
            return np.zeros(0, np.int64)
        return pair_keys(self.pair_i, self.pair_j, self.reference_ids)

    @keys.setter
    def keys(self, values):
        self._keys = values

    @property
    def partner_offsets(self) -> np.ndarray:
        """CSR of the pairs in which each particle is the partner j: its pairs are
        partner_pairs[partner_offsets[j]:partner_offsets[j + 1]], in ascending pair order
        (:func:`_partner_lists`). Made from ``pair_j`` when first read after a build, so that
        the history transfer of the build (:meth:`fragdem.state.PairHistory.remap`) runs
        before they take their memory (docs/performance.md, "Memory")."""
        if self._partner_offsets is None:
            self._make_partner_lists()
        return self._partner_offsets

    @partner_offsets.setter
    def partner_offsets(self, values):
        self._partner_offsets = values

    @property
    def partner_pairs(self) -> np.ndarray:
        """The pairs of :attr:`partner_offsets`."""
        if self._partner_pairs is None:
            self._make_partner_lists()
        return self._partner_pairs

    @partner_pairs.setter
    def partner_pairs(self, values):
        self._partner_pairs = values

    def _make_partner_lists(self):
        self._partner_offsets, self._partner_pairs = _partner_lists(
            self.owned_start.shape[0] - 1, self.pair_j)

    def partner_split(self, chunks: int) -> tuple[np.ndarray, ...]:
        """How the pair kernel (:func:`fragdem.contact.kernels.pair_forces`) splits its work
        into ``chunks`` (one per thread): (chunk_start, shared_start, partner_early,
        late_partners) of :func:`_partner_split`, computed once per build and
        chunk count."""
        chunks = int(chunks)
        if self._split_of is not self.partner_pairs or self._split_chunks != chunks:
            self._split = _partner_split(self.owned_start.shape[0] - 1, chunks,
                                         self.owned_start, self.pair_i, self.partner_offsets,
                                         self.partner_pairs)
            self._split_of, self._split_chunks = self.partner_pairs, chunks
        return self._split

    def forget_build_gaps(self):
        """Treat every pair as touching at the build (after a restart): the pair kernel then
        skips none until the next build. Skipping changes no result, only the work."""
        self.touching_end = self.owned_start[1:].copy()
        self.build_gap = np.zeros(0)

    def pairs_of(self, row: int) -> np.ndarray:
        """Rows of every candidate pair of particle ``row`` (owned ones first)."""
        owned = np.arange(self.owned_start[row], self.owned_start[row + 1])
        partner = self.partner_pairs[self.partner_offsets[row]:self.partner_offsets[row + 1]]
        return np.concatenate([owned, partner])

    def _search_half(self, positions, radii, grid, periodic, box_length, cell_of, slot_of,
                     cell_start, sorted_particles, sorted_positions, sorted_radii):
        """The half-stencil search in one pass (:func:`_find_pairs_half`). Each chunk of owners
        gets room for 25 % more pairs than it had at the last build (when the chunks are the
        same rows as then; else ``_pairs_per_particle`` per owner, from the last build's mean),
        and an owner room for as many as the largest found so far. Only a chunk whose pairs
        did not fit is searched again, with twice the room (or four times the scratch); then
        the chunks' rows are copied into place, in chunk order. Returns (owned_start, pair_i,
        pair_j, build_gap, touching_end)."""
        count = positions.shape[0]
        chunks = max(1, min(count, 8 * numba.get_num_threads()))
        chunk_start = (np.arange(chunks + 1, dtype=np.int64) * count) // chunks
        # (written for every owner by the search of its chunk that fits)
        counts = np.empty(count, np.int64)
        touching_counts = np.empty(count, np.int64)
        if self._chunk_room is not None and self._chunk_room[0] == (count, chunks):
            room = self._chunk_room[1].copy()
        else:
            room = np.ceil(self._pairs_per_particle * np.diff(chunk_start)).astype(np.int64)
        room += 16
        scratch = self._found_scratch
        level_of, levels = grid[0], grid[3].shape[0]
        # the largest radius on each grid (a pass per grid, at most MAX_LEVELS: ufunc.at is
        # several times slower)
        if levels == 1:
            level_largest = np.array([radii.max(initial=0.0)])
        else:
            level_largest = np.array([radii[level_of == level].max(initial=0.0)
                                      for level in range(levels)])
        branch_free = bool(search_hit_rate(radii, self.skin, grid) >= BRANCH_FREE_HIT_RATE)
        pieces = [None] * chunks   # per chunk: (pair_i, pair_j, build_gap) of its rows
        todo = np.arange(chunks, dtype=np.int64)
        passes = 0
        while todo.size:
            passes += 1
            capacity_start = np.zeros(todo.size + 1, np.int64)
            np.cumsum(room[todo], out=capacity_start[1:])
            rows = int(capacity_start[-1])
            buffers = np.empty(rows, np.int64), np.empty(rows, np.int64), np.empty(rows)
            used = np.zeros(todo.size, np.int64)
            _find_pairs_half(positions, radii, self.skin, periodic, box_length, *grid,
                             level_largest, cell_of,
                             slot_of, cell_start, sorted_particles, sorted_positions,
                             sorted_radii, chunk_start, todo, capacity_start, *buffers, counts,
                             touching_counts, np.empty((todo.size, scratch), np.int64),
                             np.empty((todo.size, scratch)), np.empty((todo.size, scratch)),
                             used, branch_free)
            for task in np.flatnonzero(used >= 0):
                # (slices: copied as blocks, where an index array of the rows was gathered)
                stretch = slice(capacity_start[task], capacity_start[task] + used[task])
                pieces[todo[task]] = tuple(values[stretch] for values in buffers)
            room[todo[used == -1]] *= 2
            if np.any(used == -2):
                scratch *= 4
            todo = todo[used < 0]
        starts = np.zeros(count + 1, np.int64)
        np.cumsum(counts, out=starts[1:])
        # the chunks' rows, in chunk order: the blocks of all owners in ascending order
        if passes == 1:
            # every chunk fitted at once: its rows are in the buffers in chunk order, moved
            # together in place and the room after them given back (the same rows as the
            # concatenation, without a second copy of the list at the peak of the build)
            pieces = None
            pair_i, pair_j, build_gap = (_compacted(values, capacity_start, used)
                                         for values in buffers)
            del buffers
        else:
            pair_i, pair_j, build_gap = (np.concatenate([piece[column] for piece in pieces])
                                         for column in range(3))
        self._pairs_per_particle = 1.25 * starts[-1] / max(count, 1) + 1.0
        chunk_pairs = starts[chunk_start[1:]] - starts[chunk_start[:-1]]
        self._chunk_room = ((count, chunks), np.ceil(1.25 * chunk_pairs).astype(np.int64))
        self._found_scratch = scratch
        return starts, pair_i, pair_j, build_gap, starts[:count] + touching_counts

    def build(self, positions, radii, ids, domain_lower, domain_upper, periodic, extent=None,
              groups=None):
        """Rebuild from scratch; returns, for each new pair, its row in the previous list (-1:
        new pair) and whether its orientation changed (:func:`transfer_rows`).

        ``extent``: None (these particles are all there are), or, on one MPI rank of several,
        the reductions over all ranks (:class:`fragdem.parallel.domain.GlobalExtent`) from
        which the grids are those of the whole system (corner, cell size, cell counts, size
        classes, crowding), so that the pairs of the rank's own particles, their owners and
        their order are those of a serial build.

        ``groups`` (one int per particle, -1: none): pairs of two particles of one group (the
        spheres of one rigid clump, fragdem.clumps) are left out."""
        count = positions.shape[0]
        periodic = np.asarray(periodic, dtype=np.bool_)
        box_length = np.asarray(domain_upper, float) - np.asarray(domain_lower, float)
        if count and ids.max() > MAX_ID:
            raise ValidationError(f"particle id = {int(ids.max())} is out of range: ids must be "
                                  f"<= {MAX_ID}")
        self._release_old_derived()
        # how the history finds its old rows (the ids at the last build against these): by
        # each particle's old row, which reads the old owned_start and pair_j, or by the old
        # keys. What the transfer does not read is let go before the search, whose buffers
        # then take its memory instead of adding to the peak of the build
        old_row = self._old_rows(ids)
        old_keys = None
        if old_row is None:
            old_keys = self.keys
            self.pair_j = None
        self.pair_i = None
        grid = self._grids(positions, radii, periodic, box_length, domain_lower,
                           MAX_LEVELS if self.multilevel else 1, extent)
        binned = _bin_particles(positions, *grid, periodic)
        crowded = False
        if self.multilevel is None:
            if extent is None:
                crowded = bool(count) and _crowding(binned[1], count) > CROWDED
            else:
                crowded = extent.crowding(binned[0], grid[4][-1]) > CROWDED
        if crowded:
            grid = self._grids(positions, radii, periodic, box_length, domain_lower, MAX_LEVELS,
                               extent)
            if grid[3].shape[0] > 1:
                binned = _bin_particles(positions, *grid, periodic)
        # half stencil unless a periodic axis has fewer than 3 cells (a neighbour cell would
        # then be reached through two offsets); the full stencil works on one grid
        half = not np.any(periodic & (grid[3] < 3))
        if not half and grid[3].shape[0] > 1:
            # a grid of few cells on a periodic axis: one grid, which may have enough
            grid = self._grids(positions, radii, periodic, box_length, domain_lower, 1, extent)
            binned = _bin_particles(positions, *grid, periodic)
            half = not np.any(periodic & (grid[3] < 3))
        cell_of, cell_start, sorted_particles, slot_of = binned
        sorted_positions = positions[sorted_particles]
        sorted_radii = radii[sorted_particles]
        if half:
            starts, pair_i, pair_j, build_gap, touching_end = self._search_half(
                positions, radii, grid, periodic, box_length, cell_of, slot_of, cell_start,
                sorted_particles, sorted_positions, sorted_radii)
        else:
            # full stencil, two passes: count, then fill
            counts = np.zeros(count + 1, np.int64)
            dummy = np.zeros(0, np.int64)

            lower, cell_size, cells = grid[1][0], grid[2][0], grid[3][0]   # one grid

            def find(starts, pair_i, pair_j, build_gap, touching_end, fill):
                _find_pairs(positions, radii, ids, self.skin, lower, cell_size, cells,
                            periodic, box_length, cell_of, cell_start, sorted_particles,
                            sorted_positions, sorted_radii, ids[sorted_particles], starts,
                            pair_i, pair_j, build_gap, touching_end, fill)

            find(counts, dummy, dummy, np.zeros(0), dummy, False)
            starts = np.zeros(count + 1, np.int64)
            np.cumsum(counts[:count], out=starts[1:])
            total = int(starts[-1])
            pair_i = np.empty(total, np.int64)
            pair_j = np.empty(total, np.int64)
            build_gap = np.empty(total)
            touching_end = np.empty(count, np.int64)
            find(starts, pair_i, pair_j, build_gap, touching_end, True)
        if groups is not None:
            starts, pair_i, pair_j, build_gap, touching_end = drop_pairs_within_groups(
                starts, pair_i, pair_j, build_gap, touching_end, groups)
        if old_row is not None:
            # each particle's row at the last build is known: search the two owner blocks of
            # each pair there
            source, flip = transfer_rows_mapped(self.owned_start, self.pair_j, pair_i, pair_j,
                                                old_row)
        else:
            source, flip = transfer_rows(old_keys, pair_keys(pair_i, pair_j, ids))
            del old_keys
        # (the keys follow from the pairs and the ids at the build: see keys)
        self.pair_i, self.pair_j, self._keys = pair_i, pair_j, None
        self.owned_start = starts
        self.touching_end, self.build_gap = touching_end, build_gap
        # the partner lists when first read (after the history transfer: partner_offsets)
        self._partner_offsets = self._partner_pairs = None
        self.reference_positions = positions.copy()
        self.reference_radii = radii.copy()
        self.reference_ids = ids.copy()
        self.builds += 1
        self.valid = True
        return source, flip

    def _release_old_derived(self):
        """At the start of a build: drop what the new list makes again and the history
        transfer does not read (the partner lists, the kernel's split, the gaps at the build,
        the reference positions and radii), so that their memory is free for the search
        instead of adding to the peak of the build (the transfer reads owned_start, pair_j,
        keys and reference_ids; the old owners, pair_i, go once the transfer's way is known:
        :meth:`build`)."""
        self.valid = False
        empty = np.zeros(0, np.int64)
        self.partner_offsets, self.partner_pairs = empty, empty
        self._split, self._split_of, self._split_chunks = None, None, 0
        self.touching_end, self.build_gap = empty, np.zeros(0)
        self.reference_positions = np.zeros((0, 3))
        self.reference_radii = np.zeros(0)

    def _grids(self, positions, radii, periodic, box_length, domain_lower, max_levels,
               extent=None):
        """The hierarchy of cell grids of a build: (level_of, level_lower, level_size,
        level_cells, level_offset). The coarsest grid has cells of at least the largest reach
        2 R_max + skin, each finer one cells of half the size, down to the reach of the
        smallest particle (at most ``max_levels`` grids); each particle goes to the finest
        grid whose cells are at least its own reach 2 R + skin; grids that no particle goes to
        are left out. A pair is then within one cell of the grid of its larger particle
        (multi-level grids for polydisperse particles: Ogarko & Luding, Comput. Phys.
        Commun. 183, 931-936, 2012). ``extent``: see :meth:`build` (the largest and smallest
        radius, the bounding box and the particles per grid of all ranks)."""
        count = positions.shape[0]
        skin = self.skin
        if extent is None:
            total = count
            largest = radii.max() if count else 0.0
            least = radii.min() if count else 0.0
            # the particles' bounding box, for the axes that are not periodic (column by
            # column: a reduction over axis 0 of the (N, 3) array is several times slower)
            low_corner = np.array([positions[:, axis].min() if count else 0.0
                                   for axis in range(3)])
            high_corner = np.array([positions[:, axis].max() if count else 0.0
                                    for axis in range(3)])
        else:
            total, largest, least, low_corner, high_corner = extent.bounds(positions, radii)
        reach = (2.0 * largest + skin) if total else skin
        smallest = (2.0 * least + skin) if total else skin
        levels = 1 + min(max_levels - 1, int(math.floor(math.log2(reach / smallest))))
        level_reach = reach * 0.5 ** np.arange(levels - 1, -1, -1)
        # the finest level whose cells hold the particle's reach (checked, not trusted to
        # the logarithm's rounding)
        if levels == 1:
            level_of = np.zeros(count, np.int64)
            members = np.array([total])
        else:
            level_of = np.searchsorted(level_reach, 2.0 * radii + skin, side="left").astype(
                np.int64)
            np.minimum(level_of, levels - 1, out=level_of)
            members = np.bincount(level_of, minlength=levels) if extent is None \
                else extent.members(level_of, levels)
            if not members.all():
                # only the grids that hold particles: an empty one adds no candidate, but
                # every particle of a finer grid would visit its cells (sizes 10 apart: two
                # empty grids between the fines and the coarse spheres)
                kept = np.flatnonzero(members)
                level_of = np.searchsorted(kept, level_of).astype(np.int64)
                level_reach, members = level_reach[kept], members[kept]
                levels = kept.size
        level_lower = np.empty((levels, 3))
        level_size = np.empty((levels, 3))
        level_cells = np.ones((levels, 3), np.int64)
        for level in range(levels):   # once per grid, at most MAX_LEVELS
            lower, size, cells = level_lower[level], level_size[level], level_cells[level]
            for axis in range(3):
                if periodic[axis]:
                    lower[axis] = domain_lower[axis]
                    cells[axis] = max(1, int(box_length[axis] // level_reach[level]))
                    size[axis] = box_length[axis] / cells[axis]
                else:
                    lower[axis] = low_corner[axis]
                    span = high_corner[axis] - low_corner[axis]
                    if span < (MAX_CELLS_PER_AXIS - 1) * level_reach[level]:
                        cells[axis] = max(1, int(span // level_reach[level]) + 1)
                        size[axis] = level_reach[level]
                    else:
                        # particles kilometres apart (a diverged state, or a sparse system):
                        # larger cells, so that the cell counts cannot overflow; the loop below
                        # coarsens them further anyway
                        cells[axis] = MAX_CELLS_PER_AXIS
                        size[axis] = span / (MAX_CELLS_PER_AXIS - 1)
            # Never more cells than a few per particle (sparse systems, distant particles).
            while cells.prod() > 4 * members[level] + 1000:
                for axis in range(3):
                    if cells[axis] > 1:
                        cells[axis] = max(1, cells[axis] // 2)
                        if periodic[axis]:
                            size[axis] = box_length[axis] / cells[axis]
                        else:
                            size[axis] *= 2.0
        level_offset = np.zeros(levels + 1, np.int64)
        np.cumsum(level_cells.prod(axis=1), out=level_offset[1:])
        return level_of, level_lower, level_size, level_cells, level_offset

    def _kept_rows(self, ids) -> np.ndarray | None:
        """Whether each row holds the particle it held at the last build, when every particle
        of the last build that is still there kept its row (else None). That holds when the
        rows whose id changed, and the rows added, all hold ids above every id of the last
        build: then none of them is an old particle that moved (fragments taking their
        parent's row, fed particles appended)."""
        reference = self.reference_ids
        if reference is None or ids.shape[0] < reference.shape[0]:
            return None
        kept = np.zeros(ids.shape[0], np.bool_)
        np.equal(ids[:reference.shape[0]], reference, out=kept[:reference.shape[0]])
        if kept.all() or not reference.size or ids[~kept].min() > reference.max():
            return kept
        return None

    def rows_kept(self, ids) -> np.ndarray | None:
        """Whether each row holds the particle it held at the last build, where every
        particle of the last build that is still there kept its row (else None; see
        :meth:`_kept_rows`): the next build then finds their history by row."""
        return self._kept_rows(ids)

    def _old_rows(self, ids) -> np.ndarray | None:
        """For each row, the row that held the same particle at the last build (-1: a
        particle new since then); None when the last build's ids are unknown (a first build, a
        restart from a checkpoint written without them) or too sparse for a table indexed by
        id (the keys are then sorted).

        Rows kept in place (fragments taking their parent's row, particles appended) are the
        common case; a spatial sort or a removal moves particles, and a table from id to old
        row then maps them (much faster than sorting millions of pair keys after every
        spatial sort of a large bed: docs/performance.md)."""
        kept = self._kept_rows(ids)
        if kept is not None:
            return np.where(kept, np.arange(ids.shape[0]), -1)
        reference = self.reference_ids
        if reference is None or not reference.size or not ids.size:
            return None
        largest = int(max(ids.max(), reference.max()))
        if (min(int(ids.min()), int(reference.min())) < 0
                or largest > ID_TABLE_FACTOR * (ids.size + reference.size)):
            return None
        row_of_id = np.full(largest + 1, -1, np.int64)
        row_of_id[reference] = np.arange(reference.shape[0])
        return row_of_id[ids]

    def invalidate(self):
        self.valid = False

    def restricted_to(self, rows: np.ndarray) -> tuple["NeighborList", np.ndarray]:
        """The list of the pairs of which both particles are among ``rows`` (ascending), on
        the particles renumbered 0.. in that order, and the rows of those pairs here: each
        block and the pair order as here (as a build on those particles alone, with the grids
        of all of them, would give). Used to share a loaded list among MPI ranks. The gaps at
        the build are forgotten (nothing skipped until the next build: the same results)."""
        rows = np.asarray(rows, dtype=np.int64)
        count = self.owned_start.shape[0] - 1
        new_row = np.full(count, -1, np.int64)
        new_row[rows] = np.arange(rows.shape[0])
        kept = np.flatnonzero((new_row[self.pair_i] >= 0) & (new_row[self.pair_j] >= 0))
        part = NeighborList(self.skin, multilevel=self.multilevel)
        part.pair_i = new_row[self.pair_i[kept]]
        part.pair_j = new_row[self.pair_j[kept]]
        part.keys = self.keys[kept] if self.reference_ids is None else None
        part.owned_start = np.zeros(rows.shape[0] + 1, np.int64)
        np.cumsum(np.bincount(part.pair_i, minlength=rows.shape[0]), out=part.owned_start[1:])
        part.partner_offsets, part.partner_pairs = _partner_lists(rows.shape[0], part.pair_j)
        part.reference_positions = self.reference_positions[rows]
        part.reference_radii = self.reference_radii[rows]
        part.reference_ids = None if self.reference_ids is None else self.reference_ids[rows]
        part.builds = self.builds
        part.valid = self.valid
        part.forget_build_gaps()
        return part, kept

    # -- state ----------------------------------------------------------------------------------
    STATE_ARRAYS = ("pair_i", "pair_j", "keys", "owned_start", "partner_offsets",
                    "partner_pairs", "reference_positions", "reference_radii")
    # multilevel (grids per size class) in a state: automatic, forced on, forced off
    MULTILEVEL_NAMES = {None: "auto", True: "on", False: "off"}
    # (keys: a property, stored as "keys"; the attribute _keys holds them only where the ids
    # at the build are unknown)
    STATE_ATTRIBUTES = (frozenset(STATE_ARRAYS) - {"keys", "partner_offsets",
                                                   "partner_pairs"}) | {
        "skin", "builds", "valid", "multilevel", "reference_ids", "_keys", "_partner_offsets",
        "_partner_pairs"}
    # reference_ids (the ids at the last build; None where no build was made, and in states
    # written before they were stored) only selects the faster history transfer at the next
    # rebuild (None: the sort-based transfer, same result); the pair kernel's split into
    # chunks is derived from partner_pairs and the thread count; the gaps at the build only
    # let the pair kernel skip work (after a load it skips nothing until the next build: same
    # results); the search's room estimates only size its scratch (any room gives the same
    # list)
    # (partner_offsets and partner_pairs: properties, stored as themselves; the attributes
    # _partner_offsets and _partner_pairs hold them, None until first read after a build)
    NOT_IN_STATE = frozenset({"_split", "_split_of", "_split_chunks", "touching_end",
                              "build_gap", "_pairs_per_particle", "_chunk_room",
                              "_found_scratch"})

    def state_dict(self) -> dict:
        """``skin``, ``builds``, ``valid``, ``multilevel`` ("auto", "on" or "off") and the
        arrays of STATE_ARRAYS and ``reference_ids`` (None: unknown) themselves."""
        state = {"skin": float(self.skin), "builds": int(self.builds),
                 "valid": bool(self.valid), "multilevel": self.MULTILEVEL_NAMES[self.multilevel]}
        state.update((name, getattr(self, name)) for name in self.STATE_ARRAYS)
        state["reference_ids"] = self.reference_ids
        return state

    @classmethod
    def from_state_dict(cls, state) -> "NeighborList":
        """The list of a :meth:`state_dict`, its arrays checked for consistency (offsets,
        indices in range, keys of the reference ids). ``multilevel`` and ``reference_ids``
        may be absent (states written before they existed: "auto", unknown)."""
        from .state_dict import StateError, StateReader
        state = StateReader.of(state)
        settings = {name: value for value, name in cls.MULTILEVEL_NAMES.items()}
        multilevel = state.value("multilevel", "str", optional=True) or "auto"
        if multilevel not in settings:
            raise StateError(f"{state.name('multilevel')} = {multilevel!r} is not one of "
                             f"{sorted(settings)}")
        neighbors = cls(state.value("skin", "float"), multilevel=settings[multilevel])
        builds = state.value("builds", "int")
        valid = state.value("valid", "bool")
        arrays = {}
        for name in cls.STATE_ARRAYS:
            like = getattr(neighbors, name)
            arrays[name] = state.array(name, like.dtype, (None,) + like.shape[1:])
        pairs = arrays["pair_i"].shape[0]
        rows = arrays["owned_start"].shape[0] - 1

        def name(key):
            return state.name(key, "array")

        for key in ("pair_j", "keys", "partner_pairs"):
            if arrays[key].shape[0] != pairs:
                raise StateError(f"neighbour list {name(key)} has {arrays[key].shape[0]} "
                                 f"entries, {name('pair_i')} has {pairs}")
        if rows < 0 or arrays["partner_offsets"].shape[0] != rows + 1:
            raise StateError(f"neighbour list {name('owned_start')} and "
                             f"{name('partner_offsets')} differ in length")
        for key in ("owned_start", "partner_offsets"):
            offsets = arrays[key]
            if offsets[0] != 0 or offsets[-1] != pairs or np.any(np.diff(offsets) < 0):
                raise StateError(f"neighbour list {name(key)} is not a valid offset array for "
                                 f"{rows} particles and {pairs} pairs")
        for key, upper in (("pair_i", rows), ("pair_j", rows), ("partner_pairs", pairs)):
            values = arrays[key]
            if values.size and not (values.min() >= 0 and values.max() < upper):
                raise StateError(f"neighbour list {name(key)} has entries outside [0, {upper})")
        if arrays["reference_radii"].shape[0] != arrays["reference_positions"].shape[0]:
            raise StateError(f"neighbour list {name('reference_positions')} and "
                             f"{name('reference_radii')} differ in length")
        ids = state.array("reference_ids", np.int64, (rows,), optional=True)
        # the ids of the build that made the stored pairs: their keys must be these ids'
        if ids is not None and not np.array_equal(
                pair_keys(arrays["pair_i"], arrays["pair_j"], ids), arrays["keys"]):
            raise StateError(f"neighbour list {name('reference_ids')} are not the ids of the "
                             "stored pair keys")
        for key, values in arrays.items():
            setattr(neighbors, key, values)
        neighbors.reference_ids = ids
        if ids is not None:
            neighbors.keys = None   # (the stored keys are those of these ids: derived)
        neighbors.builds = builds
        neighbors.valid = valid
        neighbors.forget_build_gaps()
        return neighbors
