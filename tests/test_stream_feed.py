"""Stream feeds (LIGGGHTS fix insert/stream): spheres in the face's extruded volume move at the
given velocity, untouched, until they cross the face, then fall; rates, caps, checkpoints."""
import math

import numpy as np
import pytest

import fragdem
from fragdem.errors import ValidationError
from fragdem.stream import InsertionFace, StreamFeed
from helpers import DENSITY, make_simulation, sphere_mass

RADIUS = 1e-3
FACE_Z = 0.1
SQUARE = ([[0, 0, FACE_Z], [0.04, 0, FACE_Z], [0.04, 0.04, FACE_Z], [0, 0.04, FACE_Z]],
          [[0, 1, 2], [0, 2, 3]])
SPEED = 1.0
TIMESTEP = 1e-5


def stream_case(seed=1, gravity=(0, 0, -9.81), **options):
    sim = make_simulation(TIMESTEP, gravity=gravity, threads=1)
    sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass"))
    settings = dict(velocity=(0, 0, -SPEED), mass_rate=0.05, extrude_length=0.01, seed=seed)
    settings.update(options)
    feed = sim.add_operation(StreamFeed(SQUARE, {"kind": "monodisperse", "diameter": 2 * RADIUS},
                                        "glass", **settings))
    return sim, feed


def crossed_mass(sim):
    particles = sim.particles
    return float(particles.masses[particles.positions[:, 2] < FACE_Z].sum())


