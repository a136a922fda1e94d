"""The rotation scheme of clumps (fragdem.clumps.integrate, NO_SQUISH) against the closed
forms of the free rigid body: conservation of energy and angular momentum, the stability of
rotation about the largest and smallest principal axes and the instability about the
intermediate one, and the precession rate of a symmetric top."""
import math

import numpy as np

from fragdem.clumps import ClumpTemplate
from fragdem.clumps.integrate import advance_free_clumps
from fragdem.clumps.rotation import rotation_matrices

DENSITY = 2500.0

# four spheres on the x and y axes, none overlapping: three distinct principal moments
ASYMMETRIC = ClumpTemplate(centres=[[2e-3, 0, 0], [-2e-3, 0, 0], [0, 1e-3, 0], [0, -1e-3, 0]],
                           radii=[1e-3, 1e-3, 0.8e-3, 0.8e-3])


def free_clump(template, body_omega, orientation=(1.0, 0.0, 0.0, 0.0)):
    """One clump's state arrays, spinning at ``body_omega`` (principal frame) [rad/s]."""
    inertia = template.principal_inertia(DENSITY)[None, :].copy()
    orientations = np.array([orientation], dtype=np.float64)
    orientations /= np.linalg.norm(orientations)
    momenta = inertia * np.asarray(body_omega, np.float64)[None, :]
    omega = np.einsum("nab,nb->na", rotation_matrices(orientations), momenta / inertia)
    return (np.zeros((1, 3)), np.zeros((1, 3)), orientations, omega, momenta, inertia)


def energy_and_momentum(state):
    _, _, orientations, _, momenta, inertia = state
    energy = 0.5 * float(np.sum(momenta ** 2 / inertia))
    world = np.einsum("nab,nb->na", rotation_matrices(orientations), momenta)[0]
    return energy, world


def test_a_free_asymmetric_clump_conserves_energy_and_angular_momentum():
    moments = ASYMMETRIC.principal_inertia(DENSITY)
    assert moments[0] < moments[1] < moments[2]
    rate = 100.0   # [rad/s]; omega dt = 1e-3, 10^5 steps: 16 turns
    state = free_clump(ASYMMETRIC, rate * np.array([0.6, 0.5, 0.62]),
                       orientation=(0.9, 0.1, -0.3, 0.2))
    energy, momentum = energy_and_momentum(state)
    advance_free_clumps(100_000, 1e-5, *state)
    energy_after, momentum_after = energy_and_momentum(state)
    assert abs(energy_after - energy) / energy < 1e-6
    assert np.linalg.norm(momentum_after - momentum) / np.linalg.norm(momentum) < 1e-6
    # it did turn (a tumbling body, not one at rest)
    assert not np.allclose(state[2][0], np.array([0.9, 0.1, -0.3, 0.2]) / math.sqrt(0.95))


def axis_alignment_history(axis, perturbation=1e-3, rate=100.0, chunks=200, steps=500):
    """cos of the angle between the body-frame angular momentum and principal axis ``axis``
    over 10^5 steps of dt = 1e-5 s, for a spin about that axis slightly perturbed."""
    body_omega = np.full(3, perturbation * rate)
    body_omega[axis] = rate
    state = free_clump(ASYMMETRIC, body_omega)
    history = []
    for _ in range(chunks):
        advance_free_clumps(steps, 1e-5, *state)
        momentum = state[4][0]
        history.append(momentum[axis] / np.linalg.norm(momentum))
    return np.array(history)


def test_rotation_about_the_intermediate_axis_is_unstable_and_about_the_others_stable():
    moments = ASYMMETRIC.principal_inertia(DENSITY)
    # the growth rate of a perturbation about the intermediate axis (Landau & Lifshitz,
    # Mechanics, section 37): omega sqrt((I2 - I1)(I3 - I2) / (I1 I3)); 10^5 steps of 1e-5 s
    # at 100 rad/s are many e-foldings
    growth = 100.0 * math.sqrt((moments[1] - moments[0]) * (moments[2] - moments[1])
                               / (moments[0] * moments[2]))
    assert growth * 1.0 > 20.0
    smallest = axis_alignment_history(0)
    intermediate = axis_alignment_history(1)
    largest = axis_alignment_history(2)
    assert smallest.min() > 0.999
    assert largest.min() > 0.999
    # the body flips: the angular momentum swings over to the opposite end of the axis
    assert intermediate.min() < -0.9


def test_a_symmetric_top_precesses_at_the_closed_form_rate():
    # two equal spheres on the x axis: I_1 (about the axis) < I_2 = I_3
    template = ClumpTemplate(centres=[[-1.5e-3, 0, 0], [1.5e-3, 0, 0]], radii=[1e-3, 1e-3])
    moments = template.principal_inertia(DENSITY)
    assert moments[1] == moments[2] and moments[0] < moments[1]
    state = free_clump(template, [80.0, 30.0, 0.0])
    _, momentum = energy_and_momentum(state)
    direction = momentum / np.linalg.norm(momentum)
    # torque-free symmetric top (Goldstein, Classical Mechanics, section 5.6): the symmetry
    # axis turns about L at |L| / I_perpendicular, at a constant angle; in the body frame the
    # angular velocity turns about the axis at (I_1 - I_perp) / I_perp omega_1
    expected = np.linalg.norm(momentum) / moments[1]
    body_rate = (moments[0] - moments[1]) / moments[1] * 80.0
    timestep, steps, chunks = 1e-5, 200, 100
    angles, body_angles, tilts = [], [], []
    reference = np.cross(direction, [0.0, 0.0, 1.0])
    reference /= np.linalg.norm(reference)
    other = np.cross(direction, reference)
    for _ in range(chunks):
        advance_free_clumps(steps, timestep, *state)
        axis = rotation_matrices(state[2])[0][:, 0]
        tilts.append(float(axis @ direction))
        angles.append(math.atan2(axis @ other, axis @ reference))
        omega_body = state[4][0] / state[5][0]
        body_angles.append(math.atan2(omega_body[2], omega_body[1]))
    times = timestep * steps * np.arange(1, chunks + 1)
    rate = np.polyfit(times, np.unwrap(angles), 1)[0]
    measured_body_rate = np.polyfit(times, np.unwrap(body_angles), 1)[0]
    assert abs(rate - expected) / expected < 1e-5
    assert abs(measured_body_rate - body_rate) / abs(body_rate) < 1e-5
    assert np.ptp(tilts) < 1e-7   # (the splitting error, O(dt^2))
