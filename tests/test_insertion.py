"""Tests of fragdem.insertion: size distributions, regions and fill_region."""
import math
import pickle
import re
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

import fragdem
from fragdem.errors import ValidationError
from fragdem.insertion import (
    BoxRegion,
    CylinderRegion,
    DiscreteTable,
    InsertionError,
    LogNormal,
    Monodisperse,
    Normal,
    Uniform,
    fill_region,
    size_distribution_from_dict,
    wall_obstacles,
)

SAMPLE_COUNT = 200_000
# Standard deviation of a normal distribution truncated at +-3 sigma, in units of sigma.
TRUNCATED_STD_FACTOR = math.sqrt(1.0 - 6.0 * math.exp(-4.5) / math.sqrt(2.0 * math.pi)
                                 / math.erf(3.0 / math.sqrt(2.0)))


def mass_weighted_mean(diameters, values):
    """Mean of ``values`` weighted by particle mass (∝ d^3)."""
    weights = diameters ** 3
    return float(np.sum(weights * values) / np.sum(weights))


def assert_no_overlap(positions, radii, other_positions=None, other_radii=None):
    """All pair distances >= r_i + r_j among the new spheres and between new and other ones."""
    if len(radii) >= 2:
        pairs = cKDTree(positions).query_pairs(2.0 * radii.max(), output_type="ndarray")
        if len(pairs):
            distances = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
            contact = radii[pairs[:, 0]] + radii[pairs[:, 1]]
            assert np.all(distances >= contact), f"overlap: gap {np.min(distances - contact)}"
    if other_positions is not None:
        distances = np.linalg.norm(positions[:, None, :] - other_positions[None, :, :], axis=2)
        contact = radii[:, None] + other_radii[None, :]
        assert np.all(distances >= contact), f"overlap: gap {np.min(distances - contact)}"


def solid_fraction(radii, region):
    return float(np.sum(4.0 / 3.0 * math.pi * radii ** 3) / region.volume())


# ------------------------------------------------------------------------------------------------
# Size distributions
# ------------------------------------------------------------------------------------------------


def test_monodisperse_gives_one_size():
    diameters = Monodisperse(2e-3).sample(10, np.random.default_rng(0))
    assert np.all(diameters == 2e-3)
    assert Monodisperse(2e-3).max_diameter() == 2e-3


def test_uniform_number_basis_statistics():
    diameters = Uniform(1e-3, 2e-3).sample(SAMPLE_COUNT, np.random.default_rng(1))
    assert diameters.min() >= 1e-3 and diameters.max() <= 2e-3
    assert diameters.mean() == pytest.approx(1.5e-3, rel=2e-3)
    # Number histogram is flat: each of 4 bins holds a quarter.
    counts, _ = np.histogram(diameters, bins=4, range=(1e-3, 2e-3))
    assert np.allclose(counts / SAMPLE_COUNT, 0.25, atol=0.005)


def test_uniform_mass_basis_statistics():
    diameters = Uniform(1e-3, 2e-3, basis="mass").sample(SAMPLE_COUNT, np.random.default_rng(2))
    assert diameters.min() >= 1e-3 and diameters.max() <= 2e-3
    # Mass-weighted mean of a mass-uniform distribution on [a, b] is (a + b) / 2.
    assert mass_weighted_mean(diameters, diameters) == pytest.approx(1.5e-3, rel=2e-3)
    # Number mean for number density ∝ d^-3 on [a, b]: (1/a - 1/b) / ((a^-2 - b^-2) / 2).
    expected_number_mean = (1e3 - 0.5e3) / ((1e6 - 0.25e6) / 2.0)
    assert diameters.mean() == pytest.approx(expected_number_mean, rel=2e-3)
    # Mass histogram is flat.
    mass, _ = np.histogram(diameters, bins=4, range=(1e-3, 2e-3), weights=diameters ** 3)
    assert np.allclose(mass / mass.sum(), 0.25, atol=0.01)