def test_the_mass_crossing_the_face_follows_the_rate_from_the_start():
    """A packet holds what is due by the next insertion: the mass below the face is the rate
    times the time from the first interval on (a region feed would be one interval late)."""
    sim, feed = stream_case()
    mass = sphere_mass(RADIUS)
    for _ in range(6):
        sim.run(500, progress=False)
        # the packet's centres lie r to L + r behind the face: crossing from r / v on
        assert abs(crossed_mass(sim) - 0.05 * (sim.time - RADIUS / SPEED)) < 8 * mass
        # packets at steps 0, 1000, ...: each holds what is due by the next one
        next_insertion = (sim.step // 1000 + 1) * 1000 * TIMESTEP
        assert abs(feed.inserted_mass - 0.05 * next_insertion) < 1.5 * mass
    assert feed.inserted_mass == pytest.approx(sim.particles.masses.sum())


def test_held_particles_move_at_the_velocity_and_fall_freely_once_across():
    """Above the face every particle has exactly the stream velocity (no gravity, no contact);
    from the step at which its centre reaches the face it falls under gravity: x and v as the
    free fall from the crossing (velocity Verlet is exact for a constant force)."""
    sim, feed = stream_case(mass_rate=0.2)
    sim.run(1, progress=False)                # the first packet (inserted at step 0)
    particles = sim.particles
    inserted_at = particles.positions.copy() + np.array([0, 0, SPEED * TIMESTEP])
    ids = particles.ids.copy()
    release = particles.release_time.copy()
    assert np.all(release > 0.0) and ids.size > 100
    crossed_seen = 0
    for _ in range(30):
        sim.run(40, progress=False)
        rows = np.searchsorted(sim.particles.ids, ids)
        z = sim.particles.positions[rows, 2]
        vz = sim.particles.velocities[rows, 2]
        held = release > sim.time
        assert np.all(sim.particles.velocities[rows][held] == [0.0, 0.0, -SPEED])
        assert np.all(z[held] > FACE_Z)
        # across the face: free from the first step whose force evaluation sees the release
        # time (its closing half kick has gravity: velocity Verlet then follows the free fall
        # from half a step before)
        release_step = np.ceil(release / TIMESTEP - 1e-9)
        fall = (sim.step - release_step[~held]) * TIMESTEP
        at_release = inserted_at[~held, 2] - SPEED * release_step[~held] * TIMESTEP
        assert np.all(at_release <= FACE_Z + 1e-12)
        assert np.all(at_release > FACE_Z - SPEED * TIMESTEP - 1e-12)
        expected_z = at_release - SPEED * fall - 0.5 * 9.81 * (fall ** 2 + fall * TIMESTEP)
        free = z[~held] > 2 * RADIUS   # (not yet on the floor or touching another)
        np.testing.assert_allclose(z[~held][free], expected_z[free], rtol=0, atol=1e-12)
        np.testing.assert_allclose(vz[~held][free], -SPEED - 9.81 * (fall[free] + 0.5 * TIMESTEP),
                                   rtol=0, atol=1e-12)
        crossed_seen = max(crossed_seen, int(np.count_nonzero(~held)))
    assert crossed_seen == ids.size


def test_held_particles_are_not_seen_by_contacts():
    """A sphere at rest inside the extruded volume (no gravity): the held stream passes
    through it without a force on either, and its contacts start only below the face
    (LIGGGHTS pushes it: measured, docs/physics.md)."""
    sim, feed = stream_case(gravity=(0, 0, 0), particle_rate=20000.0, mass_rate=None)
    sim.add_particles([[0.02, 0.02, FACE_Z + 0.005]], 0.006, "glass")
    sim.run(300, progress=False)
    big = sim.particles.ids == 1
    assert feed.inserted_count > 150
    assert np.all(sim.particles.velocities[big] == 0.0)
    held = sim.particles.release_time > sim.time
    assert held.sum() > 50 and sim.contact_count() == 0
    # held spheres overlap the big one and nothing happens to either
    distance = np.linalg.norm(sim.particles.positions[held] - sim.particles.positions[big], axis=1)
    assert np.any(distance < 0.006 + RADIUS)
    assert np.all(sim.particles.velocities[held] == [0.0, 0.0, -SPEED])


def test_no_overlaps_at_insertion():
    """Each new packet keeps off every sphere present: the packets before it (dense: the
    stream is one diameter deep) and a sphere at rest in the extruded volume."""
    sim, feed = stream_case(gravity=(0, 0, 0), mass_rate=0.5, every=200, extrude_length=None)
    sim.add_particles([[0.02, 0.02, FACE_Z + 0.002]], 0.004, "glass")
    sim.run(0, progress=False)
    for _ in range(4):
        before = int(sim.particles.ids.max())
        sim.run(200, progress=False)    # a packet at the end of the last step
        positions, radii, ids = sim.particles.positions, sim.particles.radii, sim.particles.ids
        new = ids > before
        gaps = np.linalg.norm(positions[new][:, None] - positions[None], axis=2) - \
            (radii[new][:, None] + radii[None])
        gaps[np.arange(new.sum()), np.flatnonzero(new)] = np.inf
        assert new.sum() > 80 and gaps.min() >= -1e-12
    assert feed.shortfall == 0


@pytest.mark.parametrize("cap", ["max_count", "max_mass"])
def test_caps_end_the_feed(cap):
    mass = sphere_mass(RADIUS)
    limit = {"max_count": 100, "max_mass": 100.5 * mass}[cap]
    sim, feed = stream_case(**{cap: limit})
    sim.run(4000, progress=False)
    assert feed.inserted_count == sim.particles.count == 100
    assert feed.inserted_mass <= 100.5 * mass
    assert feed._counters["ended"]


def test_same_seed_same_stream_and_a_run_split_anywhere_is_bit_identical(tmp_path):
    reference, _ = stream_case(seed=4)
    reference.run(1500, progress=False)
    again, _ = stream_case(seed=4)
    again.run(1500, progress=False)
    other, _ = stream_case(seed=5)
    other.run(1500, progress=False)
    assert not np.array_equal(other.particles.positions, reference.particles.positions)
    for split in (1, 777):
        sim, _ = stream_case(seed=4)
        sim.run(split, progress=False)
        sim.save_checkpoint(tmp_path / f"split{split}.h5")
        resumed = fragdem.Simulation.from_checkpoint(tmp_path / f"split{split}.h5")
        feed = resumed.add_operation(StreamFeed(
            SQUARE, {"kind": "monodisperse", "diameter": 2 * RADIUS}, "glass",
            velocity=(0, 0, -SPEED), mass_rate=0.05, extrude_length=0.01, seed=4))
        resumed.run(1500 - split, progress=False)
        for name, values in reference.particles.snapshot().items():
            assert np.array_equal(values, again.particles.field(name)), name
            assert np.array_equal(values, resumed.particles.field(name)), (split, name)
        assert feed.inserted_mass == reference.operations[0].inserted_mass


def test_case_file_stream_feed(tmp_path):
    from fragdem.io.case import build_simulation, load_case
    (tmp_path / "face.stl").write_text(
        "solid f\nfacet normal 0 0 1\nouter loop\nvertex 0 0 100\nvertex 40 0 100\n"
        "vertex 40 40 100\nendloop\nendfacet\nendsolid f\n")
    text = """
[simulation]
timestep = 1e-5
steps = 10
gravity = [0.0, 0.0, -9.81]
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
[[feeds]]
mode = "stream"
material = "glass"
face = { file = "face.stl", scale = 1e-3 }
distribution = { kind = "monodisperse", diameter = 2e-3 }
velocity = [0.0, 0.0, -1.0]
mass_rate = 0.05
extrude_length = 0.01
max_count = 30
"""
    (tmp_path / "case.toml").write_text(text)
    sim, _ = build_simulation(load_case(tmp_path / "case.toml"), output_dir=tmp_path / "out")
    feed = [op for op in sim.operations if isinstance(op, StreamFeed)][0]
    assert feed.max_count == 30 and feed._interval == 1000
    assert np.allclose(feed.face.vertices[:, 2], 0.1)
    for bad, message in (
            ('extrude_length = 0.01', "give exactly one of extrude_length"),  # with every
            ('region = { type = "box", lower = [0, 0, 0], upper = [1, 1, 1] }',
             "feeds[0].region is not allowed for mode = 'stream'")):
        extra = bad if "region" in bad else "every = 10"
        (tmp_path / "bad.toml").write_text(text + extra + "\n")
        with pytest.raises(ValidationError, match=message.replace("[", r"\[").replace(".", r"\.")):
            build_simulation(load_case(tmp_path / "bad.toml"), output_dir=tmp_path / "out2")


@pytest.mark.parametrize("options, message", [
    (dict(velocity=(1.0, 0.0, 0.0)), r"velocity = \(1\.0, 0\.0, 0\.0\) is out of range: its "
                                     r"component along the face normal .* must be non-zero"),
    (dict(extrude_length=-0.01), r"extrude_length = -0\.01 is out of range: must be > 0"),
    (dict(every=0, extrude_length=None), r"every = 0 is out of range: must be an integer >= 1"),
    (dict(every=10), r"extrude_length = 0\.01, every = 10: give exactly one"),
    (dict(max_count=0), r"max_count = 0 is out of range: must be an integer >= 1"),
    (dict(max_mass=0.0), r"max_mass = 0\.0 is out of range: must be > 0"),
    (dict(all_in=True, extrude_length=1e-3), r"extrude_length = 0\.001 is out of range: with "
                                             r"all_in it must be >= the largest diameter"),
])
def test_bad_input_names_key_value_and_range(options, message):
    settings = dict(velocity=(0, 0, -1.0), mass_rate=0.05, extrude_length=0.01)
    settings.update(options)
    with pytest.raises(ValidationError, match=message):
        StreamFeed(SQUARE, {"kind": "monodisperse", "diameter": 2e-3}, "glass", **settings)


def test_a_face_must_be_planar():
    vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.1]]
    with pytest.raises(ValidationError, match="not in one plane"):
        InsertionFace(vertices, [[0, 1, 2], [0, 2, 3]])


