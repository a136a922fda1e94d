"""Clump templates from a closed triangle mesh (STL, OBJ, ... through trimesh): a greedy
cover of the solid by inscribed spheres, to a stated volume error.

The method (a greedy set cover of the solid by its inscribed spheres; the medial-axis sphere
trees of Hubbard, "Approximating polyhedra with spheres for time-critical collision
detection", ACM TOG 15 (1996), and the greedy clump fills of DEM codes are of this kind):

1. The mesh's bounding box is cut into a grid of cubic cells (``grid`` cells along its
   longest side). A cell centre is inside the solid when its generalised winding number
   (the sum of the solid angles of the triangles, Van Oosterom and Strackee, IEEE Trans.
   Biomed. Eng. 30 (1983) 125, over 4 pi) exceeds 1/2; exact for a closed mesh.
2. Each inside cell centre is a candidate centre whose sphere touches the surface: its
   radius is the distance to the nearest triangle. Every such sphere lies inside the solid,
   so the union never pokes out of the mesh.
3. The inside cell centres are the volume samples (each stands for one cell). Spheres are
   chosen greedily, each time the candidate that covers the most samples not yet covered
   (lazily re-evaluated: a candidate's gain only shrinks), until the uncovered samples are at
   most a fraction ``volume_tolerance / 2`` of the inside samples, or ``max_spheres``.
4. The template's union volume (fragdem.clumps.template: exact chords, randomised
   quasi-Monte Carlo over lines, with its own error) is compared with the mesh volume
   (exact, divergence theorem, trimesh): where the relative shortfall exceeds
   ``volume_tolerance``, the cover goes on to a tolerance half as large (three times at
   most), and a fill that still misses is refused, naming the numbers.

The result is a :class:`fragdem.ClumpTemplate` whose ``mesh_fit`` (a :class:`MeshFit`)
reports the mesh volume, the relative volume error of the union (1 - V_union / V_mesh; the
union lies inside the mesh, so it is >= 0 but for the union's quadrature error), the offset
of the union's centre of mass from the mesh's, and the relative difference of the principal
moments of inertia (union against mesh, both per unit density, ascending).
"""
from __future__ import annotations

import dataclasses
import heapq
import math
import os

import numpy as np
from numba import njit, prange

from .. import validation
from ..contact.mesh_kernels import distance_squared_to_triangle
from ..errors import ValidationError
from .template import ClumpTemplate

__all__ = ["MeshFit", "template_from_mesh"]

#: the largest grid (cells along the longest side of the bounding box)
MAX_GRID = 200
#: the most halvings of the cover's target after a union volume that misses
REFINEMENTS = 3


@dataclasses.dataclass(frozen=True)
class MeshFit:
    """How a template made by :func:`template_from_mesh` fits its mesh (see the module
    docstring): ``mesh_volume`` [m^3], ``volume_error`` (1 - V_union / V_mesh),
    ``centre_offset`` (|c_union - c_mesh| [m]), ``inertia_error`` (the largest |I_union,k -
    I_mesh,k| / I_mesh,k of the ascending principal moments), ``volume_tolerance`` (the
    bound asked for), ``grid_spacing`` [m] and ``source`` (the file, or None)."""

    mesh_volume: float
    volume_error: float
    centre_offset: float
    inertia_error: float
    volume_tolerance: float
    grid_spacing: float
    source: str | None


