"""Several steps in one compiled loop (fragdem.multistep) give the bits of the same steps run one
at a time from Python (``use_compiled_steps = False``), through neighbour builds, mesh candidate
rebuilds, outputs, guard checks, feeds and runs split at any step."""
import numpy as np
import pytest

import fragdem
from fragdem import multistep
from fragdem.insertion import BoxRegion, Monodisperse, fill_region
from fragdem.outputs import ThermoWriter


@pytest.fixture
def stops(monkeypatch):
    """The codes the compiled loop returned, call by call."""
    codes = []
    loop = multistep.advance_quiet_steps

    class Recording:
        """The loop, recording its codes; the rest of the dispatcher (its versions and cache,
        which compile_ahead reads before a run) is the loop's own."""

        def __call__(self, *arguments):
            done, code = loop(*arguments)
            codes.append(int(code))
            return done, code

        def __getattr__(self, name):
            return getattr(loop, name)
    monkeypatch.setattr(multistep, "advance_quiet_steps", Recording())
    return codes


def falling_spheres(floor, compiled, tmp_path, name, count=40, check_every=50,
                    thermo=True):
    sim = fragdem.Simulation(timestep=2e-6, gravity=(0.0, 0.0, -9.81), check_every=check_every)
    sim.use_compiled_steps = compiled
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.6, friction=0.4)
    sim.add_box((0, 0, 0), (0.01, 0.01, 0.01), "glass", open_top=True)
    if floor == "mesh":
        # a raised mesh floor (a shallow V, so a sphere in its fold touches both triangles)
        vertices = np.array([[0, 0, 2e-3], [0.005, 0, 1.6e-3], [0.005, 0.01, 1.6e-3],
                             [0, 0.01, 2e-3], [0.01, 0, 2e-3], [0.01, 0.01, 2e-3]])
        triangles = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
        sim.add_mesh_wall((vertices, triangles), "glass", max_contacts=1)
        # one sphere falls into the fold: two contacts, one slot (an overflow)
        sim.add_particles([[0.005, 0.005, 2.5e-3]], 0.8e-3, "glass", velocities=[[0, 0, -0.5]])
    positions, radii = fill_region(BoxRegion((0, 0, 0.0035), (0.01, 0.01, 0.01)),
                                   Monodisperse(1.6e-3), count=count, seed=5)
    rng = np.random.default_rng(9)
    sim.add_particles(positions, radii, "glass", velocities=rng.normal(0.0, 0.5, (count, 3)),
                      angular_velocities=rng.normal(0.0, 50.0, (count, 3)))
    if thermo:
        sim.add_operation(ThermoWriter(tmp_path / f"{name}.csv", every=37))
    return sim


def assert_same_bits(one, other):
    assert one.step == other.step and one.time == other.time
    for name, values in one.particles.snapshot().items():
        assert np.array_equal(values, other.particles.field(name)), name
    assert np.array_equal(one.pair_history.shear, other.pair_history.shear)
    assert np.array_equal(one.pair_history.overlap, other.pair_history.overlap)


@pytest.mark.parametrize("floor", ["planes", "mesh"])
def test_the_compiled_loop_gives_the_bits_of_steps_from_python(tmp_path, stops, floor):
    compiled = falling_spheres(floor, True, tmp_path, "compiled")
    compiled.run(1500, progress=False)
    assert multistep.COMPLETED in stops
    assert multistep.STOPPED_FOR_NEIGHBOR_BUILD in stops
    if floor == "mesh":
        assert compiled.mesh_walls.candidate_builds > 2
        assert multistep.STOPPED_FOR_MESH_OVERFLOW in stops   # (max_contacts 1 in the fold)
    stops.clear()
    plain = falling_spheres(floor, False, tmp_path, "plain")
    with pytest.warns(RuntimeWarning) if floor == "mesh" else _nothing():
        plain.run(1500, progress=False)
    assert stops == []
    assert compiled.neighbors.builds == plain.neighbors.builds > 2
    assert_same_bits(compiled, plain)
    if floor == "mesh":
        assert compiled.mesh_walls.overflow_count == plain.mesh_walls.overflow_count
        assert compiled.mesh_walls.candidate_builds == plain.mesh_walls.candidate_builds
        assert compiled.mesh_walls.force_time == plain.mesh_walls.force_time
    assert (tmp_path / "compiled.csv").read_text().splitlines()[1:] != []
    thermo = [line.split(",")[:-1] for line in (tmp_path / "compiled.csv").read_text()
              .splitlines()]
    plain_thermo = [line.split(",")[:-1] for line in (tmp_path / "plain.csv").read_text()
                    .splitlines()]
    wall_time = thermo[0].index("wall_time") if "wall_time" in thermo[0] else None
    for row, plain_row in zip(thermo, plain_thermo):
        if wall_time is not None:
            row, plain_row = row[:wall_time], plain_row[:wall_time]
        assert row == plain_row


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exception):
        return False


