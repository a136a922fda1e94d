"""Checkpoints (fragdem.io.checkpoint): bit-identical resume, crash safety of the atomic write,
clear errors for files that are not (complete) checkpoints."""
import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numba
import numpy as np
import pytest

import fragdem
from fragdem._threads import configure_threads
from fragdem.errors import ValidationError
from fragdem.fragmentation.stage import FragmentationStage
from fragdem.insertion import BoxRegion, Monodisperse, fill_region
from fragdem.io import checkpoint
from fragdem.io.checkpoint import FORMAT_VERSION, load_checkpoint, save_checkpoint
from fragdem.neighbor import NeighborList
from fragdem.state import PARTICLE_FIELDS, PairHistory
from fragdem.state_dict import plain_scalar

SRC = str(Path(__file__).resolve().parents[2] / "src")
RADIUS = 1e-3
BOX = 0.02
TIMESTEP = 5e-6   # about 40 steps per contact of two spheres at 1 m/s (fragments: fewer)


def box_case(kind: str, count: int = 300) -> fragdem.Simulation:
    """A few hundred spheres with random velocities and spins in a box under gravity.

    ``hertz``: periodic along x and y, floor and a slowly descending lid (moving wall);
    ``rolling``: the same with rolling friction epsd (a spring per contact) and cohesion sjkr;
    ``resolved`` / ``unresolved``: closed box, breakable material that breaks on impact."""
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, -9.81))
    breakage = {}
    if kind not in ("hertz", "rolling"):
        breakage = dict(breakage_e0_times_d=2e-9, breakage_size_param=40.0,
                        breakage_probability_param=1e7 if kind == "resolved" else 3e7)
        if kind == "unresolved":
            breakage["energy_dissipation_coeff"] = 0.7
    sim.add_material("rock", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3, **breakage)
    sim.add_material("steel", density=7800.0, youngs_modulus=2e7, poissons_ratio=0.28)
    extra = {}
    if kind == "rolling":
        extra = dict(rolling_friction=0.1, rolling_viscous_damping=0.3,
                     cohesion_energy_density=2e4)
        sim.contact_model = fragdem.ContactModel(rolling_friction="epsd", cohesion="sjkr")
    sim.set_interaction("rock", "rock", restitution=0.6, friction=0.4, **extra)
    sim.set_interaction("rock", "steel", restitution=0.7, friction=0.3, **extra)
    sim.set_interaction("steel", "steel", restitution=0.8, friction=0.2, **extra)
    if kind == "resolved":
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                                 fragmentation_interval=5, max_fragments=8,
                                                 seed=3)
    elif kind == "unresolved":
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                                 unresolved_fragmentation=True, seed=3)
    if kind in ("hertz", "rolling"):
        sim.set_domain((0.0, 0.0, -0.01), (BOX, BOX, 2 * BOX), periodic=(True, True, False))
        sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="steel",
                                       name="floor"))
        sim.add_wall(fragdem.PlaneWall(point=(0, 0, BOX), normal=(0, 0, -2.0), material="steel",
                                       velocity=(0.0, 0.0, -0.2), name="lid"))
    else:
        sim.add_box((0, 0, 0), (BOX, BOX, BOX), "steel")
    positions, radii = fill_region(BoxRegion((0, 0, 0), (BOX, BOX, BOX)),
                                   Monodisperse(2 * RADIUS), count=count, seed=5)
    rng = np.random.default_rng(9)
    sim.add_particles(positions, radii, "rock", velocities=rng.normal(0.0, 1.0, (count, 3)),
                      angular_velocities=rng.normal(0.0, 100.0, (count, 3)))
    return sim


