"""Insertion of the fragments of a broken sphere, their velocities and their growth.

Placement scheme (derived here)
-------------------------------
All fragments of one parent are inserted as spheres of ONE common insertion radius ``r0`` (they grow
or shrink to their target radius afterwards, see :func:`growth_radius_step`; seed document).

1. A deterministic arrangement of n points ``p_k`` in the unit ball is built: a golden-angle
   spiral (directions) with van der Corput radii, relaxed by a few hundred steps of pairwise
   push-apart with a slowly adapted target spacing (:func:`unit_ball_arrangement`). The relaxation
   only improves the quality; every guarantee below uses the measured minimum distance.
2. Heavier fragments get the points nearer the centre (less inertia, smaller centroid shift).
3. The mass-weighted centroid ``c = sum m_k p_k / M`` is subtracted: ``q_k = p_k - c`` has
   ``sum m_k q_k = 0``; pair distances are unchanged (dmin = minimum pair distance).
4. Positions ``x_k = x_p + s q_k`` and ``r0 = s dmin / 2``. Containment of every fragment in the
   ball of radius ``R_free`` needs ``s max|q| + r0 <= R_free``, i.e.
   ``s <= R_free / (max|q| + dmin/2)``; no overlap holds since ``|x_i - x_j| >= s dmin = 2 r0``.
5. Inertia: ``I_frag(s) = s**2 J`` with ``J = sum m_k (|q_k|**2 1 - q_k q_k^T) + 2/5 M (dmin/2)**2 1``,
   so ``lambda_max(I_frag) <= 2/5 M R**2`` (the parent's moment of inertia) needs
   ``s <= R sqrt(0.4 M / lambda_max(J))``. With fragments moving as a rigid body with the parent
   (:func:`fragment_velocities`), their kinetic energy ``1/2 M v**2 + 1/2 w.I_frag.w`` (the cross term
   vanishes because ``sum m_k q_k = 0``) then never exceeds the parent's.
6. Safety: positions use ``s (1 - 1e-9)`` and ``r0`` carries a further factor ``(1 - 1e-9)``, so the
   inequalities hold strictly despite round-off.

Achieved insertion radius for equal masses (R_free = R): r0/R = 0.50 (2 fragments), 0.46 (3),
0.34 (10), 0.196 (50), 0.16 (80); for the unequal masses of :func:`resolved_fragment_masses` with
a budget of 50 about 0.19. The inertia bound is not the limiting one for these arrangements.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from .. import validation
from ..errors import ValidationError
from .rng import uniform_open01
from .size_distribution import descending_order

# Relative safety margin applied to the scale and to r0 (placement step 6).
SAFETY_FACTOR = 1.0 - 1e-9
# Seed document: "the growth rate is hard-coded to 3 volume percentage per time-step".
DEFAULT_GROWTH_RATE = 0.03

_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
_RELAXATION_STEPS = 300


def _van_der_corput(index: int) -> float:
    """Base-2 radical inverse of index (a low-discrepancy sequence in [0, 1))."""
    value, denominator = 0.0, 1.0
    while index:
        index, digit = divmod(index, 2)
        denominator *= 2.0
        value += digit / denominator
    return value


def _initial_arrangement(count: int) -> np.ndarray:
    """Golden-angle spiral directions with van der Corput radii, roughly uniform in the unit ball."""
    index = np.arange(count, dtype=np.float64)
    height = 1.0 - 2.0 * (index + 0.5) / count
    azimuth = index * _GOLDEN_ANGLE
    # Radii uniform in volume: r = u**(1/3), u a shuffled equidistant sequence in (0, 1).
    volume_fraction = (np.array([_van_der_corput(k) for k in range(count)]) * (count - 1) + 0.5) / count
    radius = np.cbrt(volume_fraction)
    ring = np.sqrt(np.maximum(1.0 - height * height, 0.0))
    return np.stack([radius * ring * np.cos(azimuth), radius * ring * np.sin(azimuth),
                     radius * height], axis=1)


@njit(cache=True, error_model="numpy")
def _relax_arrangement(points, steps):
    """Push overlapping spheres apart inside the unit ball, growing their common radius.

    Spheres of radius r with centres inside the ball of radius 1 - r; each step moves every pair
    closer than 2 r apart by half the overlap each, projects centres back inside, and grows r by 2 %
    when the largest overlap is below 0.1 % of r (shrinks it by 0.5 % otherwise).
    """
    count = points.shape[0]
    radius = 0.5 * (0.5 / count) ** (1.0 / 3.0)
    shift = np.zeros_like(points)
    for _ in range(steps):
        shift[:, :] = 0.0
        largest_overlap = 0.0
        for i in range(count):
            for j in range(i + 1, count):
                dx = points[i, 0] - points[j, 0]
                dy = points[i, 1] - points[j, 1]
                dz = points[i, 2] - points[j, 2]
                distance = math.sqrt(dx * dx + dy * dy + dz * dz)
                overlap = 2.0 * radius - distance
                if overlap > 0.0 and distance > 0.0:
                    if overlap > largest_overlap:
                        largest_overlap = overlap
                    factor = 0.5 * overlap / distance
                    shift[i, 0] += factor * dx
                    shift[i, 1] += factor * dy
                    shift[i, 2] += factor * dz
                    shift[j, 0] -= factor * dx
                    shift[j, 1] -= factor * dy
                    shift[j, 2] -= factor * dz
        limit = 1.0 - radius
        for i in range(count):
            for axis in range(3):
                points[i, axis] += shift[i, axis]
            norm = math.sqrt(points[i, 0] ** 2 + points[i, 1] ** 2 + points[i, 2] ** 2)
            if norm > limit:
                for axis in range(3):
                    points[i, axis] *= limit / norm
        if largest_overlap < 1e-3 * radius:
            radius *= 1.02
        else:
            radius *= 0.995
    return points


def unit_ball_arrangement(count) -> np.ndarray:
    """Deterministic arrangement of ``count`` well-separated points in the unit ball, shape (n, 3).

    Sorted by distance from the origin (innermost first). Pure function of ``count``, computed
    once per count and kept.
    """
    count = validation.integer_at_least("fragment count", count, 1)
    return _arrangement(count).copy()


@functools.lru_cache(maxsize=None)
def _arrangement(count: int) -> np.ndarray:
    if count == 1:
        points = np.zeros((1, 3))
    else:
        points = _relax_arrangement(_initial_arrangement(count), _RELAXATION_STEPS)
        points = points[np.argsort(np.einsum("ij,ij->i", points, points), kind="stable")]
    points.flags.writeable = False
    return points


def arrangement_table(counts) -> tuple[np.ndarray, np.ndarray]:
    """The arrangements of the fragment counts in ``counts`` as one table for kernels:
    (start, points), the points of count n at rows start[n]..start[n] + n (start[n] = -1 for
    counts not asked for)."""
    wanted = np.unique(np.asarray(counts, dtype=np.int64))
    start = np.full(int(wanted.max(initial=0)) + 1, -1, np.int64)
    blocks = []
    rows = 0
    for count in wanted.tolist():   # once per distinct fragment count, not per particle
        start[count] = rows
        blocks.append(_arrangement(count))
        rows += count
    points = np.concatenate(blocks) if blocks else np.zeros((0, 3))
    return start, points


@njit(cache=True, error_model="numpy")
def rotation_from_quaternion(w, x, y, z, rotation):
    """Rotation matrix of the quaternion (w, x, y, z), normalised here, into ``rotation``."""
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if norm == 0.0:
        w, norm = 1.0, 1.0
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    rotation[0, 0] = 1 - 2 * (y * y + z * z)
    rotation[0, 1] = 2 * (x * y - w * z)
    rotation[0, 2] = 2 * (x * z + w * y)
    rotation[1, 0] = 2 * (x * y + w * z)
    rotation[1, 1] = 1 - 2 * (x * x + z * z)
    rotation[1, 2] = 2 * (y * z - w * x)
    rotation[2, 0] = 2 * (x * z - w * y)
    rotation[2, 1] = 2 * (y * z + w * x)
    rotation[2, 2] = 1 - 2 * (x * x + y * y)
    return rotation


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed rotation matrix from a normalised Gaussian quaternion."""
    w, x, y, z = rng.normal(size=4)
    return rotation_from_quaternion(w, x, y, z, np.empty((3, 3)))