def test_the_extruded_volume_must_lie_in_the_domain():
    sim, _ = stream_case()
    sim.set_domain((0, 0, 0), (0.04, 0.04, 0.105))
    with pytest.raises(ValidationError, match="leaves the domain .* along z"):
        sim.add_operation(StreamFeed(SQUARE, {"kind": "monodisperse", "diameter": 2e-3},
                                     "glass", velocity=(0, 0, -1.0), mass_rate=0.05,
                                     extrude_length=0.01, name="second"))


def test_region_feed_caps():
    from fragdem.feed import Feed
    from fragdem.insertion import BoxRegion, Monodisperse
    sim = make_simulation(2e-5, gravity=(0, 0, -9.81))
    sim.add_box((0, 0, 0), (0.04, 0.04, 0.2), "glass", open_top=True)
    feed = sim.add_operation(Feed(BoxRegion((0.002, 0.002, 0.15), (0.038, 0.038, 0.19)),
                                  Monodisperse(2 * RADIUS), "glass", particle_rate=20000.0,
                                  every=50, seed=3, max_mass=123.5 * sphere_mass(RADIUS)))
    sim.run(1000, progress=False)
    assert feed.inserted_count == sim.particles.count == 123
    assert DENSITY > 0 and math.isfinite(feed.inserted_mass)
