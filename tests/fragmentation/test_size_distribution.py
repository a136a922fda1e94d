"""Tests of fragdem.fragmentation.size_distribution (t10 model, resolved and halving-class PSDs)."""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from scipy import integrate

from fragdem.errors import ValidationError
from fragdem.fragmentation import size_distribution as sd
from fragdem.fragmentation.size_distribution import (
    FINE_TAIL_EXPONENT, breakage_indices, cumulative_mass_fraction_finer as P,
    fragment_number_between, halving_class_diameters, halving_class_edges,
    halving_class_mass_fractions, halving_class_numbers, halving_class_psd, log_spaced_class_edges,
    mass_histogram, resolved_fragment_masses, sauter_diameter)

SETTINGS = settings(max_examples=150, deadline=None)

probabilities = st.floats(0.0, 1.0)
size_params = st.floats(0.0, 100.0)
t10s = st.floats(0.0, 1.0)
radii = st.floats(1e-4, 1e-1)
densities = st.floats(500.0, 8000.0)
budgets = st.integers(2, 80)
fines_modes = st.sampled_from(["lump", "ledger"])
class_counts = st.integers(1, 12)


# ----------------------------------------------------------------------------- breakage index
@given(p=probabilities, A=size_params)
@SETTINGS
def test_breakage_indices_follow_the_seed_document(p, A):
    t10, t25, t50 = breakage_indices(p, A)
    assert t10 == pytest.approx(A * p / 100.0, rel=1e-15, abs=0)
    assert t25 == 0.5 * t10 and t50 == 0.26 * t10
    assert 0.0 <= t50 <= t25 <= t10 <= 1.0


@pytest.mark.parametrize("p, A, name", [(1.5, 50, "p"), (-0.1, 50, "p"), (0.5, 101, "A"),
                                        (0.5, -1, "A"), (float("nan"), 10, "p")])
def test_breakage_indices_reject_out_of_range(p, A, name):
    with pytest.raises(ValidationError, match=name):
        breakage_indices(p, A)


# ----------------------------------------------------------------------------- cumulative P(x)
@given(t10=t10s)
@SETTINGS
def test_cumulative_passes_through_the_knots(t10):
    values = P(np.array([0.0, 1 / 50, 1 / 25, 1 / 10, 1.0, 3.0]), t10)
    expected = [0.0, 0.26 * t10, 0.5 * t10, t10, 1.0, 1.0]
    np.testing.assert_allclose(values, expected, rtol=1e-13, atol=1e-300)
    # The fine tail joins the log-linear piece continuously at 1/50.
    assert P(1 / 50 * (1 - 1e-12), t10) == pytest.approx(0.26 * t10, rel=1e-10, abs=1e-300)


def test_fine_tail_exponent_is_the_log_log_slope_between_1_50_and_1_25():
    assert FINE_TAIL_EXPONENT == pytest.approx(math.log(0.5 / 0.26) / math.log(2.0))
    t10 = 0.3
    assert P(1 / 100, t10) == pytest.approx(0.26 * t10 * 0.5 ** FINE_TAIL_EXPONENT, rel=1e-13)


@given(t10=t10s, x=st.lists(st.floats(0.0, 1.5), min_size=2, max_size=30))
@SETTINGS
def test_cumulative_is_monotone_in_size_and_bounded(t10, x):
    x = np.sort(np.array(x))
    values = P(x, t10)
    assert np.all(np.diff(values) >= 0.0)
    assert np.all((values >= 0.0) & (values <= 1.0))


@given(t10_a=t10s, t10_b=t10s, x=st.floats(0.0, 1.0))
@SETTINGS
def test_cumulative_is_monotone_in_t10(t10_a, t10_b, x):
    low, high = sorted((t10_a, t10_b))
    assert P(x, low) <= P(x, high)


def test_cumulative_for_zero_t10_has_no_fines():
    assert P(0.099, 0.0) == 0.0
    assert P(0.5, 0.0) == pytest.approx(math.log10(5.0))
    assert isinstance(P(0.5, 0.1), float)
    with pytest.raises(ValidationError, match="size_ratio"):
        P(-0.1, 0.2)
    with pytest.raises(ValidationError, match="t10"):
        P(0.5, 1.2)


