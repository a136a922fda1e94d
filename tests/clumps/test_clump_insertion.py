"""Clumps filled into a region (fragdem.clumps.insertion): no constituent sphere overlaps a
sphere of another clump, a pre-existing particle or a wall; every sphere lies in the region;
the orientations are unit quaternions spread over the rotations; from Python and from a case
file."""
import math

import numpy as np
import pytest

import fragdem
from fragdem.clumps.insertion import bounding_radius, fill_region_with_clumps
from fragdem.clumps.rotation import rotation_matrices
from fragdem.insertion import BoxRegion, CylinderRegion, InsertionError, wall_obstacles
from fragdem.io.case import InsertionShortfallWarning, build_simulation, parse_case

from test_clump_case import CASE
from test_clump_simulation import RADIUS, simulation

CORNERS = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3.0)
TETRAHEDRON = fragdem.ClumpTemplate(centres=0.6 * RADIUS * CORNERS, radii=[RADIUS] * 4)


def constituents(template, positions, orientations):
    """The spheres' centres (clump-major) and radii: x_k = X + R b_k."""
    levers = np.einsum("nab,kb->nka", rotation_matrices(orientations), template.centres)
    return ((positions[:, None, :] + levers).reshape(-1, 3),
            np.tile(template.radii, positions.shape[0]))


def closest_gap(centres, radii, owner, other_centres=None, other_radii=None):
    """The smallest |x_i - x_j| - r_i - r_j over pairs of spheres of different clumps (or,
    with ``other_*``, between the spheres and those)."""
    if other_centres is None:
        distance = np.linalg.norm(centres[:, None] - centres[None], axis=2)
        gap = distance - radii[:, None] - radii[None]
        gap[owner[:, None] == owner[None]] = np.inf
    else:
        distance = np.linalg.norm(centres[:, None] - other_centres[None], axis=2)
        gap = distance - radii[:, None] - other_radii[None]
    return float(gap.min())


def test_filled_clumps_overlap_nothing_and_lie_in_the_region():
    sim = simulation(1e-6, floor=False)
    sim.add_box((0.0, 0.0, 0.0), (0.012, 0.012, 0.012), "glass", open_top=True)
    # pre-existing spheres in the region, and the box's planes cut through it
    sim.add_particles([[x, y, 4e-3] for x in (2e-3, 6e-3, 1e-2) for y in (3e-3, 8e-3)],
                      0.8 * RADIUS, "glass")
    existing = sim.particles.positions.copy(), sim.particles.radii.copy()
    region = BoxRegion((-1e-3, -1e-3, 0.0), (0.012, 0.012, 0.012))   # (wider than the box)
    with pytest.raises(InsertionError, match=r"placed \d+ of 300 requested clumps") as jammed:
        fill_region_with_clumps(region, TETRAHEDRON, count=300, seed=3,
                                existing_positions=existing[0], existing_radii=existing[1],
                                walls=wall_obstacles(sim))
    placed = jammed.value.placed_count
    assert 20 < placed < 300   # (the error holds what fit)
    assert jammed.value.positions.shape == (placed, 3)
    assert jammed.value.orientations.shape == (placed, 4)
    positions, orientations = fill_region_with_clumps(
        region, TETRAHEDRON, count=20, seed=3, existing_positions=existing[0],
        existing_radii=existing[1], walls=wall_obstacles(sim))
    assert np.array_equal(positions, jammed.value.positions[:20])   # the same draws
    assert np.allclose(np.linalg.norm(orientations, axis=1), 1.0, rtol=0, atol=1e-15)
    centres, radii = constituents(TETRAHEDRON, positions, orientations)
    owner = np.repeat(np.arange(20), 4)
    assert closest_gap(centres, radii, owner) >= 0.0
    assert closest_gap(centres, radii, owner, *existing) >= 0.0
    # every sphere inside the region and in front of the box's five planes
    assert np.all(centres - radii[:, None] >= region.lower - 1e-15)
    assert np.all(centres + radii[:, None] <= region.upper + 1e-15)
    for wall in sim.walls.walls:
        signed = (centres - wall.point) @ wall.normal
        assert signed.min() >= radii.max() - 1e-15
    # they go into the simulation as they are: the first run finds no overlap and no motion
    # but the fall
    sim.add_clumps(template=TETRAHEDRON, positions=positions, orientations=orientations,
                   material="glass")
    sim.run(1)
    assert sim.contact_count() == 0


def test_fill_orientations_are_spread_over_the_rotations_and_the_volume_fraction_is_met():
    # uniform (Haar) rotations have E[R] = 0: each entry of the mean of n rotation matrices
    # has standard deviation 1 / sqrt(3 n)
    region = CylinderRegion((0.0, 0.0, 0.0), "z", 0.02, 0.02)
    positions, orientations = fill_region_with_clumps(region, TETRAHEDRON,
                                                      volume_fraction=0.1, seed=5)
    count = positions.shape[0]
    assert count == math.ceil(0.1 * region.volume() / TETRAHEDRON.volume)
    assert count * TETRAHEDRON.volume / region.volume() >= 0.1
    mean = rotation_matrices(orientations).mean(axis=0)
    assert np.abs(mean).max() < 5.0 / math.sqrt(3.0 * count)
    # every sphere inside the cylinder
    centres, radii = constituents(TETRAHEDRON, positions, orientations)
    assert np.all(np.hypot(centres[:, 0], centres[:, 1]) + radii <= 0.02 + 1e-15)
    # (the centre of mass of the overlapping spheres is estimated: its stated accuracy)
    assert bounding_radius(TETRAHEDRON) == pytest.approx(1.6 * RADIUS, rel=1e-4)


