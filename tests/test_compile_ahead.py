"""The kernels compiled ahead (fragdem.compile_ahead) are the versions that runs call, and a run
after compiling ahead on an empty cache compiles nothing more and gives the same bits.

Each case runs in a new process, so that a kernel's versions are the ones that case loaded or
compiled (in this process they would add up over the tests)."""
import inspect
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time

import numba
import pytest

import fragdem
from fragdem import compile_ahead
from fragdem.errors import ValidationError

MATERIAL = """
import numpy as np
import fragdem
def rock(sim, **extra):
    sim.add_material("rock", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                     breakage_e0_times_d=0.0, breakage_probability_param=1e9,
                     breakage_size_param=50.0, **extra)
    sim.set_interaction("rock", "rock", restitution=0.5, friction=0.5)
def lattice(sim, count, spacing, z0, speed=0.0):
    side = int(np.ceil(count ** (1 / 3)))
    index = np.arange(count)
    points = np.column_stack([index % side, index // side % side, index // side ** 2])
    sim.add_particles(points * spacing + (0, 0, z0), 1e-3, "rock",
                      velocities=np.tile((0.0, 0.0, -speed), (count, 1)))
"""

# name: (threads, the set-up, the run); each case runs until at least two neighbour builds
# and a stability check (check_every) have happened
CASES = {
    "bed on planes, one thread": (1, """
sim = fragdem.Simulation(timestep=2e-6, threads=1, check_every=50)
rock(sim)
sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
lattice(sim, 64, 2.1e-3, 1.1e-3, speed=0.5)
""", "sim.run(400, progress=False)"),
    # touching from the start: contacts cross the threads' chunks at every step
    "dense bed, two threads": (2, """
sim = fragdem.Simulation(timestep=2e-6, threads=2, check_every=50)
rock(sim)
sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
lattice(sim, 216, 1.999e-3, 1.0e-3, speed=0.2)
""", "sim.run(400, progress=False)"),
    # farther apart than the skin at the start: no pair crosses the threads' chunks until the
    # bed closes up (the pair kernel must not need a second version then)
    "sparse start, two threads": (2, """
sim = fragdem.Simulation(timestep=2e-6, threads=2, check_every=50)
rock(sim)
sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
lattice(sim, 216, 2.5e-3, 1.02e-3, speed=0.5)
""", "sim.run(800, progress=False)"),
    "no walls": (1, """
sim = fragdem.Simulation(timestep=2e-6, threads=1, gravity=(0.0, 0.0, 0.0), check_every=50)
rock(sim)
sim.add_particles([[0, 0, 0], [3e-3, 0, 0]], 1e-3, "rock", velocities=[[2, 0, 0], [-2, 0, 0]])
""", "sim.run(600, progress=False)"),
    "mesh floor": (1, """
sim = fragdem.Simulation(timestep=2e-6, threads=1, check_every=50)
rock(sim)
vertices = np.array([[-0.02, -0.02, 0], [0.02, -0.02, 0], [0.02, 0.02, 0], [-0.02, 0.02, 0]])
sim.add_mesh_wall((vertices, np.array([[0, 1, 2], [0, 2, 3]])), "rock")
lattice(sim, 27, 2.1e-3, 1.1e-3, speed=0.5)
""", "sim.run(400, progress=False)"),
    "moving walls": (1, """
sim = fragdem.Simulation(timestep=2e-6, threads=1, check_every=50)
rock(sim)
vertices = np.array([[-0.02, -0.02, 0], [0.02, -0.02, 0], [0.02, 0.02, 0], [-0.02, 0.02, 0]])
sim.add_mesh_wall((vertices, np.array([[0, 1, 2], [0, 2, 3]])), "rock",
                  motion=fragdem.Rotation((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 5.0))
sim.add_wall(fragdem.PlaneWall((0.03, 0, 0), (-1, 0, 0), "rock",
                               motion=fragdem.Vibration((0.0, 1e-4, 0.0), 50.0)))
lattice(sim, 27, 2.1e-3, 1.1e-3, speed=0.5)
""", "sim.run(400, progress=False)"),
    "resolved breakage": (1, """
sim = fragdem.Simulation(timestep=2e-7, threads=1)
rock(sim)
sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                         fragmentation_interval=5)
sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
sim.add_particles([[0, 0, 1.001e-3], [0.01, 0, 1.001e-3]], 1e-3, "rock",
                  velocities=[[0, 0, -3.0]])
""", """
for _ in range(2000):
    sim.run(1, progress=False)
    if sim.particles.count > 2:
        break
assert sim.particles.count > 2, "the spheres did not break"
sim.run(50, progress=False)
"""),
    "unresolved breakage": (1, """
sim = fragdem.Simulation(timestep=2e-7, threads=1)
rock(sim, energy_dissipation_coeff=0.7)
sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                         unresolved_fragmentation=True)
sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
sim.add_particles([[0, 0, 1.001e-3], [0.01, 0, 1.001e-3]], 1e-3, "rock",
                  velocities=[[0, 0, -3.0]])
""", """
sim.run(1500, progress=False)
assert sim.particles.marked.any(), "no sphere broke"
"""),
}

