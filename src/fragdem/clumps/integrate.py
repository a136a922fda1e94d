"""Velocity Verlet for rigid clumps: numba kernels, in the structure of the spheres'
(fragdem.integrate, LIGGGHTS fix nve/sphere): a half kick and the drift before the force
evaluation, a half kick after it.

Translation: V += dt/2 F/M, X += dt V (the centre of mass).
Rotation (NO_SQUISH: Miller et al., J. Chem. Phys. 116 (2002) 8649, as in LIGGGHTS' fix
multisphere and LAMMPS' fix rigid/nve): the angular momentum pi in the principal (body) frame
takes the half kicks, pi += dt/2 R(q)^T T, and the free rotation over dt is the symmetric
splitting R_3(dt/2) R_2(dt/2) R_1(dt) R_2(dt/2) R_3(dt/2) of the exact flows of
pi_k^2 / (2 I_k) (:func:`fragdem.clumps.rotation.body_axis_rotation`): symplectic and
time-reversible; |pi| and the world-frame angular momentum R pi are kept exactly but for
rounding, the energy to O(dt^2) without drift.

A spherical top (I_1 = I_2 = I_3 exactly, e.g. a clump of one sphere at its centre) has no
gyroscopic term: omega = L / I in the world frame, the kick omega += dt/2 T / I is exact, as
is the free rotation q <- exp(omega dt / 2) q about the fixed omega. It is integrated so,
with the operations of fragdem.integrate in the same order: a clump of one sphere moves as
that sphere, bit for bit.

The constituent spheres follow their clump: x_k = X + R b_k, v_k = V + omega x (R b_k),
omega_k = omega (b_k: the sphere's centre in the body frame). Each clump's loads are summed
over its spheres in their template order (one thread per clump, no shared writes: the same
bits for any thread count and any order of the clumps). The kernels take the clumps in
``order``, that of their first sphere's particle row (fragdem.clumps.arrays.ClumpArrays.
member_rows): after the spatial sort of the particles, clumps that follow each other then
touch particle rows near each other (taken in the order of their ids, they touch rows all over
the arrays: measured twice as slow at 20,000 clumps).
"""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

from numba import njit, prange

from .. import neighbor
from ..contact import kernel_cache
from ..neighbor import displacement_and_growth
from . import rotation
from .rotation import body_axis_rotation, multiply, normalised, rotation_matrix


@njit(cache=True, inline="always", error_model="numpy")
def _clump_loads(c, member_start, member_rows, member_body, orientations, particle_masses,
                 gravity, particle_forces, particle_torques, forces, torques):
    """Force and torque (about the centre of mass) on clump c: F = sum_k F_k, T = sum_k
    (T_k + r_k x F_k), r_k = R b_k. The contact kernels gave every sphere its own m_k g (m_k:
    the clump's mass, see fragdem.clumps.arrays), so the weight is counted once: F = F_1 +
    sum_{k>1} (F_k - m_k g), and the lever arms act on F_k - m_k g (gravity acts at the
    centre of mass). A sphere at the centre (b_k = 0) adds no lever term."""
    rotation = rotation_matrix(orientations[c, 0], orientations[c, 1], orientations[c, 2],
                               orientations[c, 3])
    start = member_start[c]
    for slot in range(start, member_start[c + 1]):
        row = member_rows[slot]
        fx = particle_forces[row, 0]
        fy = particle_forces[row, 1]
        fz = particle_forces[row, 2]
        # the contact forces alone: F_k - m_k g (for the lever arm, and for k > 1)
        cx = fx - particle_masses[row] * gravity[0]
        cy = fy - particle_masses[row] * gravity[1]
        cz = fz - particle_masses[row] * gravity[2]
        tx = particle_torques[row, 0]
        ty = particle_torques[row, 1]
        tz = particle_torques[row, 2]
        bx = member_body[slot, 0]
        by = member_body[slot, 1]
        bz = member_body[slot, 2]
        if bx != 0.0 or by != 0.0 or bz != 0.0:
            rx = rotation[0] * bx + rotation[1] * by + rotation[2] * bz
            ry = rotation[3] * bx + rotation[4] * by + rotation[5] * bz
            rz = rotation[6] * bx + rotation[7] * by + rotation[8] * bz
            tx += ry * cz - rz * cy
            ty += rz * cx - rx * cz
            tz += rx * cy - ry * cx
        if slot == start:
            forces[c, 0] = fx
            forces[c, 1] = fy
            forces[c, 2] = fz
            torques[c, 0] = tx
            torques[c, 1] = ty
            torques[c, 2] = tz
        else:
            forces[c, 0] += cx
            forces[c, 1] += cy
            forces[c, 2] += cz
            torques[c, 0] += tx
            torques[c, 1] += ty
            torques[c, 2] += tz


