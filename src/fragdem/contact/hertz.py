"""Plain NumPy reference of the contact law (the test oracle of the numba kernels) and the
closed-form results of Hertz theory used for time-step checks and tests.

Force law after LIGGGHTS `model hertz` + `tangential history` (LIGGGHTS 3.x documentation of
pair gran, normal_model_hertz / tangential_model_history):
  s = sqrt(R* delta), k_n = 4/3 Y* s, S_n = 2 Y* s, k_t = S_t = 8 G* s,
  gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*), gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*),
  F_n = k_n delta - gamma_n v_n.
"""
from __future__ import annotations

import math

import numpy as np

SQRT_FIVE_SIXTHS = math.sqrt(5.0 / 6.0)


def hertz_coefficients(youngs_effective, shear_effective, beta, effective_radius, effective_mass,
                       overlap, tangential_damping=True):
    """(k_n, k_t, gamma_n, gamma_t) of LIGGGHTS model hertz for an overlap > 0."""
    root = np.sqrt(effective_radius * overlap)
    normal_stiffness_sn = 2.0 * youngs_effective * root
    tangential_stiffness = 8.0 * shear_effective * root
    normal_spring = 4.0 / 3.0 * youngs_effective * root
    normal_damping = -2.0 * SQRT_FIVE_SIXTHS * beta * np.sqrt(normal_stiffness_sn * effective_mass)
    tangential_damping_coefficient = (-2.0 * SQRT_FIVE_SIXTHS * beta
                                      * np.sqrt(tangential_stiffness * effective_mass))
    if not tangential_damping:
        tangential_damping_coefficient = tangential_damping_coefficient * 0.0
    return normal_spring, tangential_stiffness, normal_damping, tangential_damping_coefficient


def contact_force_reference(position_i, position_j, velocity_i, velocity_j, omega_i, omega_j,
                            radius_i, radius_j, mass_i, mass_j, youngs_effective, shear_effective,
                            beta, friction, shear, timestep, limit_force=False,
                            tangential_damping=True, wall=False):
    """One contact evaluated step by step in plain NumPy (the oracle).

    For a wall contact pass ``wall=True``: position_j is the closest point on the wall,
    velocity_j the wall velocity, omega_j ignored, R* = R_i and m* = m_i (LIGGGHTS fix wall/gran).
    Returns (force_on_i (3,), torque_on_i (3,), torque_on_j (3,), new_shear (3,), overlap).
    """
    delta = np.asarray(position_i, float) - np.asarray(position_j, float)
    distance = float(np.linalg.norm(delta))
    radius_sum = radius_i if wall else radius_i + radius_j
    overlap = radius_sum - distance
    zero = np.zeros(3)
    if overlap <= 0.0:
        return zero, zero, zero, zero.copy(), overlap
    normal = delta / distance
    if wall:
        effective_radius, effective_mass = radius_i, mass_i
        lever_i, lever_j = radius_i - 0.5 * overlap, 0.0
        omega_j = zero
    else:
        effective_radius = radius_i * radius_j / (radius_i + radius_j)
        effective_mass = mass_i * mass_j / (mass_i + mass_j)
        lever_i, lever_j = radius_i - 0.5 * overlap, radius_j - 0.5 * overlap
    relative_velocity = np.asarray(velocity_i, float) - np.asarray(velocity_j, float)
    normal_speed = float(relative_velocity @ normal)
    tangential_velocity = relative_velocity - normal_speed * normal
    rotation = lever_i * np.asarray(omega_i, float) + lever_j * np.asarray(omega_j, float)
    # contact-point sliding velocity: v_t - (R_i w_i + R_j w_j) x n
    sliding_velocity = tangential_velocity - np.cross(rotation, normal)
    kn, kt, gamma_n, gamma_t = hertz_coefficients(youngs_effective, shear_effective, beta,
                                                  effective_radius, effective_mass, overlap,
                                                  tangential_damping)
    normal_force = kn * overlap - gamma_n * normal_speed
    if limit_force and normal_force < 0.0:
        normal_force = 0.0
    new_shear = np.asarray(shear, float) + sliding_velocity * timestep
    new_shear = new_shear - (new_shear @ normal) * normal
    tangential_force = -kt * new_shear
    spring_force = kt * float(np.linalg.norm(new_shear))
    friction_limit = friction * abs(normal_force)
    if spring_force > friction_limit:
        if spring_force > 0.0:
            tangential_force = tangential_force * (friction_limit / spring_force)
            new_shear = -tangential_force / kt
        else:
            tangential_force = zero
    else:
        tangential_force = tangential_force - gamma_t * sliding_velocity
    force = normal_force * normal + tangential_force
    normal_cross_tangential = np.cross(normal, tangential_force)
    return (force, -lever_i * normal_cross_tangential, -lever_j * normal_cross_tangential,
            new_shear, overlap)


def hertz_contact_time(effective_mass, effective_radius, youngs_effective, impact_speed):
    """Duration of an elastic Hertz impact: 2.87 (m*^2 / (R* Y*^2 v))^(1/5) (Johnson 1985, §11.4)."""
    return 2.87 * (effective_mass ** 2 / (effective_radius * youngs_effective ** 2
                                          * impact_speed)) ** 0.2


def hertz_max_overlap(effective_mass, effective_radius, youngs_effective, impact_speed):
    """Maximum overlap of an elastic Hertz impact: (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5)."""
    return (15.0 * effective_mass * impact_speed ** 2
            / (16.0 * youngs_effective * math.sqrt(effective_radius))) ** 0.4


def hooke_spring(effective_mass, effective_radius, youngs_effective, characteristic_velocity):
    """k_n of LIGGGHTS model hooke: 16/15 sqrt(R*) Y* (15 m* V^2 / (16 sqrt(R*) Y*))^(1/5)
    (LIGGGHTS documentation of pair gran, normal_model_hooke; the kernels' formula is
    fragdem.contact.submodels.normal_hooke)."""
    root_radius = math.sqrt(effective_radius)
    return (16.0 / 15.0 * root_radius * youngs_effective
            * (15.0 * effective_mass * characteristic_velocity ** 2
               / (16.0 * root_radius * youngs_effective)) ** 0.2)


def hooke_contact_time(effective_mass, normal_spring):
    """Duration of an elastic impact on a linear spring k_n: half a period, pi sqrt(m*/k_n),
    whatever the impact speed."""
    return math.pi * math.sqrt(effective_mass / normal_spring)


def hooke_max_overlap(effective_mass, normal_spring, impact_speed):
    """Maximum overlap of an elastic impact on a linear spring: v sqrt(m*/k_n)."""
    return impact_speed * math.sqrt(effective_mass / normal_spring)


def rayleigh_time(radius, density, youngs_modulus, poissons_ratio):
    """Rayleigh wave time pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (Ning & Thornton; LIGGGHTS
    and EDEM time-step guidance), with G = Y / (2 (1 + nu))."""
    shear_modulus = youngs_modulus / (2.0 * (1.0 + poissons_ratio))
    return (math.pi * radius * math.sqrt(density / shear_modulus)
            / (0.1631 * poissons_ratio + 0.8766))