# streams of the counter-based generator (rng.py) for the arrangement's rotation; stream 0 is
# the particle's strength
ROTATION_STREAMS = (1, 2, 3, 4)


@njit(cache=True, error_model="numpy")
def parent_rotation(seed, parent_id, rotation):
    """Uniformly distributed rotation of a broken parent's fragment arrangement, a function of
    (seed, parent id) only: a quaternion of four standard normal numbers (uniformly distributed
    on the unit 3-sphere after normalisation; Shoemake, Graphics Gems III, 1992), each pair from
    two uniforms by the Box-Muller transform (Box & Muller, Ann. Math. Stat. 29, 1958)."""
    u1 = uniform_open01(seed, parent_id, ROTATION_STREAMS[0])
    u2 = uniform_open01(seed, parent_id, ROTATION_STREAMS[1])
    u3 = uniform_open01(seed, parent_id, ROTATION_STREAMS[2])
    u4 = uniform_open01(seed, parent_id, ROTATION_STREAMS[3])
    first = math.sqrt(-2.0 * math.log(u1))
    second = math.sqrt(-2.0 * math.log(u3))
    return rotation_from_quaternion(first * math.cos(2.0 * math.pi * u2),
                                    first * math.sin(2.0 * math.pi * u2),
                                    second * math.cos(2.0 * math.pi * u4),
                                    second * math.sin(2.0 * math.pi * u4), rotation)