def assert_same_state(a: fragdem.Simulation, b: fragdem.Simulation):
    """Everything the next step depends on is bit-identical."""
    assert (a.step, a.time, a.next_id, a.lost_mass, a.lost_count) == \
        (b.step, b.time, b.next_id, b.lost_mass, b.lost_count)
    assert a.particles.count == b.particles.count
    assert (a.particles.wall_count, a.particles.size_classes) == \
        (b.particles.wall_count, b.particles.size_classes)
    for name in PARTICLE_FIELDS:
        left, right = a.particles.field(name), b.particles.field(name)
        assert left.dtype == right.dtype and np.array_equal(left, right), name
    for name in PairHistory.HISTORY_FIELDS:
        assert np.array_equal(getattr(a.pair_history, name), getattr(b.pair_history, name)), name
    assert (a.neighbors is None) == (b.neighbors is None)
    if a.neighbors is not None:
        for name in NeighborList.STATE_ARRAYS:
            assert np.array_equal(getattr(a.neighbors, name), getattr(b.neighbors, name)), name
        assert (a.neighbors.skin, a.neighbors.builds, a.neighbors.valid) == \
            (b.neighbors.skin, b.neighbors.builds, b.neighbors.valid)
        assert (a.neighbors.reference_ids is None) == (b.neighbors.reference_ids is None)
        if a.neighbors.reference_ids is not None:
            assert np.array_equal(a.neighbors.reference_ids, b.neighbors.reference_ids)
    stage_a, stage_b = a._fragmentation_stage, b._fragmentation_stage
    assert (stage_a is None) == (stage_b is None)
    if stage_a is not None:
        assert stage_a.events == stage_b.events
        assert stage_a.unwritten_events == stage_b.unwritten_events
        assert stage_a.fines_mass == stage_b.fines_mass
        assert np.array_equal(stage_a.fines_momentum, stage_b.fines_momentum)
        assert stage_a.fines_class_diameters == stage_b.fines_class_diameters
        assert stage_a.fines_class_masses == stage_b.fines_class_masses
        scalars = {name for name, value in vars(stage_a).items()
                   if plain_scalar(value)}   # growing, feed_diameter, ...
        assert {name: getattr(stage_a, name) for name in scalars} == \
            {name: getattr(stage_b, name) for name in scalars}


# -- exact resume -------------------------------------------------------------------------------
# (kind, steps before the first save, between the saves, after the second load)
RESUME_CASES = [("hertz", 500, 300, 400), ("resolved", 602, 301, 300),
                ("unresolved", 402, 300, 300), ("rolling", 500, 300, 400)]


@pytest.mark.parametrize("kind, first, second, third", RESUME_CASES)
def test_resume_is_bit_identical(tmp_path, kind, first, second, third):
    reference = box_case(kind)
    reference.run(first + second + third)

    sim = box_case(kind)
    sim.run(first)
    stage = sim._fragmentation_stage
    if stage is not None:
        # the save point falls inside the fragmentation: events before it, fragments growing
        assert stage.events
        events_at_save = len(stage.events)
        if kind == "resolved":
            assert np.any(sim.particles.radii != sim.particles.target_radii)
            assert sim.step % 5 != 0  # between two replacement steps
    if kind == "rolling":
        # rolling springs of pair and of floor/lid contacts are in the file (assert_same_state)
        assert np.any(sim.pair_history.contact_history != 0.0)
        assert np.any(sim.particles.wall_contact_history != 0.0)
    path = tmp_path / "run.h5"
    save_checkpoint(sim, path)
    assert sim.last_checkpoint == str(path)
    loaded = load_checkpoint(path)
    assert_same_state(sim, loaded)
    assert loaded.last_checkpoint == str(path)
    loaded.run(second)
    save_checkpoint(loaded, path)           # overwrite the checkpoint in place
    resumed = load_checkpoint(path)
    resumed.run(third)

    assert resumed.step == reference.step == first + second + third
    assert resumed.time == reference.time
    assert_same_state(reference, resumed)
    if stage is not None:
        assert len(reference._fragmentation_stage.events) > events_at_save  # breakage continued
        if kind == "unresolved":
            assert np.any(resumed.particles.fragmented == 1)
            assert np.any(resumed.particles.psd > 0)
            assert resumed.particles.count == 300
        else:
            assert resumed.particles.count > 300