def test_lognormal_number_basis_statistics():
    distribution = LogNormal(2e-3, 0.3)
    log_diameters = np.log(distribution.sample(SAMPLE_COUNT, np.random.default_rng(3)))
    assert np.mean(log_diameters) == pytest.approx(math.log(2e-3), abs=3e-3)
    assert np.std(log_diameters) == pytest.approx(0.3 * TRUNCATED_STD_FACTOR, rel=0.01)
    assert distribution.min_diameter() == pytest.approx(2e-3 * math.exp(-0.9))
    assert distribution.max_diameter() == pytest.approx(2e-3 * math.exp(0.9))


def test_lognormal_mass_basis_statistics():
    diameters = LogNormal(2e-3, 0.3, basis="mass").sample(SAMPLE_COUNT, np.random.default_rng(4))
    log_diameters = np.log(diameters)
    mean_log = mass_weighted_mean(diameters, log_diameters)
    assert mean_log == pytest.approx(math.log(2e-3), abs=4e-3)
    spread = math.sqrt(mass_weighted_mean(diameters, (log_diameters - mean_log) ** 2))
    assert spread == pytest.approx(0.3 * TRUNCATED_STD_FACTOR, rel=0.02)
    # By number the particles are clearly finer (Hatch-Choate: median shifts by exp(-3 sigma^2)).
    assert np.median(diameters) < 2e-3 * math.exp(-0.15)


def test_normal_number_and_mass_basis_statistics():
    rng = np.random.default_rng(5)
    by_number = Normal(2e-3, 3e-4).sample(SAMPLE_COUNT, rng)
    assert by_number.mean() == pytest.approx(2e-3, rel=1e-3)
    assert by_number.std() == pytest.approx(3e-4 * TRUNCATED_STD_FACTOR, rel=0.01)
    assert by_number.min() >= 2e-3 - 9e-4 and by_number.max() <= 2e-3 + 9e-4
    by_mass = Normal(2e-3, 3e-4, basis="mass").sample(SAMPLE_COUNT, rng)
    assert mass_weighted_mean(by_mass, by_mass) == pytest.approx(2e-3, rel=1.5e-3)
    assert by_mass.mean() < 2e-3 * 0.97


def test_normal_default_truncation_and_bounds():
    wide = Normal(1e-3, 1e-3)
    assert wide.min_diameter() == pytest.approx(1e-5)  # floor: 1 % of the mean
    assert wide.max_diameter() == pytest.approx(4e-3)
    bounded = Normal(1e-3, 1e-3, min_diameter=5e-4, max_diameter=1.5e-3)
    diameters = bounded.sample(10_000, np.random.default_rng(6))
    assert diameters.min() >= 5e-4 and diameters.max() <= 1.5e-3


def test_discrete_table_number_and_mass_basis():
    diameters = [1e-3, 2e-3, 4e-3]
    fractions = [2.0, 3.0, 5.0]  # normalised to 0.2, 0.3, 0.5
    rng = np.random.default_rng(7)
    by_number = DiscreteTable(diameters, fractions).sample(SAMPLE_COUNT, rng)
    number_shares = [np.mean(by_number == size) for size in diameters]
    assert np.allclose(number_shares, [0.2, 0.3, 0.5], atol=0.005)
    by_mass = DiscreteTable(diameters, fractions, basis="mass").sample(SAMPLE_COUNT, rng)
    mass = by_mass ** 3
    mass_shares = [mass[by_mass == size].sum() / mass.sum() for size in diameters]
    assert np.allclose(mass_shares, [0.2, 0.3, 0.5], atol=0.01)
    assert DiscreteTable(diameters, [1.0, 1.0, 0.0]).max_diameter() == 2e-3


def test_sampling_is_deterministic_for_a_seed():
    distribution = LogNormal(1e-3, 0.5, basis="mass")
    first = distribution.sample(1000, np.random.default_rng(42))
    second = distribution.sample(1000, np.random.default_rng(42))
    assert np.array_equal(first, second)


