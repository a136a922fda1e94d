"""Whole-system diagnostics as single passes (numba): the finite-state check and the largest
overlap ratio of the instability guard (Simulation.check_stability), which run every
``check_every`` steps and on a million particles cost ~0.5 s per call as NumPy expressions
(temporary arrays of every field)."""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, error_model="numpy")
def first_non_finite(positions, velocities, angular_velocities, found):
    """Rows of the first particles (up to ``found.shape[0]``) with a non-finite position,
    velocity or angular velocity, written to ``found``; returns how many were found."""
    count = 0
    for a in range(positions.shape[0]):
        finite = True
        for axis in range(3):
            finite &= (math.isfinite(positions[a, axis]) and math.isfinite(velocities[a, axis])
                       and math.isfinite(angular_velocities[a, axis]))
        if not finite:
            found[count] = a
            count += 1
            if count == found.shape[0]:
                break
    return count


@njit(cache=True, error_model="numpy")
def _larger(best, ratio):
    # NaN wins, as in np.max
    if ratio > best or ratio != ratio:
        return ratio
    return best


@njit(cache=True, error_model="numpy")
def max_overlap_ratio(pair_i, pair_j, pair_overlap, wall_overlap, radii, target_radii,
                      settled_only):
    """Largest overlap / radius of the smaller sphere over all pair contacts, and overlap /
    radius over all wall contacts. With ``settled_only``, contacts of a particle whose radius
    differs from its target radius (a fragment still growing) are left out."""
    best = 0.0
    for k in range(pair_overlap.shape[0]):
        overlap = pair_overlap[k]
        if overlap == 0.0:
            continue
        i = pair_i[k]
        j = pair_j[k]
        if settled_only and (radii[i] != target_radii[i] or radii[j] != target_radii[j]):
            continue
        best = _larger(best, overlap / min(radii[i], radii[j]))
    for a in range(wall_overlap.shape[0]):
        if settled_only and radii[a] != target_radii[a]:
            continue
        for w in range(wall_overlap.shape[1]):
            overlap = wall_overlap[a, w]
            if overlap != 0.0:
                best = _larger(best, overlap / radii[a])
    return best


@njit(cache=True, error_model="numpy")
def deep_contacts(pair_i, pair_j, pair_overlap, wall_overlap, radii, target_radii, limit,
                  deepest):
    """The settled contacts (neither particle growing toward its target radius) whose overlap
    exceeds ``limit`` x the smaller radius (pairs) or x the radius (walls).

    Returns (count, smallest and largest radius of the smaller sphere of these contacts) and
    writes the deepest of them to ``deepest`` = (ratio, 0 for a pair or 1 for a wall, pair
    index or particle row, wall column); ratio 0 when there is none. The same contacts as
    :func:`max_overlap_ratio` with ``settled_only``, so the deepest is the one it measures."""
    count = 0
    smallest = math.inf
    largest = 0.0
    deepest[0] = 0.0
    deepest[1] = 0.0
    deepest[2] = -1.0
    deepest[3] = -1.0
    for k in range(pair_overlap.shape[0]):
        overlap = pair_overlap[k]
        if overlap == 0.0:
            continue
        i = pair_i[k]
        j = pair_j[k]
        if radii[i] != target_radii[i] or radii[j] != target_radii[j]:
            continue
        smaller = min(radii[i], radii[j])
        ratio = overlap / smaller
        if ratio > limit:
            count += 1
            smallest = min(smallest, smaller)
            largest = max(largest, smaller)
            if ratio > deepest[0]:
                deepest[0] = ratio
                deepest[1] = 0.0
                deepest[2] = k
                deepest[3] = -1.0
    for a in range(wall_overlap.shape[0]):
        if radii[a] != target_radii[a]:
            continue
        for w in range(wall_overlap.shape[1]):
            ratio = wall_overlap[a, w] / radii[a]
            if ratio > limit:
                count += 1
                smallest = min(smallest, radii[a])
                largest = max(largest, radii[a])
                if ratio > deepest[0]:
                    deepest[0] = ratio
                    deepest[1] = 1.0
                    deepest[2] = a
                    deepest[3] = w
    return count, smallest, largest
