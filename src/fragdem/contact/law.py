"""The contact law composed of its sub-models, evaluated for one contact (inlined into the pair,
plane-wall and mesh-wall kernels, which all call it the same way).

Order of a contact, as LIGGGHTS 3.8 evaluates its surface models: the normal force (``hertz``,
``hooke`` or ``hooke/hysteresis``, which also give the tangential stiffness and damping),
``limitForce``, the
cohesion, the tangential force (``history`` or ``no_history``), the rolling torque. Each slot
branches on its model's code (:mod:`fragdem.contact.submodels.registry`); a model reads its
parameters from the per-pair table row (type_i, type_j) and the global constants, so the
kernels' arguments do not change when a sub-model is added.

A contact's history beyond the tangential spring is one row of ``contact_history`` (a pair's
row, or a particle's row for one wall): the columns of the normal model from column 0, then
those of the rolling-friction model from the column in ``model`` (ContactModel.kernel_codes).
:func:`load_history` reads them for the law, :func:`store_history` writes what it returns,
:func:`clear_history` cleans them when the contact opens.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .fastmath import CONTACT_FASTMATH
from .submodels.cohesion_sjkr import sjkr2_area, sjkr_area
from .submodels.normal_hertz import hertz_normal
from .submodels.normal_hooke import hooke_normal
from .submodels.normal_hooke_hysteresis import hooke_hysteresis_normal
from .submodels.registry import (GLOBAL_CHARACTERISTIC_VELOCITY, PAIR_ADHESION_STIFFNESS_RATIO,
                                 PAIR_BETA, PAIR_COHESION_ENERGY_DENSITY, PAIR_FRICTION,
                                 PAIR_MAX_ELASTIC_STIFFNESS_RATIO, PAIR_PLASTICITY_DEPTH,
                                 PAIR_ROLLING_FRICTION, PAIR_ROLLING_VISCOUS_DAMPING,
                                 PAIR_SHEAR_EFFECTIVE, PAIR_YOUNGS_EFFECTIVE)
from .submodels.rolling_friction import cdt_torque, spring_torque
from .submodels.tangential_history import history_tangential
from .submodels.tangential_no_history import no_history_tangential

# model codes (the `code` of each declaration in fragdem.contact.submodels)
NORMAL_HERTZ = 0
NORMAL_HOOKE = 1
NORMAL_HOOKE_HYSTERESIS = 3
TANGENTIAL_HISTORY = 0
TANGENTIAL_NO_HISTORY = 1
ROLLING_OFF = 0
ROLLING_CDT = 1
ROLLING_EPSD = 2
ROLLING_EPSD2 = 3
COHESION_OFF = 0
COHESION_SJKR = 1
COHESION_SJKR2 = 2

# positions in the model-code array of the kernels
CODE_NORMAL = 0
CODE_TANGENTIAL = 1
CODE_ROLLING = 2
CODE_COHESION = 3
# the column of the contact history at which the rolling-friction model's columns start
CODE_ROLLING_HISTORY = 4
# its position in the ``model`` tuple of kernel_model (after the characteristic velocity; the
# codes have the positions CODE_* there too)
MODEL_ROLLING_HISTORY = 5


@njit(cache=True, inline="always", error_model="numpy")
def kernel_model(model_codes, model_constants):
    """The ``model`` tuple of :func:`contact_law` from the kernels' arguments: the codes of
    ContactModel.kernel_codes and the characteristic velocity of the global constants
    (ContactModel.kernel_arguments). For model hertz + tangential history without rolling
    friction and cohesion the codes are None: numba compiles a kernel for that case apart (None
    is a type of its own), in which every code is the constant 0 and the other models'
    branches fold away. Every other combination shares one compiled kernel that branches on
    the codes at run time (a kernel per combination was tried: it multiplied the compile
    time of the test suite about fourfold, for a few per cent; docs/architecture.md)."""
    if model_codes is None:
        return (NORMAL_HERTZ, TANGENTIAL_HISTORY, ROLLING_OFF, COHESION_OFF, 0.0, 0)
    return (model_codes[CODE_NORMAL], model_codes[CODE_TANGENTIAL], model_codes[CODE_ROLLING],
            model_codes[CODE_COHESION], model_constants[GLOBAL_CHARACTERISTIC_VELOCITY],
            model_codes[CODE_ROLLING_HISTORY])


@njit(cache=True, inline="always", error_model="numpy")
def load_history(contact_history, at, model):
    """(the normal model's history, the rolling spring (3)) of one contact from its row of the
    contact history (zeros where the models keep none: the row then has no such columns).
    ``at`` is the row's index tuple: (k,) for pair k, (a, column) for particle a's wall
    contact ``column``. The array is indexed at once with the column appended, not through a
    view of the row: a row view cost the settled bed's pair kernel with epsd2 about 8 %
    (docs/performance.md). ``model`` is the tuple of :func:`kernel_model`."""
    normal_history = 0.0
    if model[CODE_NORMAL] == NORMAL_HOOKE_HYSTERESIS:
        normal_history = contact_history[at + (0,)]   # the largest overlap
    rolling_x = 0.0
    rolling_y = 0.0
    rolling_z = 0.0
    if model[CODE_ROLLING] == ROLLING_EPSD or model[CODE_ROLLING] == ROLLING_EPSD2:
        first = np.uint64(model[MODEL_ROLLING_HISTORY])
        rolling_x = contact_history[at + (first,)]
        rolling_y = contact_history[at + (first + np.uint64(1),)]
        rolling_z = contact_history[at + (first + np.uint64(2),)]
    return (normal_history, rolling_x, rolling_y, rolling_z)


@njit(cache=True, inline="always", error_model="numpy")
def store_history(contact_history, at, model, law):
    """Write the history that :func:`contact_law` returned (``law``) into the contact's row
    (``at`` as for :func:`load_history`)."""
    if model[CODE_NORMAL] == NORMAL_HOOKE_HYSTERESIS:
        contact_history[at + (0,)] = law[17]
    if model[CODE_ROLLING] == ROLLING_EPSD or model[CODE_ROLLING] == ROLLING_EPSD2:
        first = np.uint64(model[MODEL_ROLLING_HISTORY])
        contact_history[at + (first,)] = law[12]
        contact_history[at + (first + np.uint64(1),)] = law[13]
        contact_history[at + (first + np.uint64(2),)] = law[14]


@njit(cache=True, inline="always", error_model="numpy")
def clear_history(row):
    """Zero a contact's row of the contact history where it is not zero yet (at most
    MAX_CONTACT_HISTORY columns, written out: numba does not inline a function with a loop
    into a parallel loop)."""
    columns = row.shape[0]
    if columns > 0 and row[0] != 0.0:
        row[0] = 0.0
    if columns > 1 and row[1] != 0.0:
        row[1] = 0.0
    if columns > 2 and row[2] != 0.0:
        row[2] = 0.0
    if columns > 3 and row[3] != 0.0:
        row[3] = 0.0


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def contact_law(model, pair_table, type_i, type_j, normal, overlap, distance, radius_i,
                radius_j, mass_i, mass_j, wall, relative_velocity, rotation, relative_spin,
                effective_radius, effective_mass, shear, history, timestep, rolling_timestep,
                options, scales):
    """One touching contact of the composed model.

    ``model`` = (the codes of the normal, tangential, rolling-friction and cohesion models, the
    characteristic velocity, the rolling model's first history column), from
    :func:`kernel_model`; 3-vectors are tuples: ``normal`` (unit, from the partner to i),
    ``relative_velocity`` = v_i - v_j, ``rotation`` = lever_i * omega_i + lever_j * omega_j
    (for the sliding velocity), ``relative_spin`` = omega_i - omega_j (a wall: omega_i, for the
    rolling torque); ``distance`` is the centre distance (a wall: the distance to the wall).
    ``shear`` and ``history`` are the contact's history (tangential spring; the normal model's
    history and the rolling spring torque, from :func:`load_history`); ``timestep`` is that
    of the tangential spring, 0 when the history must not
    advance (a force evaluation at set-up); ``rolling_timestep`` that of the rolling spring,
    the time step also at set-up (LIGGGHTS 3.8's set-up torque has one increment of the
    rolling spring, which it does not keep; the caller stores the returned spring only when
    the history advances). ``mass_j`` and ``radius_j`` are not read for a wall. ``options`` = (limit_force, tangential_damping); ``scales`` = (elastic, damping)
    scales of the normal force (1, 1 except while an impact of unresolved fragmentation
    unloads with energy dissipation).
    Returns (force on i (3), n x F_t (3), rolling torque on i (3), new shear (3), new rolling
    spring (3), F_n of the normal model (for the impact energy), v_n, the normal model's new
    history).
    """
    normal_code, tangential_code, rolling_code, cohesion_code, characteristic_velocity = \
        model[0], model[1], model[2], model[3], model[4]
    normal_x, normal_y, normal_z = normal
    relative_vx, relative_vy, relative_vz = relative_velocity
    rotation_x, rotation_y, rotation_z = rotation
    relative_wx, relative_wy, relative_wz = relative_spin
    shear_x, shear_y, shear_z = shear
    normal_history, rolling_x, rolling_y, rolling_z = history
    limit_force, tangential_damping = options
    elastic_scale, damping_scale = scales
    normal_speed = relative_vx * normal_x + relative_vy * normal_y + relative_vz * normal_z
    tangential_vx = relative_vx - normal_speed * normal_x
    tangential_vy = relative_vy - normal_speed * normal_y
    tangential_vz = relative_vz - normal_speed * normal_z
    # sliding velocity at the contact point: v_t - (lever_i w_i + lever_j w_j) x n
    sliding_x = tangential_vx - (rotation_y * normal_z - rotation_z * normal_y)
    sliding_y = tangential_vy - (rotation_z * normal_x - rotation_x * normal_z)
    sliding_z = tangential_vz - (rotation_x * normal_y - rotation_y * normal_x)

    youngs_effective = pair_table[type_i, type_j, PAIR_YOUNGS_EFFECTIVE]
    beta = pair_table[type_i, type_j, PAIR_BETA]
    hysteresis_force = 0.0
    if normal_code == NORMAL_HOOKE:
        normal_spring, normal_damping, tangential_spring, tangential_damping_coefficient = \
            hooke_normal(effective_radius, effective_mass, youngs_effective, beta,
                         characteristic_velocity, tangential_damping)
    elif normal_code == NORMAL_HOOKE_HYSTERESIS:
        (hysteresis_force, normal_damping, tangential_spring, tangential_damping_coefficient,
         normal_history) = hooke_hysteresis_normal(
            overlap, normal_history, effective_radius, effective_mass, youngs_effective, beta,
            characteristic_velocity, pair_table[type_i, type_j, PAIR_MAX_ELASTIC_STIFFNESS_RATIO],
            pair_table[type_i, type_j, PAIR_ADHESION_STIFFNESS_RATIO],
            pair_table[type_i, type_j, PAIR_PLASTICITY_DEPTH], tangential_damping)
        # the secant stiffness f / delta (only the rolling models read k_n; ContactModel
        # refuses them with this model, which they were not measured with)
        normal_spring = hysteresis_force / overlap
    else:
        normal_spring, normal_damping, tangential_spring, tangential_damping_coefficient = \
            hertz_normal(overlap, effective_radius, effective_mass, youngs_effective,
                         pair_table[type_i, type_j, PAIR_SHEAR_EFFECTIVE], beta,
                         tangential_damping)
    # F_n = k_n delta - gamma_n v_n; ``scales`` multiply the elastic and damping parts (1 except
    # during the unloading of an impact with energy dissipation in unresolved fragmentation)
    if normal_code == NORMAL_HOOKE_HYSTERESIS:
        # F_n = f - gamma_n v_n; LIGGGHTS 3.8 does not limit it (measured; docs/physics.md)
        normal_force = (elastic_scale * hysteresis_force
                        - damping_scale * normal_damping * normal_speed)
    else:
        normal_force = (elastic_scale * normal_spring * overlap
                        - damping_scale * normal_damping * normal_speed)
        if limit_force and normal_force < 0.0:
            normal_force = 0.0

    # cohesion: an attraction k A along -n (simplified JKR)
    total_normal_force = normal_force
    if cohesion_code != COHESION_OFF:
        area = 0.0
        if cohesion_code == COHESION_SJKR:
            area = sjkr_area(distance, radius_i, radius_j, overlap, wall)
        elif cohesion_code == COHESION_SJKR2:
            area = sjkr2_area(overlap, radius_i if wall else 2.0 * effective_radius)
        total_normal_force = (normal_force
                              - pair_table[type_i, type_j, PAIR_COHESION_ENERGY_DENSITY] * area)

    friction_limit = pair_table[type_i, type_j, PAIR_FRICTION] * abs(normal_force)
    if tangential_code == TANGENTIAL_NO_HISTORY:
        force_tx, force_ty, force_tz = no_history_tangential(
            sliding_x, sliding_y, sliding_z, tangential_damping_coefficient, friction_limit)
    else:
        force_tx, force_ty, force_tz, shear_x, shear_y, shear_z = history_tangential(
            normal_x, normal_y, normal_z, sliding_x, sliding_y, sliding_z, shear_x, shear_y,
            shear_z, timestep, tangential_spring, tangential_damping_coefficient,
            friction_limit)

    rolling_tx = 0.0
    rolling_ty = 0.0
    rolling_tz = 0.0
    if rolling_code != ROLLING_OFF:
        # the relative spin in the tangent plane, w_t = w_r - (w_r . n) n (LIGGGHTS 3.8
        # without torsionTorque)
        spin_normal = relative_wx * normal_x + relative_wy * normal_y + relative_wz * normal_z
        rolling_wx = relative_wx - spin_normal * normal_x
        rolling_wy = relative_wy - spin_normal * normal_y
        rolling_wz = relative_wz - spin_normal * normal_z
        rolling_friction = pair_table[type_i, type_j, PAIR_ROLLING_FRICTION]
        if rolling_code == ROLLING_CDT:
            # (k_n delta without the unloading scale of unresolved fragmentation: the same
            # product as in F_n would be shared with it, and the compiler would then fuse
            # F_n's multiply-adds differently, changing F_n of every model by an ulp)
            rolling_tx, rolling_ty, rolling_tz = cdt_torque(
                rolling_wx, rolling_wy, rolling_wz,
                math.sqrt(relative_wx * relative_wx + relative_wy * relative_wy
                          + relative_wz * relative_wz),
                effective_radius, normal_spring * overlap, rolling_friction)
        else:
            if wall:
                # LIGGGHTS 3.8 turns a wall contact's rolling spring faster than a pair's by
                # the lever over the centre-wall distance, (R - delta/2) / (R - delta)
                # (measured to 1e-13; docs/physics.md)
                wall_factor = (radius_i - 0.5 * overlap) / (radius_i - overlap)
                rolling_wx *= wall_factor
                rolling_wy *= wall_factor
                rolling_wz *= wall_factor
            # the spring is capped at mu_r R* |F_n| (the normal model's force, no cohesion)
            limit = rolling_friction * effective_radius * abs(normal_force)
            if rolling_code == ROLLING_EPSD:
                # k_r = 2.25 k_n mu_r^2 R*^2, C_r = eta_r 2 sqrt(I_r k_r) with
                # 1/I_r = 1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2), I = 2/5 m R^2 (Ai et al.
                # 2011, eqs. 19-23; a wall: I_r = 7/5 m_i R_i^2)
                rolling_stiffness = (2.25 * normal_spring * rolling_friction * rolling_friction
                                     * effective_radius * effective_radius)
                rolling_inertia = 1.4 * mass_i * radius_i * radius_i
                if not wall:
                    partner_inertia = 1.4 * mass_j * radius_j * radius_j
                    rolling_inertia = 1.0 / (1.0 / rolling_inertia + 1.0 / partner_inertia)
                damping_coefficient = (
                    pair_table[type_i, type_j, PAIR_ROLLING_VISCOUS_DAMPING] * 2.0
                    * math.sqrt(rolling_inertia * rolling_stiffness))
            else:
                # k_r = k_t R*^2 (Wensrich & Katterfeld 2012), k_t of the normal model
                rolling_stiffness = tangential_spring * effective_radius * effective_radius
                damping_coefficient = 0.0
            rolling_tx, rolling_ty, rolling_tz, rolling_x, rolling_y, rolling_z = \
                spring_torque(rolling_wx, rolling_wy, rolling_wz, rolling_x, rolling_y,
                              rolling_z, rolling_stiffness, limit, damping_coefficient,
                              rolling_timestep)

    force_x = total_normal_force * normal_x + force_tx
    force_y = total_normal_force * normal_y + force_ty
    force_z = total_normal_force * normal_z + force_tz
    # n x F_t; torque on each sphere = -(R - delta/2) n x F_t
    axis_x = normal_y * force_tz - normal_z * force_ty
    axis_y = normal_z * force_tx - normal_x * force_tz
    axis_z = normal_x * force_ty - normal_y * force_tx
    return (force_x, force_y, force_z, axis_x, axis_y, axis_z, rolling_tx, rolling_ty,
            rolling_tz, shear_x, shear_y, shear_z, rolling_x, rolling_y, rolling_z,
            normal_force, normal_speed, normal_history)
