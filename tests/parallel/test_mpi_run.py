"""A run on 2 MPI ranks gives the serial run's positions and velocities bit for bit: a small
settling bed (144 or 288 spheres, 1000 steps, spatial sort every 100 steps, particles
crossing the cut between the ranks with their contacts' history; in a box, and periodic
along x and y with a floor), launched with mpirun -n 2 in a subprocess; skipped, saying why,
only where MPI cannot start here."""
import functools
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import wait_for_a_later_checkpoint

HERE = Path(__file__).parent
CASE = HERE / "settle_case.py"
HELLO = "from mpi4py import MPI; print(f'size={MPI.COMM_WORLD.Get_size()};')"


@functools.lru_cache(maxsize=1)
def _launcher() -> tuple[tuple[str, ...], str]:
    """(launcher command, "") or ((), why MPI cannot start), found once."""
    try:
        return tuple(_find_launcher()), ""
    except pytest.skip.Exception as reason:
        return (), str(reason)


def launcher() -> list[str]:
    command, reason = _launcher()
    if not command:
        pytest.skip(reason)
    return list(command)


def _find_launcher() -> list[str]:
    """The MPI launcher of this Python (the mpich wheel puts mpiexec beside it), else one on
    PATH, with the options Open MPI needs as root and on few cores; skips the test where none
    starts 2 ranks of this Python with mpi4py."""
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        pytest.skip("mpi4py is not installed (pip install \"fragdem[mpi]\")")
    beside = Path(sys.executable).parent / "mpiexec"
    found = str(beside) if beside.exists() else (shutil.which("mpiexec")
                                                 or shutil.which("mpirun"))
    if found is None:
        pytest.skip("no MPI launcher (mpiexec, mpirun) found")
    command = [found, "-n", "2"]
    version = subprocess.run([found, "--version"], capture_output=True, text=True, timeout=30)
    if "Open MPI" in version.stdout + version.stderr:
        command += ["--oversubscribe"] + (["--allow-run-as-root"] if os.geteuid() == 0 else [])
    try:
        probe = subprocess.run(command + [sys.executable, "-c", HELLO], capture_output=True,
                               text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.skip(f"MPI cannot start here: {' '.join(command)} did not answer in 120 s")
    # (the two ranks' lines may interleave)
    if probe.returncode != 0 or probe.stdout.count("size=2;") != 2:
        pytest.skip(f"MPI cannot start 2 ranks here ({' '.join(command)}): "
                    f"{(probe.stdout + probe.stderr).strip()[-300:]}")
    return command


def environment():
    source = str(Path(__file__).parents[2] / "src")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [source] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}


@pytest.mark.parametrize("case", [
    [],                                                      # box walls, cut along z
    ["--periodic", "--nx", "12", "--ny", "3", "--nz", "4"],  # periodic x (the cut) and y
    ["--cut-sample", "40"],                                  # re-cut from a sample of 40
])
def test_two_ranks_give_the_serial_bits(case, tmp_path):
    command = launcher()
    options = ["--steps", "1000", "--sort-every", "100", *case]
    subprocess.run([sys.executable, str(CASE), str(tmp_path / "serial.npz"), *options],
                   check=True, env=environment(), timeout=300)
    ranks = subprocess.run(command + [sys.executable, str(CASE), str(tmp_path / "ranks.npz"),
                                      *options, "--threads", "1"],
                           capture_output=True, text=True, env=environment(), timeout=300)
    assert ranks.returncode == 0, ranks.stdout + ranks.stderr
    serial = np.load(tmp_path / "serial.npz")
    parallel = np.load(tmp_path / "ranks.npz")
    assert int(parallel["ranks"]) == 2
    builds, migrated, history_rows, ghosts, rebalances = parallel["statistics"]
    # the run exercises what it checks: builds, particles that change rank with contact
    # history, ghosts on both sides of the cut, re-balanced boxes (at the sorts)
    assert builds > 20 and migrated > 0 and history_rows > 0 and ghosts > 0 and rebalances > 0
    assert np.array_equal(serial["ids"], parallel["ids"])
    for name in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(serial[name], parallel[name]), name
    assert int(serial["contacts"]) == int(parallel["contacts"]) > 0
    # thermo reduced over the ranks: the same energies up to the order of the sum
    assert parallel["kinetic"] == pytest.approx(serial["kinetic"], rel=1e-12)