def test_resume_maps_the_history_by_the_ids_of_the_last_build(tmp_path, monkeypatch):
    """The ids of the last build are stored, so the first build after a restart maps the pair
    history through rows (no sort of the pair keys), as the uninterrupted run does; a file
    without them (written before they were stored) takes the keys. Both give the same bits."""
    from fragdem import neighbor
    reference = box_case("hertz")
    reference.run(900)
    sim = box_case("hertz")
    sim.run(500)
    path = tmp_path / "run.h5"
    save_checkpoint(sim, path)
    older = _copy(path, tmp_path / "older.h5")
    with h5py.File(older, "a") as file:
        del file["neighbors/reference_ids"]
    key_sorts = []
    original = neighbor.transfer_rows
    monkeypatch.setattr(neighbor, "transfer_rows",
                        lambda *args: key_sorts.append(1) or original(*args))
    for file, sorts in ((path, 0), (older, 1)):
        key_sorts.clear()
        loaded = load_checkpoint(file)
        builds = loaded.neighbors.builds
        loaded.run(400)
        assert loaded.neighbors.builds > builds   # the list was rebuilt after the load
        assert len(key_sorts) == sorts
        assert_same_state(reference, loaded)


def test_resume_before_the_first_run(tmp_path):
    """Saved right after set-up (no neighbour list, forces not computed, stage not prepared)."""
    reference = box_case("resolved")
    reference.run(200)
    sim = box_case("resolved")
    assert sim.neighbors is None and not sim._forces_current
    save_checkpoint(sim, tmp_path / "start.h5")
    loaded = load_checkpoint(tmp_path / "start.h5")
    assert loaded.neighbors is None and not loaded._forces_current
    loaded.run(200)
    assert_same_state(reference, loaded)


def test_resume_with_another_thread_count(tmp_path):
    previous = numba.get_num_threads()
    try:
        reference = box_case("hertz", count=150)
        reference.run(300)
        sim = box_case("hertz", count=150)
        sim.run(100)
        save_checkpoint(sim, tmp_path / "run.h5")
        loaded = load_checkpoint(tmp_path / "run.h5", threads=1)
        assert loaded.threads == 1
        loaded.run(200)
        assert_same_state(reference, loaded)
    finally:
        configure_threads(previous)


def test_settings_round_trip(tmp_path):
    sim = box_case("hertz", count=20)
    sim.contact_model = fragdem.ContactModel(limit_force=True, tangential_damping=False, seed=11,
                                             fragment_size_classes=4, psd_output_classes=2)
    sim.on_leave = "error"
    sim.run(3)
    save_checkpoint(sim, tmp_path / "s.h5")
    loaded = load_checkpoint(tmp_path / "s.h5")
    assert loaded.contact_model == sim.contact_model
    assert loaded.materials.materials == sim.materials.materials
    assert loaded.materials.interactions == sim.materials.interactions
    assert list(loaded.materials.interactions) == list(sim.materials.interactions)
    assert [(w.name, w.material, w.velocity) for w in loaded.walls.walls] == \
        [(w.name, w.material, w.velocity) for w in sim.walls.walls]
    for left, right in zip(loaded.walls.walls, sim.walls.walls):
        assert np.array_equal(left.unit_normal, right.unit_normal)
        assert np.array_equal(left.origin, right.origin)
    assert np.array_equal(loaded.gravity, sim.gravity)
    assert np.array_equal(loaded.domain_lower, sim.domain_lower)
    assert np.array_equal(loaded.domain_upper, sim.domain_upper)
    assert np.array_equal(loaded.periodic, sim.periodic)
    assert (loaded.timestep, loaded.skin, loaded.on_leave, loaded.wall_time) == \
        (sim.timestep, sim.skin, sim.on_leave, sim.wall_time)
    assert (loaded._forces_current, loaded._initial_output_done, loaded._checked_count) == \
        (True, True, sim.particles.count)
    assert loaded._pair_table is None
    assert np.array_equal(loaded.pair_table(), sim.pair_table(), equal_nan=True)
    assert loaded.operations == []


def test_events_round_trip_with_mixed_keys(tmp_path):
    sim = box_case("resolved", count=20)
    stage = sim._stage()
    stage.events = [{"step": 1, "time": 0.1, "note": "a", "big": 1 << 70},
                    {"step": 2, "time": 0.2, "note": "b", "big": 3}]
    stage.unwritten_events = 1
    save_checkpoint(sim, tmp_path / "e.h5")
    assert load_checkpoint(tmp_path / "e.h5")._fragmentation_stage.events == stage.events
    stage.events.append({"step": 3, "other": [1.5, None]})
    save_checkpoint(sim, tmp_path / "e.h5")
    loaded = load_checkpoint(tmp_path / "e.h5")._fragmentation_stage
    assert loaded.events == stage.events and loaded.unwritten_events == 1


