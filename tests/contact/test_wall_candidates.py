"""The plane-wall kernel visits only the particles within the skin of a plane (and every
particle for a moving plane): results are bit-identical to checking every plane, and no contact
is missed between neighbour builds."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fragdem
from fragdem.contact import kernels
from fragdem.insertion import BoxRegion, Monodisperse, fill_region
from helpers import make_simulation

RADIUS = 1e-3


def pile(moving_lid: bool) -> fragdem.Simulation:
    """Spheres thrown into a closed box (tilted floor), settling with friction: contacts open
    and close on every plane and the neighbour list is rebuilt many times."""
    sim = make_simulation(2e-6, restitution=0.4, friction=0.5, gravity=(0.0, 0.0, -9.81))
    side = 0.012
    sim.add_box((0, 0, 0), (side, side, 0.02), "glass", open_top=True)
    sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0.001), normal=(0.2, 0.1, 1.0),
                                   material="glass", name="tilted"))
    if moving_lid:
        sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0.021), normal=(0, 0, -1), material="glass",
                                       velocity=(0.0, 0.0, -0.5), name="lid"))
    positions, radii = fill_region(BoxRegion((0, 0, 0.003), (side, side, 0.02)),
                                   Monodisperse(2 * RADIUS), count=100, seed=4)
    rng = np.random.default_rng(3)
    sim.add_particles(positions, radii, "glass",
                      velocities=rng.normal(0.0, 0.5, (100, 3)) - (0, 0, 1.0),
                      angular_velocities=rng.normal(0.0, 50.0, (100, 3)))
    return sim


@pytest.mark.parametrize("moving_lid", [False, True])
def test_culled_planes_give_the_same_bits_as_checking_every_plane(monkeypatch, moving_lid):
    states = []
    for cull in (True, False):
        if not cull:
            # more planes than mask bits: every particle is checked against every plane
            monkeypatch.setattr(kernels, "WALL_MASK_BITS", 0)
        sim = pile(moving_lid)
        sim.run(10000, progress=False)
        rows, masks = sim.force_compute._wall_candidates
        if cull:
            # the static planes are culled; a moving plane is checked for every particle
            bits = sum(int(mask).bit_count() for mask in masks)
            assert 0 < bits < sim.particles.count * len(sim.walls)
            assert (rows.size == sim.particles.count) == moving_lid
            assert sim.neighbors.builds > 5
            assert np.count_nonzero(sim.particles.wall_overlap) > 20
        else:
            assert rows.size == sim.particles.count and np.all(masks == kernels.ALL_WALLS)
        states.append(sim.particles.snapshot())
    for name, values in states[0].items():
        assert np.array_equal(values, states[1][name]), name


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_no_touching_plane_is_missed_before_the_next_build(seed):
    """Reference positions anywhere near 4 planes, then every particle moved and grown by up
    to half the skin (the most a neighbour build allows): every touching (particle, plane) is
    a candidate, and a touching contact left out of the candidates could not have been."""
    rng = np.random.default_rng(seed)
    count, skin = 400, 2e-4
    normals = rng.normal(size=(4, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    points = rng.uniform(-1e-3, 1e-3, (4, 3))
    reference = rng.uniform(-4e-3, 4e-3, (count, 3))
    reference_radii = rng.uniform(0.5e-3, 1.5e-3, count)
    moves = np.array([False, False, False, rng.random() < 0.5])
    history = [np.zeros((count, 4, 3)), np.zeros((count, 4, 0)), np.zeros((count, 4)),
               np.zeros((count, 4), np.int8),
               np.zeros((count, 4)), np.ones((count, 4)), np.zeros((count, 4)),
               np.zeros((count, 4))]
    # wall 2 is a cylinder about the axis ``normals[2]`` through ``points[2]`` (of a random
    # side), the others planes
    shapes = np.zeros((4, 4))
    side = rng.choice([0.0, -1.0, 1.0])
    shapes[2] = (rng.uniform(1e-3, 3e-3), side, 0.0, 0.0)
    masks = np.zeros(count, np.int64)
    kernels.plane_wall_candidates(reference, reference_radii, points, normals, shapes, moves,
                                  skin, *history, True, masks)
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    share = rng.uniform(0.0, 1.0, count)   # of the half skin: displacement, the rest growth
    budget = 0.4999 * skin * rng.uniform(0.0, 1.0, count)
    positions = reference + direction * (share * budget)[:, None]
    radii = reference_radii + (1.0 - share) * budget
    # gap[a, w] = signed distance of particle a from plane w - its radius
    gap = np.einsum("wak,wk->aw", positions[None, :, :] - points[:, None, :], normals) \
        - radii[:, None]
    relative = positions - points[2]
    radial = relative - np.outer(relative @ normals[2], normals[2])
    beyond = np.linalg.norm(radial, axis=1) - shapes[2, 0]
    gap[:, 2] = {0.0: np.abs(beyond), 1.0: beyond, -1.0: -beyond}[side] - radii
    touching = gap < 0.0
    candidate = ((masks[:, None] >> np.arange(4)) & 1).astype(bool)
    assert touching.any() and not candidate.all()
    assert np.all(candidate[touching])
    if moves[3]:
        assert np.all(candidate[:, 3])   # a moving plane is a candidate for every particle