def test_checkpoints_resume_on_any_rank_count(tmp_path):
    """A checkpoint written on 2 ranks (gathered by rank 0) resumes serially, and a serial one
    on 2 ranks, each giving the bits of the serial run without a stop."""
    command = launcher()
    options = ["--steps", "600", "--sort-every", "100"]

    def serial(out, *extra):
        subprocess.run([sys.executable, str(CASE), str(tmp_path / out), *options, *extra],
                       check=True, env=environment(), timeout=300)

    def ranks(out, *extra):
        done = subprocess.run(command + [sys.executable, str(CASE), str(tmp_path / out),
                                         *options, "--threads", "1", *extra],
                              capture_output=True, text=True, env=environment(), timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr

    serial("whole.npz")
    ranks("ranks_saved.npz", "--save-at", "300", "--checkpoint", str(tmp_path / "ranks.h5"))
    serial("serial_saved.npz", "--save-at", "300", "--checkpoint", str(tmp_path / "serial.h5"))
    serial("from_ranks.npz", "--resume", str(tmp_path / "ranks.h5"))
    ranks("from_serial.npz", "--resume", str(tmp_path / "serial.h5"))
    # the gathered checkpoint is the serial run's: particles in its row order, its neighbour
    # list (pairs, owners, order in each block) and the history of every pair
    import fragdem
    gathered = fragdem.Simulation.from_checkpoint(tmp_path / "ranks.h5").state_dict()
    alone = fragdem.Simulation.from_checkpoint(tmp_path / "serial.h5").state_dict()
    for part, names in (("particles", None), ("neighbors", ("pair_i", "pair_j", "keys",
                         "owned_start", "partner_offsets", "partner_pairs",
                         "reference_positions", "reference_radii")), ("pair_history", None)):
        for name in names or alone[part]:
            assert np.array_equal(np.asarray(gathered[part][name]),
                                  np.asarray(alone[part][name])), (part, name)
    assert gathered["neighbors"]["valid"] and gathered["neighbors"]["pair_i"].size
    whole = np.load(tmp_path / "whole.npz")
    for out in ("ranks_saved.npz", "serial_saved.npz", "from_ranks.npz", "from_serial.npz"):
        other = np.load(tmp_path / out)
        for name in ("ids", "positions", "velocities", "angular_velocities"):
            assert np.array_equal(whole[name], other[name]), (out, name)


def write_case(folder, steps=600, checkpoint_every=300):
    """A case file of 120 spheres thrown into a box (folder/case.toml)."""
    rng = np.random.default_rng(7)
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(4), np.arange(5), indexing="ij"),
                    axis=-1).reshape(-1, 3)
    positions = (grid + 0.5) * 2.3e-3 + rng.uniform(-4e-5, 4e-5, grid.shape)
    rows = ", ".join(f"[{x!r}, {y!r}, {z!r}]" for x, y, z in positions.tolist())
    case = f"""
[simulation]
timestep = 1e-5
gravity = [0.0, 0.0, -9.81]
skin = 2e-4
steps = {steps}
[[materials]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poissons_ratio = 0.3
[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5
[[walls]]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.0138, 0.0092, 0.03]
material = "glass"
open_top = true
[[particles]]
material = "glass"
radius = 1e-3
velocity = [0.3, 0.0, -0.2]
positions = [{rows}]
[output]
vtk_every = 200
thermo_every = 100
checkpoint_every = {checkpoint_every}
"""
    (folder / "case.toml").write_text(case, encoding="utf-8")