def fragment_inertia_tensor(positions, masses, insertion_radius, centre) -> np.ndarray:
    """Moment of inertia tensor of the fragment spheres about ``centre`` (3, 3) [kg m^2].

    ``I = sum m_k (|q_k|**2 1 - q_k q_k^T) + sum 2/5 m_k r0**2 1`` with q_k = x_k - centre
    (parallel-axis theorem for solid spheres).
    """
    relative = np.asarray(positions, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    masses = np.asarray(masses, dtype=np.float64)
    squared = np.einsum("ij,ij->i", relative, relative)
    tensor = np.eye(3) * np.sum(masses * squared) - np.einsum("i,ij,ik->jk", masses, relative, relative)
    return tensor + np.eye(3) * (0.4 * masses.sum() * insertion_radius ** 2)


def place_fragments(parent_position, parent_radius, fragment_masses, free_radius=None, rng=None,
                    rotation=None):
    """Positions and common insertion radius of the fragments of a broken parent.

    Parameters
    ----------
    parent_position : (3,) parent centre [m].
    parent_radius : parent radius R [m], > 0.
    fragment_masses : (n,) fragment masses [kg], > 0, n >= 1.
    free_radius : radius [m] of the ball around the parent centre that the fragments must stay in,
        in (0, R]; default R. The caller passes R minus the largest overlap with neighbours so that
        no new overlaps appear.
    rng : numpy.random.Generator, optional
        If given, the arrangement is turned by a random rotation (nothing else changes).
    rotation : (3, 3) rotation matrix, optional
        The rotation to turn the arrangement by (the simulation passes :func:`parent_rotation`);
        not together with ``rng``. Without either the result is a deterministic function of the
        other arguments.

    Returns
    -------
    positions : (n, 3) fragment centres [m], in the order of ``fragment_masses``.
    insertion_radius : common radius r0 [m] of the inserted fragment spheres.

    Guarantees (see module docstring): every sphere inside ``free_radius``; pair distances >= 2 r0;
    ``sum m_k x_k / M = x_p`` to round-off; largest eigenvalue of the fragments' inertia tensor about
    ``x_p`` <= 2/5 M R**2.
    """
    parent_position = validation.vector3("parent_position", parent_position)
    parent_radius = validation.positive("parent_radius", parent_radius)
    if free_radius is None:
        free_radius = parent_radius
    free_radius = validation.in_range("free_radius", free_radius, 0.0, parent_radius, low_open=True)
    masses = np.asarray(fragment_masses, dtype=np.float64)
    if masses.ndim != 1 or masses.size == 0:
        raise ValidationError(f"fragment_masses = {fragment_masses!r} must be a non-empty 1-d array")
    if not np.all(np.isfinite(masses)) or np.any(masses <= 0.0):
        raise ValidationError(f"fragment_masses = {fragment_masses!r} must be finite and > 0")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng = {rng!r} must be a numpy.random.Generator or None")
    if rng is not None and rotation is not None:
        raise ValidationError("rng and rotation: give at most one of them")
    if rng is not None:
        rotation = _random_rotation(rng)
    elif rotation is None:
        rotation = np.eye(3)
    else:
        rotation = np.asarray(rotation, dtype=np.float64)
        if rotation.shape != (3, 3) or not np.allclose(rotation @ rotation.T, np.eye(3),
                                                       atol=1e-12):
            raise ValidationError(f"rotation = {rotation!r} must be a (3, 3) rotation matrix")
    positions = np.empty((masses.size, 3))
    insertion_radius = place_into(parent_position, parent_radius, np.ascontiguousarray(masses),
                                  free_radius, np.ascontiguousarray(rotation),
                                  _arrangement(masses.size), positions)
    return positions, insertion_radius


@njit(cache=True, error_model="numpy")
def place_into(parent_position, parent_radius, masses, free_radius, rotation, points, positions):
    """The placement of :func:`place_fragments` (steps 2 to 6 of the module docstring) without
    checks, for kernels: ``points`` is the arrangement of ``masses.size`` points
    (:func:`unit_ball_arrangement`), turned by ``rotation``; writes ``positions`` (n, 3) and
    returns the insertion radius."""
    count = masses.shape[0]
    if count == 1:
        for axis in range(3):
            positions[0, axis] = parent_position[axis]
        return free_radius * SAFETY_FACTOR
    # Step 2: heaviest fragment on the innermost point (stable order for equal masses).
    order = descending_order(masses)
    relative = np.empty((count, 3))
    total_mass = 0.0
    centroid = np.zeros(3)
    for k in range(count):
        point = points[k]
        fragment = order[k]
        for axis in range(3):
            turned = (rotation[axis, 0] * point[0] + rotation[axis, 1] * point[1]
                      + rotation[axis, 2] * point[2])
            relative[fragment, axis] = turned
    for k in range(count):
        total_mass += masses[k]
        for axis in range(3):
            centroid[axis] += masses[k] * relative[k, axis]
    # Step 3: mass-weighted centroid to the origin.
    for k in range(count):
        for axis in range(3):
            relative[k, axis] -= centroid[axis] / total_mass
    minimum_distance = np.inf
    largest_offset = 0.0
    for k in range(count):
        offset = math.sqrt(relative[k, 0] ** 2 + relative[k, 1] ** 2 + relative[k, 2] ** 2)
        largest_offset = max(largest_offset, offset)
        for other in range(k + 1, count):
            distance = math.sqrt((relative[k, 0] - relative[other, 0]) ** 2
                                 + (relative[k, 1] - relative[other, 1]) ** 2
                                 + (relative[k, 2] - relative[other, 2]) ** 2)
            minimum_distance = min(minimum_distance, distance)
    # Step 4: containment, s (max|q| + dmin/2) <= R_free.
    scale = free_radius / (largest_offset + 0.5 * minimum_distance)
    # Step 5: inertia, s**2 lambda_max(J) <= 2/5 M R**2, J about the origin with spheres of
    # radius dmin/2 (parallel-axis theorem, see fragment_inertia_tensor).
    inertia = np.zeros((3, 3))
    for k in range(count):
        squared = relative[k, 0] ** 2 + relative[k, 1] ** 2 + relative[k, 2] ** 2
        for row in range(3):
            inertia[row, row] += masses[k] * squared
            for column in range(3):
                inertia[row, column] -= masses[k] * relative[k, row] * relative[k, column]
    for axis in range(3):
        inertia[axis, axis] += 0.4 * total_mass * (0.5 * minimum_distance) ** 2
    largest_eigenvalue = np.linalg.eigvalsh(inertia)[-1]
    scale = min(scale, parent_radius * math.sqrt(0.4 * total_mass / largest_eigenvalue))
    # Step 6: safety margins.
    scale *= SAFETY_FACTOR
    for k in range(count):
        for axis in range(3):
            positions[k, axis] = parent_position[axis] + scale * relative[k, axis]
    return 0.5 * scale * minimum_distance * SAFETY_FACTOR


def fragment_velocities(parent_velocity, parent_angular_velocity, positions, parent_position):
    """Rigid-body velocities of the fragments: ``v_k = v_p + w_p x (x_k - x_p)``, ``w_k = w_p``.

    With the mass-weighted centroid at x_p this conserves linear momentum (sum m_k v_k = M v_p);
    see the module docstring for the kinetic-energy bound.

    Returns
    -------
    velocities : (n, 3) [m/s]; angular_velocities : (n, 3) [rad/s].
    """
    parent_velocity = validation.vector3("parent_velocity", parent_velocity)
    parent_angular_velocity = validation.vector3("parent_angular_velocity", parent_angular_velocity)
    parent_position = validation.vector3("parent_position", parent_position)
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3 or not np.all(np.isfinite(positions)):
        raise ValidationError(f"positions (shape {positions.shape}) must be a finite (n, 3) array")
    velocities = parent_velocity + np.cross(parent_angular_velocity, positions - parent_position)
    angular_velocities = np.tile(parent_angular_velocity, (positions.shape[0], 1))
    return velocities, angular_velocities


# ---------------------------------------------------------------------------------------------
# Growth of inserted fragments towards their target radius
# ---------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def growth_radius_step_into(current_radius, target_radius, growth_rate, new_radius):
    """Numba kernel of :func:`growth_radius_step`, writing into ``new_radius`` (may alias current).

    No argument checks; for the time loop. Volume changes by at most the fraction growth_rate:
    grow ``min(target, r (1 + g)**(1/3))``, shrink ``max(target, r (1 - g)**(1/3))`` (chosen here).
    """
    grow_factor = (1.0 + growth_rate) ** (1.0 / 3.0)
    shrink_factor = (1.0 - growth_rate) ** (1.0 / 3.0)
    for i in range(current_radius.shape[0]):
        radius = current_radius[i]
        target = target_radius[i]
        if radius < target:
            new_radius[i] = min(target, radius * grow_factor)
        elif radius > target:
            new_radius[i] = max(target, radius * shrink_factor)
        else:
            new_radius[i] = target
    return new_radius


def growth_radius_step(current_radius, target_radius, growth_rate=DEFAULT_GROWTH_RATE) -> np.ndarray:
    """One growth step of fragment radii towards their targets; returns the new radii.

    The sphere volume changes by at most the fraction ``growth_rate`` per call (seed document: 3 %
    per time step): ``r_new = min(target, r (1 + g)**(1/3))`` when growing and
    ``r_new = max(target, r (1 - g)**(1/3))`` when shrinking. The target is reached exactly after at
    most ``ceil(3 ln(target / r) / ln(1 + g))`` (growing) or ``ceil(3 ln(r / target) / -ln(1 - g))``
    (shrinking) steps.
    """
    current = np.ascontiguousarray(current_radius, dtype=np.float64).reshape(-1)
    target = np.ascontiguousarray(target_radius, dtype=np.float64).reshape(-1)
    if current.shape != target.shape:
        raise ValidationError(f"current_radius (size {current.size}) and target_radius (size "
                              f"{target.size}) must have the same length")
    for name, array in (("current_radius", current), ("target_radius", target)):
        if not np.all(np.isfinite(array)) or np.any(array <= 0.0):
            raise ValidationError(f"{name} must contain finite numbers > 0")
    growth_rate = validation.in_range("growth_rate", growth_rate, 0.0, 1.0, low_open=True,
                                      high_open=True)
    new_radius = np.empty_like(current)
    growth_radius_step_into(current, target, growth_rate, new_radius)
    return new_radius.reshape(np.shape(current_radius))