@njit(cache=True, parallel=True, error_model="numpy")
def _winding_numbers(points, vertices, triangles):
    """The generalised winding number of the closed mesh at each point: sum over the
    triangles of their solid angle Omega seen from the point, over 4 pi, with
    tan(Omega / 2) = a . (b x c) / (|a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|) (Van Oosterom
    and Strackee 1983; a, b, c: the corners relative to the point)."""
    result = np.zeros(points.shape[0])
    for p in prange(points.shape[0]):
        total = 0.0
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        for t in range(triangles.shape[0]):
            first, second, third = triangles[t, 0], triangles[t, 1], triangles[t, 2]
            ax = vertices[first, 0] - px
            ay = vertices[first, 1] - py
            az = vertices[first, 2] - pz
            bx = vertices[second, 0] - px
            by = vertices[second, 1] - py
            bz = vertices[second, 2] - pz
            cx = vertices[third, 0] - px
            cy = vertices[third, 1] - py
            cz = vertices[third, 2] - pz
            la = math.sqrt(ax * ax + ay * ay + az * az)
            lb = math.sqrt(bx * bx + by * by + bz * bz)
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            triple = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            denominator = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
                           + (ax * cx + ay * cy + az * cz) * lb
                           + (bx * cx + by * cy + bz * cz) * la)
            total += 2.0 * math.atan2(triple, denominator)
        result[p] = total / (4.0 * math.pi)
    return result


@njit(cache=True, parallel=True, error_model="numpy")
def _surface_distances(points, vertices, triangles):
    """The distance from each point to the nearest triangle of the mesh."""
    result = np.empty(points.shape[0])
    for p in prange(points.shape[0]):
        nearest = np.inf
        for t in range(triangles.shape[0]):
            nearest = min(nearest, distance_squared_to_triangle(
                points[p, 0], points[p, 1], points[p, 2], vertices, triangles, t))
        result[p] = math.sqrt(nearest)
    return result


@njit(cache=True, error_model="numpy")
def _gain(candidate, cells, radii, covered_grid, spacing, dims, cover):
    """How many samples not yet covered the sphere of ``candidate`` covers (a sample: the
    centre of an inside cell, ``covered_grid`` 0 uncovered, 1 covered, -1 outside); with
    ``cover``, marks them covered."""
    ci, cj, ck = cells[candidate, 0], cells[candidate, 1], cells[candidate, 2]
    radius = radii[candidate]
    reach = int(math.floor(radius / spacing))
    limit = (radius / spacing) ** 2
    count = 0
    for i in range(max(ci - reach, 0), min(ci + reach + 1, dims[0])):
        di = (i - ci) ** 2
        for j in range(max(cj - reach, 0), min(cj + reach + 1, dims[1])):
            dj = di + (j - cj) ** 2
            if dj > limit:
                continue
            for k in range(max(ck - reach, 0), min(ck + reach + 1, dims[2])):
                if dj + (k - ck) ** 2 <= limit and covered_grid[i, j, k] == 0:
                    count += 1
                    if cover:
                        covered_grid[i, j, k] = 1
    return count


def _read_mesh(source, scale):
    import trimesh
    path = None
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        if not os.path.isfile(path):
            raise ValidationError(f"mesh file {path!r} does not exist")
        try:
            mesh = trimesh.load(path, force="mesh", process=True)
        except Exception as error:   # trimesh raises many kinds of errors on bad files
            raise ValidationError(f"mesh file {path!r} could not be read: {error}") from None
    elif isinstance(source, trimesh.Trimesh):
        mesh = source.copy()
    else:
        try:
            vertices, triangles = source
            mesh = trimesh.Trimesh(vertices=np.asarray(vertices, np.float64),
                                   faces=np.asarray(triangles, np.int64), process=True)
        except (TypeError, ValueError):
            raise ValidationError(f"mesh = {source!r} must be a file path, a trimesh.Trimesh "
                                  "or (vertices, triangles)") from None
    what = f"mesh file {path!r}" if path else "the mesh"
    if len(mesh.faces) == 0:
        raise ValidationError(f"{what} holds no triangles")
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        raise ValidationError(f"{what} is not a closed triangle mesh (watertight, its "
                              "triangles consistently wound): a clump template needs a solid")
    mesh.apply_scale(scale)
    if mesh.volume < 0.0:
        mesh.invert()   # (triangles wound inwards)
    return mesh, path