def test_size_distribution_from_dict_builds_each_kind():
    lognormal = size_distribution_from_dict({"kind": "lognormal", "median": 2e-3, "sigma": 0.2,
                                             "basis": "mass"})
    assert isinstance(lognormal, LogNormal) and lognormal.basis == "mass"
    assert isinstance(size_distribution_from_dict({"kind": "monodisperse", "diameter": 1e-3}),
                      Monodisperse)
    assert isinstance(size_distribution_from_dict(
        {"kind": "uniform", "min_diameter": 1e-3, "max_diameter": 2e-3}), Uniform)
    assert isinstance(size_distribution_from_dict({"kind": "normal", "mean": 1e-3, "std": 1e-4}),
                      Normal)
    table = size_distribution_from_dict({"kind": "discrete", "diameters": [1e-3, 2e-3],
                                         "fractions": [1, 3]})
    assert np.allclose(table.fractions, [0.25, 0.75])


@pytest.mark.parametrize("description, expected", [
    ({"kind": "lognormall", "median": 1e-3, "sigma": 0.2}, "did you mean 'lognormal'"),
    ({"kind": "lognormal", "medain": 1e-3, "sigma": 0.2}, "did you mean 'median'"),
    ({"kind": "normal", "mean": 1e-3}, "'std'"),
    ({"kidn": "normal"}, "did you mean 'kind'"),
    ({"median": 1e-3}, "'kind'"),
    ("lognormal", "mapping"),
])
def test_size_distribution_from_dict_rejects_bad_keys(description, expected):
    with pytest.raises(ValidationError, match=expected):
        size_distribution_from_dict(description)


@pytest.mark.parametrize("build, parameter", [
    (lambda: Monodisperse(0.0), "diameter"),
    (lambda: Uniform(2e-3, 1e-3), "max_diameter"),
    (lambda: Uniform(-1e-3, 1e-3), "min_diameter"),
    (lambda: Uniform(1e-3, 2e-3, basis="volume"), "basis"),
    (lambda: Normal(1e-3, -1.0), "std"),
    (lambda: Normal(float("nan"), 1e-4), "mean"),
    (lambda: Normal(1e-3, 1e-4, min_diameter=2e-3), "max_diameter"),
    (lambda: LogNormal(1e-3, 0.0), "sigma"),
    (lambda: LogNormal(0.0, 0.2), "median"),
    (lambda: LogNormal(1e-3, 0.2, max_diameter=-1.0), "max_diameter"),
    (lambda: DiscreteTable([1e-3, -2e-3], [1, 1]), "diameters[1]"),
    (lambda: DiscreteTable([1e-3, 2e-3], [1, -1]), "fractions[1]"),
    (lambda: DiscreteTable([1e-3, 2e-3], [0, 0]), "fractions"),
    (lambda: DiscreteTable([1e-3, 2e-3], [1]), "fractions"),
    (lambda: Monodisperse(1e-3).sample(-1, np.random.default_rng()), "count"),
    (lambda: Monodisperse(1e-3).sample(3, 42), "rng"),
])
def test_distributions_reject_bad_parameters(build, parameter):
    with pytest.raises(ValidationError, match=re.escape(parameter)):
        build()


# ------------------------------------------------------------------------------------------------
# Regions
# ------------------------------------------------------------------------------------------------


def test_region_volumes():
    assert BoxRegion([0, 0, 0], [1, 2, 3]).volume() == pytest.approx(6.0)
    assert CylinderRegion([0, 0, 0], "z", 0.5, 2.0).volume() == pytest.approx(math.pi * 0.5)


def test_box_contains_and_sample_points():
    box = BoxRegion([0, 0, 0], [1, 2, 3])
    assert box.contains([0.5, 0.5, 0.5], 0.5)
    assert not box.contains([0.5, 0.5, 0.5], 0.51)
    assert list(box.contains([[0.5, 1, 1], [1.5, 1, 1]])) == [True, False]
    points = box.sample_points(50_000, np.random.default_rng(0), margin=0.1)
    assert np.all(box.contains(points, 0.1))
    assert np.all(points[:, 0] >= 0.1) and np.all(points[:, 2] <= 2.9)
    # Uniform: the lower half in z (of the shrunk box [0.1, 2.9]) holds half the points.
    assert np.mean(points[:, 2] < 1.5) == pytest.approx(0.5, abs=0.01)
    per_point_margins = np.linspace(0.0, 0.5, 100)
    points = box.sample_points(100, np.random.default_rng(0), margin=per_point_margins)
    assert np.all(box.contains(points, per_point_margins))


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_cylinder_contains_and_sample_points(axis):
    cylinder = CylinderRegion([1.0, -1.0, 2.0], axis, 0.5, 2.0)
    axis_index = "xyz".index(axis)
    points = cylinder.sample_points(40_000, np.random.default_rng(1), margin=0.05)
    assert np.all(cylinder.contains(points, 0.05))
    offsets = points - np.array([1.0, -1.0, 2.0])
    radial = np.hypot(offsets[:, (axis_index + 1) % 3], offsets[:, (axis_index + 2) % 3])
    # Uniform over the disc of radius 0.45: a quarter of the points lie within half the radius.
    assert np.mean(radial < 0.225) == pytest.approx(0.25, abs=0.01)
    assert offsets[:, axis_index].min() >= 0.05 and offsets[:, axis_index].max() <= 1.95
    centre = np.array([1.0, -1.0, 2.0])
    centre[axis_index] += 1.0
    assert cylinder.contains(centre, 0.5)
    assert not cylinder.contains(centre, 0.51)