@given(t10=st.floats(0.01, 1.0), a=st.floats(1e-3, 1.0), b=st.floats(1e-3, 1.0))
@settings(max_examples=60, deadline=None)
def test_fragment_number_matches_quadrature(t10, a, b):
    lower, upper = sorted((a, b))
    assume(upper / lower > 1.001)

    # Integration by parts (independent of the closed form):
    # integral x**-3 dP = [P x**-3]_a^b + 3 integral P x**-4 dx.
    points = [k for k in sd.KNOT_SIZE_RATIOS if lower < k < upper]
    integral, _ = integrate.quad(lambda x: P(x, t10) * x ** -4, lower, upper,
                                 points=points or None, limit=200, epsrel=1e-10)
    expected = P(upper, t10) / upper ** 3 - P(lower, t10) / lower ** 3 + 3.0 * integral
    assert fragment_number_between(lower, upper, t10) == pytest.approx(expected, rel=1e-8)


# ----------------------------------------------------------------------------- resolved fragments
@given(radius=radii, density=densities, p=probabilities, A=size_params, budget=budgets,
       fines=fines_modes)
@settings(max_examples=200, deadline=None)
def test_resolved_fragments_invariants(radius, density, p, A, budget, fines):
    t10, _, _ = breakage_indices(p, A)
    diameter = 2.0 * radius
    mass = density * math.pi / 6.0 * diameter ** 3
    result = resolved_fragment_masses(mass, diameter, t10, budget, fines, density)
    assert 2 <= result.count <= budget
    assert result.masses.shape == result.diameters.shape == (result.count,)
    assert np.all(result.masses > 0.0)
    assert np.all(result.diameters < diameter)
    np.testing.assert_allclose(result.masses, density * math.pi / 6.0 * result.diameters ** 3,
                               rtol=1e-12)
    assert result.masses.sum() + result.fines_mass == pytest.approx(mass, rel=1e-12)
    assert result.fines_mass >= 0.0
    if fines == "lump":
        assert result.fines_mass == 0.0 and result.fines_class_masses.size == 0
        assert result.masses.sum() == pytest.approx(mass, rel=1e-12)
    else:
        assert np.all(result.fines_class_masses >= 0.0)
        assert result.fines_class_masses.shape == result.fines_class_diameters.shape
        assert result.fines_class_masses.sum() == pytest.approx(result.fines_mass, rel=1e-12,
                                                                abs=1e-14 * mass)
        assert np.all(result.fines_class_diameters < diameter)
    assert result.requested_t10 == t10
    assert 0.0 <= result.realised_t10 <= 1.0
    # Sorted coarse to fine.
    assert np.all(np.diff(result.masses) <= 0.0)


@given(t10=t10s, budget=budgets, fines=fines_modes)
@SETTINGS
def test_resolved_fragments_are_deterministic(t10, budget, fines):
    first = resolved_fragment_masses(2.0, 0.1, t10, budget, fines)
    second = resolved_fragment_masses(2.0, 0.1, t10, budget, fines)
    assert np.array_equal(first.masses, second.masses)
    assert np.array_equal(first.diameters, second.diameters)


@pytest.mark.parametrize("t10", [0.0, 1e-12, 1e-6, 1.0])
@pytest.mark.parametrize("fines", ["lump", "ledger"])
def test_two_fragments_at_least_for_extreme_t10(t10, fines):
    result = resolved_fragment_masses(1.0, 1.0, t10, 2, fines)
    assert result.count == 2
    assert result.masses.sum() + result.fines_mass == pytest.approx(1.0, rel=1e-12)


def test_full_budget_is_used_by_lump():
    result = resolved_fragment_masses(1.0, 1.0, 0.3, 50, "lump")
    assert result.count == 50


@pytest.mark.parametrize("t10", [0.05, 0.2, 0.5, 0.9])
def test_ledger_with_large_budget_reproduces_t10(t10):
    # With enough fragments to resolve beyond d/10, the realised t10 lies between P at the edges of
    # the resolution classes next to d/10 (class ratio 2**(1/3), diameters adjusted within a class).
    result = resolved_fragment_masses(1.0, 1.0, t10, 3000, "ledger")
    ratio = sd.RESOLUTION_CLASS_RATIO
    assert P(0.1 * ratio, t10) <= result.realised_t10 <= P(0.1 / ratio, t10)