def test_every_attribute_is_accounted_for():
    """New state in Simulation or the fragmentation stage must be added to its state dict."""
    sim = box_case("resolved", count=20)
    known = fragdem.Simulation.STATE_ATTRIBUTES | fragdem.Simulation.NOT_IN_STATE
    assert set(vars(sim)) - known == set()
    stage = FragmentationStage(sim.contact_model)
    stage.prepare(sim)
    unknown = {name for name, value in vars(stage).items()
               if name not in FragmentationStage.STATE_ATTRIBUTES
               and name not in FragmentationStage.NOT_IN_STATE
               and not plain_scalar(value)}
    assert unknown == set()
    assert set(vars(PairHistory())) == PairHistory.STATE_ATTRIBUTES | PairHistory.NOT_IN_STATE
    assert set(vars(NeighborList(1.0))) == NeighborList.STATE_ATTRIBUTES | \
        NeighborList.NOT_IN_STATE


def test_file_layout(tmp_path):
    sim = box_case("resolved", count=30)
    sim.run(10)
    save_checkpoint(sim, tmp_path / "c.h5")
    with h5py.File(tmp_path / "c.h5", "r") as file:
        assert file.attrs["format"] == "fragdem-checkpoint"
        assert file.attrs["format_version"] == FORMAT_VERSION
        assert file.attrs["fragdem_version"] == fragdem.__version__
        assert file.attrs["step"] == 10 and file.attrs["time"] == sim.time
        assert "threads" not in file.attrs
        assert set(file["particles"]) == set(PARTICLE_FIELDS)
        assert file["particles/positions"].dtype == np.float64
        assert file["particles/positions"].fletcher32
        assert file["particles/wall_shear"].shape == (30, 6, 3)
        assert set(file) >= {"materials", "interactions", "walls", "contact_model", "particles",
                             "pair_history", "neighbors", "fragmentation"}
        assert json.loads(file["fragmentation"].attrs["extra"]).get("feed_diameter", 1) != 0
    assert [p.name for p in tmp_path.iterdir()] == ["c.h5"]  # no temporary file left


# -- crash safety -------------------------------------------------------------------------------
SAVE_EVERY = 3
CHILD = f"""
import sys
sys.path.insert(0, {SRC!r})
import numpy as np, fragdem
from fragdem.io.checkpoint import save_checkpoint
sim = fragdem.Simulation(timestep=1e-5, gravity=(0, 0, -9.81), threads=1)
sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
sim.add_box((0, 0, 0), (0.01, 0.01, 0.01), "glass")
grid = (np.indices((4, 4, 4)).reshape(3, -1).T + 0.5) * 0.0025
sim.add_particles(grid, 1e-3, "glass",
                  velocities=np.random.default_rng(1).normal(0.0, 0.5, (64, 3)))
while True:
    sim.run({SAVE_EVERY})
    save_checkpoint(sim, sys.argv[1])
    print(sim.step, flush=True)
"""


def _read_lines(process, timeout):
    """Lines printed so far (waits up to ``timeout`` for the first one)."""
    lines = []
    deadline = time.monotonic() + timeout
    while not lines and time.monotonic() < deadline:
        ready, _, _ = select.select([process.stdout], [], [], 0.05)
        if ready:
            lines.append(process.stdout.readline())
            if not lines[-1]:
                break
    return lines