@pytest.mark.parametrize("build, parameter", [
    (lambda: BoxRegion([0, 0, 0], [1, 0, 1]), "upper"),
    (lambda: BoxRegion([0, 0], [1, 1, 1]), "lower"),
    (lambda: CylinderRegion([0, 0, 0], "w", 1.0, 1.0), "axis"),
    (lambda: CylinderRegion([0, 0, 0], "z", -1.0, 1.0), "radius"),
    (lambda: CylinderRegion([0, 0, 0], "z", 1.0, 0.0), "height"),
    (lambda: BoxRegion([0, 0, 0], [1, 1, 1]).sample_points(3, np.random.default_rng(), 0.6),
     "margin"),
    (lambda: BoxRegion([0, 0, 0], [1, 1, 1]).contains([[0, 0]]), "points"),
    (lambda: BoxRegion([0, 0, 0], [1, 1, 1]).contains([0, 0, 0], -1.0), "margin"),
])
def test_regions_reject_bad_parameters(build, parameter):
    with pytest.raises(ValidationError, match=parameter):
        build()


# ------------------------------------------------------------------------------------------------
# fill_region
# ------------------------------------------------------------------------------------------------


def test_fill_box_by_count_no_overlap_inside_sorted():
    box = BoxRegion([0, 0, 0], [0.02, 0.03, 0.02])
    positions, radii = fill_region(box, Uniform(5e-4, 1.5e-3), count=2000, seed=3)
    assert positions.shape == (2000, 3) and radii.shape == (2000,)
    assert np.all(np.diff(radii) <= 0.0)  # largest first
    assert np.all(box.contains(positions, radii))
    assert_no_overlap(positions, radii)


def test_fill_cylinder_by_volume_fraction():
    cylinder = CylinderRegion([0, 0, 0.01], "x", 0.01, 0.03)
    distribution = LogNormal(1e-3, 0.25, basis="mass")
    positions, radii = fill_region(cylinder, distribution, volume_fraction=0.25, seed=1)
    assert np.all(cylinder.contains(positions, radii))
    assert_no_overlap(positions, radii)
    achieved = solid_fraction(radii, cylinder)
    largest_volume_fraction = math.pi / 6.0 * distribution.max_diameter() ** 3 / cylinder.volume()
    assert 0.25 <= achieved <= 0.25 + largest_volume_fraction


def test_fill_accepts_a_distribution_mapping():
    box = BoxRegion([0, 0, 0], [0.01, 0.01, 0.01])
    positions, radii = fill_region(box, {"kind": "monodisperse", "diameter": 1e-3}, count=50)
    assert np.all(radii == 5e-4)


def test_fill_is_deterministic_for_a_seed():
    box = BoxRegion([0, 0, 0], [0.02, 0.02, 0.02])
    distribution = Normal(1e-3, 2e-4)
    first = fill_region(box, distribution, volume_fraction=0.2, seed=11)
    second = fill_region(box, distribution, volume_fraction=0.2, seed=11)
    other = fill_region(box, distribution, volume_fraction=0.2, seed=12)
    assert np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1])
    assert not np.array_equal(first[0][:10], other[0][:10])