@pytest.mark.parametrize("t10", [0.0, 0.05, 0.2, 0.5, 0.9])
def test_ledger_fines_count_in_t10_by_their_diameters(t10):
    """With the default budget of 50 the ledger holds classes coarser than d/10 up to t10 = 0.5
    (the coarsest at 0.14 d; before, all its mass counted as finer: 0.197 for t10 = 0, 0.358 for
    0.2): the realised t10 counts each class by its diameter, so it stays at the requested t10
    (within the resolution classes next to d/10), and 0 for t10 = 0."""
    result = resolved_fragment_masses(1.0, 1.0, t10, 50, "ledger")
    assert result.fines_mass > 0.0
    if t10 <= 0.5:
        assert result.fines_class_diameters.max() > 0.1
    fine = (result.masses[result.diameters < 0.1].sum()
            + result.fines_class_masses[result.fines_class_diameters < 0.1].sum())
    assert result.realised_t10 == pytest.approx(fine, rel=1e-12, abs=1e-15)
    ratio = sd.RESOLUTION_CLASS_RATIO
    assert P(0.1 * ratio, t10) <= result.realised_t10 <= P(0.1 / ratio, t10)
    if t10 == 0.0:
        assert result.realised_t10 == 0.0


def test_zero_t10_with_enough_budget_resolves_everything():
    result = resolved_fragment_masses(1.0, 1.0, 0.0, 1000, "ledger")
    assert result.fines_mass == 0.0
    assert result.diameters.min() > 0.09  # no fines: all fragments around or above d/10
    assert result.realised_t10 < 0.01


@pytest.mark.parametrize("kwargs, name", [
    (dict(parent_mass=-1.0, parent_diameter=1.0, t10=0.1), "parent_mass"),
    (dict(parent_mass=1.0, parent_diameter=0.0, t10=0.1), "parent_diameter"),
    (dict(parent_mass=1.0, parent_diameter=1.0, t10=1.1), "t10"),
    (dict(parent_mass=1.0, parent_diameter=1.0, t10=0.1, max_fragments=1), "max_fragments"),
    (dict(parent_mass=1.0, parent_diameter=1.0, t10=0.1, fines="ledgr"), "ledger"),
    (dict(parent_mass=1.0, parent_diameter=1.0, t10=0.1, density=1000.0), "density"),
])
def test_resolved_rejects_bad_input(kwargs, name):
    with pytest.raises(ValidationError, match=name):
        resolved_fragment_masses(**kwargs)


# ----------------------------------------------------------------------------- halving classes
def test_halving_class_edges():
    np.testing.assert_allclose(halving_class_edges(1), [1.0, 0.0])
    np.testing.assert_allclose(halving_class_edges(3), [1.0, 2 ** -1.5, 2 ** -2.5, 0.0])
    np.testing.assert_allclose(halving_class_diameters(0.2, 3), [0.1, 0.05, 0.025])


@given(t10=t10s, K=class_counts)
@SETTINGS
def test_halving_mass_fractions_sum_to_one(t10, K):
    fractions = halving_class_mass_fractions(t10, K)
    assert fractions.shape == (K,)
    assert np.all(fractions >= 0.0)
    assert fractions.sum() == pytest.approx(1.0, rel=1e-13)


def test_halving_mass_fractions_for_zero_t10_and_one_class():
    np.testing.assert_allclose(halving_class_mass_fractions(0.3, 1), [1.0])
    fractions = halving_class_mass_fractions(0.0, 6)
    # No fines: nothing finer than d/10, i.e. classes 4.. (sizes <= d/16) are empty.
    assert np.all(fractions[3:] == 0.0)
    assert fractions.sum() == pytest.approx(1.0)


