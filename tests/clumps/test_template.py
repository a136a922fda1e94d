"""ClumpTemplate: the mass properties of a union of spheres against independent integrals,
its principal frame, and its refusal of bad input."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

import fragdem
from fragdem.clumps.template import sphere_mass

DENSITY = 2500.0


def test_a_template_of_one_sphere_has_the_spheres_mass_and_inertia_exactly():
    template = fragdem.ClumpTemplate(centres=[[1e-3, -2e-3, 5e-4]], radii=[1e-3])
    assert not template.overlapping and template.inertia_error == 0.0
    assert np.array_equal(template.centres, np.zeros((1, 3)))
    mass = DENSITY * 4.0 / 3.0 * math.pi * 1e-3 ** 3   # as Simulation.add_particles
    assert template.mass(DENSITY) == mass
    assert np.array_equal(template.principal_inertia(DENSITY),
                          np.full(3, 0.4 * mass * 1e-3 * 1e-3))


def test_spheres_apart_give_the_parallel_axis_sums_in_principal_axes():
    rng = np.random.default_rng(3)
    centres = np.array([[0, 0, 0], [3e-3, 0, 0], [0, 2.5e-3, 1e-3], [1e-3, 1e-3, -3e-3]])
    radii = np.array([1e-3, 0.8e-3, 0.6e-3, 1.2e-3])
    template = fragdem.ClumpTemplate(centres=centres, radii=radii)
    assert not template.overlapping
    masses = np.array([sphere_mass(DENSITY, r) for r in radii])
    centre = (masses[:, None] * centres).sum(axis=0) / masses.sum()
    # the inertia tensor about the centre of mass, sphere by sphere (Steiner)
    tensor = np.zeros((3, 3))
    for m, r, c in zip(masses, radii, centres):
        d = c - centre
        tensor += 0.4 * m * r * r * np.eye(3) + m * (d @ d * np.eye(3) - np.outer(d, d))
    expected = np.linalg.eigvalsh(tensor)
    assert template.mass(DENSITY) == pytest.approx(masses.sum(), rel=1e-15)
    assert np.allclose(template.principal_inertia(DENSITY), expected, rtol=1e-12, atol=0)
    assert np.allclose(DENSITY * template.principal_inertia_per_density, expected, rtol=1e-12, atol=0)
    assert template.volume == pytest.approx(4.0 / 3.0 * math.pi * np.sum(radii ** 3),
                                            rel=1e-15)
    assert np.allclose(template.input_centre_of_mass, centre, rtol=0, atol=1e-18)
    # the body frame is principal: the tensor of the stored centres is diagonal
    body = np.zeros((3, 3))
    for m, r, b in zip(masses, radii, template.centres):
        body += 0.4 * m * r * r * np.eye(3) + m * (b @ b * np.eye(3) - np.outer(b, b))
    assert np.abs(body - np.diag(np.diag(body))).max() < 1e-12 * expected.max()
    assert np.allclose(np.linalg.norm(template.centres, axis=1),
                       np.linalg.norm(centres - centre, axis=1), rtol=1e-12, atol=0)
    # a rotated copy has the same principal moments
    angle = rng.uniform(0, 2 * math.pi)
    turn = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle),
                                                               math.cos(angle), 0], [0, 0, 1]])
    turned = fragdem.ClumpTemplate(centres=centres @ turn.T, radii=radii)
    assert np.allclose(turned.principal_inertia(DENSITY), expected, rtol=1e-12, atol=0)
    assert np.linalg.det(template.input_rotation) == pytest.approx(1.0, abs=1e-12)


def axisymmetric_union(centres_x, radii):
    """Volume, centre of mass x and the moments of inertia per unit density (about the axis,
    and about a perpendicular axis through the centre of mass) of a union of spheres on the
    x axis, by adaptive quadrature over its profile rho(x) = max_k sqrt(r_k^2 - (x - x_k)^2)
    (discs: area pi rho^2, axial moment pi rho^4 / 2, diametral moment pi rho^4 / 4)."""
    def rho2(x):
        return max(max(r * r - (x - c) ** 2, 0.0) for c, r in zip(centres_x, radii))

    low = min(c - r for c, r in zip(centres_x, radii))
    high = max(c + r for c, r in zip(centres_x, radii))
    # the profile has a kink where two spheres' surfaces cross
    (c1, c2), (r1, r2) = centres_x, radii
    kink = 0.5 * (c1 + c2) + (r1 * r1 - r2 * r2) / (2.0 * (c2 - c1))
    points = [kink]

    def integral(f):
        return quad(f, low, high, points=points, epsabs=0, epsrel=1e-13, limit=200)[0]

    volume = integral(lambda x: math.pi * rho2(x))
    centre = integral(lambda x: math.pi * rho2(x) * x) / volume
    axial = integral(lambda x: 0.5 * math.pi * rho2(x) ** 2)
    perpendicular = integral(lambda x: math.pi * (0.25 * rho2(x) ** 2
                                                  + (x - centre) ** 2 * rho2(x)))
    return volume, centre, axial, perpendicular


def test_overlapping_spheres_match_an_independent_integral_within_the_reported_error():
    centres_x, radii = (0.0, 1.2e-3), (1e-3, 0.7e-3)
    # any orientation of the pair: the template integrates along the x axis of its input
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    template = fragdem.ClumpTemplate(centres=np.outer(centres_x, axis), radii=radii)
    volume, centre, axial, perpendicular = axisymmetric_union(centres_x, radii)
    assert template.overlapping
    assert 0.0 < template.volume_error < 1e-3 and 0.0 < template.inertia_error < 1e-3
    assert abs(template.volume - volume) <= template.volume_error * volume
    moments = template.principal_inertia_per_density
    # (the two equal moments are the perpendicular ones; the axial one is the smallest)
    largest = moments.max()
    assert abs(moments[0] - axial) <= template.inertia_error * largest
    assert abs(moments[1] - perpendicular) <= template.inertia_error * largest
    assert abs(moments[2] - perpendicular) <= template.inertia_error * largest
    assert np.linalg.norm(template.input_centre_of_mass - centre * axis) < 1e-3 * 1e-3
    # the lens the two share is counted once: less than the two spheres' volumes
    assert volume < 4.0 / 3.0 * math.pi * sum(r ** 3 for r in radii) * 0.95
    assert template.mass(DENSITY) == pytest.approx(DENSITY * template.volume, rel=1e-15)


@pytest.mark.parametrize("centres, radii, message", [
    ([[0, 0, 0]], [0.0], r"radius = 0\.0 \(sphere 0\) is out of range: must be > 0"),
    ([[0, 0, 0], [1, 0, 0]], [1e-3, -1e-3], r"radius = -0\.001 \(sphere 1\)"),
    ([[0, 0, 0], [1, 0, 0]], [1e-3], r"radii has shape \(1,\): must be \(2,\)"),
    ([[0, 0], [1, 0]], [1e-3, 1e-3], r"centres has shape \(2, 2\): must be \(n, 3\)"),
    ([[0, 0, float("nan")]], [1e-3], "centres must be finite"),
    ([[0, 0, 0]], [float("inf")], r"radius = inf"),
])
def test_bad_templates_are_refused_naming_the_parameter(centres, radii, message):
    with pytest.raises(fragdem.ValidationError, match=message):
        fragdem.ClumpTemplate(centres=centres, radii=radii)


def test_bad_quadrature_settings_are_refused():
    with pytest.raises(fragdem.ValidationError, match="samples = 1000 .* power of 2"):
        fragdem.ClumpTemplate(centres=[[0, 0, 0], [1e-3, 0, 0]], radii=[1e-3, 1e-3],
                              samples=1000)


def test_random_orientations_are_uniform_over_the_rotations():
    from fragdem.clumps import random_orientations
    quaternions = random_orientations(20000, seed=4)
    assert quaternions.shape == (20000, 4)
    assert np.allclose(np.linalg.norm(quaternions, axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.array_equal(quaternions, random_orientations(20000, seed=4))
    # the rotation angle of a uniform rotation has the density (1 - cos t) / pi on [0, pi]
    # (Miles, Biometrika 52 (1965) 636): mean pi/2 + 2/pi; a rotated axis is uniform on the
    # sphere: mean 0, mean square 1/3 for each component
    angles = 2.0 * np.arccos(np.minimum(np.abs(quaternions[:, 0]), 1.0))
    assert angles.mean() == pytest.approx(math.pi / 2.0 + 2.0 / math.pi, abs=0.02)
    w, x, y, z = quaternions.T
    rotated_z = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), w * w - x * x - y * y + z * z])
    assert np.abs(rotated_z.mean(axis=1)).max() < 0.02
    assert np.allclose((rotated_z ** 2).mean(axis=1), 1.0 / 3.0, rtol=0, atol=0.01)
    with pytest.raises(fragdem.ValidationError, match="count"):
        random_orientations(-1, seed=1)


def test_a_template_whose_mass_properties_overflow_is_refused():
    with pytest.raises(fragdem.ValidationError, match="overflows"):
        fragdem.ClumpTemplate(centres=[[0, 0, 0], [1e300, 0, 0]], radii=[1e300, 1.0])
