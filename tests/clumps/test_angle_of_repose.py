"""The angle-of-repose measurement of validation/angle_of_repose.py against synthetic heaps of
known angle: spheres whose tops lie on a cone of half-opening 90 deg - theta (closed form:
top = H - r tan theta), with spheres inside the heap, beside the base and below it."""
import math

import numpy as np
import pytest

from helpers import load_script


def _module():
    return load_script("validation/angle_of_repose.py", "angle_of_repose")


angle_of_repose = _module().angle_of_repose

RADIUS = 1e-3
BASE_RADIUS = 0.02


def cone_heap(angle_deg, *, cap_fraction=1.0, centre=(0.0, 0.0), seed=0):
    """Spheres of RADIUS: 6000 whose tops lie on the cone top = H - r tan(angle) over the base
    (H = BASE_RADIUS tan(angle), so the cone meets the base at its rim), the cone cut flat at
    ``cap_fraction`` H (a rounded apex stand-in), one at the apex, 3000 below the surface, 500
    outside the base and 500 below it (none of which may count)."""
    rng = np.random.default_rng(seed)
    slope = math.tan(math.radians(angle_deg))
    height = BASE_RADIUS * slope

    def disc_points(count, radius):
        distance = radius * np.sqrt(rng.uniform(0.0, 1.0, count))
        azimuth = rng.uniform(-math.pi, math.pi, count)
        return distance, np.column_stack([centre[0] + distance * np.cos(azimuth),
                                          centre[1] + distance * np.sin(azimuth)])

    distance, xy = disc_points(6000, BASE_RADIUS)
    distance = np.r_[0.0, distance]
    xy = np.vstack([centre, xy])
    top = np.minimum(height - distance * slope, cap_fraction * height)
    surface = np.column_stack([xy, top - RADIUS])
    inner_distance, inner_xy = disc_points(3000, BASE_RADIUS)
    inner_top = (height - inner_distance * slope) * rng.uniform(0.1, 0.9, 3000)
    inner = np.column_stack([inner_xy, inner_top - RADIUS + 1e-9])
    azimuth = rng.uniform(-math.pi, math.pi, 500)
    beside = np.column_stack([centre[0] + 1.2 * BASE_RADIUS * np.cos(azimuth),
                              centre[1] + 1.2 * BASE_RADIUS * np.sin(azimuth),
                              np.full(500, 2.0 * height)])
    _, below_xy = disc_points(500, BASE_RADIUS)
    below = np.column_stack([below_xy, rng.uniform(-0.05, -RADIUS - 1e-6, 500)])
    positions = np.vstack([surface, inner, beside, below])
    order = rng.permutation(positions.shape[0])
    return positions[order], np.full(positions.shape[0], RADIUS), height


@pytest.mark.parametrize("angle_deg", [12.0, 30.0, 41.0])
def test_cone_of_known_angle(angle_deg):
    positions, radii, height = cone_heap(angle_deg, centre=(0.003, -0.002))
    result = angle_of_repose(positions, radii, BASE_RADIUS, centre=(0.003, -0.002))
    # the surface points are the cone's: the flank fit and atan(H / R) are the cone's angle
    assert result["angle_deg"] == pytest.approx(angle_deg, abs=1e-9)
    assert result["height"] == pytest.approx(height, rel=1e-12)
    assert result["cone_angle_deg"] == pytest.approx(angle_deg, abs=1e-9)
    assert result["spheres"] == 6001 + 3000
    assert result["flank_points"] > 20


def test_flat_cap_leaves_the_flank_angle():
    # a cone cut flat at 0.85 H: H is the cap's, the flank (0.2 to 0.8 of it) still the cone's
    positions, radii, height = cone_heap(30.0, cap_fraction=0.85, seed=1)
    result = angle_of_repose(positions, radii, BASE_RADIUS)
    assert result["height"] == pytest.approx(0.85 * height, rel=1e-12)
    assert result["angle_deg"] == pytest.approx(30.0, abs=1e-9)
    assert result["cone_angle_deg"] == pytest.approx(
        math.degrees(math.atan(0.85 * height / BASE_RADIUS)), abs=1e-9)


def test_refuses_what_it_cannot_measure():
    with pytest.raises(ValueError, match="base_radius"):
        angle_of_repose(np.zeros((1, 3)), np.ones(1), 0.0)
    with pytest.raises(ValueError, match="no sphere lies over the base"):
        angle_of_repose([[1.0, 0.0, 0.5]], [1e-3], BASE_RADIUS)
    with pytest.raises(ValueError, match="flank"):
        angle_of_repose([[0.0, 0.0, 1e-3]], [1e-3], BASE_RADIUS)