# in a new process: the versions of the listed kernels that the case called, and the ones
# fragdem.compile_ahead asks for (with compiling ahead off, so that it loads nothing)
USED = """
from fragdem import compile_ahead
compile_ahead.ensure_compiled = lambda simulation: None
{material}
{setup}
requested = compile_ahead.requests_for(sim)
{run}
used = [[name, ", ".join(compile_ahead.argument_text(t) for t in version)]
        for name in compile_ahead.KERNELS
        for version in compile_ahead.dispatcher(name).signatures]
# (and the versions that those call from compiled code, e.g. the loop of quiet steps)
used += [list(call) for name, arguments in used
         for call in compile_ahead.called_inside(name, arguments)]
import json
print(json.dumps({{"requested": requested, "used": used, "builds": sim.neighbors.builds}}))
"""


def run_child(code, **environment):
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env={**os.environ, **environment}, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_every_listed_kernel_is_a_kernel_with_that_many_arguments():
    fills = [{"model_codes": codes} for codes in ("none", "int64[:]")]
    # (the compiled loop of quiet steps takes the arguments of the kernels it calls)
    fills = [{**fill, **compile_ahead.quiet_fill(fill, loads, meshes, moving, moving)}
             for fill in fills for loads in (False, True) for meshes in (False, True)
             for moving in (False, True)]
    for name, kernel in compile_ahead.KERNELS.items():
        function = compile_ahead.dispatcher(name)
        assert hasattr(function, "signatures"), f"{name} is not a numba kernel"
        parameters = inspect.signature(function.py_func).parameters
        for fill in fills:
            types = compile_ahead.signature(kernel.arguments.format(**fill))
            assert len(types) == len(parameters), name
            assert ", ".join(map(compile_ahead.argument_text, types)) == \
                kernel.arguments.format(**fill)


@pytest.mark.parametrize("case", list(CASES))
def test_a_run_calls_exactly_the_kernel_versions_compiled_ahead(case):
    threads, setup, run = CASES[case]
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs two numba threads")
    result = run_child(USED.format(material=MATERIAL, setup=textwrap.dedent(setup),
                                   run=textwrap.dedent(run)))
    assert result["builds"] >= 2
    requested = {tuple(request) for request in result["requested"]}
    used = {tuple(version) for version in result["used"]}
    missing = sorted(used - requested)
    assert not missing, (
        "kernel versions that this run calls and fragdem.compile_ahead does not compile; "
        "list them in KERNELS (or extend requests_for):\n"
        + "\n".join(f'{name}: "{arguments}"' for name, arguments in missing))
    assert requested <= used, ("compiled ahead but not called by this run: "
                               f"{sorted(requested - used)}")


BREAKAGE_HASH = MATERIAL + """
import hashlib, time
from numba.core import event
{setup}
compiled = []
class Compiled(event.Listener):
    def on_start(self, ev): pass
    def on_end(self, ev): compiled.append(ev.data["dispatcher"].py_func.__qualname__)
if {early}:   # fragdem run: started before the particle insertion, finished at the run
    fragdem.compile_ahead.start_early(sim, 5.0)
    assert fragdem.compile_ahead._early is not None, "no worker was started"
fragdem.compile_ahead.ensure_compiled(sim)
event.register("numba:compile", Compiled())
{run}
particles = sim.particles
state = b"".join(a[:particles.count].tobytes() for a in
                 (particles.positions, particles.velocities, particles.radii, particles.ids))
print(json.dumps({{"hash": hashlib.sha256(state).hexdigest(), "count": particles.count,
                  "compiled": sorted(set(compiled) & set(fragdem.compile_ahead.KERNELS))}}))
""".replace("import hashlib", "import hashlib, json")


def breakage_code(early):
    _, setup, run = CASES["resolved breakage"]
    return BREAKAGE_HASH.format(setup=textwrap.dedent(setup), run=textwrap.dedent(run),
                                early=early)


