"""Sub-domains of a decomposed run: recursive coordinate bisection by particle count, the owner
of a position, and the ranks on which a particle is a ghost. Functions of positions and boxes
(NumPy, and a numba kernel for the table of ghosts), testable without MPI.

A decomposition is an array ``boxes`` of shape (P, 2, 3): rank r owns the points x with
``boxes[r, 0] <= x < boxes[r, 1]`` on every axis. The boxes tile all of space (the outer faces
are at -inf and +inf), so every position has exactly one owner, also a particle that has left
the region the cuts were made in.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


def bisection_boxes(positions: np.ndarray, ranks: int, grid=None) -> np.ndarray:
    """Recursive coordinate bisection (Berger & Bokhari, IEEE Trans. Comput. 36, 570-580,
    1987): the set of points is cut normal to its longest extent so that the two halves hold
    particles in the ratio of the ranks given to each (floor(P/2) : ceil(P/2)), and each half
    is cut again until one box per rank is left. Returns ``boxes`` (P, 2, 3), outer faces at
    +-inf. ``ranks`` >= 1; the cut of a set without points (or of one coordinate only) is at
    its middle, so that every rank gets a box.

    ``grid``: (lower corner, cell size) of the cells of the spatial sort, which orders the
    rows (the axis with the most cells slowest). Each cut is then normal to the axis of the
    set's longest extent in cells (ties: the first, as the sort takes them) and moved to the
    nearest face of the cells, where that leaves the counts within :data:`SNAP_TOLERANCE` of
    the set's points of the ratio: a rank's rows, in the sort's order, are then whole cells,
    and its ghosts and the particles it sends a few stretches of rows, which the builds
    copy as blocks (``ParticleArrays.remove`` and ``.reorder``). The boxes decide only where
    a particle's rows are kept, never a result."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    ranks = int(ranks)
    if ranks < 1:
        raise ValueError(f"ranks = {ranks} is out of range: must be >= 1")
    boxes = np.empty((ranks, 2, 3))
    whole = np.array([np.full(3, -np.inf), np.full(3, np.inf)])
    _bisect(positions, whole, 0, ranks, boxes, grid)
    return boxes


#: the largest change of a cut's counts, as a fraction of the points cut, that moving the cut to
#: a face of the sort's cells may make (bisection_boxes)
SNAP_TOLERANCE = 0.02


def _snapped(coordinates, split, cut, low, size):
    """The face of the cells (``low`` + k ``size``) nearest to ``cut``, if it leaves the count
    below it within SNAP_TOLERANCE of ``split`` (and points on both sides), else ``cut``."""
    face = low + np.rint((cut - low) / size) * size
    below = int(np.searchsorted(coordinates, face, side="left"))
    if 0 < below < coordinates.shape[0] and \
            abs(below - split) <= SNAP_TOLERANCE * coordinates.shape[0]:
        return face
    return cut


def _bisect(points, box, first, ranks, boxes, grid=None):
    """Cut ``box`` (with ``points`` inside) for the ``ranks`` ranks from ``first`` on."""
    if ranks == 1:
        boxes[first] = box
        return
    low_ranks = ranks // 2
    if points.shape[0]:
        extent = points.max(axis=0) - points.min(axis=0)
        if grid is None:
            axis = int(np.argmax(extent))
        else:
            axis = int(np.argmax(np.floor(extent / grid[1])))
        coordinates = np.sort(points[:, axis], kind="stable")
        # the first particle of the upper part: low_ranks / ranks of the points lie below
        split = (points.shape[0] * low_ranks) // ranks
        if split == 0:
            cut = np.nextafter(coordinates[0], -np.inf)
        else:
            # halfway between the last point below and the first above (equal coordinates
            # go to the upper part, so the counts differ from the ratio only where points
            # share the coordinate of the cut)
            cut = 0.5 * (coordinates[split - 1] + coordinates[min(split, coordinates.size - 1)])
            if grid is not None:
                cut = _snapped(coordinates, split, cut, grid[0][axis], grid[1])
    else:
        # no points: a cut inside the box along x (its middle, or 1 from its one finite face)
        axis = 0
        low, high = box[0, 0], box[1, 0]
        if np.isfinite(low) and np.isfinite(high):
            cut = 0.5 * (low + high)
        elif np.isfinite(low):
            cut = low + 1.0
        elif np.isfinite(high):
            cut = high - 1.0
        else:
            cut = 0.0
    lower, upper = box.copy(), box.copy()
    lower[1, axis] = cut
    upper[0, axis] = cut
    below = points[:, axis] < cut
    _bisect(points[below], lower, first, low_ranks, boxes, grid)
    _bisect(points[~below], upper, first + low_ranks, ranks - low_ranks, boxes, grid)


