"""Tests of fragdem.fragmentation.placement (insertion, velocities, growth)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fragdem.errors import ValidationError
from fragdem.fragmentation.placement import (
    DEFAULT_GROWTH_RATE, fragment_inertia_tensor, fragment_velocities, growth_radius_step,
    growth_radius_step_into, place_fragments, unit_ball_arrangement)
from fragdem.fragmentation.size_distribution import breakage_indices, resolved_fragment_masses

EPS = np.finfo(float).eps

radii = st.floats(1e-4, 1e-1)
densities = st.floats(500.0, 8000.0)
coordinates = st.floats(-1.0, 1.0)
positions = st.tuples(coordinates, coordinates, coordinates)
velocity_components = st.floats(-10.0, 10.0)
velocities = st.tuples(velocity_components, velocity_components, velocity_components)
angular_components = st.floats(-1e4, 1e4)
angular_velocities = st.tuples(angular_components, angular_components, angular_components)


@st.composite
def fragment_mass_sets(draw, parent_mass):
    """Either the masses of resolved_fragment_masses or arbitrary masses of wide spread."""
    if draw(st.booleans()):
        t10, _, _ = breakage_indices(draw(st.floats(0.0, 1.0)), draw(st.floats(0.0, 100.0)))
        result = resolved_fragment_masses(parent_mass, 1.0, t10, draw(st.integers(2, 80)),
                                          draw(st.sampled_from(["lump", "ledger"])))
        return result.masses
    weights = np.array(draw(st.lists(st.floats(1e-3, 1.0), min_size=1, max_size=80)))
    return parent_mass * weights / weights.sum()


def _check_placement(parent_position, parent_radius, masses, free_radius, placed, insertion_radius):
    total_mass = masses.sum()
    assert placed.shape == (masses.size, 3)
    assert insertion_radius > 0.0
    relative = placed - parent_position
    offset = np.sqrt(np.einsum("ij,ij->i", relative, relative))
    # Containment: every fragment sphere inside the free ball.
    assert np.all(offset + insertion_radius <= free_radius)
    # No sibling overlap.
    if masses.size > 1:
        difference = placed[:, None, :] - placed[None, :, :]
        distance = np.sqrt(np.einsum("ijk,ijk->ij", difference, difference))
        np.fill_diagonal(distance, np.inf)
        assert distance.min() >= 2.0 * insertion_radius
    # Mass-weighted centre = parent centre; round-off of 1e-12 R plus the representation limit of
    # the absolute coordinates (one ulp of |x_p| per coordinate).
    # (measured on the offsets, which subtract exactly (Sterbenz), so that the test's own sum
    # over the fragments does not add N ulps of |x_p| to what is measured)
    centroid_error = np.linalg.norm(masses @ relative / total_mass)
    assert centroid_error <= 1e-12 * parent_radius + 4 * EPS * np.abs(parent_position).max()
    # Inertia bound: largest eigenvalue <= parent's 2/5 M R^2.
    inertia = fragment_inertia_tensor(placed, masses, insertion_radius, parent_position)
    assert np.linalg.eigvalsh(inertia)[-1] <= 0.4 * total_mass * parent_radius ** 2 * (1 + 1e-12)
    return centroid_error


@given(data=st.data(), radius=radii, density=densities, position=positions,
       free_fraction=st.floats(0.3, 1.0), rotate=st.booleans(), seed=st.integers(0, 2 ** 32))
@settings(max_examples=150, deadline=None)
def test_placement_invariants(data, radius, density, position, free_fraction, rotate, seed):
    parent_mass = density * 4.0 / 3.0 * math.pi * radius ** 3
    masses = data.draw(fragment_mass_sets(parent_mass))
    parent_position = np.array(position)
    free_radius = free_fraction * radius
    rng = np.random.default_rng(seed) if rotate else None
    placed, insertion_radius = place_fragments(parent_position, radius, masses, free_radius, rng)
    _check_placement(parent_position, radius, masses, free_radius, placed, insertion_radius)


@given(data=st.data(), radius=radii, density=densities, position=positions, velocity=velocities,
       angular_velocity=angular_velocities)
@settings(max_examples=150, deadline=None)
def test_velocities_conserve_momentum_and_bound_energy(data, radius, density, position, velocity,
                                                        angular_velocity):
    masses = data.draw(fragment_mass_sets(density * 4.0 / 3.0 * math.pi * radius ** 3))
    # Ledger fines leave the DEM: the fragments in the DEM carry the mass M = sum m_k.
    parent_mass = masses.sum()
    parent_position = np.array(position)
    placed, insertion_radius = place_fragments(parent_position, radius, masses)
    v_parent, w_parent = np.array(velocity), np.array(angular_velocity)
    v_frag, w_frag = fragment_velocities(v_parent, w_parent, placed, parent_position)
    assert v_frag.shape == w_frag.shape == (masses.size, 3)
    np.testing.assert_array_equal(w_frag, np.tile(w_parent, (masses.size, 1)))
    np.testing.assert_allclose(v_frag, v_parent + np.cross(w_parent, placed - parent_position))
    # Linear momentum: the error comes from the centroid error times |w| and round-off of v.
    speed_scale = np.linalg.norm(v_parent) + np.linalg.norm(w_parent) * radius
    centroid_tolerance = 1e-12 * radius + 4 * EPS * np.abs(parent_position).max()
    momentum_error = np.linalg.norm(masses @ v_frag - parent_mass * v_parent)
    assert momentum_error <= parent_mass * (1e-12 * speed_scale
                                            + np.linalg.norm(w_parent) * centroid_tolerance)
    # Kinetic energy (translation + rotation of the fragment spheres) <= the parent's.
    spin_inertia = 0.4 * masses * insertion_radius ** 2
    fragment_energy = 0.5 * np.sum(masses * np.einsum("ij,ij->i", v_frag, v_frag)) \
        + 0.5 * np.sum(spin_inertia * np.einsum("ij,ij->i", w_frag, w_frag))
    parent_energy = 0.5 * parent_mass * v_parent @ v_parent \
        + 0.5 * 0.4 * parent_mass * radius ** 2 * w_parent @ w_parent
    assert fragment_energy <= parent_energy * (1 + 1e-9) + 1e-300


@pytest.mark.parametrize("count, minimum_ratio", [(2, 0.4999), (3, 0.46), (4, 0.44), (10, 0.34),
                                                  (20, 0.27), (50, 0.19), (80, 0.155)])
def test_insertion_radius_quality_for_equal_masses(count, minimum_ratio):
    placed, insertion_radius = place_fragments([0.0, 0.0, 0.0], 1.0, np.ones(count))
    assert insertion_radius >= minimum_ratio
    _check_placement(np.zeros(3), 1.0, np.ones(count), 1.0, placed, insertion_radius)


def test_insertion_radius_quality_for_resolved_fragments():
    for t10 in (0.0, 0.2, 0.5, 1.0):
        masses = resolved_fragment_masses(1.0, 2.0, t10, 50).masses
        _, insertion_radius = place_fragments([0.0, 0.0, 0.0], 1.0, masses)
        assert insertion_radius >= 0.15


def test_free_radius_scales_the_arrangement():
    masses = np.ones(10)
    full, r_full = place_fragments([0.0, 0.0, 0.0], 1.0, masses)
    half, r_half = place_fragments([0.0, 0.0, 0.0], 1.0, masses, free_radius=0.5)
    assert r_half == pytest.approx(0.5 * r_full, rel=1e-12)
    np.testing.assert_allclose(half, 0.5 * full, rtol=1e-12, atol=1e-15)


def test_single_fragment_sits_at_the_parent_centre():
    placed, insertion_radius = place_fragments([1.0, 2.0, 3.0], 0.1, [5.0], free_radius=0.08)
    np.testing.assert_array_equal(placed, [[1.0, 2.0, 3.0]])
    assert 0.08 * (1 - 1e-8) < insertion_radius < 0.08


def test_placement_is_deterministic_and_rotation_only_turns_it():
    masses = np.linspace(1.0, 3.0, 17)
    first, r_first = place_fragments([0.1, 0.2, 0.3], 0.01, masses)
    second, r_second = place_fragments([0.1, 0.2, 0.3], 0.01, masses)
    np.testing.assert_array_equal(first, second)
    assert r_first == r_second
    turned_a, r_a = place_fragments([0.1, 0.2, 0.3], 0.01, masses, rng=np.random.default_rng(4))
    turned_b, _ = place_fragments([0.1, 0.2, 0.3], 0.01, masses, rng=np.random.default_rng(4))
    np.testing.assert_array_equal(turned_a, turned_b)
    assert r_a == pytest.approx(r_first, rel=1e-9)
    # Distances from the centre are unchanged by the rotation.
    np.testing.assert_allclose(np.linalg.norm(turned_a - [0.1, 0.2, 0.3], axis=1),
                               np.linalg.norm(first - [0.1, 0.2, 0.3], axis=1), rtol=1e-9)


def test_heaviest_fragment_is_placed_nearest_the_centre():
    masses = np.array([1.0, 1.0, 10.0, 1.0, 1.0, 1.0])
    placed, _ = place_fragments([0.0, 0.0, 0.0], 1.0, masses)
    assert np.argmin(np.linalg.norm(placed, axis=1)) == 2


def test_unit_ball_arrangement_is_inside_and_sorted():
    points = unit_ball_arrangement(30)
    norms = np.linalg.norm(points, axis=1)
    assert np.all(norms <= 1.0 + 1e-12) and np.all(np.diff(norms) >= -1e-12)


@pytest.mark.parametrize("kwargs, name", [
    (dict(parent_position=[0, 0], parent_radius=1.0, fragment_masses=[1.0]), "parent_position"),
    (dict(parent_position=[0, 0, 0], parent_radius=-1.0, fragment_masses=[1.0]), "parent_radius"),
    (dict(parent_position=[0, 0, 0], parent_radius=1.0, fragment_masses=[1.0, -1.0]),
     "fragment_masses"),
    (dict(parent_position=[0, 0, 0], parent_radius=1.0, fragment_masses=[]), "fragment_masses"),
    (dict(parent_position=[0, 0, 0], parent_radius=1.0, fragment_masses=[1.0], free_radius=1.5),
     "free_radius"),
    (dict(parent_position=[0, 0, 0], parent_radius=1.0, fragment_masses=[1.0], rng=3), "rng"),
])
def test_placement_rejects_bad_input(kwargs, name):
    with pytest.raises(ValidationError, match=name):
        place_fragments(**kwargs)


# ----------------------------------------------------------------------------- growth
@given(current=st.lists(st.floats(1e-5, 1e-1), min_size=1, max_size=20), data=st.data(),
       growth_rate=st.floats(5e-3, 0.5))
@settings(max_examples=150, deadline=None)
def test_growth_step_bounds_volume_change_and_reaches_target(current, data, growth_rate):
    current = np.array(current)
    target = np.array(data.draw(st.lists(st.floats(1e-5, 1e-1), min_size=current.size,
                                         max_size=current.size)))
    # Steps needed (derived here): the volume ratio changes by (1+g) or (1-g) per step.
    volume_ratio = (target / current) ** 3
    needed = np.where(volume_ratio >= 1.0, np.log(volume_ratio) / np.log1p(growth_rate),
                      np.log(volume_ratio) / np.log1p(-growth_rate))
    limit = int(np.ceil(needed.max())) + 1
    history = np.empty((limit + 1, current.size))
    history[0] = current
    history[1] = growth_radius_step(current, target, growth_rate)  # the checked wrapper
    for step in range(1, limit):  # the kernel, as used in the time loop
        growth_radius_step_into(history[step], target, growth_rate, history[step + 1])
    before, after = history[:-1], history[1:]
    ratio = (after / before) ** 3
    assert np.all(ratio <= (1.0 + growth_rate) * (1 + 1e-12))
    assert np.all(ratio >= (1.0 - growth_rate) * (1 - 1e-12))
    # Moves towards the target and never overshoots.
    assert np.all(np.abs(after - target) <= np.abs(before - target))
    assert np.all(np.sign(after - target) * np.sign(before - target) >= 0.0)
    np.testing.assert_array_equal(history[-1], target)


def test_growth_kernel_in_place_and_defaults():
    radius = np.array([1.0, 2.0, 3.0])
    target = np.array([2.0, 1.0, 3.0])
    growth_radius_step_into(radius, target, DEFAULT_GROWTH_RATE, radius)
    np.testing.assert_allclose(radius, [1.03 ** (1 / 3), 2.0 * 0.97 ** (1 / 3), 3.0])
    assert DEFAULT_GROWTH_RATE == 0.03
    assert growth_radius_step(np.ones((2, 2)), np.full((2, 2), 2.0)).shape == (2, 2)


@pytest.mark.parametrize("growth_rate", [0.0, 1.0, -0.1, float("nan")])
def test_growth_rejects_bad_rate(growth_rate):
    with pytest.raises(ValidationError, match="growth_rate"):
        growth_radius_step([1.0], [2.0], growth_rate)


def test_growth_rejects_bad_radii():
    with pytest.raises(ValidationError, match="current_radius"):
        growth_radius_step([0.0], [2.0])
    with pytest.raises(ValidationError, match="same length"):
        growth_radius_step([1.0, 2.0], [2.0])


@given(values=st.lists(st.sampled_from([0.1, 0.2, 0.5, 1.0, 3.0]), min_size=0, max_size=60))
def test_descending_order_is_a_stable_sort(values):
    from fragdem.fragmentation.size_distribution import descending_order
    values = np.array(values, dtype=np.float64)
    np.testing.assert_array_equal(descending_order(values),
                                  np.argsort(-values, kind="stable"))