def test_runs_split_at_any_step_equal_one_run(tmp_path, stops):
    whole = falling_spheres("planes", True, tmp_path, "whole", check_every=30)
    whole.run(700, progress=False)
    pieces = falling_spheres("planes", True, tmp_path, "pieces", check_every=30)
    for length in (1, 2, 3, 61, 7, 100, 1, 250, 13, 262):
        pieces.run(length, progress=False)
        assert not pieces._kick_pending
    assert pieces.step == 700
    assert_same_bits(whole, pieces)


def test_a_feed_between_quiet_steps(tmp_path, stops):
    def fed(compiled):
        sim = fragdem.Simulation(timestep=5e-6, gravity=(0.0, 0.0, -9.81))
        sim.use_compiled_steps = compiled
        sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
        sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
        sim.add_box((0, 0, 0), (0.02, 0.02, 0.03), "glass", open_top=True)
        sim.add_particles([[0.01, 0.01, 1e-3]], 1e-3, "glass")
        sim.add_operation(fragdem.Feed(BoxRegion((0.002, 0.002, 0.02), (0.018, 0.018, 0.028)),
                                       Monodisperse(2e-3), "glass", particle_rate=2000.0,
                                       every=25, start_time=2e-3))
        sim.run(2000, progress=False)
        return sim
    compiled = fed(True)
    assert multistep.COMPLETED in stops
    plain = fed(False)
    assert compiled.particles.count == plain.particles.count > 10
    assert_same_bits(compiled, plain)


def test_a_feed_starting_between_multiples_of_every_split_resumed_and_compiled(tmp_path):
    """A feed given at step 413 inserts at 413, 438, ... (its own schedule, as LIGGGHTS
    inserts at once and every N steps from there); the compiled loop stops for each packet,
    and runs split into pieces or resumed from a checkpoint give the same bits."""
    def fed(compiled=True):
        sim = fragdem.Simulation(timestep=5e-6, gravity=(0.0, 0.0, -9.81))
        sim.use_compiled_steps = compiled
        sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
        sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
        sim.add_box((0, 0, 0), (0.02, 0.02, 0.03), "glass", open_top=True)
        sim.add_particles([[0.01, 0.01, 1e-3]], 1e-3, "glass")
        feed = fragdem.Feed(BoxRegion((0.002, 0.002, 0.02), (0.018, 0.018, 0.028)),
                            Monodisperse(2e-3), "glass", particle_rate=40000.0, every=25,
                            start_time=413 * 5e-6)
        sim.add_operation(feed)
        return sim, feed
    plain, feed = fed(False)
    counts = []
    for _ in range(480):
        plain.run(1, progress=False)
        counts.append(plain.particles.count)
    plain.run(1520, progress=False)
    # packets of 40000 /s x 25 x 5 us = 5 after steps 413 and 438 (before them, 1 particle)
    assert (counts[411], counts[412], counts[436], counts[437]) == (1, 6, 6, 11)
    compiled, _ = fed(True)
    compiled.run(2000, progress=False)
    assert_same_bits(compiled, plain)
    pieces, _ = fed(True)
    for length in (413, 1, 24, 1, 600, 961):
        pieces.run(length, progress=False)
    assert_same_bits(pieces, plain)
    first, _ = fed(True)
    first.run(427, progress=False)
    first.save_checkpoint(tmp_path / "fed.h5")
    resumed = fragdem.Simulation.from_checkpoint(tmp_path / "fed.h5")
    again = fragdem.Feed(feed.region, feed.distribution, "glass", particle_rate=40000.0,
                         every=25, start_time=413 * 5e-6)
    resumed.add_operation(again)
    resumed.run(1573, progress=False)
    assert_same_bits(resumed, plain)
    assert again.inserted_count == feed.inserted_count > 100


def test_a_resumed_run_through_the_compiled_loop_equals_the_uninterrupted_one(tmp_path, stops):
    """After a restart the mesh candidate lists are built at another step than the neighbour
    list (which the checkpoint holds): the steps go through Python until the next neighbour
    build, which builds both, and then through the loop."""
    whole = falling_spheres("mesh", True, tmp_path, "whole", thermo=False)
    whole.run(1500, progress=False)
    first = falling_spheres("mesh", True, tmp_path, "first", thermo=False)
    first.run(430, progress=False)
    first.save_checkpoint(tmp_path / "at430.h5")
    stops.clear()
    resumed = fragdem.Simulation.from_checkpoint(tmp_path / "at430.h5")
    resumed.run(1070, progress=False)
    assert multistep.COMPLETED in stops
    assert_same_bits(whole, resumed)


def test_the_loop_cache_is_dropped_when_a_kernel_it_calls_changes(tmp_path, monkeypatch):
    """numba checks only multistep.py for the loop's cache; the loop holds the code of the
    integration and contact kernels, so their sources are in its stamp."""
    from pathlib import Path

    from fragdem import integrate
    digest = multistep.loop_sources_digest()
    assert Path(integrate.__file__) in multistep.LOOP_SOURCES
    edited = tmp_path / "integrate.py"
    edited.write_bytes(Path(integrate.__file__).read_bytes() + b"# edited\n")
    monkeypatch.setattr(multistep, "LOOP_SOURCES", (edited,) + multistep.LOOP_SOURCES[1:])
    assert multistep.loop_sources_digest() != digest
    folder = tmp_path / "cache"
    folder.mkdir()
    (folder / "multistep.advance_quiet_steps-47.py311.1.nbc").write_bytes(b"old")
    (folder / "multistep.kernel-sources.sha256").write_text(digest)
    monkeypatch.setattr(multistep.advance_quiet_steps._cache, "_cache_path", str(folder))
    multistep.drop_stale_loop()
    assert not (folder / "multistep.advance_quiet_steps-47.py311.1.nbc").exists()
    assert (folder / "multistep.kernel-sources.sha256").read_text() != digest