def test_fill_avoids_existing_particles():
    box = BoxRegion([0, 0, 0], [0.02, 0.02, 0.02])
    existing_positions, existing_radii = fill_region(box, Monodisperse(3e-3), count=40, seed=0)
    # One existing particle straddles a wall, a 1 m boulder reaches 5 mm into the box from
    # below, and one far away must be ignored.
    existing_positions = np.vstack((existing_positions, [[0.0, 0.01, 0.01], [0.01, 0.01, -0.995],
                                                         [5.0, 5.0, 5.0]]))
    existing_radii = np.concatenate((existing_radii, [4e-3, 1.0, 1.0]))
    positions, radii = fill_region(box, Uniform(5e-4, 1e-3), count=1500, seed=1,
                                   existing_positions=existing_positions,
                                   existing_radii=existing_radii)
    assert np.all(box.contains(positions, radii))
    assert_no_overlap(positions, radii, existing_positions[:-1], existing_radii[:-1])


def test_fill_handles_100000_spheres_quickly():
    box = BoxRegion([0, 0, 0], [0.1, 0.1, 0.1])
    fill_region(box, Monodisperse(1e-3), count=10)  # compile the kernels outside the timing
    start = time.perf_counter()
    positions, radii = fill_region(box, Uniform(1e-3, 2e-3, basis="mass"), count=100_000, seed=2)
    elapsed = time.perf_counter() - start
    assert len(radii) == 100_000
    assert elapsed < 10.0
    assert_no_overlap(positions, radii)
    assert np.all(box.contains(positions, radii))


def test_fill_raises_insertion_error_when_too_dense():
    box = BoxRegion([0, 0, 0], [0.01, 0.01, 0.01])
    with pytest.raises(InsertionError, match=r"placed \d+ of 1500") as caught:
        fill_region(box, Monodisperse(1e-3), count=1500, max_attempts_per_particle=50)
    error = caught.value
    assert isinstance(error, ValidationError)
    assert 0 < error.placed_count < error.requested_count == 1500
    assert "larger region" in str(error)
    copy = pickle.loads(pickle.dumps(error))
    assert copy.placed_count == error.placed_count and str(copy) == str(error)


def test_fill_raises_when_largest_sphere_does_not_fit():
    cylinder = CylinderRegion([0, 0, 0], "z", 1e-3, 0.1)
    with pytest.raises(InsertionError, match="does not fit"):
        fill_region(cylinder, Monodisperse(3e-3), count=1)


def test_fill_zero_count_gives_empty_arrays():
    positions, radii = fill_region(BoxRegion([0, 0, 0], [1, 1, 1]), Monodisperse(0.1), count=0)
    assert positions.shape == (0, 3) and radii.shape == (0,)


BOX = BoxRegion([0, 0, 0], [0.01, 0.01, 0.01])
SIZES = Monodisperse(1e-3)


@pytest.mark.parametrize("call, parameter", [
    (lambda: fill_region(BOX, SIZES), "count"),
    (lambda: fill_region(BOX, SIZES, count=10, volume_fraction=0.1), "volume_fraction"),
    (lambda: fill_region(BOX, SIZES, volume_fraction=0.7), "volume_fraction"),
    (lambda: fill_region(BOX, SIZES, volume_fraction=0.0), "volume_fraction"),
    (lambda: fill_region(BOX, SIZES, count=-1), "count"),
    (lambda: fill_region(BOX, SIZES, count=2.5), "count"),
    (lambda: fill_region(BOX, SIZES, count=10, seed=-1), "seed"),
    (lambda: fill_region(BOX, SIZES, count=10, max_attempts_per_particle=0),
     "max_attempts_per_particle"),
    (lambda: fill_region(BOX, SIZES, count=10, existing_positions=[[0, 0, 0]]), "existing_radii"),
    (lambda: fill_region(BOX, SIZES, count=10, existing_positions=[[0, 0, 0]],
                         existing_radii=[-1.0]), "existing_radii"),
    (lambda: fill_region(BOX, SIZES, count=10, existing_positions=[0, 0, 0],
                         existing_radii=[1.0]), "existing_positions"),
    (lambda: fill_region("box", SIZES, count=10), "region"),
    (lambda: fill_region(BOX, 1e-3, count=10), "distribution"),
    (lambda: fill_region(BOX, {"kind": "mono"}, count=10), "kind"),
])
def test_fill_rejects_bad_parameters(call, parameter):
    with pytest.raises(ValidationError, match=parameter):
        call()


