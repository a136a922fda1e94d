"""Unit quaternions (w, x, y, z) as the clump kernels use them: products, the rotation matrix,
and the rotations of the NO_SQUISH splitting (numba functions, inlined into the kernels).

A clump's orientation q rotates its body (principal) frame into the world frame:
x_world = R(q) x_body (Kuipers, "Quaternions and Rotation Sequences", 1999, ch. 5).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def rotation_matrix(q0, q1, q2, q3):
    """R(q) of a unit quaternion (w, x, y, z), row by row as nine numbers (r00, r01, r02,
    r10, ..., r22): the body frame's axes are its columns. (A tuple, not an array: an array
    made in a kernel is a heap allocation per clump and call, which cost more than the
    arithmetic of the clump kernels.)"""
    return (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),
            2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
            2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1),
            q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)


@njit(cache=True, inline="always", error_model="numpy")
def multiply(a0, a1, a2, a3, b0, b1, b2, b3):
    """The Hamilton product a b (rotation b first, then a)."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, inline="always", error_model="numpy")
def body_axis_rotation(axis, inertia_x, inertia_y, inertia_z, momentum_x, momentum_y,
                       momentum_z, q0, q1, q2, q3, tau):
    """The exact flow over ``tau`` of the part pi_k^2 / (2 I_k) of the free rigid body's
    kinetic energy, k = ``axis`` (Miller, Eleftheriou, Pattnaik, Ndirango, Newns and
    Martyna, J. Chem. Phys. 116 (2002) 8649, NO_SQUISH; in rotation form, Dullweber,
    Leimkuhler and McLachlan, J. Chem. Phys. 107 (1997) 5840): the body turns about its axis
    k by phi = tau pi_k / I_k, q <- q (cos phi/2, sin phi/2 e_k), and the body-frame angular
    momentum turns the other way, pi <- R_k(phi)^T pi, so R(q) pi (the world-frame angular
    momentum) is unchanged. Returns the new (pi_x, pi_y, pi_z, q0, q1, q2, q3). Numbers,
    not rows of the clumps' arrays: a row view is reference-counted, two atomic operations
    per view and call (docs/performance.md, "Reference counting")."""
    # pi_k, I_k and the two other components pi_i, pi_j, (i, j) = (k + 1, k + 2) mod 3
    if axis == 0:
        momentum, inertia, first, second = momentum_x, inertia_x, momentum_y, momentum_z
    elif axis == 1:
        momentum, inertia, first, second = momentum_y, inertia_y, momentum_z, momentum_x
    else:
        momentum, inertia, first, second = momentum_z, inertia_z, momentum_x, momentum_y
    angle = tau * momentum / inertia
    half_cosine = math.cos(0.5 * angle)
    half_sine = math.sin(0.5 * angle)
    # cos phi and sin phi from the half angle (double-angle formulas): one sine and cosine
    # per turn, not two (they were most of the clump kernels' time)
    cosine = (half_cosine - half_sine) * (half_cosine + half_sine)
    sine = 2.0 * half_sine * half_cosine
    turned_first = cosine * first + sine * second
    turned_second = cosine * second - sine * first
    if axis == 0:
        momentum_y, momentum_z = turned_first, turned_second
    elif axis == 1:
        momentum_z, momentum_x = turned_first, turned_second
    else:
        momentum_x, momentum_y = turned_first, turned_second
    # the turn (cos phi/2, sin phi/2 e_k), as numbers (no array: see rotation_matrix)
    r0, r1, r2, r3 = multiply(q0, q1, q2, q3, half_cosine, half_sine if axis == 0 else 0.0,
                              half_sine if axis == 1 else 0.0, half_sine if axis == 2 else 0.0)
    return momentum_x, momentum_y, momentum_z, r0, r1, r2, r3


@njit(cache=True, inline="always", error_model="numpy")
def normalised(q0, q1, q2, q3):
    """q / |q| (the rounding of the products drifts |q| by ~1e-16 per step)."""
    norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return q0 / norm, q1 / norm, q2 / norm, q3 / norm


def rotation_matrices(orientations):
    """R(q) for an (n, 4) array of unit quaternions, (n, 3, 3) (NumPy; outside the time
    loop)."""
    q0, q1, q2, q3 = (orientations[:, k] for k in range(4))
    return np.stack([
        np.stack([q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),
                  2.0 * (q1 * q3 + q0 * q2)], axis=-1),
        np.stack([2.0 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
                  2.0 * (q2 * q3 - q0 * q1)], axis=-1),
        np.stack([2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1),
                  q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3], axis=-1)], axis=-2)