def moving_walls_case(compiled, mesh_motion, plane_motion, tmp_path, name):
    """falling_spheres on the V-shaped mesh floor, the mesh and the floor plane (under it)
    moving; thermo rows with the wall loads every 37 steps."""
    sim = falling_spheres("mesh", compiled, tmp_path, name, thermo=False)
    sim.mesh_walls.meshes[0].motion = mesh_motion
    sim.walls.walls[0].motion = plane_motion
    sim.add_operation(ThermoWriter(tmp_path / f"{name}.csv", every=37, wall_loads=True))
    return sim


@pytest.mark.parametrize("mesh_motion, plane_motion", [
    (fragdem.Rotation((0.005, 0.005, 0.0), (0.0, 0.0, 1.0), 30.0), None),
    (fragdem.Rotation((0.005, 0.005, 0.0), (0.2, 0.1, 1.0), 30.0, start_time=7e-4,
                      end_time=2.1e-3), fragdem.ConstantVelocity((0.0, 0.0, 0.02))),
    (fragdem.Vibration((0.0, 1e-5, 2e-4), 300.0, phase=0.4),
     fragdem.Vibration((0.0, 0.0, 1e-4), 250.0, phase=-0.3, start_time=1e-3)),
    (fragdem.ConstantVelocity((0.0, 0.0, 0.05), start_time=5e-4, end_time=2e-3), None),
])
def test_moving_walls_in_the_compiled_loop(tmp_path, stops, mesh_motion, plane_motion):
    """Meshes and planes that follow fragdem.motion's motions are placed at each step inside
    the loop, with the bits of their placement from Python at every step."""
    compiled = moving_walls_case(True, mesh_motion, plane_motion, tmp_path, "compiled")
    with pytest.warns(RuntimeWarning):   # (the overflow in the fold)
        compiled.run(1500, progress=False)
    assert multistep.COMPLETED in stops
    stops.clear()
    plain = moving_walls_case(False, mesh_motion, plane_motion, tmp_path, "plain")
    with pytest.warns(RuntimeWarning):
        plain.run(1500, progress=False)
    assert stops == []
    assert_same_bits(compiled, plain)
    assert compiled.mesh_walls.candidate_builds == plain.mesh_walls.candidate_builds
    assert compiled.mesh_walls.force_time == plain.mesh_walls.force_time
    assert compiled.walls.arrays_time == plain.walls.arrays_time
    rows = [line.split(",") for line in (tmp_path / "compiled.csv").read_text().splitlines()]
    plain_rows = [line.split(",") for line in (tmp_path / "plain.csv").read_text().splitlines()]
    assert len(rows) == len(plain_rows) > 30 and "mesh_0_power" in rows[0][-8:] + rows[0]
    wall_time = rows[0].index("wall_time")
    for row, plain_row in zip(rows, plain_rows):
        # (all but the wall time: the wall loads' forces, torques and powers included)
        assert row[:wall_time] + row[wall_time + 1:] \
            == plain_row[:wall_time] + plain_row[wall_time + 1:]


def test_a_stream_feed_that_released_its_particles_lets_the_loop_run(tmp_path, stops):
    """While a stream feed holds particles the loop is off (their release is tested against
    each evaluation's time); once the last one crossed the face it runs, and from the next
    run the kernels no longer test the release times."""
    from fragdem.stream import StreamFeed

    def fed(compiled):
        sim = fragdem.Simulation(timestep=1e-5, gravity=(0.0, 0.0, -9.81), threads=1)
        sim.use_compiled_steps = compiled
        sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
        sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
        sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass"))
        face = ([[0, 0, 0.02], [0.02, 0, 0.02], [0.02, 0.02, 0.02], [0, 0.02, 0.02]],
                [[0, 1, 2], [0, 2, 3]])
        sim.add_operation(StreamFeed(face, {"kind": "monodisperse", "diameter": 2e-3}, "glass",
                                     velocity=(0, 0, -1.0), mass_rate=0.1,
                                     extrude_length=0.004, end_time=1e-3, seed=3))
        sim.run(2500, progress=False)
        return sim
    compiled = fed(True)
    # (released by about step 500: the loop took the rest of the run)
    assert sum(code == multistep.COMPLETED for code in stops) > 10
    assert compiled._holds_particles
    stops.clear()
    plain = fed(False)
    assert plain.particles.count == compiled.particles.count > 5
    assert_same_bits(compiled, plain)
    for sim in (compiled, plain):
        sim.run(300, progress=False)
        assert not sim._holds_particles
    assert_same_bits(compiled, plain)