def test_kill_while_saving_leaves_a_readable_checkpoint(tmp_path):
    box_case("hertz", count=20).run(2)  # compiled kernels are in numba's cache for the children
    rng = np.random.default_rng(2024)
    runs = 10
    processes = []
    for k in range(runs):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        process = subprocess.Popen([sys.executable, "-c", CHILD, str(folder / "state.h5")],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        processes.append((folder, process))
    try:
        for folder, process in processes:
            first = _read_lines(process, timeout=120)
            assert first and first[0].strip(), process.stderr.read() if process.poll() else ""
            time.sleep(float(rng.uniform(0.0, 0.25)))
            os.kill(process.pid, signal.SIGKILL)
            process.wait()
            printed = [int(line) for line in first + process.stdout.readlines() if line.strip()]
            path = folder / "state.h5"
            assert path.exists()
            loaded = load_checkpoint(path)
            assert loaded.step % SAVE_EVERY == 0
            # the file holds the last announced save or the one completed just before the kill
            assert loaded.step in (printed[-1], printed[-1] + SAVE_EVERY)
            assert loaded.time == loaded.step * 1e-5
            assert loaded.particles.count == 64
            # a temporary file left by the kill is either complete or refused cleanly
            for leftover in folder.iterdir():
                if leftover.name != "state.h5":
                    assert leftover.name.startswith(".state.h5.")
                    try:
                        load_checkpoint(leftover)
                    except ValidationError as error:
                        assert str(leftover) in str(error)
    finally:
        for _, process in processes:
            if process.poll() is None:
                process.kill()
            process.wait()
            process.stdout.close()
            process.stderr.close()
    loaded.run(SAVE_EVERY)  # a checkpoint written by a killed process resumes


# -- damaged files ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory):
    sim = box_case("resolved", count=60)
    sim.run(20)
    path = tmp_path_factory.mktemp("good") / "good.h5"
    save_checkpoint(sim, path)
    return path


def _copy(source: Path, target: Path) -> Path:
    target.write_bytes(source.read_bytes())
    return target


def _refused(path, *fragments):
    with pytest.raises(ValidationError) as info:
        load_checkpoint(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_good_checkpoint_loads(good_checkpoint):
    assert load_checkpoint(good_checkpoint).step == 20


def test_wall_load_columns_round_trip(tmp_path, good_checkpoint):
    # static planes only: the wall-load fields have no columns, in memory and in the file
    sim = load_checkpoint(good_checkpoint)
    walls = sim.particles.wall_count
    assert walls == 6 and sim.particles.field("wall_force").shape[1:] == (0, 3)
    # asking for the loads gives them a column per wall, and the file keeps them
    assert len(sim.wall_loads()) == walls
    for name in ("wall_force", "wall_contact_point", "wall_contact_normal", "wall_load_shear"):
        assert sim.particles.field(name).shape[1:] == (walls, 3), name
    path = save_checkpoint(sim, tmp_path / "loads.h5")
    assert_same_state(load_checkpoint(path), sim)
    # files written before the L attribute existed hold the load fields for every wall
    with h5py.File(path, "r+") as file:
        del file["particles"].attrs["L"]
    assert_same_state(load_checkpoint(path), sim)
    with h5py.File(path, "r+") as file:
        file["particles"].attrs["L"] = 3
    _refused(path, "L = 3", "0 or W = 6")


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_truncated_file(tmp_path, good_checkpoint, fraction):
    data = good_checkpoint.read_bytes()
    path = tmp_path / "cut.h5"
    path.write_bytes(data[: int(fraction * len(data))])
    _refused(path)


def test_random_bytes(tmp_path):
    path = tmp_path / "noise.h5"
    path.write_bytes(np.random.default_rng(0).bytes(5000))
    _refused(path, "not an HDF5 file")


def test_missing_file(tmp_path):
    _refused(tmp_path / "nothing.h5", "does not exist")


def test_hdf5_file_that_is_not_a_checkpoint(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as file:
        file["x"] = np.arange(3)
    _refused(path, "not a fragdem checkpoint")
    with h5py.File(path, "a") as file:
        file.attrs["format"] = "something-else"
    _refused(path, "not a fragdem checkpoint", "something-else")


def test_newer_format_version(tmp_path, good_checkpoint):
    path = _copy(good_checkpoint, tmp_path / "new.h5")
    with h5py.File(path, "a") as file:
        file.attrs["format_version"] = FORMAT_VERSION + 1
    message = _refused(path, f"format_version {FORMAT_VERSION + 1}", "newer")
    assert message.count(str(path)) == 1
    with h5py.File(path, "a") as file:
        file.attrs["format_version"] = "one"
    _refused(path, "format_version")


def test_missing_dataset(tmp_path, good_checkpoint):
    path = _copy(good_checkpoint, tmp_path / "missing.h5")
    with h5py.File(path, "a") as file:
        del file["particles/positions"]
    _refused(path, "particles/positions", "missing")


def test_missing_attribute(tmp_path, good_checkpoint):
    path = _copy(good_checkpoint, tmp_path / "missing.h5")
    with h5py.File(path, "a") as file:
        del file.attrs["step"]
    _refused(path, "'step'", "missing")


def test_flipped_data_byte_is_detected(tmp_path, good_checkpoint):
    path = _copy(good_checkpoint, tmp_path / "flipped.h5")
    with h5py.File(path, "r") as file:
        offset = file["particles/positions"].id.get_chunk_info(0).byte_offset
    data = bytearray(path.read_bytes())
    data[offset + 17] ^= 0x10
    path.write_bytes(bytes(data))
    _refused(path, "damaged")


def test_inconsistent_arrays_are_refused_not_crashing(tmp_path, good_checkpoint):
    """Index arrays that would make the kernels read outside the particle arrays."""
    for name, edit in [("neighbors/pair_j", lambda a: a + 10 ** 6),
                       ("neighbors/owned_start", lambda a: a[::-1].copy()),
                       ("particles/material", lambda a: a + 7)]:
        path = _copy(good_checkpoint, tmp_path / "bad.h5")
        with h5py.File(path, "a") as file:
            values = edit(file[name][()])
            del file[name]
            file[name] = values
        _refused(path, name.split("/")[1])
    for values in (lambda a: a[::-1].copy(), lambda a: a[:-1].copy()):
        # ids that are not those of the stored pairs' build, or too few of them
        path = _copy(good_checkpoint, tmp_path / "bad.h5")
        with h5py.File(path, "a") as file:
            edited = values(file["neighbors/reference_ids"][()])
            del file["neighbors/reference_ids"]
            file["neighbors/reference_ids"] = edited
        _refused(path, "reference_ids")
    path = _copy(good_checkpoint, tmp_path / "bad.h5")
    with h5py.File(path, "a") as file:
        del file["pair_history/overlap"]
        file["pair_history/overlap"] = np.zeros(3)
    _refused(path, "pair_history/overlap", "shape")
    path = _copy(good_checkpoint, tmp_path / "bad.h5")
    with h5py.File(path, "a") as file:
        file["materials/0"].attrs["density"] = -1.0
    _refused(path, "invalid setting", "density")


def test_empty_and_wall_free_simulations(tmp_path):
    empty = fragdem.Simulation(timestep=1e-6)
    save_checkpoint(empty, tmp_path / "empty.h5")
    loaded = load_checkpoint(tmp_path / "empty.h5")
    assert loaded.particles.count == 0 and len(loaded.walls) == 0
    assert loaded.skin is None and loaded.domain_lower is None

    def free(seed_velocity):
        sim = fragdem.Simulation(timestep=TIMESTEP, skin=2e-4)
        sim.add_material("rock", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
        sim.set_interaction("rock", "rock", restitution=0.6, friction=0.4)
        sim.add_particles([[0, 0, 0], [2.1 * RADIUS, 0, 0], [0, 2.1 * RADIUS, 0]], RADIUS,
                          "rock", velocities=[[seed_velocity, 0, 0], [-1, 0, 0], [0, -1, 0]])
        return sim

    reference = free(1.0)
    reference.run(300)
    sim = free(1.0)
    sim.run(100)
    save_checkpoint(sim, tmp_path / "free.h5")
    loaded = load_checkpoint(tmp_path / "free.h5")
    assert loaded.particles.wall_count == 0
    loaded.run(200)
    assert_same_state(reference, loaded)
    assert reference.contact_count() == 0 and reference.neighbors.builds > 1


def test_an_edited_wall_is_saved_as_edited(tmp_path):
    sim = box_case("hertz", count=20)
    sim.walls.walls[0].point = (5.0, 5.0, 5.0)   # an edit is used (tests/test_walls.py)
    assert np.array_equal(sim.walls.walls[0].origin, [5.0, 5.0, 5.0])
    save_checkpoint(sim, tmp_path / "w.h5")
    loaded = load_checkpoint(tmp_path / "w.h5")
    assert np.array_equal(loaded.walls.walls[0].origin, sim.walls.walls[0].origin)
    assert np.array_equal(loaded.walls.walls[1].unit_normal, sim.walls.walls[1].unit_normal)


def test_checkpoint_written_by_an_operation_during_a_run(tmp_path):
    """How a run writes checkpoints: from an operation after a step, inside run()."""

    class Saver(fragdem.Operation):
        every = 150

        def __call__(self, simulation):
            if simulation.step:
                save_checkpoint(simulation, tmp_path / f"step{simulation.step}.h5")

    reference = box_case("unresolved", count=150)
    reference.run(450)
    sim = box_case("unresolved", count=150)
    sim.add_operation(Saver())
    sim.run(450)
    assert_same_state(reference, sim)
    resumed = load_checkpoint(tmp_path / "step150.h5")
    assert resumed.step == 150 and resumed.operations == []
    resumed.run(300)
    assert_same_state(reference, resumed)


def test_impact_history_round_trip(tmp_path, good_checkpoint):
    # without fragmentation the impact fields have no rows, in memory and in the file
    sim = box_case("hertz", count=60)
    sim.run(50)
    pairs = sim.pair_history.shear.shape[0]
    assert pairs > 0 and sim.particles.field("wall_impact_energy").shape == (60, 0)
    assert all(getattr(sim.pair_history, name).shape == (0,)
               for name in PairHistory.IMPACT_FIELDS)
    path = save_checkpoint(sim, tmp_path / "hertz.h5")
    with h5py.File(path, "r") as file:
        assert file["particles"].attrs["I"] == 0
        assert file["particles/wall_unloading_scale"].shape == (60, 0)
        assert file["pair_history/unloading_scale"].shape == (0,)
    loaded = load_checkpoint(path)
    assert_same_state(sim, loaded)
    # files written before the I attribute existed hold the impact fields of every wall and
    # pair; a model without fragmentation never reads them, so they are dropped on load
    walls = sim.particles.wall_count
    with h5py.File(path, "r+") as file:
        del file["particles"].attrs["I"]
        for name in ("wall_impact_energy", "wall_previous_force", "wall_completed_energy"):
            del file["particles"][name]
            file["particles"][name] = np.zeros((60, walls))
        del file["particles/wall_unloading_scale"]
        file["particles/wall_unloading_scale"] = np.ones((60, walls))
        del file["particles/wall_impact_state"]
        file["particles/wall_impact_state"] = np.zeros((60, walls), np.int8)
        for name in ("impact_energy", "previous_force", "completed_energy", "unloading_scale",
                     "impact_state"):
            like = getattr(PairHistory(track_impacts=True), name)
            del file["pair_history"][name]
            file["pair_history"][name] = np.full(pairs, 1 if name == "unloading_scale" else 0,
                                                 like.dtype)
    old_format = load_checkpoint(path)
    assert old_format.particles.field("wall_impact_energy").shape == (60, 0)
    assert old_format.pair_history.impact_energy.shape == (0,)
    sim.run(100)
    old_format.run(100)
    assert_same_state(sim, old_format)
    with h5py.File(path, "r+") as file:
        file["particles"].attrs["I"] = 1
    _refused(path, "I = 1", f"0 or W = {walls}")
    # a model with fragmentation: a row per pair and a column per wall, in memory and file
    broken = load_checkpoint(good_checkpoint)
    count, box_walls = broken.particles.count, broken.particles.wall_count
    assert broken.particles.field("wall_impact_state").shape == (count, box_walls)
    with h5py.File(good_checkpoint, "r") as file:
        assert file["particles"].attrs["I"] == box_walls
        assert file["pair_history/impact_state"].shape == file["pair_history/overlap"].shape
    # switching a Hertz run to fragmentation gives fresh impact history to every contact
    loaded.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller")
    assert np.all(loaded.particles.wall_unloading_scale == 1.0)
    assert loaded.particles.wall_unloading_scale.shape == (60, walls)
    assert np.all(loaded.pair_history.unloading_scale == 1.0)
    assert loaded.pair_history.unloading_scale.shape == (pairs,)
    loaded.run(100)
    assert np.all(np.isfinite(loaded.particles.positions))