@pytest.fixture(scope="module")
def plain_breakage():
    """The breakage run of benchmarks/startup.py compiling nothing ahead (this process's
    warm cache)."""
    return run_child(breakage_code(False), FRAGDEM_COMPILE_WORKERS="0")


@pytest.fixture(scope="module")
def cold_breakage(tmp_path_factory):
    """That run on an empty numba cache with one worker process, compiling ahead from before
    the particle insertion (as ``fragdem run``): (its result, its cache folder)."""
    cache = tmp_path_factory.mktemp("empty_numba_cache")
    result = run_child(breakage_code(True), NUMBA_CACHE_DIR=str(cache),
                       FRAGDEM_COMPILE_WORKERS="1")
    return result, cache


def test_a_run_on_an_empty_cache_compiles_ahead_in_a_worker_and_gives_the_same_bits(
        cold_breakage, plain_breakage):
    """After compile_ahead, nothing listed is compiled; the state at the end is the same, bit
    for bit, as in a run that compiled nothing ahead."""
    cold, cache = cold_breakage
    assert cold["compiled"] == []
    assert any(cache.rglob("*pair_forces*.nbc")), "nothing was written to the cache"
    assert cold["count"] == plain_breakage["count"] > 2
    assert cold["hash"] == plain_breakage["hash"]


#: kernels the run at the run compiles ahead (the others are in the cache it starts from)
MISSING_AT_THE_RUN = ("fragment_sizes_of_parents", "place_fragments_of_parents",
                      "damage_of_flagged_particles", "grow_fragments")


def test_compiling_ahead_at_the_run_compiles_what_the_cache_lacks_and_gives_the_same_bits(
        cold_breakage, plain_breakage, tmp_path):
    """compile_ahead started at the run alone (the API's path), on a cache that lacks some
    of the run's kernels (a copy of the cold run's without them: the empty cache's full
    compilation is tested above): it compiles them ahead, nothing listed is compiled after,
    and the bits are those of the run that compiled nothing ahead."""
    _, cold_cache = cold_breakage
    cache = tmp_path / "cache"
    shutil.copytree(cold_cache, cache)
    removed = [path for name in MISSING_AT_THE_RUN for path in cache.rglob(f"*.{name}-*")]
    assert {name for name in MISSING_AT_THE_RUN if any(name in p.name for p in removed)} == \
        set(MISSING_AT_THE_RUN)
    for path in removed:
        path.unlink()
    result = run_child(breakage_code(False), NUMBA_CACHE_DIR=str(cache),
                       FRAGDEM_COMPILE_WORKERS="1")
    assert result["compiled"] == []
    for name in MISSING_AT_THE_RUN:
        assert any(cache.rglob(f"*.{name}-*.nbc")), f"{name} was not compiled ahead"
    assert result["count"] == plain_breakage["count"] > 2
    assert result["hash"] == plain_breakage["hash"]


def test_plan_balances_and_needs_no_worker_for_short_work():
    requests = [("pair_forces", ""), ("_find_pairs_half", ""), ("pair_keys", "")]
    parts = compile_ahead.plan(requests, 1)
    assert [[name for name, _ in part] for part in parts] == [
        ["pair_forces"], ["_find_pairs_half", "pair_keys"]]
    assert compile_ahead.plan([("pair_keys", ""), ("_partner_lists", "")], 3) == [
        [("_partner_lists", ""), ("pair_keys", "")]]
    # this process busy with other work first: the longest goes to the worker
    assert [[name for name, _ in part] for part in compile_ahead.plan(requests, 1, 8.0)] == [
        ["_find_pairs_half"], ["pair_forces", "pair_keys"]]
    assert compile_ahead.plan(requests, 0) == [sorted(
        requests, key=lambda r: -compile_ahead.KERNELS[r[0]].compile_seconds)]


@pytest.mark.parametrize("text", ["-1", "two", "1.5"])
def test_bad_worker_count_is_refused_naming_the_variable(monkeypatch, text):
    monkeypatch.setenv(compile_ahead.WORKERS_VARIABLE, text)
    with pytest.raises(ValidationError, match="FRAGDEM_COMPILE_WORKERS.*integer >= 0"):
        compile_ahead.worker_count()


def test_worker_count_from_the_variable(monkeypatch):
    monkeypatch.setenv(compile_ahead.WORKERS_VARIABLE, "0")
    assert compile_ahead.worker_count() == 0
    monkeypatch.setenv(compile_ahead.WORKERS_VARIABLE, "3")
    assert compile_ahead.worker_count() == 3


