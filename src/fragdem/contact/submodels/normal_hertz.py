"""Normal sub-model ``hertz`` (LIGGGHTS ``model hertz``) and ``hertz/fragmentation/bruchmueller``
(the same force, plus the Bruchmueller fragmentation stage of the seed document).

LIGGGHTS 3.x documentation of pair gran, normal_model_hertz:
  s = sqrt(R* delta), k_n = 4/3 Y* s, S_n = 2 Y* s, k_t = S_t = 8 G* s,
  gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*), gamma_t = -2 sqrt(5/6) beta sqrt(S_t m*),
  beta = ln(e) / sqrt(ln(e)^2 + pi^2), F_n = k_n delta - gamma_n v_n.
"""
from __future__ import annotations

import math

from numba import njit

from ..fastmath import CONTACT_FASTMATH
from .base import Parameter, SubModel

SQRT_FIVE_SIXTHS = math.sqrt(5.0 / 6.0)

YOUNGS_MODULUS = Parameter("youngs_modulus", "Pa", "material", "youngsModulus",
                           "Young's modulus Y of the material", low=0.0, low_open=True)
POISSONS_RATIO = Parameter("poissons_ratio", "-", "material", "poissonsRatio",
                           "Poisson's ratio nu (isotropic elastic solid)", low=-1.0, high=0.5,
                           low_open=True, high_open=False)
# (nu = 0.5, an incompressible solid, is allowed: every use is finite there, E / (1 - nu^2) and
# 2 (2 - nu) (1 + nu) / E of the effective moduli, G = E / (2 (1 + nu)) of the Rayleigh time;
# none divides by 1 - 2 nu)
# e = 0 would make ln(e) infinite in the damping coefficient; e > 1 creates energy
RESTITUTION = Parameter("restitution", "-", "pair", "coefficientRestitution",
                        "coefficient of restitution e", low=0.0, high=1.0, low_open=True)

_HERTZ = dict(
    slot="normal", code=0, parameters=(YOUNGS_MODULUS, POISSONS_RATIO, RESTITUTION),
    source="LIGGGHTS documentation, pair gran model hertz",
)
HERTZ = SubModel(name="hertz", liggghts_name="hertz",
                 description="Hertz elastic force with viscous damping (Di Renzo & Di Maio 2004)",
                 **_HERTZ)
HERTZ_BRUCHMUELLER = SubModel(
    name="hertz/fragmentation/bruchmueller", liggghts_name="hertz/fragmentation/bruchmueller",
    description="the Hertz force, and particles that break (Bruchmueller et al. 2011; seed "
                "document)", fragmentation="bruchmueller", **_HERTZ)


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def hertz_normal(overlap, effective_radius, effective_mass, youngs_effective, shear_effective,
                 beta, tangential_damping):
    """(k_n, gamma_n, k_t, gamma_t) of LIGGGHTS model hertz for an overlap > 0: the force is
    F_n = k_n delta - gamma_n v_n (fragdem.contact.law)."""
    # s = sqrt(R* delta), kn = 4/3 Y* s, Sn = 2 Y* s, kt = St = 8 G* s
    root = math.sqrt(effective_radius * overlap)
    stiffness_sn = 2.0 * youngs_effective * root
    normal_spring = 4.0 / 3.0 * youngs_effective * root
    tangential_spring = 8.0 * shear_effective * root
    # gamma = -2 sqrt(5/6) beta sqrt(S m*)
    normal_damping = -2.0 * SQRT_FIVE_SIXTHS * beta * math.sqrt(stiffness_sn * effective_mass)
    tangential_damping_coefficient = 0.0
    if tangential_damping:
        tangential_damping_coefficient = (-2.0 * SQRT_FIVE_SIXTHS * beta
                                          * math.sqrt(tangential_spring * effective_mass))
    return normal_spring, normal_damping, tangential_spring, tangential_damping_coefficient
