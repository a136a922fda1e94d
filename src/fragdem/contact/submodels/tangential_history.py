"""Tangential sub-model ``history`` (LIGGGHTS ``tangential history``): an elastic spring of the
accumulated tangential displacement, with viscous damping while it sticks, capped by Coulomb
friction mu |F_n|; when it slides the spring is reset to -F_t / k_t.

LIGGGHTS 3.x documentation of pair gran, tangential_model_history."""
from __future__ import annotations

import math

from numba import njit

from ..fastmath import CONTACT_FASTMATH
from .base import Parameter, SubModel

FRICTION = Parameter("friction", "-", "pair", "coefficientFriction",
                     "coefficient of (sliding) friction mu", low=0.0)

HISTORY = SubModel(
    slot="tangential", name="history", liggghts_name="history", code=0,
    description="spring-dashpot of the accumulated tangential displacement, Coulomb limit",
    source="LIGGGHTS documentation, pair gran tangential history",
    parameters=(FRICTION,), history=("shear_x", "shear_y", "shear_z"),
    history_reverses=(True, True, True))


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def history_tangential(normal_x, normal_y, normal_z, sliding_x, sliding_y, sliding_z, shear_x,
                       shear_y, shear_z, timestep, tangential_spring,
                       tangential_damping_coefficient, friction_limit):
    """(F_t, the new spring) of tangential history; F_t is the force on i."""
    # spring += v_t dt, projected onto the tangent plane
    shear_x += sliding_x * timestep
    shear_y += sliding_y * timestep
    shear_z += sliding_z * timestep
    shear_normal = shear_x * normal_x + shear_y * normal_y + shear_z * normal_z
    shear_x -= shear_normal * normal_x
    shear_y -= shear_normal * normal_y
    shear_z -= shear_normal * normal_z
    force_tx = -tangential_spring * shear_x
    force_ty = -tangential_spring * shear_y
    force_tz = -tangential_spring * shear_z
    shear_squared = shear_x * shear_x + shear_y * shear_y + shear_z * shear_z
    # |F_t| = k_t |spring| > mu |F_n|, compared squared: the root only when sliding
    if tangential_spring * tangential_spring * shear_squared > friction_limit * friction_limit:
        # Coulomb sliding: scale the force to mu |F_n|, reset the spring to -F_t / k_t
        if shear_squared > 0.0:
            ratio = friction_limit / (tangential_spring * math.sqrt(shear_squared))
            force_tx *= ratio
            force_ty *= ratio
            force_tz *= ratio
            shear_x = -force_tx / tangential_spring
            shear_y = -force_ty / tangential_spring
            shear_z = -force_tz / tangential_spring
        else:
            force_tx = 0.0
            force_ty = 0.0
            force_tz = 0.0
    else:
        force_tx -= tangential_damping_coefficient * sliding_x
        force_ty -= tangential_damping_coefficient * sliding_y
        force_tz -= tangential_damping_coefficient * sliding_z
    return force_tx, force_ty, force_tz, shear_x, shear_y, shear_z