@njit(cache=True, inline="always", error_model="numpy")
def _rotational_kick(c, half, orientations, angular_velocities, momenta, inertia, torques):
    """The half kick of the rotation (see the module docstring); omega and pi both current
    after it."""
    rotation = rotation_matrix(orientations[c, 0], orientations[c, 1], orientations[c, 2],
                               orientations[c, 3])
    if inertia[c, 0] == inertia[c, 1] and inertia[c, 1] == inertia[c, 2]:
        # a spherical top: omega += dt/2 T / I, as fragdem.integrate does it
        spin = half / inertia[c, 0]
        for axis in range(3):
            angular_velocities[c, axis] += spin * torques[c, axis]
        for axis in range(3):   # pi = I R^T omega (derived)
            momenta[c, axis] = inertia[c, axis] * (
                rotation[axis] * angular_velocities[c, 0]
                + rotation[3 + axis] * angular_velocities[c, 1]
                + rotation[6 + axis] * angular_velocities[c, 2])
    else:
        for axis in range(3):   # pi += dt/2 R^T T
            momenta[c, axis] += half * (rotation[axis] * torques[c, 0]
                                        + rotation[3 + axis] * torques[c, 1]
                                        + rotation[6 + axis] * torques[c, 2])
        _angular_velocity(c, rotation, angular_velocities, momenta, inertia)


@njit(cache=True, inline="always", error_model="numpy")
def _angular_velocity(c, rotation, angular_velocities, momenta, inertia):
    """omega = R (pi / I) in the world frame."""
    wx = momenta[c, 0] / inertia[c, 0]
    wy = momenta[c, 1] / inertia[c, 1]
    wz = momenta[c, 2] / inertia[c, 2]
    for axis in range(3):
        angular_velocities[c, axis] = (rotation[3 * axis] * wx + rotation[3 * axis + 1] * wy
                                       + rotation[3 * axis + 2] * wz)


@njit(cache=True, inline="always", error_model="numpy")
def _place_members(c, positions, velocities, orientations, angular_velocities, member_start,
                   member_rows, member_body, particle_positions, particle_velocities,
                   particle_angular_velocities, place):
    """The spheres of clump c from its motion: x_k = X + R b_k (with ``place``), v_k = V +
    omega x R b_k, omega_k = omega."""
    rotation = rotation_matrix(orientations[c, 0], orientations[c, 1], orientations[c, 2],
                               orientations[c, 3])
    wx = angular_velocities[c, 0]
    wy = angular_velocities[c, 1]
    wz = angular_velocities[c, 2]
    for slot in range(member_start[c], member_start[c + 1]):
        row = member_rows[slot]
        bx = member_body[slot, 0]
        by = member_body[slot, 1]
        bz = member_body[slot, 2]
        rx = rotation[0] * bx + rotation[1] * by + rotation[2] * bz
        ry = rotation[3] * bx + rotation[4] * by + rotation[5] * bz
        rz = rotation[6] * bx + rotation[7] * by + rotation[8] * bz
        if place:
            particle_positions[row, 0] = positions[c, 0] + rx
            particle_positions[row, 1] = positions[c, 1] + ry
            particle_positions[row, 2] = positions[c, 2] + rz
        particle_velocities[row, 0] = velocities[c, 0] + (wy * rz - wz * ry)
        particle_velocities[row, 1] = velocities[c, 1] + (wz * rx - wx * rz)
        particle_velocities[row, 2] = velocities[c, 2] + (wx * ry - wy * rx)
        particle_angular_velocities[row, 0] = wx
        particle_angular_velocities[row, 1] = wy
        particle_angular_velocities[row, 2] = wz


@njit(cache=True, inline="always", error_model="numpy")
def _drift_and_rotate(c, timestep, positions, velocities, orientations, angular_velocities,
                      momenta, inertia):
    """X += dt V; the free rotation over dt (NO_SQUISH; a spherical top turns about omega)."""
    for axis in range(3):
        positions[c, axis] += timestep * velocities[c, axis]
    # the clump's rows as numbers (a row view is reference-counted at every call:
    # fragdem.clumps.rotation.body_axis_rotation)
    q0 = orientations[c, 0]
    q1 = orientations[c, 1]
    q2 = orientations[c, 2]
    q3 = orientations[c, 3]
    inertia_x = inertia[c, 0]
    inertia_y = inertia[c, 1]
    inertia_z = inertia[c, 2]
    spherical = inertia_x == inertia_y and inertia_y == inertia_z
    if spherical:
        wx = angular_velocities[c, 0]
        wy = angular_velocities[c, 1]
        wz = angular_velocities[c, 2]
        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        if rate > 0.0:
            # q <- (cos(|omega| dt/2), sin(|omega| dt/2) omega/|omega|) q: exact for a
            # spherical top, whose omega is constant between kicks
            half_angle = 0.5 * rate * timestep
            scale = math.sin(half_angle) / rate
            q0, q1, q2, q3 = multiply(math.cos(half_angle), scale * wx, scale * wy,
                                      scale * wz, q0, q1, q2, q3)
    else:
        half = 0.5 * timestep
        px = momenta[c, 0]
        py = momenta[c, 1]
        pz = momenta[c, 2]
        for axis, tau in ((2, half), (1, half), (0, timestep), (1, half), (2, half)):
            px, py, pz, q0, q1, q2, q3 = body_axis_rotation(
                axis, inertia_x, inertia_y, inertia_z, px, py, pz, q0, q1, q2, q3, tau)
        momenta[c, 0] = px
        momenta[c, 1] = py
        momenta[c, 2] = pz
    q0, q1, q2, q3 = normalised(q0, q1, q2, q3)
    orientations[c, 0] = q0
    orientations[c, 1] = q1
    orientations[c, 2] = q2
    orientations[c, 3] = q3
    if not spherical:
        _angular_velocity(c, rotation_matrix(q0, q1, q2, q3), angular_velocities, momenta,
                          inertia)


