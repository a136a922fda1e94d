"""Velocity Verlet for translation and rotation of spheres (LIGGGHTS fix nve/sphere).

Half kick and drift before the force evaluation, half kick after it; the moment of inertia of a
solid sphere is I = 2/5 m R^2 with its current radius.
"""
from __future__ import annotations

from numba import njit, prange

from .neighbor import displacement_and_growth

INERTIA_FACTOR_SPHERE = 0.4  # I = 2/5 m R^2


@njit(parallel=True, cache=True, error_model="numpy")
def initial_integrate(count, positions, velocities, angular_velocities, forces, torques, masses,
                      radii, timestep):
    """v += dt/2 F/m; x += dt v; omega += dt/2 T/I."""
    half = 0.5 * timestep
    for a in prange(count):
        kick = half / masses[a]
        spin = half / (INERTIA_FACTOR_SPHERE * masses[a] * radii[a] * radii[a])
        for axis in range(3):
            velocities[a, axis] += kick * forces[a, axis]
            positions[a, axis] += timestep * velocities[a, axis]
            angular_velocities[a, axis] += spin * torques[a, axis]


#: below this many particles the loop of :func:`initial_integrate_and_displacement` runs
#: serially: one launch of a parallel loop costs about 1.3 us (omp layer), more than the work
#: of a few hundred particles (3 particles: 1.3 us against 0.03 us per call; 500: 4.0 against
#: 3.8 us; 20,000 particles: the parallel loop is faster, also on one thread;
#: benchmarks/small_system.py gives the Python cost of a step; numba's cache of this file
#: sees a change of it, as it is defined here)
SERIAL_BELOW = 512


@njit(cache=True, error_model="numpy")
def initial_integrate_and_displacement(count, positions, velocities, angular_velocities, forces,
                                       torques, masses, radii, timestep, reference_positions,
                                       reference_radii, previous_final_kick, moved):
    """:func:`initial_integrate`, and in the same pass over the particles the neighbour-list
    test: returns the largest |x - x_build| + max(R - R_build, 0)
    (:func:`fragdem.neighbor.displacement_and_growth`), and ``moved`` keeps each particle's
    largest value since the build (the pair kernel skips pairs whose gap at the build exceeds
    the sum of their two). The largest so far, not the present value: a pair that the kernel
    evaluated once must stay evaluated until the next build, so that the step at which its
    contact opens resets its history. With the present value, two spheres that bounce apart
    along the line of their centres are skipped from that step on (their gap is then exactly
    the build gap less the two displacements) and keep the overlap and spring of their last
    contact until the next build.
    With ``previous_final_kick``, first the half kick of :func:`final_integrate` that the
    previous step left pending (same forces, same operations in the same order: the result is
    bit-identical to the two passes).
    The loop is serial below :data:`SERIAL_BELOW` particles, else parallel: the same
    arithmetic per particle, so the same bits (the largest value is exact in any order)."""
    if count >= SERIAL_BELOW:
        return _integrate_and_displacement_parallel(
            count, positions, velocities, angular_velocities, forces, torques, masses, radii,
            timestep, reference_positions, reference_radii, previous_final_kick, moved)
    largest = 0.0
    for a in range(count):
        displacement = _integrate_and_displace(
            a, positions, velocities, angular_velocities, forces, torques, masses, radii,
            timestep, reference_positions, reference_radii, previous_final_kick, moved)
        largest = max(largest, displacement)
    return largest


@njit(parallel=True, cache=True, error_model="numpy")
def _integrate_and_displacement_parallel(count, positions, velocities, angular_velocities,
                                         forces, torques, masses, radii, timestep,
                                         reference_positions, reference_radii,
                                         previous_final_kick, moved):
    largest = 0.0
    for a in prange(count):
        displacement = _integrate_and_displace(
            a, positions, velocities, angular_velocities, forces, torques, masses, radii,
            timestep, reference_positions, reference_radii, previous_final_kick, moved)
        largest = max(largest, displacement)
    return largest


@njit(inline="always", error_model="numpy")
def _integrate_and_displace(a, positions, velocities, angular_velocities, forces, torques,
                            masses, radii, timestep, reference_positions, reference_radii,
                            previous_final_kick, moved):
    """Particle a's step of :func:`initial_integrate_and_displacement`; returns its
    displacement since the build."""
    half = 0.5 * timestep
    kick = half / masses[a]
    spin = half / (INERTIA_FACTOR_SPHERE * masses[a] * radii[a] * radii[a])
    if previous_final_kick:
        for axis in range(3):
            velocities[a, axis] += kick * forces[a, axis]
            angular_velocities[a, axis] += spin * torques[a, axis]
    for axis in range(3):
        velocities[a, axis] += kick * forces[a, axis]
        positions[a, axis] += timestep * velocities[a, axis]
        angular_velocities[a, axis] += spin * torques[a, axis]
    displacement = displacement_and_growth(a, positions, reference_positions, radii,
                                           reference_radii)
    # the pair kernel's bound grows only (see above); the list's test is the present value
    moved[a] = max(moved[a], displacement)
    return displacement


@njit(parallel=True, cache=True, error_model="numpy")
def final_integrate(count, velocities, angular_velocities, forces, torques, masses, radii,
                    timestep):
    """v += dt/2 F/m; omega += dt/2 T/I."""
    half = 0.5 * timestep
    for a in prange(count):
        kick = half / masses[a]
        spin = half / (INERTIA_FACTOR_SPHERE * masses[a] * radii[a] * radii[a])
        for axis in range(3):
            velocities[a, axis] += kick * forces[a, axis]
            angular_velocities[a, axis] += spin * torques[a, axis]
