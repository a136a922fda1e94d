"""Rolling-resistance sub-models ``cdt``, ``epsd`` and ``epsd2`` (LIGGGHTS 3.8
``rolling_friction cdt|epsd|epsd2``): a torque that opposes the relative rolling of the two
surfaces, w_r = w_i - w_j (a wall: w_i), with the rolling friction coefficient mu_r.

LIGGGHTS 3.x documentation of pair gran, rolling_model_cdt / epsd / epsd2; Ai, Chen, Rotter &
Ooi, Powder Technology 206 (2011) 269-282 (model types A and C); Wensrich & Katterfeld, Powder
Technology 217 (2012) 409-417:
  cdt   (constant directional torque): M_r = -mu_r (k_n delta) R* w_t / |w_r|;
  epsd  (elastic-plastic spring-dashpot): a spring M_r += -k_r w_t dt with
        k_r = 2.25 k_n mu_r^2 R*^2, capped at mu_r R* |F_n|, plus a viscous part
        -eta_r 2 sqrt(I_r k_r) w_t while the spring is not at the cap;
  epsd2 : the same spring with k_r = k_t R*^2 and no viscous part;
with w_t = w_r - (w_r . n) n the relative spin in the tangent plane, F_n the normal model's
force (no cohesion). The details (which |w_r|, the wall factor of the spring rate, the
inertia I_r) are those LIGGGHTS 3.8 computes, measured against it (docs/physics.md).
"""
from __future__ import annotations

import math

from numba import njit

from ..fastmath import CONTACT_FASTMATH
from .base import Parameter, SubModel

ROLLING_FRICTION = Parameter(
    "rolling_friction", "-", "pair", "coefficientRollingFriction",
    "coefficient of rolling friction mu_r (lever of the normal force / R*)", low=0.0)
ROLLING_VISCOUS_DAMPING = Parameter(
    "rolling_viscous_damping", "-", "pair", "coefficientRollingViscousDamping",
    "rolling viscous damping ratio eta_r of epsd", low=0.0)

_SPRING_HISTORY = ("rolling_torque_x", "rolling_torque_y", "rolling_torque_z")
# (the spring torque is that of the owner relative to the partner)
_SPRING_REVERSES = (True, True, True)

CDT = SubModel(
    slot="rolling_friction", name="cdt", liggghts_name="cdt", code=1,
    description="constant directional torque mu_r k_n delta R* against the relative rolling",
    source="LIGGGHTS documentation, rolling_friction cdt; Ai et al. 2011 (model A)",
    parameters=(ROLLING_FRICTION,))
EPSD = SubModel(
    slot="rolling_friction", name="epsd", liggghts_name="epsd", code=2,
    description="elastic-plastic spring-dashpot torque, k_r = 2.25 k_n mu_r^2 R*^2, "
                "capped at mu_r R* |F_n|",
    source="LIGGGHTS documentation, rolling_friction epsd; Ai et al. 2011 (model C)",
    parameters=(ROLLING_FRICTION, ROLLING_VISCOUS_DAMPING), history=_SPRING_HISTORY,
    history_reverses=_SPRING_REVERSES)
EPSD2 = SubModel(
    slot="rolling_friction", name="epsd2", liggghts_name="epsd2", code=3,
    description="elastic-plastic spring torque, k_r = k_t R*^2, capped at mu_r R* |F_n|",
    source="LIGGGHTS documentation, rolling_friction epsd2; Wensrich & Katterfeld 2012",
    parameters=(ROLLING_FRICTION,), history=_SPRING_HISTORY,
    history_reverses=_SPRING_REVERSES)


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def cdt_torque(rolling_wx, rolling_wy, rolling_wz, spin_magnitude, effective_radius,
               elastic_normal_force, rolling_friction):
    """Rolling torque on i of cdt: -mu_r (k_n delta) R* w_t / |w_r|, w_t the relative spin in
    the tangent plane, |w_r| the magnitude of the whole relative spin (LIGGGHTS 3.8 divides by
    it, not by |w_t| as its documentation writes: a contact that also spins about its normal
    resists rolling less), k_n delta the elastic part of the normal force."""
    if spin_magnitude == 0.0:
        return 0.0, 0.0, 0.0
    scale = -rolling_friction * elastic_normal_force * effective_radius / spin_magnitude
    return scale * rolling_wx, scale * rolling_wy, scale * rolling_wz


@njit(cache=True, inline="always", error_model="numpy", fastmath=CONTACT_FASTMATH)
def spring_torque(relative_wx, relative_wy, relative_wz, torque_x, torque_y, torque_z,
                  rolling_stiffness, limit, damping_coefficient, timestep):
    """(rolling torque on i, the new spring torque) of epsd / epsd2: the spring grows by
    -k_r w_r dt and is capped at ``limit``; the viscous part -C_r w_r acts while it is not."""
    torque_x -= rolling_stiffness * relative_wx * timestep
    torque_y -= rolling_stiffness * relative_wy * timestep
    torque_z -= rolling_stiffness * relative_wz * timestep
    squared = torque_x * torque_x + torque_y * torque_y + torque_z * torque_z
    # The cap, without a branch: in a bed at rest about half of the springs sit at the cap, in
    # an order no branch predictor learns (the branch cost the settled bed's pair kernel with
    # epsd2 about 6 %; docs/performance.md). The ratio is computed for every contact and the
    # test reads it, so that the compiler cannot sink the root and the division back into a
    # branch; a zero spring gives inf (or nan with a zero cap): no cap.
    cap_ratio = limit / math.sqrt(squared)
    capped = cap_ratio < 1.0
    ratio = cap_ratio if capped else 1.0
    damping = 0.0 if capped else damping_coefficient
    torque_x *= ratio
    torque_y *= ratio
    torque_z *= ratio
    return (torque_x - damping * relative_wx, torque_y - damping * relative_wy,
            torque_z - damping * relative_wz, torque_x, torque_y, torque_z)