@njit(cache=True, error_model="numpy")
def advance_free_clumps(steps, timestep, positions, velocities, orientations,
                        angular_velocities, momenta, inertia):
    """``steps`` steps of clumps on which no load acts (the kicks add nothing): the drift and
    the free rotation only, in one compiled loop (for conservation tests of the rotation
    scheme, which run 10^5 steps in well under a second)."""
    for _ in range(steps):
        for c in range(positions.shape[0]):
            _drift_and_rotate(c, timestep, positions, velocities, orientations,
                              angular_velocities, momenta, inertia)


@njit(parallel=True, cache=True, error_model="numpy")
def initial_integrate_clumps(pending, count, order, timestep, positions, velocities, orientations,
                             angular_velocities, momenta, masses, inertia, forces, torques,
                             member_start, member_rows, member_body, particle_positions,
                             particle_velocities, particle_angular_velocities,
                             particle_masses, gravity, particle_forces, particle_torques):
    """The loads of each clump from its spheres' (:func:`_clump_loads`); with ``pending``
    first the closing half kick of the step before (the kicks of
    :func:`final_integrate_clumps`: the loads are the same, so they are summed once and the
    spheres placed once, with the bits of the two kernels called one after the other); then
    V += dt/2 F/M, X += dt V; pi += dt/2 R^T T and the free rotation over dt; then the
    clump's spheres placed (see the module docstring)."""
    half = 0.5 * timestep
    for index in prange(count):
        c = order[index]
        _clump_loads(c, member_start, member_rows, member_body, orientations, particle_masses,
                     gravity, particle_forces, particle_torques, forces, torques)
        kick = half / masses[c]
        if pending:
            for axis in range(3):
                velocities[c, axis] += kick * forces[c, axis]
            _rotational_kick(c, half, orientations, angular_velocities, momenta, inertia,
                             torques)
        for axis in range(3):
            velocities[c, axis] += kick * forces[c, axis]
        _rotational_kick(c, half, orientations, angular_velocities, momenta, inertia, torques)
        _drift_and_rotate(c, timestep, positions, velocities, orientations,
                          angular_velocities, momenta, inertia)
        _place_members(c, positions, velocities, orientations, angular_velocities,
                       member_start, member_rows, member_body, particle_positions,
                       particle_velocities, particle_angular_velocities, True)


@njit(parallel=True, cache=True, error_model="numpy")
def final_integrate_clumps(count, order, timestep, positions, velocities, orientations,
                           angular_velocities, momenta, masses, inertia, forces, torques,
                           member_start, member_rows, member_body, particle_positions,
                           particle_velocities, particle_angular_velocities,
                           particle_masses, gravity, particle_forces, particle_torques):
    """The loads of each clump from its spheres'; V += dt/2 F/M, pi += dt/2 R^T T; the
    spheres' velocities and spins from the clump."""
    half = 0.5 * timestep
    for index in prange(count):
        c = order[index]
        _clump_loads(c, member_start, member_rows, member_body, orientations, particle_masses,
                     gravity, particle_forces, particle_torques, forces, torques)
        kick = half / masses[c]
        for axis in range(3):
            velocities[c, axis] += kick * forces[c, axis]
        _rotational_kick(c, half, orientations, angular_velocities, momenta, inertia, torques)
        _place_members(c, positions, velocities, orientations, angular_velocities,
                       member_start, member_rows, member_body, particle_positions,
                       particle_velocities, particle_angular_velocities, False)


@njit(parallel=True, cache=True, error_model="numpy")
def displacement_since_build(count, positions, reference_positions, radii, reference_radii,
                             moved):
    """The neighbour-list test after the clumps placed their spheres: the largest
    |x - x_build| + max(R - R_build, 0), and each particle's largest value since the build in
    ``moved`` (as fragdem.integrate.initial_integrate_and_displacement)."""
    largest = 0.0
    for a in prange(count):
        displacement = displacement_and_growth(a, positions, reference_positions, radii,
                                               reference_radii)
        moved[a] = max(moved[a], displacement)
        largest = max(largest, displacement)
    return largest


#: the files whose functions these kernels inline (numba's cache checks only this file)
INLINED_SOURCES = (Path(rotation.__file__), Path(neighbor.__file__))


def inlined_sources_digest() -> str:
    """SHA-256 of :data:`INLINED_SOURCES`."""
    digest = hashlib.sha256()
    for path in INLINED_SOURCES:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


# the cached kernels of this file are dropped when a file they inline changed (as
# fragdem.contact.kernel_cache does for the contact kernels)
kernel_cache.drop_cache_unless(initial_integrate_clumps, "integrate",
                               "integrate.inlined-sources.sha256", inlined_sources_digest())