def test_command_line_on_two_ranks(tmp_path):
    """mpirun -n 2 fragdem run case.toml writes the serial run's thermo.csv (energies summed
    over the ranks in another order: to 1e-12) and its VTK frames (gathered by rank 0, in the
    serial order), and --resume on 2 ranks goes on from its checkpoint."""
    command = launcher()
    write_case(tmp_path)
    fragdem_command = [sys.executable, "-m", "fragdem", "run", str(tmp_path / "case.toml"),
                       "-q"]
    subprocess.run(fragdem_command + ["-o", str(tmp_path / "serial")], check=True,
                   env=environment(), timeout=300)
    for arguments in (["-o", str(tmp_path / "ranks"), "--steps", "300"],
                      ["--resume", str(tmp_path / "ranks"), "--steps", "300"]):
        call = command + (fragdem_command if arguments[0] == "-o" else
                          [sys.executable, "-m", "fragdem", "run", "-q"]) + arguments
        done = subprocess.run(call, capture_output=True, text=True, env=environment(),
                              timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
    tables = [np.genfromtxt(tmp_path / folder / "thermo.csv", delimiter=",", names=True)
              for folder in ("serial", "ranks")]
    assert tables[0].shape == tables[1].shape == (7,)
    for name in ("step", "particles", "contacts"):
        assert np.array_equal(tables[0][name], tables[1][name]), name
    assert tables[0]["contacts"][-1] > 0
    for name in ("kinetic_energy_translational", "kinetic_energy_rotational"):
        assert tables[1][name] == pytest.approx(tables[0][name], rel=1e-12, abs=1e-300), name
    import meshio
    frames = [sorted((tmp_path / folder / "vtk").glob("particles_*.vtu"))
              for folder in ("serial", "ranks")]
    assert len(frames[0]) == len(frames[1]) == 4   # steps 0, 200, 400, 600
    for serial_frame, ranks_frame in zip(*frames):
        serial_mesh, ranks_mesh = meshio.read(serial_frame), meshio.read(ranks_frame)
        assert np.array_equal(serial_mesh.points, ranks_mesh.points), ranks_frame.name
        for name, values in serial_mesh.point_data.items():
            assert np.array_equal(values, ranks_mesh.point_data[name]), (ranks_frame.name, name)


def _serial_and_two_ranks(tmp_path, options, outputs=True):
    """The case script serially and on 2 ranks with ``options``: (serial, ranks) npz, the
    events.csv and psd.csv of each in tmp_path/serial and tmp_path/ranks."""
    command = launcher()
    loaded = []
    for name, prefix, extra in (("serial", [], []), ("ranks", command, ["--threads", "1"])):
        folder = ["--outputs", str(tmp_path / name)] if outputs else []
        done = subprocess.run(prefix + [sys.executable, str(CASE), str(tmp_path / f"{name}.npz"),
                                        *options, *folder, *extra],
                              capture_output=True, text=True, env=environment(), timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
        loaded.append(np.load(tmp_path / f"{name}.npz"))
    return loaded


BREAKING = ["--nx", "4", "--ny", "4", "--nz", "9", "--steps", "200", "--sort-every", "100"]
# every field a fragment gets from the breakage: sizes, ids, strengths, parents, damage, PSD;
# and the ids in the row order of the serial run (fragments and fed particles in their places)
BROKEN_FIELDS = ("ids", "positions", "velocities", "angular_velocities", "radii", "masses",
                 "strength", "parent_ids", "damage", "fragmented", "psd", "row_ids")


@pytest.mark.parametrize("mode", ["resolved", "unresolved"])
def test_breakage_on_two_ranks_gives_the_serial_run(mode, tmp_path):
    """Every sphere breaks on its first impact (144 spheres, 200 steps): 2 ranks give the
    serial run's particles bit for bit (fragments' ids, sizes, strengths, placements and
    velocities included), the same events in the same order, the same fines ledger and
    next id, and events.csv and psd.csv equal to the serial run's byte for byte."""
    serial, parallel = _serial_and_two_ranks(tmp_path, BREAKING + ["--breaking", mode])
    # both ranks' particles broke, and (resolved) fragments multiplied the particles
    assert np.all(parallel["events_per_rank"] > 0), parallel["events_per_rank"]
    assert int(parallel["events_per_rank"].sum()) == serial["events"].shape[0]
    if mode == "resolved":
        assert serial["ids"].shape[0] > 2 * 144
        assert parallel["statistics"][1] > 0   # particles changed rank
    for name in BROKEN_FIELDS:
        assert np.array_equal(serial[name], parallel[name]), name
    assert np.array_equal(serial["events"], parallel["events"])
    assert np.array_equal(serial["fines"], parallel["fines"])
    for table in ("events.csv", "psd.csv"):
        written = [(tmp_path / folder / table).read_bytes() for folder in ("serial", "ranks")]
        assert written[0] == written[1], table
        assert written[0].count(b"\n") > 2, table


def test_breakage_checkpoints_resume_on_any_rank_count(tmp_path):
    """A checkpoint written at a step that appended fragments (the neighbour list is rebuilt
    at the next step) on 2 ranks is the serial run's state, and it resumes serially, and a
    serial one on 2 ranks, each giving the bits of the serial run without a stop (a region
    and a stream feed insert again after the save: their counters resume too)."""
    command = launcher()
    options = BREAKING + ["--breaking", "resolved", "--steps", "120", "--feed", "--stream"]

    def run(prefix, out, *extra):
        threads = ["--threads", "1"] if prefix else []
        done = subprocess.run(prefix + [sys.executable, str(CASE), str(tmp_path / out),
                                        *options, *threads, *extra],
                              capture_output=True, text=True, env=environment(), timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
        return np.load(tmp_path / out)

    # step 60: a multiple of the fragmentation interval (10) at which particles broke
    whole = run([], "whole.npz")
    saved = {name: run(prefix, f"{name}_saved.npz", "--save-at", "60", "--checkpoint",
                       str(tmp_path / f"{name}.h5"))
             for name, prefix in (("ranks", command), ("serial", []))}
    resumed = [run([], "from_ranks.npz", "--resume", str(tmp_path / "ranks.h5")),
               run(command, "from_serial.npz", "--resume", str(tmp_path / "serial.h5"))]
    import fragdem
    gathered = fragdem.Simulation.from_checkpoint(tmp_path / "ranks.h5").state_dict()
    alone = fragdem.Simulation.from_checkpoint(tmp_path / "serial.h5").state_dict()
    # the case this test is about: fragments appended after the list's rows at the save
    assert not alone["neighbors"]["valid"]
    assert alone["neighbors"]["owned_start"].shape[0] - 1 < alone["particles"]["count"]
    for part in ("particles", "neighbors", "pair_history"):
        for name in alone[part]:
            assert np.array_equal(np.asarray(gathered[part][name]),
                                  np.asarray(alone[part][name])), (part, name)
    assert gathered["fragmentation"]["events"] == alone["fragmentation"]["events"]
    for other in (*saved.values(), *resumed):
        assert int(other["inserted"]) == int(whole["inserted"])
        for name in BROKEN_FIELDS + ("events", "fines"):
            assert np.array_equal(whole[name], other[name]), name


def test_feeds_into_breaking_bed_on_two_ranks_give_the_serial_run(tmp_path):
    """A region feed and a stream feed (its spheres held until they cross the face) insert
    spheres above a breaking bed every 100 steps (300 steps): on 2 ranks the same particles
    are inserted (positions, sizes, ids) and break as in the serial run, bit for bit, the
    fragments and fed particles taking their places in the serial order."""
    serial, parallel = _serial_and_two_ranks(
        tmp_path, BREAKING + ["--steps", "300", "--feed", "--stream", "--breaking", "resolved"],
        outputs=False)
    assert int(serial["inserted"]) == int(parallel["inserted"]) > 20
    assert np.all(parallel["events_per_rank"] > 0)
    for name in BROKEN_FIELDS:
        assert np.array_equal(serial[name], parallel[name]), name
    assert np.array_equal(serial["events"], parallel["events"])


def test_meshes_and_moving_walls_on_two_ranks_give_the_serial_run(tmp_path):
    """A static mesh floor, a mesh lid coming down and a side plane moving in (144 spheres,
    300 steps, the cut across the floor): 2 ranks give the serial run's particles bit for bit,
    and thermo.csv's wall loads (each rank sums its own particles' contacts, the sums added
    over the ranks: in another order) to 1e-12."""
    serial, parallel = _serial_and_two_ranks(
        tmp_path, ["--nx", "9", "--ny", "4", "--nz", "4", "--steps", "300", "--sort-every",
                   "100", "--walls"])
    assert parallel["statistics"][1] > 0   # particles changed rank
    for name in ("ids", "positions", "velocities", "angular_velocities", "row_ids"):
        assert np.array_equal(serial[name], parallel[name]), name
    tables = [np.genfromtxt(tmp_path / folder / "thermo.csv", delimiter=",", names=True)
              for folder in ("serial", "ranks")]
    from fragdem.outputs import RANK_COLUMNS
    # (2 ranks: the balance of the ranks' particle counts after the serial run's columns)
    assert tables[0].dtype.names + RANK_COLUMNS == tables[1].dtype.names
    for name in ("step", "particles", "contacts"):
        assert np.array_equal(tables[0][name], tables[1][name]), name
    # every wall carries a load (the lid and the piston reach the bed)
    for wall in ("mesh_floor_fz", "mesh_lid_fz", "wall_piston_fy"):
        assert np.abs(tables[0][wall]).max() > 1e-3, wall
    for name in tables[0].dtype.names:
        if name.startswith(("wall_", "mesh_")) and name != "wall_time":
            assert tables[1][name] == pytest.approx(tables[0][name], rel=1e-12, abs=1e-18), name


def test_lopsided_bed_is_rebalanced_during_the_run(tmp_path):
    """A bed of 144 spheres slides to one side of a box twice its length (1000 steps, no
    spatial sort): the particles the first cut gave each rank become lopsided (checked on the
    serial run's end: the initial boxes would hold them out of balance), the neighbour builds
    cut the boxes anew whenever the imbalance exceeds rebalance_threshold (1.1), the run ends
    below it, thermo.csv reports the balance on 2 ranks (a serial table has the same columns
    without it), and the particles are the serial run's bit for bit."""
    from fragdem.outputs import RANK_COLUMNS
    from fragdem.parallel.decomposition import bisection_boxes, owner_of
    from fragdem.parallel.domain import imbalance
    threshold = 1.1
    serial, parallel = _serial_and_two_ranks(
        tmp_path, ["--nx", "12", "--ny", "3", "--nz", "4", "--steps", "1000", "--drift", "1.0",
                   "--rebalance-threshold", str(threshold)])
    first_boxes = bisection_boxes(serial["initial_positions"], 2)
    kept = np.bincount(owner_of(serial["positions"], first_boxes), minlength=2)
    assert imbalance(kept) > 1.3, kept   # the case this test is about
    rebalances, largest, mean = parallel["balance"]
    assert rebalances >= 1
    assert mean == 72.0 and largest / mean <= threshold
    for name in ("ids", "positions", "velocities", "angular_velocities", "row_ids"):
        assert np.array_equal(serial[name], parallel[name]), name
    tables = [np.genfromtxt(tmp_path / folder / "thermo.csv", delimiter=",", names=True)
              for folder in ("serial", "ranks")]
    assert tables[1].dtype.names == tables[0].dtype.names + RANK_COLUMNS
    assert np.array_equal(tables[1]["owned_largest"] / tables[1]["owned_mean"],
                          tables[1]["imbalance"])
    assert tables[1]["owned_largest"][-1] == largest
    assert np.all(tables[1]["imbalance"] <= threshold)


@functools.lru_cache(maxsize=1)
def _serial_run_of_200_steps(folder: str):
    """The settle case run serially for 200 steps (shared by the failing-save cases)."""
    out = Path(folder) / "serial_200.npz"
    subprocess.run([sys.executable, str(CASE), str(out), "--steps", "200"], check=True,
                   env=environment(), timeout=300)
    return dict(np.load(out))


@pytest.mark.parametrize("how, rank", [("kill", 0), ("kill", 1), ("raise", 0)])
def test_a_rank_failing_in_a_checkpoint_leaves_the_last_complete_one(how, rank, tmp_path,
                                                                     tmp_path_factory):
    """2 ranks write a checkpoint at step 60 and another at step 120, which fails: rank 0 (the
    writer) killed (SIGKILL) in the middle of the file, rank 1 killed as it sends its part, or
    rank 0 unable to write (an OSError in the middle of the file). The run ends (killed: the
    launcher ends the other rank; the error: every rank raises it, where the others waited
    for rank 0 forever before), the checkpoint file is still the complete one of step 60 (a
    killed writer leaves only a temporary file beside it), and it resumes to the serial run's
    bits at step 200."""
    command = launcher()
    checkpoint = tmp_path / "state.h5"
    done = subprocess.run(command + [sys.executable, str(CASE), str(tmp_path / "ranks.npz"),
                                     "--steps", "200", "--threads", "1", "--save-at", "60",
                                     "--fail-saving-at", "120", "--fail-how", how,
                                     "--fail-rank", str(rank), "--checkpoint", str(checkpoint)],
                          capture_output=True, text=True, env=environment(), timeout=120)
    printed = done.stdout + done.stderr
    assert done.returncode != 0, printed
    assert "the checkpoint was written" not in printed
    if how == "raise":
        assert done.returncode == 3, printed
        assert "rank 0: OSError: [Errno 28] No space left on device" in printed
        assert "rank 1: SimulationError: step 120: rank 0 could not write the checkpoint" \
            in printed
    left = sorted(path.name for path in tmp_path.iterdir() if path.name.startswith("."))
    assert all(name.startswith(".state.h5.") for name in left), left
    assert bool(left) == (how == "kill" and rank == 0), left   # (an error removes its own)
    import fragdem
    assert fragdem.Simulation.from_checkpoint(checkpoint).step == 60
    resumed = tmp_path / "resumed.npz"
    subprocess.run([sys.executable, str(CASE), str(resumed), "--steps", "200", "--resume",
                    str(checkpoint)], check=True, env=environment(), timeout=300)
    serial = _serial_run_of_200_steps(str(tmp_path_factory.getbasetemp()))
    resumed = np.load(resumed)
    for name in ("ids", "positions", "velocities", "angular_velocities"):
        assert np.array_equal(serial[name], resumed[name]), name


def _rank_pid(launcher_pid: int, rank: int, timeout: float = 120.0) -> int:
    """The process id of MPI rank ``rank`` among the processes the launcher started (its
    descendants whose environment names that rank: MPICH's PMI_RANK, Open MPI's
    OMPI_COMM_WORLD_RANK); skips where /proc cannot tell."""
    if not Path("/proc/self/environ").exists():
        pytest.skip("the MPI ranks' process ids are looked up in /proc (Linux)")
    names = (f"PMI_RANK={rank}".encode(), f"OMPI_COMM_WORLD_RANK={rank}".encode())
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        parents = {}
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                try:
                    status = (entry / "status").read_text()
                except OSError:
                    continue
                parent = next((line.split()[1] for line in status.splitlines()
                               if line.startswith("PPid:")), "0")
                parents[int(entry.name)] = int(parent)
        for pid in parents:
            ancestor = parents.get(pid)
            while ancestor and ancestor != launcher_pid:
                ancestor = parents.get(ancestor)
            if ancestor != launcher_pid:
                continue
            try:
                environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
                command = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if b"fragdem" in command and any(name in environ for name in names):
                return pid
        time.sleep(0.1)
    raise AssertionError(f"no process of MPI rank {rank} under the launcher {launcher_pid}")


def test_sigterm_to_one_rank_stops_every_rank_with_a_checkpoint_that_resumes(tmp_path):
    """mpirun -n 2 fragdem run case.toml, SIGTERM sent to rank 1's process only (not to the
    launcher, not to rank 0, which writes the checkpoints) during the run: both ranks stop
    after the same step, the command exits 143 saying so, the checkpoint is that step's, and
    --resume on 2 ranks ends with the serial run's particles bit for bit."""
    command = launcher()
    steps = 1500
    write_case(tmp_path, steps=steps, checkpoint_every=200)
    subprocess.run([sys.executable, "-m", "fragdem", "run", str(tmp_path / "case.toml"), "-q",
                    "-o", str(tmp_path / "serial")], check=True, env=environment(), timeout=300)
    out = tmp_path / "ranks"
    process = subprocess.Popen(command + [sys.executable, "-m", "fragdem", "run",
                                          str(tmp_path / "case.toml"), "-q", "-o", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=environment())
    try:
        target = _rank_pid(process.pid, 1)
        # (after the step-200 checkpoint: the signal then arrives mid-run)
        checkpoint = out / "checkpoint.h5"
        wait_for_a_later_checkpoint(checkpoint)
        os.kill(target, signal.SIGTERM)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    if process.returncode == 0:
        pytest.skip("the run finished before SIGTERM arrived")
    assert process.returncode == 143, stdout + stderr
    # every rank stopped after the same step: rank 0 says which, rank 1 the same (quiet)
    assert "SIGTERM received: stopped after step" in stderr, stderr
    import fragdem
    stopped = fragdem.Simulation.from_checkpoint(checkpoint)
    assert 200 <= stopped.step < steps and stopped.step % 100 == 0
    assert f"stopped after step {stopped.step} " in stderr
    resumed = subprocess.run(command + [sys.executable, "-m", "fragdem", "run", "-q",
                                        "--resume", str(out)],
                             capture_output=True, text=True, env=environment(), timeout=300)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    done = fragdem.Simulation.from_checkpoint(checkpoint)
    expected = fragdem.Simulation.from_checkpoint(tmp_path / "serial" / "checkpoint.h5")
    assert done.step == expected.step == steps
    for name in ("ids", "positions", "velocities", "angular_velocities"):
        assert np.array_equal(expected.particles.field(name), done.particles.field(name)), name