@settings(max_examples=40, deadline=None)
# (boxes from 3 diameters: in a box of 2, the first sphere near the middle can leave no spot
# for a second one, which random sequential addition then cannot place; found by hypothesis)
@given(extents=st.tuples(*[st.floats(3.0, 12.0)] * 3),
       fraction=st.floats(0.005, 0.15),
       spread=st.floats(0.0, 0.8),
       seed=st.integers(0, 2**31 - 1))
def test_fill_property_random_boxes(extents, fraction, spread, seed):
    diameter = 1e-3
    lower = np.array([-0.3, 0.1, 2.0])
    box = BoxRegion(lower, lower + np.array(extents) * diameter)
    distribution = (Monodisperse(diameter) if spread < 0.01
                    else Uniform(diameter * (1.0 - spread), diameter))
    count = max(1, int(fraction * box.volume() / (math.pi / 6.0 * diameter ** 3)))
    positions, radii = fill_region(box, distribution, count=count, seed=seed,
                                   max_attempts_per_particle=2000)
    assert len(radii) == count
    assert np.all(box.contains(positions, radii))
    assert_no_overlap(positions, radii)


def test_a_region_behind_a_wall_is_named_with_the_wall():
    """A fill region outside the walls: the error says which wall it lies behind, instead of
    asking for a larger region."""
    sim = fragdem.Simulation(timestep=1e-6)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.add_box((0.0, 0.0, 0.0), (0.08, 0.08, 0.1), "glass", open_top=True)
    region = BoxRegion((0.1, 0.1, 0.01), (0.2, 0.2, 0.05))
    with pytest.raises(InsertionError, match="lies behind wall 'x_upper'"):
        fill_region(region, Monodisperse(4e-3), count=10, walls=wall_obstacles(sim))
    close = BoxRegion((0.01, 0.01, -0.05), (0.07, 0.07, 0.001))
    with pytest.raises(InsertionError, match="reaches only 0.001 m in front of wall 'z_lower'"):
        fill_region(close, Monodisperse(4e-3), count=10, walls=wall_obstacles(sim))
    inside = BoxRegion((0.01, 0.01, 0.01), (0.07, 0.07, 0.05))
    positions, _ = fill_region(inside, Monodisperse(4e-3), count=10, walls=wall_obstacles(sim))
    assert positions.shape == (10, 3)


def _liggghts_first_packets():
    import json
    from pathlib import Path
    path = Path(__file__).parent / "data" / "liggghts_insertion.json"
    return json.loads(path.read_text())["first_packet"]


def _placed(region, diameter, *, pooled_attempts, seed, **amount):
    from fragdem.insertion import InsertionError
    try:
        return fill_region(region, Monodisperse(diameter), seed=seed,
                           max_attempts_per_particle=50, pooled_attempts=pooled_attempts,
                           **amount)[0].shape[0]
    except InsertionError as error:
        assert error.positions.shape == (error.placed_count, 3)
        return error.placed_count


def test_pooled_attempts_place_as_many_as_liggghts_insert_pack():
    """One insert/pack packet of LIGGGHTS 3.8 (maxattempt 50, all_in yes; three seeds,
    tests/data/liggghts_insertion.json): 1500 spheres of 0.08 m asked for in movingMeshGran's
    box, 756-764 placed; 890 of 0.008 m at volume fraction 0.25 in heatTransfer_1's cylinder,
    889-891 placed. Pooled tries (count x 50 in all) place as many; 50 tries for each sphere,
    stopping at the first that fails, place about a fifth and a tenth fewer."""
    reference = _liggghts_first_packets()
    box = BoxRegion((-0.9, -0.4, -0.5), (0.9, 0.4, 0.0))
    liggghts_box = np.mean(reference["movingMeshGran"]["counts"])
    pooled = np.mean([_placed(box, 0.08, pooled_attempts=True, seed=seed, count=1500)
                      for seed in (1, 2, 3)])
    assert abs(pooled - liggghts_box) < 0.02 * liggghts_box
    cylinder = CylinderRegion((0.0, 0.0, 0.0), "z", 0.045, 0.15)
    low, high = min(reference["heatTransfer_1"]["counts"]), max(
        reference["heatTransfer_1"]["counts"])
    for seed in (1, 2, 3):
        assert low <= _placed(cylinder, 0.008, pooled_attempts=True, seed=seed,
                              volume_fraction=0.25) <= high
    # each sphere on its own 50 tries falls short
    assert _placed(box, 0.08, pooled_attempts=False, seed=1, count=1500) < 0.9 * liggghts_box
    assert _placed(cylinder, 0.008, pooled_attempts=False, seed=1, volume_fraction=0.25) < low


