"""Normal sub-model ``hooke/hysteresis`` (LIGGGHTS 3.8 ``model hooke/hysteresis``): the
elastic-plastic spring of Walton & Braun (1986) with the adhesive branch of Luding (2008), on top
of the ``hooke`` spring and dashpot.

Walton & Braun, J. Rheol. 30 (1986) 949; Luding, Granular Matter 10 (2008) 235 (the figure and
the two equations of LIGGGHTS' documentation of hooke/hysteresis); measured against LIGGGHTS 3.8
in single contacts (validation/liggghts_reference.py; docs/physics.md):
  k1 = k_n of model hooke (characteristicVelocity), the loading stiffness;
  k2^ = coefficientMaxElasticStiffness k1, k_c = coefficientAdhesionStiffness k1;
  delta*_max = k2^ / (k2^ - k1) phi_f 2 R* (phi_f = coefficientPlasticityDepth; a wall: R* = R);
  k2 = k1 + (k2^ - k1) delta_max / delta*_max for delta_max < delta*_max, else k2^;
  delta_0 = (1 - k1/k2) min(delta_max, delta*_max), the overlap where the unloading force is 0;
  f = k1 delta                 on first loading (delta = delta_max < delta*_max),
      k2 (delta - delta_0)     on un- and reloading, and beyond delta*_max (elastic there),
      -k_c delta               where k2 (delta - delta_0) would fall below it (adhesion);
  F_n = f - gamma_n v_n with gamma_n of model hooke; k_t, gamma_t those of hooke.
delta_max, the largest overlap of the contact, is its history. On the adhesive branch it is
lowered, so that the unloading line k2(delta_max) (delta - delta_0) meets -k_c delta at the
present overlap: with a = (k2^ - k1) / delta*_max that is the root of
a D^2 - a delta D - (k1 + k_c) delta = 0 (LIGGGHTS 3.8, measured to 1e-16; Luding's
delta_max = (k2 + k_c)/(k2 - k1) delta with k2 held fixed differs by 1e-4 of the force).
LIGGGHTS 3.8 does not apply limitForce to this model (measured): the force may be attractive.
"""
from __future__ import annotations

import math

from numba import njit

from ..fastmath import CONTACT_FASTMATH
from .base import Parameter, SubModel
from .normal_hertz import POISSONS_RATIO, RESTITUTION, YOUNGS_MODULUS
from .normal_hooke import CHARACTERISTIC_VELOCITY, hooke_normal

MAX_ELASTIC_STIFFNESS_RATIO = Parameter(
    "max_elastic_stiffness_ratio", "-", "pair", "coefficientMaxElasticStiffness",
    "largest un-/reloading stiffness k2^ as a multiple of the loading stiffness k1 (> 1: "
    "plastic loading)", low=1.0, low_open=True)
ADHESION_STIFFNESS_RATIO = Parameter(
    "adhesion_stiffness_ratio", "-", "pair", "coefficientAdhesionStiffness",
    "adhesion stiffness k_c as a multiple of the loading stiffness k1 (0: no adhesion)",
    low=0.0)
PLASTICITY_DEPTH = Parameter(
    "plasticity_depth", "-", "pair", "coefficientPlasticityDepth",
    "plastic flow depth phi_f, a fraction of 2 R*: sets the overlap delta*_max beyond which "
    "the contact is elastic", low=0.0, low_open=True)

HOOKE_HYSTERESIS = SubModel(
    slot="normal", name="hooke/hysteresis", liggghts_name="hooke/hysteresis", code=3,
    description="hooke's spring for loading, a stiffer one for un- and reloading (plastic "
                "hysteresis, Walton & Braun) and an adhesive branch -k_c delta (Luding)",
    source="LIGGGHTS documentation, pair gran model hooke/hysteresis; Walton & Braun 1986; "
           "Luding 2008",
    parameters=(YOUNGS_MODULUS, POISSONS_RATIO, RESTITUTION, CHARACTERISTIC_VELOCITY,
                MAX_ELASTIC_STIFFNESS_RATIO, ADHESION_STIFFNESS_RATIO, PLASTICITY_DEPTH),
    history=("max_overlap",), history_reverses=(False,))


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def hooke_hysteresis_normal(overlap, max_overlap, effective_radius, effective_mass,
                            youngs_effective, beta, characteristic_velocity,
                            max_stiffness_ratio, adhesion_ratio, plasticity_depth,
                            tangential_damping):
    """(elastic force f, gamma_n, k_t, gamma_t, new largest overlap) of LIGGGHTS model
    hooke/hysteresis for an overlap > 0 and the contact's largest overlap so far (0: new
    contact); the force is F_n = f - gamma_n v_n (fragdem.contact.law)."""
    loading_stiffness, normal_damping, tangential_spring, tangential_damping_coefficient = \
        hooke_normal(effective_radius, effective_mass, youngs_effective, beta,
                     characteristic_velocity, tangential_damping)
    max_stiffness = max_stiffness_ratio * loading_stiffness
    adhesion_stiffness = adhesion_ratio * loading_stiffness
    # delta*_max = k2^ / (k2^ - k1) phi_f 2 R* (LIGGGHTS documentation, hooke/hysteresis eq. 1)
    plastic_limit = (max_stiffness / (max_stiffness - loading_stiffness) * plasticity_depth
                     * 2.0 * effective_radius)
    max_overlap = max(max_overlap, overlap)
    # k2(delta_max): k1 + (k2^ - k1) delta_max / delta*_max below delta*_max, else k2^
    # (LIGGGHTS documentation, hooke/hysteresis eq. 2)
    if max_overlap >= plastic_limit:
        unloading_stiffness = max_stiffness
        plastic_overlap = (1.0 - loading_stiffness / max_stiffness) * plastic_limit
    else:
        unloading_stiffness = (loading_stiffness + (max_stiffness - loading_stiffness)
                               * max_overlap / plastic_limit)
        plastic_overlap = (1.0 - loading_stiffness / unloading_stiffness) * max_overlap
    unloading_force = unloading_stiffness * (overlap - plastic_overlap)
    loading_force = loading_stiffness * overlap
    adhesion_force = -adhesion_stiffness * overlap
    if unloading_force >= loading_force and max_overlap < plastic_limit:
        # first loading (Walton & Braun): along k1
        elastic_force = loading_force
    elif unloading_force <= adhesion_force:
        # the adhesive branch (Luding 2008); delta_max drops so that the unloading line
        # k2(D) (delta - delta_0(D)) passes through (delta, -k_c delta): the positive root of
        # a D^2 - a delta D - (k1 + k_c) delta = 0, a = (k2^ - k1) / delta*_max (measured)
        elastic_force = adhesion_force
        slope = (max_stiffness - loading_stiffness) / plastic_limit
        max_overlap = (slope * overlap + math.sqrt(
            slope * slope * overlap * overlap
            + 4.0 * slope * (loading_stiffness + adhesion_stiffness) * overlap)) / (2.0 * slope)
    else:
        # un- and reloading (Walton & Braun)
        elastic_force = unloading_force
    return (elastic_force, normal_damping, tangential_spring, tangential_damping_coefficient,
            max_overlap)