@given(radius=radii, p=probabilities, A=size_params, K=class_counts)
@SETTINGS
def test_halving_numbers_conserve_volume_and_bound_sauter(radius, p, A, K):
    diameter = 2.0 * radius
    t10, _, _ = breakage_indices(p, A)
    numbers = halving_class_numbers(diameter, t10, K)
    class_diameters = halving_class_diameters(diameter, K)
    assert np.all(numbers >= 0.0)
    assert np.sum(numbers * class_diameters ** 3) == pytest.approx(diameter ** 3, rel=1e-12)
    sauter = sauter_diameter(class_diameters, numbers)
    assert diameter / 2 ** K * (1 - 1e-12) <= sauter <= diameter * (1 + 1e-12)
    psd = halving_class_psd(p, A, K, diameter)
    assert psd.t10 == t10
    np.testing.assert_array_equal(psd.numbers, numbers)
    assert psd.sauter_diameter == sauter


@given(t10_a=t10s, t10_b=t10s, K=class_counts)
@SETTINGS
def test_halving_psd_never_coarser_for_larger_t10(t10_a, t10_b, K):
    low, high = sorted((t10_a, t10_b))
    # Cumulative fraction finer than each class boundary, counted from the fine end.
    finer_low = np.cumsum(halving_class_mass_fractions(low, K)[::-1])
    finer_high = np.cumsum(halving_class_mass_fractions(high, K)[::-1])
    assert np.all(finer_high >= finer_low - 1e-15)


@given(t10=t10s, K=class_counts)
@SETTINGS
def test_halving_classes_reproduce_t10_within_the_interpolation_bound(t10, K):
    # Classes with d_k < d/10 are k >= 4 (d/8 > d/10 > d/16). Derived here: d/10 lies between the
    # class boundaries 2**-3.5 and 2**-2.5, so the class PSD's mass finer than d/10, which is
    # P(2**-3.5) for K >= 4 (0 for K < 4), is within [P(2**-3.5), P(2**-2.5)], as is t10 = P(1/10).
    fractions = halving_class_mass_fractions(t10, K)
    class_t10 = fractions[3:].sum()
    lower, upper = P(2 ** -3.5, t10), P(2 ** -2.5, t10)
    if K >= 4:
        assert class_t10 == pytest.approx(lower, rel=1e-12, abs=1e-15)
        # On the log-linear piece between 1/25 and 1/10: P(2**-3.5) = 0.5 t10 (1 + ln(25/2**3.5)/ln 2.5).
        ratio = 0.5 * (1.0 + math.log(25 * 2 ** -3.5) / math.log(2.5))
        assert class_t10 == pytest.approx(ratio * t10, rel=1e-12, abs=1e-15)
        assert lower <= t10 <= upper
        assert abs(class_t10 - t10) <= upper - lower + 1e-15
    else:
        assert class_t10 == 0.0


def test_sauter_diameter_and_its_checks():
    assert sauter_diameter([1.0, 0.5], [1.0, 0.0]) == 1.0
    assert sauter_diameter([1.0, 0.5], [1.0, 8.0]) == pytest.approx((1 + 1) / (1 + 2))
    with pytest.raises(ValidationError, match="numbers"):
        sauter_diameter([1.0], [0.0])
    with pytest.raises(ValidationError, match="class_diameters"):
        sauter_diameter([1.0, -1.0], [1.0, 1.0])


# ----------------------------------------------------------------------------- population PSD
def test_log_spaced_edges_and_mass_histogram():
    edges = log_spaced_class_edges(1e-4, 1e-2, 4)
    assert edges.shape == (5,)
    np.testing.assert_allclose(np.diff(np.log(edges)), np.log(10.0) / 2.0)
    diameters = np.array([1e-4, 5e-4, 3e-3, 1e-2, 2e-2])
    masses = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    histogram = mass_histogram(diameters, masses, edges)
    assert histogram.sum() == pytest.approx(10.0)  # the 2e-2 particle is outside
    with pytest.raises(ValidationError, match="max_diameter"):
        log_spaced_class_edges(1e-2, 1e-4, 4)
    with pytest.raises(ValidationError, match="edges"):
        mass_histogram(diameters, masses, [1.0, 0.5])


@given(radius=radii, t10=t10s, budget=budgets)
@settings(max_examples=50, deadline=None)
def test_histogram_of_fragments_holds_their_mass(radius, t10, budget):
    diameter = 2 * radius
    result = resolved_fragment_masses(1.0, diameter, t10, budget)
    edges = log_spaced_class_edges(diameter / 1000, diameter, 30)
    assert mass_histogram(result.diameters, result.masses, edges).sum() == pytest.approx(1.0)