def regular_sample(points: np.ndarray, count: int) -> np.ndarray:
    """Every k-th row of ``points`` from the first, k = ceil(len / count): at most ``count``
    rows (all where there are fewer), spread as the rows are (in the spatial sort's order,
    over the space the points fill)."""
    every = max(1, -(-points.shape[0] // max(int(count), 1)))
    return points[::every]


def owner_of(positions: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The rank whose box holds each position (int64; every position has one: the boxes tile
    space). A position that is not finite has no box: -1."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    owner = np.full(positions.shape[0], -1, np.int64)
    for rank in range(boxes.shape[0]):
        inside = np.all((positions >= boxes[rank, 0]) & (positions < boxes[rank, 1]), axis=1)
        owner[inside] = rank
    return owner


def periodic_shifts(periodic, box_length) -> np.ndarray:
    """The shifts (-L, 0 or +L along each periodic axis, 0 along the others) of the periodic
    images of a position next to the box, (0, 0, 0) first."""
    choices = [(0.0, -length, length) if flag else (0.0,)
               for flag, length in zip(np.asarray(periodic, bool), np.asarray(box_length, float))]
    return np.array([(x, y, z) for x in choices[0] for y in choices[1] for z in choices[2]])


def ghost_ranks(positions: np.ndarray, owners: np.ndarray, boxes: np.ndarray,
                cutoff: float, periodic=(False, False, False),
                box_length=(1.0, 1.0, 1.0)) -> np.ndarray:
    """(N, P) booleans: particle n is a ghost on rank r when r does not own it and it, or
    one of its periodic images (``periodic`` axes of the domain lengths ``box_length``), lies
    closer than ``cutoff`` to r's box. With ``cutoff`` the largest pair reach of the
    neighbour list (2 R_max + skin), every partner of a rank's own particles is there (a
    ghost is sent once, at its own position: the contact kernels take the minimum image)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    ghosts = np.zeros((positions.shape[0], boxes.shape[0]), np.bool_)
    shifts = periodic_shifts(periodic, box_length)
    _mark_ghosts(positions, np.ascontiguousarray(owners, dtype=np.int64),
                 np.ascontiguousarray(boxes, dtype=np.float64), float(cutoff), shifts, ghosts)
    return ghosts


@njit(cache=True, error_model="numpy")
def _mark_ghosts(positions, owners, boxes, cutoff, shifts, ghosts):
    """ghosts[n, r] = True where rank r does not own particle n and an image of it (shifts)
    lies closer than ``cutoff`` to box r (the Euclidean distance to the box, 0 inside; a
    coordinate that is not finite is near no box). One pass over the particles, no
    temporary arrays (at a build on every rank)."""
    for n in range(positions.shape[0]):
        for rank in range(boxes.shape[0]):
            if owners[n] == rank:
                continue
            for image in range(shifts.shape[0]):
                gap_squared = 0.0
                for axis in range(3):
                    x = positions[n, axis] + shifts[image, axis]
                    if not math.isfinite(x):
                        gap_squared = math.inf
                        break
                    gap = max(boxes[rank, 0, axis] - x, x - boxes[rank, 1, axis], 0.0)
                    gap_squared += gap * gap
                if math.sqrt(gap_squared) < cutoff:
                    ghosts[n, rank] = True
                    break