def template_from_mesh(mesh, *, volume_tolerance: float = 0.05, grid: int = 40,
                       max_spheres: int = 400, scale: float = 1.0) -> ClumpTemplate:
    """A :class:`fragdem.ClumpTemplate` of spheres inscribed in the closed triangle mesh
    ``mesh`` (a file path, a ``trimesh.Trimesh`` or ``(vertices, triangles)``; ``scale``
    multiplies the coordinates, 1e-3 for a file in mm) whose union misses at most
    ``volume_tolerance`` of the mesh volume (see the module docstring for the method).
    ``grid``: cells along the longest side of the bounding box (the smallest sphere is about
    half a cell); ``max_spheres``: the most spheres. The fit is in ``template.mesh_fit``.
    """
    volume_tolerance = validation.in_range("volume_tolerance", volume_tolerance, 0.0, 0.5,
                                           low_open=True)
    grid = validation.integer_at_least("grid", grid, 4)
    if grid > MAX_GRID:
        raise ValidationError(f"grid = {grid} is out of range: must be 4 to {MAX_GRID}")
    max_spheres = validation.integer_at_least("max_spheres", max_spheres, 1)
    scale = validation.positive("scale", scale)
    solid, path = _read_mesh(mesh, scale)
    vertices = np.ascontiguousarray(solid.vertices, np.float64)
    triangles = np.ascontiguousarray(solid.faces, np.int64)
    lower, upper = solid.bounds
    spacing = float((upper - lower).max()) / grid
    dims = np.maximum(np.ceil((upper - lower) / spacing).astype(np.int64), 1)
    index = np.indices(dims).reshape(3, -1).T
    points = lower + (index + 0.5) * spacing
    inside = _winding_numbers(points, vertices, triangles) > 0.5
    if inside.sum() < 1:
        raise ValidationError(f"grid = {grid}: no cell centre lies inside the mesh; use a "
                              "finer grid")
    cells = np.ascontiguousarray(index[inside])
    centres = points[inside]
    radii = _surface_distances(centres, vertices, triangles)
    covered = np.full(tuple(dims), -1, np.int8)
    covered[tuple(cells.T)] = 0
    samples = cells.shape[0]
    chosen: list[int] = []
    # lazy greedy: a max-heap of (-gain, candidate) with gains that may be stale (too high)
    heap = [(-_gain(c, cells, radii, covered, spacing, dims, False), c)
            for c in range(samples)]
    heapq.heapify(heap)
    uncovered = samples
    target = 0.5 * volume_tolerance
    template = None
    for _ in range(REFINEMENTS + 1):
        while uncovered > target * samples and len(chosen) < max_spheres and heap:
            stale, candidate = heapq.heappop(heap)
            gain = _gain(candidate, cells, radii, covered, spacing, dims, False)
            if heap and gain < -heap[0][0]:
                heapq.heappush(heap, (-gain, candidate))   # re-evaluated: back in its place
                continue
            if gain == 0:
                break
            _gain(candidate, cells, radii, covered, spacing, dims, True)
            uncovered -= gain
            chosen.append(candidate)
        template = ClumpTemplate(centres=centres[chosen], radii=radii[chosen])
        error = 1.0 - template.volume / solid.volume
        if error <= volume_tolerance or len(chosen) >= max_spheres or not heap:
            break
        target *= 0.5
    if error > volume_tolerance:
        raise ValidationError(
            f"template_from_mesh: {len(chosen)} inscribed spheres miss {error:.4g} of the "
            f"mesh volume, more than volume_tolerance = {volume_tolerance:g} (max_spheres = "
            f"{max_spheres}, grid = {grid}): allow more spheres, a finer grid or a larger "
            "tolerance")
    # the mesh's own mass properties per unit density (trimesh: exact for the polyhedron)
    solid.density = 1.0
    mesh_moments = np.sort(np.linalg.eigvalsh(solid.moment_inertia))
    union_moments = template.principal_inertia_per_density
    template.mesh_fit = MeshFit(
        mesh_volume=float(solid.volume), volume_error=float(error),
        centre_offset=float(np.linalg.norm(template.input_centre_of_mass - solid.center_mass)),
        inertia_error=float(np.max(np.abs(union_moments - mesh_moments) / mesh_moments)),
        volume_tolerance=float(volume_tolerance), grid_spacing=spacing, source=path)
    return template