def _process_holding_the_lock(seconds: float) -> subprocess.Popen:
    """Another process that takes the compile lock and holds it for ``seconds``; returned once
    it holds it."""
    holder = subprocess.Popen(
        [sys.executable, "-c", "import time, fragdem.compile_ahead as c; c._take_lock(); "
                               f"print('held', flush=True); time.sleep({seconds})"],
        stdout=subprocess.PIPE, text=True)
    if holder.stdout.readline().strip() != "held":
        holder.kill()
        holder.wait()
        pytest.fail("the other process did not take the lock")
    return holder


@pytest.fixture
def private_lock(monkeypatch, tmp_path):
    """The compile lock of these tests in a folder of their own (TMPDIR, which the holder
    processes inherit), so that a run of the tests in several processes, one of them
    compiling ahead under the real lock, does not take part in them."""
    import tempfile
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)     # (gettempdir reads TMPDIR again)
    assert compile_ahead._lock is None
    yield
    compile_ahead._release_lock()


@pytest.mark.skipif(sys.platform == "win32", reason="no fcntl lock on Windows")
def test_one_process_at_a_time_compiles_ahead_for_one_cache(private_lock):
    """A second process waits while the first holds the lock, and is told that it waited (its
    kernels are then loaded from the cache instead of compiled again)."""
    assert compile_ahead._take_lock() is False
    compile_ahead._release_lock()
    holder = _process_holding_the_lock(1.5)
    try:
        started = time.perf_counter()
        assert compile_ahead._take_lock() is True
        assert time.perf_counter() - started > 0.5, "not blocked while the other held it"
    finally:
        compile_ahead._release_lock()
        holder.wait()


def test_a_worker_that_cannot_start_is_left_out(monkeypatch):
    """(e.g. an embedded interpreter without a Python executable): its part compiles at the
    first calls instead, and the run goes on."""
    def refuse(part):
        raise OSError("no python here")
    monkeypatch.setattr(compile_ahead, "_start_worker", refuse)
    assert compile_ahead._start_workers([[("pair_keys", "int64[:], int64[:], int64[:]")]]) == []


@pytest.mark.skipif(sys.platform == "win32", reason="no fcntl lock on Windows")
def test_a_stuck_holder_of_the_lock_is_waited_for_only_so_long(monkeypatch, private_lock):
    monkeypatch.setattr(compile_ahead, "LOCK_WAIT_SECONDS", 0.3)
    holder = _process_holding_the_lock(30)
    try:
        started = time.perf_counter()
        assert compile_ahead._take_lock() is True
        assert compile_ahead._lock is None, "went on without the lock"
        assert 0.3 < time.perf_counter() - started < 10.0
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.skipif(sys.platform == "win32", reason="no fcntl lock on Windows")
def test_workers_started_early_release_the_lock_when_they_end(private_lock):
    """A simulation built with its workers started early (build_simulation, fragdem run) and
    never run must not hold the lock for as long as its process lives: another process would
    wait LOCK_WAIT_SECONDS at its first run. The lock goes when the workers end; a lock
    taken again meanwhile stays."""
    assert compile_ahead._take_lock() is False
    worker = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.5)"])
    compile_ahead._release_when_done([(worker, None, None)])
    assert compile_ahead._lock is not None        # (held while the worker runs)
    worker.wait()
    deadline = time.monotonic() + 10.0
    while compile_ahead._lock is not None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert compile_ahead._lock is None
    holder = _process_holding_the_lock(0.1)        # another process takes it at once
    holder.wait()
    # released and taken again before the workers end: the new lock is kept
    assert compile_ahead._take_lock() is False
    quick = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.3)"])
    compile_ahead._release_when_done([(quick, None, None)])
    handle = compile_ahead._lock
    compile_ahead._release_lock()
    assert compile_ahead._take_lock() is False
    quick.wait()
    time.sleep(0.3)
    assert compile_ahead._lock is not None and compile_ahead._lock is not handle


@pytest.mark.skipif(sys.platform == "win32", reason="no fcntl lock on Windows")
def test_a_process_that_holds_the_lock_does_not_wait_for_itself(monkeypatch, private_lock):
    """Taking the lock again while holding it (a second simulation compiling ahead before
    the first one's workers ended) keeps it, at once: a second lock of the same file would
    wait LOCK_WAIT_SECONDS for this very process."""
    monkeypatch.setattr(compile_ahead, "LOCK_WAIT_SECONDS", 2.0)
    assert compile_ahead._take_lock() is False
    handle = compile_ahead._lock
    started = time.perf_counter()
    assert compile_ahead._take_lock() is False
    assert compile_ahead._lock is handle and time.perf_counter() - started < 1.0