def test_bad_fills_are_refused_naming_the_parameter():
    region = BoxRegion((0, 0, 0), (0.01, 0.01, 0.01))
    with pytest.raises(fragdem.ValidationError, match="exactly one of count or volume_fraction"):
        fill_region_with_clumps(region, TETRAHEDRON)
    with pytest.raises(fragdem.ValidationError, match="volume_fraction"):
        fill_region_with_clumps(region, TETRAHEDRON, volume_fraction=0.7)
    with pytest.raises(fragdem.ValidationError, match="max_attempts_per_clump = 0"):
        fill_region_with_clumps(region, TETRAHEDRON, count=3, max_attempts_per_clump=0)
    with pytest.raises(fragdem.ValidationError, match="must be a fragdem.ClumpTemplate"):
        fill_region_with_clumps(region, [[0, 0, 0]], count=3)
    with pytest.raises(InsertionError, match=r"bounding radius 0.0016\d* m.*does not fit"):
        fill_region_with_clumps(BoxRegion((0, 0, 0), (0.003, 0.01, 0.01)), TETRAHEDRON,
                                count=1)


def test_a_case_file_fills_clumps_into_a_region():
    text = CASE.replace(
        "positions = [[0.0, 0.0, 0.01], [0.004, 0.0, 0.01]]\n",
        "insert = { count = 25, seed = 4, region = { type = \"box\", lower = [-0.01, -0.01, "
        "0.0], upper = [0.01, 0.01, 0.01] } }\n")
    sim, _ = build_simulation(parse_case(text))
    assert sim.clumps.count == 25
    assert sim.particles.positions[:, 2].min() - sim.particles.radii.max() >= 0.0
    with pytest.raises(fragdem.ValidationError, match="exactly one of positions and insert"):
        build_simulation(parse_case(CASE.replace(
            "velocity = [0.0, 0.0, -0.5]\n",
            "insert = { count = 2, region = { type = \"box\", lower = [0, 0, 0], upper = "
            "[0.01, 0.01, 0.01] } }\n")))
    with pytest.raises(fragdem.ValidationError, match="random_orientations is not allowed "
                                                      "with insert"):
        build_simulation(parse_case(text.replace("velocity = [0.0, 0.0, -0.5]\n",
                                                 "random_orientations = 3\n")))
    crowded = text.replace("count = 25", "count = 5000")
    with pytest.raises(fragdem.ValidationError, match="placed .* of 5000 requested clumps"):
        build_simulation(parse_case(crowded))
    with pytest.warns(InsertionShortfallWarning, match="of the 5000"):
        sim, _ = build_simulation(parse_case(crowded.replace("seed = 4", "seed = 4, "
                                                          "on_shortfall = \"warn\"")))
    assert 25 < sim.clumps.count < 5000


def test_pooled_tries_refill_a_full_bed_further():
    """The refill of a nearly full bed of clumps (25 of them, 8 more asked for): with a pool of
    tries grown as LIGGGHTS' insert/pack grows it (top_up_tries: 8 x 20 / (1 - 25/33)) the
    refill follows the plain pool's tries draw for draw (the same seed) and goes on where that
    pool runs out, so it places at least as many, and more where the plain pool ran out."""
    from fragdem.insertion import top_up_tries
    region = BoxRegion((0.0, 0.0, 0.0), (0.012, 0.012, 0.012))
    bed, bed_orientations = fill_region_with_clumps(region, TETRAHEDRON, count=25, seed=2,
                                                    max_attempts_per_clump=2000)
    existing, existing_radii = constituents(TETRAHEDRON, bed, bed_orientations)
    placed = {False: [], True: []}
    for seed in range(6):
        for grown in (False, True):
            tries = top_up_tries(8, 20, 25, 33) if grown else None
            try:
                positions, _ = fill_region_with_clumps(
                    region, TETRAHEDRON, count=8, seed=seed, existing_positions=existing,
                    existing_radii=existing_radii, max_attempts_per_clump=20,
                    pooled_attempts=True, pooled_attempts_total=tries)
            except InsertionError as error:
                positions = error.positions
            placed[grown].append(positions.shape[0])
    assert max(placed[False]) < 8                   # the plain pool of 8 x 20 tries runs out
    assert all(more >= fewer for more, fewer in zip(placed[True], placed[False]))
    assert sum(placed[True]) > sum(placed[False]) + 6   # four times the tries place more


def test_pooled_tries_are_checked():
    region = BoxRegion((0.0, 0.0, 0.0), (0.01, 0.01, 0.01))
    with pytest.raises(fragdem.ValidationError, match="pooled_attempts_total = 10 .*without "
                                                      "pooled"):
        fill_region_with_clumps(region, TETRAHEDRON, count=3, pooled_attempts_total=10)
    with pytest.raises(fragdem.ValidationError, match=r"pooled_attempts_total = 10 is out of "
                                                      r"range"):
        fill_region_with_clumps(region, TETRAHEDRON, count=3, pooled_attempts=True,
                                max_attempts_per_clump=50, pooled_attempts_total=10)
