"""Filling a region with rigid clumps that overlap nothing: random sequential addition (RSA)
of whole clumps, as :func:`fragdem.insertion.fill_region` does it for spheres.

Each clump in turn is tried at a centre of mass drawn uniformly in the region shrunk by the
template's bounding radius max_k(|b_k| + r_k) (so that every sphere of the clump lies inside
the region) with an orientation drawn uniformly over the rotations (four standard normal
numbers divided by their norm: Shoemake, "Uniform random rotations", Graphics Gems III,
1992). The try is kept when none of its spheres overlaps a sphere of a clump placed before
it, a pre-existing particle or a wall (planes on their particle side, cylinders, mesh
triangles); touching (distance = r_i + r_j) is allowed. The overlap tests are those of the
sphere fill (a uniform grid whose cells are at least the largest sphere diameter), on the
constituent spheres.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import validation
from ..errors import ValidationError
from ..insertion import (InsertionError, Region, WallObstacles, _cell_of, _check_existing_binning,
                         _check_region_in_front_of_planes, _existing_particles, _hash_grid,
                         _overlaps_any, _sample_point, _touches_walls, _bin_existing)
from .rotation import rotation_matrix
from .template import ClumpTemplate

__all__ = ["fill_region_with_clumps", "bounding_radius"]

#: fill_region_with_clumps refuses volume fractions (solid volume of the clumps / region
#: volume) at or above this (far beyond what random sequential addition reaches)
MAX_VOLUME_FRACTION = 0.6
#: most clumps one fill may place (memory guard)
MAX_CLUMPS = 5_000_000


def bounding_radius(template: ClumpTemplate) -> float:
    """The radius of the smallest sphere about the centre of mass that holds the clump:
    max_k(|b_k| + r_k) [m]."""
    return float(np.max(np.linalg.norm(template.centres, axis=1) + template.radii))


@njit(cache=True, error_model="numpy")
def _clump_sequential_addition(kind, parameters, body, radii, margin, count,
                               existing_positions, existing_radii, grid_origin, cell_size,
                               grid_dims, max_attempts, pooled_attempts, rng, positions,
                               orientations, sphere_positions, sphere_radii, plane_points,
                               plane_normals, plane_shapes, mesh_vertices, mesh_triangles):
    """Place ``count`` clumps of the body-frame spheres (``body``, ``radii``) in turn (see the
    module docstring), each with ``max_attempts`` tries, or, where ``pooled_attempts`` > 0,
    all of them sharing that many tries (a clump may use all that the ones before it left;
    as the sphere fill's pool), writing their centres of mass to ``positions``, their
    orientations to ``orientations`` and their spheres' centres to ``sphere_positions``
    (clump-major; ``sphere_radii`` their radii). Returns how many were placed (it stops at
    the first clump that runs out of tries)."""
    spheres = radii.shape[0]
    remaining = pooled_attempts
    existing_start, existing_members = _bin_existing(existing_positions, existing_radii,
                                                     grid_origin, cell_size, grid_dims)
    cell_head = np.full(grid_dims[0] * grid_dims[1] * grid_dims[2], -1, dtype=np.int64)
    next_in_cell = np.full(sphere_radii.shape[0], -1, dtype=np.int64)
    centre = np.empty(3, dtype=np.float64)
    candidate = np.empty((spheres, 3), dtype=np.float64)
    quaternion = np.empty(4, dtype=np.float64)
    for clump in range(count):
        placed = False
        limit = remaining if pooled_attempts > 0 else max_attempts
        used = 0
        for _attempt in range(limit):
            used += 1
            _sample_point(kind, parameters, margin, rng, centre)
            norm = 0.0
            while norm < 1e-12:   # (a draw at the origin is drawn again)
                for component in range(4):
                    quaternion[component] = rng.standard_normal()
                norm = math.sqrt(quaternion[0] ** 2 + quaternion[1] ** 2 + quaternion[2] ** 2
                                 + quaternion[3] ** 2)
            for component in range(4):
                quaternion[component] /= norm
            rotation = rotation_matrix(quaternion[0], quaternion[1], quaternion[2],
                                       quaternion[3])
            free = True
            for k in range(spheres):
                for axis in range(3):   # x_k = X + R b_k
                    candidate[k, axis] = centre[axis] + (rotation[3 * axis] * body[k, 0]
                                                         + rotation[3 * axis + 1] * body[k, 1]
                                                         + rotation[3 * axis + 2] * body[k, 2])
                if _overlaps_any(candidate[k], radii[k], sphere_positions, sphere_radii,
                                 cell_head, next_in_cell, existing_positions, existing_radii,
                                 existing_start, existing_members, grid_origin, cell_size,
                                 grid_dims) or \
                        _touches_walls(candidate[k], radii[k], plane_points, plane_normals,
                                       plane_shapes, mesh_vertices, mesh_triangles):
                    free = False
                    break
            if free:
                positions[clump, :] = centre
                orientations[clump, :] = quaternion
                for k in range(spheres):
                    row = clump * spheres + k
                    sphere_positions[row, :] = candidate[k]
                    cell = _cell_of(candidate[k], grid_origin, cell_size, grid_dims)
                    next_in_cell[row] = cell_head[cell]
                    cell_head[cell] = row
                placed = True
                break
        remaining -= used
        if not placed:
            return clump
    return count


def fill_region_with_clumps(region: Region, template: ClumpTemplate, *,
                            count: int | None = None, volume_fraction: float | None = None,
                            seed: int = 0, existing_positions=None, existing_radii=None,
                            max_attempts_per_clump: int = 200, pooled_attempts: bool = False,
                            pooled_attempts_total: int | None = None,
                            walls: WallObstacles | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Fill ``region`` with clumps of ``template`` that overlap nothing (see the module
    docstring); returns ``(positions (n, 3), orientations (n, 4))``: the centres of mass [m]
    and unit quaternions (w, x, y, z) for :meth:`fragdem.Simulation.add_clumps`.

    Give exactly one of ``count`` (clumps) or ``volume_fraction`` (the clumps' solid volume,
    the template's union volume each, over the region's volume, in (0, 0.6): the fewest clumps
    that reach it). The clumps keep off the pre-existing spheres (``existing_positions``
    (m, 3), ``existing_radii`` (m,) [m], e.g. ``sim.particles.positions`` and ``.radii``) and
    ``walls`` (:func:`fragdem.insertion.wall_obstacles` of a simulation). The result is
    deterministic for a given ``seed``. ``pooled_attempts``: the clumps share n x
    ``max_attempts_per_clump`` tries in all (LIGGGHTS' ``maxattempt``, as
    :func:`fragdem.insertion.fill_region` does for spheres); ``pooled_attempts_total``: the
    size of that pool instead (at least n x ``max_attempts_per_clump``; with
    ``pooled_attempts`` only), which a feed that tops a region up grows with the region's fill
    (:func:`fragdem.insertion.top_up_tries`). Raises :class:`fragdem.insertion.InsertionError`
    where a clump finds no free place in ``max_attempts_per_clump`` tries; the error holds the
    clumps placed before it (``positions``; ``orientations``) and the fill reached.
    """
    if not isinstance(region, Region):
        raise ValidationError(f"region = {region!r} must be a BoxRegion or a CylinderRegion")
    if not isinstance(template, ClumpTemplate):
        raise ValidationError(f"template = {template!r} must be a fragdem.ClumpTemplate")
    if (count is None) == (volume_fraction is None):
        raise ValidationError(f"count = {count!r}, volume_fraction = {volume_fraction!r}: give "
                              "exactly one of count or volume_fraction")
    seed = validation.integer_at_least("seed", seed, 0)
    attempts = validation.integer_at_least("max_attempts_per_clump", max_attempts_per_clump, 1)
    if pooled_attempts_total is not None and not pooled_attempts:
        raise ValidationError(f"pooled_attempts_total = {pooled_attempts_total!r} is given "
                              "without pooled_attempts = True: it is the size of the pool")
    if count is not None:
        count = validation.integer_at_least("count", count, 0)
    else:
        fraction = validation.in_range("volume_fraction", volume_fraction, 0.0,
                                       MAX_VOLUME_FRACTION, low_open=True, high_open=True)
        count = math.ceil(fraction * region.volume() / template.volume)
    if count > MAX_CLUMPS:
        raise ValidationError(f"the fill needs {count} clumps: at most {MAX_CLUMPS} are "
                              "allowed; use a smaller region or a lower volume_fraction")
    old_positions, old_radii = _existing_particles(existing_positions, existing_radii)
    if count == 0:
        return np.empty((0, 3)), np.empty((0, 4))
    margin = bounding_radius(template)
    if margin > region.max_margin():
        raise InsertionError(f"fill_region_with_clumps placed 0 of {count} clumps: the clump "
                             f"(bounding radius {margin:.6g} m) does not fit in {region!r}; "
                             "use a larger region", placed_count=0, requested_count=count)
    largest = float(template.radii.max())
    lower, upper = region.bounding_box()
    # only the pre-existing spheres that can reach into the region's bounding box matter
    gap = np.maximum(np.maximum(lower - old_positions, old_positions - upper), 0.0)
    relevant = np.linalg.norm(gap, axis=1) <= old_radii + largest
    old_positions = np.ascontiguousarray(old_positions[relevant])
    old_radii = np.ascontiguousarray(old_radii[relevant])
    spheres = template.sphere_count
    grid_origin, cell_size, grid_dims = _hash_grid(lower, upper, 2.0 * largest,
                                                   count * spheres)
    _check_existing_binning(old_positions, old_radii, grid_origin, cell_size, grid_dims)
    if walls is None:
        walls = WallObstacles.none()
    elif not isinstance(walls, WallObstacles):
        raise ValidationError(f"walls = {walls!r} must be a fragdem.insertion.WallObstacles")
    _check_region_in_front_of_planes(region, walls, largest, count)
    walls = walls.near(lower, upper, largest)
    pooled = count * attempts if pooled_attempts else 0
    if pooled_attempts_total is not None:
        # (at least the clumps' count x max_attempts_per_clump)
        pooled = validation.integer_at_least("pooled_attempts_total", pooled_attempts_total,
                                             pooled)
    positions = np.zeros((count, 3))
    orientations = np.zeros((count, 4))
    sphere_positions = np.zeros((count * spheres, 3))
    sphere_radii = np.tile(template.radii, count)
    placed = _clump_sequential_addition(
        region._kind, region._parameters, np.ascontiguousarray(template.centres),
        np.ascontiguousarray(template.radii), margin, count, old_positions, old_radii,
        grid_origin, cell_size, grid_dims, attempts, pooled, np.random.default_rng(seed),
        positions,
        orientations, sphere_positions, sphere_radii, walls.plane_points, walls.plane_normals,
        walls.plane_shapes, walls.vertices, walls.triangles)
    if placed < count:
        achieved = placed * template.volume / region.volume()
        tries = (f"the {pooled} pooled tries ({count} clumps, max_attempts_per_clump = "
                 f"{attempts})" if pooled_attempts else
                 f"max_attempts_per_clump = {attempts} tries")
        error = InsertionError(
            f"fill_region_with_clumps placed {placed} of {count} requested clumps (solid "
            f"fraction {achieved:.3f}): clump {placed + 1} found no free place in "
            f"{tries}; use a larger region, a lower "
            "count or volume_fraction, or more attempts", placed_count=placed,
            requested_count=count, positions=positions[:placed].copy(),
            radii=sphere_radii[:placed * spheres].copy())
        error.orientations = orientations[:placed].copy()
        raise error
    return positions, orientations