def test_top_up_tries_grow_as_liggghts_insert_pack_gives_them():
    """LIGGGHTS 3.8's insert/pack (calc_maxtry): count x maxattempt / (1 - np_region /
    particles_in_region), truncated; an empty region: count x maxattempt."""
    from fragdem.insertion import top_up_tries
    assert top_up_tries(1500, 50, 0, 1500) == 75000
    assert top_up_tries(736, 50, 764, 1500) == int(36800 / (1.0 - 764 / 1500))
    assert top_up_tries(0, 50, 1500, 1500) == 0
    assert top_up_tries(10, 50, 1600, 1500) == 500    # (over-full: no more than the plain pool)


def test_refills_of_an_unmoved_bed_place_as_many_as_liggghts_insert_pack():
    """LIGGGHTS 3.8 tops movingMeshGran's box up to 1500 spheres of 0.08 m every 100 steps
    without gravity, so each packet fills the gaps of the unmoved bed before it (eight seeds,
    tests/data/liggghts_insertion.json ``refills``): after a first packet of about 760 the six
    refills place 59-78 spheres in all (mean 67.3). fragdem's packets with the tries that
    grow with the fill (top_up_tries), eight seeds, place 73.1 on average; a pool of
    count x 50 alone places 54.6."""
    from fragdem.insertion import InsertionError, top_up_tries
    import json
    from pathlib import Path
    packets = json.loads((Path(__file__).parent / "data" / "liggghts_insertion.json")
                         .read_text())["refills"]["packets"]
    liggghts_refills = np.mean([sum(seed[1:]) for seed in packets])
    box = BoxRegion((-0.9, -0.4, -0.5), (0.9, 0.4, 0.0))
    target = 1500

    def refilled(seed, grown):
        positions, radii = np.empty((0, 3)), np.empty(0)
        placed = []
        for packet in range(len(packets[0])):
            count = target - positions.shape[0]
            tries = top_up_tries(count, 50, positions.shape[0], target) if grown else None
            try:
                new, new_radii = fill_region(box, Monodisperse(0.08), count=count,
                                             seed=1000 * seed + packet,
                                             existing_positions=positions,
                                             existing_radii=radii,
                                             max_attempts_per_particle=50, pooled_attempts=True,
                                             pooled_attempts_total=tries)
            except InsertionError as error:
                new, new_radii = error.positions, error.radii
            placed.append(new.shape[0])
            positions = np.concatenate([positions, new])
            radii = np.concatenate([radii, new_radii])
        return sum(placed[1:])

    grown = np.mean([refilled(seed, True) for seed in range(8)])
    assert abs(grown - liggghts_refills) < 0.15 * liggghts_refills
    plain = np.mean([refilled(seed, False) for seed in range(8)])
    assert plain < 0.85 * liggghts_refills


def test_pooled_attempts_total_is_checked():
    from fragdem.errors import ValidationError
    box = BoxRegion((0.0, 0.0, 0.0), (0.1, 0.1, 0.1))
    with pytest.raises(ValidationError, match="pooled_attempts_total = 10 .*without pooled"):
        fill_region(box, Monodisperse(0.01), count=5, pooled_attempts_total=10)
    with pytest.raises(ValidationError, match=r"pooled_attempts_total = 10 is out of range: "
                                              r"must be an integer >= 250"):
        fill_region(box, Monodisperse(0.01), count=5, pooled_attempts=True,
                    max_attempts_per_particle=50, pooled_attempts_total=10)
