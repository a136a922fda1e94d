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

import math

import numpy as np
from numba import njit

from .. import validation
from ..errors import ValidationError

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


@njit(cache=True)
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

    Sorted by distance from the origin (innermost first). Pure function of ``count``.
    """
    count = validation.integer_at_least("fragment count", count, 1)
    if count == 1:
        return np.zeros((1, 3))
    points = _relax_arrangement(_initial_arrangement(count), _RELAXATION_STEPS)
    order = np.argsort(np.einsum("ij,ij->i", points, points), kind="stable")
    return points[order]


def _minimum_pair_distance(points: np.ndarray) -> float:
    difference = points[:, None, :] - points[None, :, :]
    distance = np.sqrt(np.einsum("ijk,ijk->ij", difference, difference))
    np.fill_diagonal(distance, np.inf)
    return float(distance.min())


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed rotation matrix from a normalised Gaussian quaternion."""
    w, x, y, z = rng.normal(size=4)
    norm = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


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


def place_fragments(parent_position, parent_radius, fragment_masses, free_radius=None, rng=None):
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
        If given, the arrangement is turned by a random rotation (nothing else changes); without
        it the result is a deterministic function of the arguments.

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
    count = masses.size
    total_mass = float(masses.sum())
    if count == 1:
        return parent_position.reshape(1, 3).copy(), free_radius * SAFETY_FACTOR

    points = unit_ball_arrangement(count)
    if rng is not None:
        points = points @ _random_rotation(rng).T
    # Step 2: heaviest fragment on the innermost point (stable order for equal masses).
    assigned = np.empty_like(points)
    assigned[np.argsort(-masses, kind="stable")] = points
    # Step 3: mass-weighted centroid to the origin.
    centroid = masses @ assigned / total_mass
    relative = assigned - centroid
    minimum_distance = _minimum_pair_distance(relative)
    largest_offset = float(np.sqrt(np.einsum("ij,ij->i", relative, relative)).max())
    # Step 4: containment, s (max|q| + dmin/2) <= R_free.
    scale = free_radius / (largest_offset + 0.5 * minimum_distance)
    # Step 5: inertia, s**2 lambda_max(J) <= 2/5 M R**2.
    unit_inertia = fragment_inertia_tensor(relative, masses, 0.5 * minimum_distance, np.zeros(3))
    largest_eigenvalue = float(np.linalg.eigvalsh(unit_inertia)[-1])
    scale = min(scale, parent_radius * math.sqrt(0.4 * total_mass / largest_eigenvalue))
    # Step 6: safety margins.
    scale *= SAFETY_FACTOR
    insertion_radius = 0.5 * scale * minimum_distance * SAFETY_FACTOR
    return parent_position + scale * relative, insertion_radius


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
@njit(cache=True)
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
