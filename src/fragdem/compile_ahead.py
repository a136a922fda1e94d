"""The first run after install: the kernels a run needs are compiled in parallel processes.

numba compiles a kernel at its first call, and one kernel after another: a small breakage run
spends 40-50 s compiling on a 2-core laptop-class machine (the pair kernel 15 s, the neighbour
search 10 s; docs/performance.md), all on one core. When the on-disk cache does not have them
yet, :func:`ensure_compiled` (called by the first :meth:`Simulation.run` of a process) compiles
the kernels of :data:`KERNELS` that the simulation will call, split between this process and
worker processes (``python -m fragdem._compile_worker``), which write them to numba's cache;
this process then loads them from there. The results are the same bits: the same code is
compiled, only earlier and elsewhere. One process at a time does this for one cache (a file
lock): runs started together on an empty cache wait for the first, then load its kernels.

With a warm cache this only loads the kernels, which their first calls would do anyway.
``FRAGDEM_COMPILE_WORKERS`` sets the number of worker processes (default: the usable cores less
one, at most 3; 0: compile at the first call as numba does by itself).

The argument types of each kernel are written out below (numba compiles one version per
argument types). ``tests/test_compile_ahead.py`` runs simulations of every kind listed in
:func:`requests_for` and checks that they call exactly these versions; when a kernel's
arguments change, it prints the line to put here. A version missing here is not an error: it
is compiled at its first call, as without this module.
"""
from __future__ import annotations

import importlib
import json
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numba
from numba.core import types
from numba.core.compiler_lock import global_compiler_lock

from .errors import ValidationError

log = logging.getLogger(__name__)

WORKERS_VARIABLE = "FRAGDEM_COMPILE_WORKERS"


@dataclass(frozen=True)
class Kernel:
    """A kernel called from Python: its module, its function, its argument types (``{name}``
    marks an argument whose type depends on the case, see :func:`requests_for`) and the
    seconds its compilation took (breakage run of ``benchmarks/startup.py``, AMD EPYC Zen 5;
    only their proportions matter: they balance the work between the processes)."""
    module: str
    function: str
    arguments: str
    compile_seconds: float = 1.0


def _kernel(path: str, arguments: str, compile_seconds: float = 1.0) -> Kernel:
    module, function = path.rsplit(".", 1)
    return Kernel("fragdem." + module, function, " ".join(arguments.split()), compile_seconds)


KERNELS = {kernel.function: kernel for kernel in (
    # every run
    _kernel("contact.kernels.pair_forces", """
        int64, int64[:], int64[:], int64[:], float64[:], float64[:], int64[:], float64[:,:],
        float64[:,:], float64[:,:], float64[:], float64[:], int32[:], float64[:,:,:],
        {model_codes}, float64[:], float64[:], float64[:], bool[:], float64[:,:],
        float64[:,:], float64[:],
        int8[:], float64[:], float64[:], float64,
        bool, bool, bool, bool, bool, float64[:], float64[:], int64[:], int64[:], int64[:],
        float64[:,:], bool[:], int64[:], float64[:,:], bool[:], int64[:], int64[:],
        float64[:,:],
        float64[:,:], float64[:,:], float64[:,:], int32[:], float64[:,:,:], float64[:,:,:], float64[:,:],
        int8[:,:],
        float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:,:],
        bool[:], float64[:], float64""", 15.0),
    _kernel("contact.kernels.reset_pairs_open_at_build", """
        int64[:], int64[:], float64[:], float64[:,:], float64[:,:], float64[:], int8[:],
        float64[:], float64[:], float64[:], float64[:], bool""", 1.2),
    # the compiled loop of quiet steps (fragdem.multistep): its argument groups are the
    # arguments of the kernels it calls ({pair_forces} etc.: see requests_for)
    _kernel("multistep.advance_quiet_steps", """
        int64, int64, float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:,:],
        float64[:], float64[:], float64, float64[:,:], float64[:], bool, float64[:], float64,
        ({pair_forces}), {plane_wall_loads}, {candidate_drift}, float64, {mesh_wall_forces},
        int64, int64, float64, {mesh_motion_arrays}, {plane_motion_arrays},
        {clump_arguments}""",
            2.0),
    # moving walls (fragdem.motion's compiled motions): meshes at every step from Python, and
    # meshes and planes inside the loop of quiet steps
    _kernel("motion.mesh_motion_arrays", """
        float64[:,:], float64, float64[:,:], float64[:,:], float64[:,:], int64[:], int64[:],
        float64[:,:], float64[:,:], float64[:,:], float64[:,:,:], float64[:,:], float64[:,:],
        float64[:,:], float64[:,:]""", 0.5),
    _kernel("motion.plane_motion_arrays", """
        float64[:,:], float64, float64[:,:], float64[:,:], float64[:,:], float64[:,:]""", 0.3),
    _kernel("integrate.initial_integrate", """
        int64, float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:],
        float64[:], float64""", 1.2),
    _kernel("integrate.initial_integrate_and_displacement", """
        int64, float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:],
        float64[:], float64, float64[:,:], float64[:], bool, float64[:]""", 1.7),
    _kernel("integrate.final_integrate", """
        int64, float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:], float64[:],
        float64""", 0.6),
    _kernel("neighbor._bin_particles", """
        float64[:,:], int64[:], float64[:,:], float64[:,:], int64[:,:], int64[:], bool[:]""",
            1.0),
    _kernel("neighbor._find_pairs_half", """
        float64[:,:], float64[:], float64, bool[:], float64[:], int64[:], float64[:,:],
        float64[:,:], int64[:,:], int64[:], float64[:], int64[:], int64[:], int64[:], int64[:],
        float64[:,:], float64[:], int64[:], int64[:], int64[:], int64[:], int64[:], float64[:],
        int64[:], int64[:], int64[:,:], float64[:,:], float64[:,:], int64[:], bool""", 10.1),
    _kernel("neighbor._partner_lists", "int64, int64[:]", 0.3),
    _kernel("neighbor._partner_split", "int64, int64, int64[:], int64[:], int64[:], int64[:]",
            1.9),
    _kernel("neighbor.pair_keys", "int64[:], int64[:], int64[:]", 0.2),
    _kernel("neighbor.transfer_rows_mapped",
            "int64[:], int64[:], int64[:], int64[:], int64[:]", 1.25),
    _kernel("state._take_spring_rows",
            "int64[:], bool[:], bool[:], float64[:,:], float64[:,:]", 0.3),
    _kernel("state._take_impact_rows", """
        int64[:], float64[:], int8[:], float64[:], float64[:], float64[:], int8[:], float64[:],
        float64[:], float64[:]""", 0.3),
    _kernel("diagnostics.max_overlap_ratio",
            "int64[:], int64[:], float64[:], float64[:,:], float64[:], float64[:], bool", 0.4),
    _kernel("diagnostics.deep_contacts", """
        int64[:], int64[:], float64[:], float64[:,:], float64[:], float64[:], float64,
        float64[:]""", 0.4),
    _kernel("diagnostics.first_non_finite", "float64[:,:], float64[:,:], float64[:,:], int64[:]",
            0.2),
    # plane walls
    _kernel("contact.kernels.plane_wall_candidates", """
        float64[:,:], float64[:], float64[:,:], float64[:,:], float64[:,:], bool[:], float64, float64[:,:,:],
        float64[:,:,:], float64[:,:], int8[:,:], float64[:,:], float64[:,:], float64[:,:],
        float64[:,:], bool, int64[:]""", 1.3),
    # mesh walls
    _kernel("contact.mesh_kernels.bin_triangles", """
        float64[:,:], int64[:,:], int64, int64, float64[:], float64, int64[:], bool, int64[:],
        int64[:], int64[:]"""),
    _kernel("contact.mesh_kernels.count_candidates", """
        int64, float64[:,:], float64[:], float64, float64[:,:,:], float64[:,:], float64[:,:],
        float64[:], int64[:,:], int64[:], int64[:], int64[:], float64[:,:], int64[:,:],
        int64[:]"""),
    _kernel("contact.mesh_kernels.fill_candidates", """
        int64, float64[:,:], float64[:], float64, float64[:,:,:], float64[:,:], float64[:,:],
        float64[:], int64[:,:], int64[:], int64[:], int64[:], float64[:,:], int64[:,:], int64[:],
        int64[:], int64[:], float64[:,:,:], float64[:], int64[:], int64[:]"""),
    _kernel("contact.mesh_kernels.compact_candidates",
            "int64, int64[:], int64[:], int64[:], int64[:]", 0.5),
    _kernel("contact.mesh_kernels.candidate_drift", """
        int64, float64[:,:], float64[:], int64[:], float64[:,:,:], float64[:,:], float64[:,:,:],
        float64[:], int64[:], float64[:]"""),
    _kernel("contact.mesh_kernels.mesh_wall_forces", """
        int64, float64[:,:], float64[:,:], float64[:,:], float64[:], float64[:], int32[:],
        int64[:], int64[:], int64[:], float64[:,:], int64[:,:], float64[:,:], int64[:], int32[:], int64[:],
        float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:,:,:], {model_codes},
        float64[:], float64[:], float64, float64,
        float64[:,:], float64[:,:], float64[:], int8[:], int8[:], int64[:], float64[:,:,:],
        float64[:,:,:], float64[:,:], int8[:,:], float64[:,:], float64[:,:], float64, bool, bool, bool, bool,
        float64[:,:], float64[:,:], float64[:,:,:], float64[:,:,:], float64[:,:,:],
        float64[:,:,:], float64[:,:], float64[:,:], int64[:], bool[:], float64[:],
        float64, bool""", 8.0),
    _kernel("contact.mesh_kernels.plane_wall_loads", """
        int64, float64[:,:], float64[:,:], float64[:,:], float64[:], float64[:], int32[:],
        float64[:,:], float64[:,:], float64[:,:], float64[:,:], int32[:], float64[:,:,:],
        {model_codes}, float64[:], float64[:,:,:], float64[:,:,:], float64[:,:,:],
        float64[:,:], float64, bool, bool, bool, bool, float64[:,:], float64[:,:,:],
        float64[:,:,:], float64[:,:,:], float64[:,:,:], int64[:], int64[:], bool""", 2.0),
    # fragmentation (model hertz/fragmentation/bruchmueller)
    _kernel("fragmentation.criterion.damage_of_flagged_particles", """
        bool[:], float64[:], int32[:], float64[:], bool[:], float64, bool[:], float64[:],
        int64[:], int64[:], int64[:], float64[:], float64[:,:], float64[:]""", 1.5),
    _kernel("fragmentation.criterion.grow_fragments", """
        int64[:], float64[:], float64[:], float64, float64, int64[:], int64[:], int64[:],
        float64[:], float64[:,:]""", 1.6),
    _kernel("fragmentation.resolved.fragment_sizes_of_parents", """
        float64[:], float64[:], float64[:], float64[:], int64, bool, float64[:], int64[:],
        float64[:,:], float64[:,:], float64[:], int64[:], float64[:,:], float64[:,:],
        float64[:]""", 3.8),
    _kernel("fragmentation.resolved.place_fragments_of_parents", """
        int64[:], int64[:], int64, float64[:,:], float64[:,:], float64[:,:], float64[:],
        int64[:], int64[:], int64[:], float64[:], float64[:,:], int64[:], int64[:], float64[:,:],
        int64[:], float64[:,:], float64[:,:], float64[:,:], float64[:,:], float64[:]""", 4.7),
    _kernel("fragmentation.placement._relax_arrangement", "float64[:,:], int64", 0.9),
    _kernel("fragmentation.unresolved.refine_rows", """
        int64[:], float64[:], int32[:], float64[:], float64[:], float64[:], float64[:,:],
        float64[:], int8[:]"""),
    _kernel("fragmentation.criterion.scale_unloading", """
        int64[:], int64[:], float64[:], float64[:], float64[:], float64[:,:], float64[:,:]"""),
    # filling a region (fragdem.insertion.fill_region), before a run: see start_early()
    _kernel("insertion._random_sequential_addition", """
        int64, float64[:], float64[:], float64[:,:], float64[:], float64[:], float64, int64[:],
        int64, int64, generator, float64[:,:], float64[:,:], float64[:,:], float64[:,:],
        float64[:,:],
        int64[:,:]""",
            6.7),
    # a stream feed's packets (fragdem.stream.StreamFeed), in the time loop
    _kernel("stream._stream_sequential_addition", """
        float64[:,:,:], float64[:], float64[:], float64, float64, bool, float64[:,:,:],
        float64[:],
        float64[:,:], float64[:], float64[:], float64, int64[:], int64, generator, float64[:,:],
        float64[:], float64[:,:], float64[:,:], float64[:,:], float64[:,:], int64[:,:]""", 3.0),
)}

_EVERY_RUN = ("pair_forces", "reset_pairs_open_at_build", "initial_integrate_and_displacement",
              "final_integrate", "_bin_particles", "_find_pairs_half", "_partner_lists",
              "_partner_split", "pair_keys", "transfer_rows_mapped", "_take_spring_rows",
              "max_overlap_ratio", "first_non_finite")
_MESH = ("bin_triangles", "count_candidates", "fill_candidates", "compact_candidates",
         "mesh_wall_forces")
_RESOLVED = ("grow_fragments", "fragment_sizes_of_parents", "place_fragments_of_parents",
             "_relax_arrangement")


def requests_for(simulation) -> list[tuple[str, str]]:
    """(kernel, argument types) of the kernels that ``simulation``'s runs call.

    The pair kernel's shared-partner list, plane candidates and release times are arrays
    (empty with nothing shared, without plane walls, with nobody held). The first step after
    the particle set changed (fragment replacement, a feed) integrates without the
    displacement test, and the loads on the plane walls are a second
    kernel where walls move, a mesh exists or loads are tracked. What is not foreseen here
    (e.g. particles that leave the domain, loads first asked for during a run, the test of a
    static mesh's candidate lists after a restart) is compiled at its first call."""
    from .mesh import mesh_walls, plane_loads_tracked
    names = list(_EVERY_RUN)
    planes = len(simulation.walls) > 0
    # (model hertz + tangential history alone: the kernels' own version, with None for the
    # model codes; see fragdem.contact.law.kernel_model)
    fill = {"model_codes": ("none" if simulation.contact_model.kernel_arguments[0] is None
                            else "int64[:]")}
    loads = planes and plane_loads_tracked(simulation)
    if planes:
        names.append("plane_wall_candidates")
        if loads:
            names.append("plane_wall_loads")
    meshes = mesh_walls(simulation)
    mesh_motion = meshes is not None and any(mesh.motion is not None for mesh in meshes.meshes)
    if meshes is not None and len(meshes):
        names.extend(_MESH)
        if mesh_motion:
            # (static meshes' lists are tested by the neighbour list's test: fragdem.mesh)
            names.extend(("candidate_drift", "mesh_motion_arrays"))
    from .feed import Feed
    from .stream import StreamFeed
    model = simulation.contact_model
    resolved = model.fragmentation and not model.unresolved_fragmentation
    if resolved or any(isinstance(operation, (Feed, StreamFeed))
                       for operation in simulation.operations):
        names.append("initial_integrate")   # the step after the particle set changed
    if any(isinstance(operation, StreamFeed) for operation in simulation.operations):
        names.append("_stream_sequential_addition")
    if model.fragmentation:
        names.extend(("damage_of_flagged_particles", "_take_impact_rows"))
        if model.unresolved_fragmentation:
            names.extend(("refine_rows", "scale_unloading"))
        else:
            names.extend(_RESOLVED)
    # (the loop's version with rigid clumps, like the clump kernels, is compiled at its first
    # call: neither is listed here yet)
    if quiet_steps_called(simulation) and not simulation.clumps.count:
        names.append("advance_quiet_steps")
        if planes and simulation.walls.any_moving():
            names.append("plane_motion_arrays")   # (called by the loop alone)
        meshed = meshes is not None and len(meshes) > 0
        # (the loop runs while no particle is held in a stream, with the kernels' version of
        # the run: ForceCompute.quiet_steps_possible)
        fill.update(quiet_fill(fill, loads, meshed, mesh_motion,
                               planes and simulation.walls.any_moving()))
    return [(name, KERNELS[name].arguments.format(**fill)) for name in names]


def quiet_fill(fill: dict, plane_loads: bool, meshes: bool, mesh_motion: bool = False,
               plane_motion: bool = False) -> dict:
    """The argument groups of advance_quiet_steps: the arguments of the kernels it calls
    (``pair_forces`` always, the others with plane loads, mesh walls and moving walls), or
    none (a motion's group lacks the time, which the loop adds)."""
    def group(name, called=True):
        return f"({KERNELS[name].arguments.format(**fill)})" if called else "none"

    def without_time(name, called):
        if not called:
            return "none"
        first, time, rest = KERNELS[name].arguments.split(", ", 2)
        assert time == "float64", name
        return f"({first}, {rest})"
    return {"pair_forces": group("pair_forces")[1:-1],
            "plane_wall_loads": group("plane_wall_loads", plane_loads),
            # (static meshes: the neighbour list's test is theirs, MeshWallSet.quiet_step_arguments)
            "candidate_drift": group("candidate_drift", meshes and mesh_motion),
            "mesh_wall_forces": group("mesh_wall_forces", meshes),
            "mesh_motion_arrays": without_time("mesh_motion_arrays", mesh_motion),
            "plane_motion_arrays": without_time("plane_motion_arrays", plane_motion),
            "clump_arguments": "none"}


#: the kernels advance_quiet_steps calls from compiled code: the argument group of each (its
#: index in the loop's arguments), None for one whose arguments are the loop's own
QUIET_STEP_CALLS = (("initial_integrate_and_displacement", None), ("pair_forces", 15),
                    ("plane_wall_loads", 16), ("candidate_drift", 17),
                    ("mesh_wall_forces", 19), ("mesh_motion_arrays", 23),
                    ("plane_motion_arrays", 24))
#: the callees whose group lacks their second argument, the time (the loop computes it)
_TIMED_CALLS = ("mesh_motion_arrays", "plane_motion_arrays")


def called_inside(name: str, arguments: str) -> list[tuple[str, str]]:
    """The kernel versions that the version ``arguments`` of kernel ``name`` calls from
    compiled code (a version loaded from numba's cache does not show them among the callees'
    own versions)."""
    if name != "advance_quiet_steps":
        return []
    groups = signature(arguments)
    calls = []
    for callee, index in QUIET_STEP_CALLS:
        if index is None:
            calls.append((callee, KERNELS[callee].arguments))
        elif groups[index] != types.none:
            text = argument_text(groups[index])[1:-1]
            if callee in _TIMED_CALLS:
                first, rest = text.split(", ", 1)
                text = f"{first}, float64, {rest}"
            calls.append((callee, text))
    return calls


def quiet_steps_called(simulation) -> bool:
    """Whether runs of ``simulation`` may call the compiled loop of quiet steps
    (Simulation._quiet_step_count and ForceCompute.quiet_step_arguments): no fragmentation,
    and every moving wall (plane or mesh) follows one of fragdem.motion's motions."""
    from .mesh import mesh_walls
    from .motion import motion_row
    if simulation.contact_model.fragmentation or not simulation.use_compiled_steps:
        return False
    if simulation.walls.any_moving() and simulation.walls.motion_arguments() is None:
        return False
    meshes = mesh_walls(simulation)
    return meshes is None or all(motion_row(mesh.motion) is not None for mesh in meshes.meshes)


_GENERATOR = types.NumPyRandomGeneratorType("NumPyRandomGeneratorType")
_SCALARS = {"int64": types.int64, "int32": types.int32, "int8": types.int8,
            "uint64": types.uint64, "float64": types.float64, "bool": types.boolean}


def argument_type(text: str) -> types.Type:
    """numba type of one argument: a scalar (``float64``), ``none``, ``generator`` (a NumPy
    random Generator), a C-contiguous array (``float64[:,:]``, ``readonly float64[:]``) or a
    tuple of these (``(int64, float64[:])``: the arguments of a kernel that another kernel
    calls)."""
    text = text.strip()
    if text == "none":
        return types.none
    if text.startswith("(") and text.endswith(")"):
        return types.Tuple(signature(text[1:-1]))
    if text == "generator":   # numpy.random.Generator
        return _GENERATOR
    readonly = text.startswith("readonly ")
    if readonly:
        text = text[len("readonly "):]
    if text.endswith("]"):
        name, dimensions = text[:-1].split("[")
        return types.Array(_SCALARS[name], dimensions.count(":"), "C", readonly=readonly)
    return _SCALARS[text]


def argument_text(numba_type: types.Type) -> str:
    """The inverse of :func:`argument_type` (what the test prints for a kernel to list)."""
    if numba_type == types.none:
        return "none"
    if numba_type == _GENERATOR:
        return "generator"
    if isinstance(numba_type, types.BaseTuple):
        return f"({', '.join(argument_text(element) for element in numba_type)})"
    if isinstance(numba_type, types.Array):
        prefix = "" if numba_type.mutable else "readonly "
        if numba_type.layout != "C":
            return f"{numba_type} (not C-contiguous: cannot be listed)"
        return f"{prefix}{numba_type.dtype}[{','.join(':' * numba_type.ndim)}]"
    return str(numba_type)


def signature(arguments: str) -> tuple:
    """numba argument types of a comma-separated list (commas inside [] belong to an array,
    inside () to a tuple)."""
    parts, depth, start = [], 0, 0
    for index, character in enumerate(arguments):
        if character in "[(":
            depth += 1
        elif character in "])":
            depth -= 1
        elif character == "," and depth == 0:
            parts.append(arguments[start:index])
            start = index + 1
    parts.append(arguments[start:])
    return tuple(argument_type(part) for part in parts)


def dispatcher(name: str):
    kernel = KERNELS[name]
    return getattr(importlib.import_module(kernel.module), kernel.function)


def load_cached(name: str, arguments: str) -> bool:
    """Whether this process has the kernel version now: already loaded, or loaded here from
    numba's on-disk cache (never compiled here)."""
    function = dispatcher(name)
    argument_types = signature(arguments)
    if argument_types in function.overloads:
        return True
    # Dispatcher.compile() without its last resort (compiling): what it does with a version
    # found in the disk cache (numba 0.68, numba/core/dispatcher.py)
    with global_compiler_lock:
        compiled = function._cache.load_overload(argument_types, function.targetctx)
        if compiled is None:
            return False
        function.targetctx.insert_user_function(compiled.entry_point, compiled.fndesc,
                                                [compiled.library])
        function.add_overload(compiled)
    return True


# the pair kernel alone compiles for about a third of the total (15 of 45 s), which bounds the
# gain of more workers; each takes about 230 MB while it compiles (peak RSS of a worker compiling
# the pair kernel)
DEFAULT_MAX_WORKERS = 3


def worker_count() -> int:
    """FRAGDEM_COMPILE_WORKERS, else the usable cores less one, at most DEFAULT_MAX_WORKERS."""
    text = os.environ.get(WORKERS_VARIABLE)
    if text is not None and text.strip():
        try:
            value = int(text)
        except ValueError:
            value = -1
        if value < 0:
            raise ValidationError(f"{WORKERS_VARIABLE} = {text!r} is out of range: it must be "
                                  "an integer >= 0 (0: no worker processes)")
        return value
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:   # (not on every platform)
        cores = os.cpu_count() or 1
    return min(max(cores - 1, 0), DEFAULT_MAX_WORKERS)


WORKER_START_SECONDS = 1.5   # a worker's Python start and `import fragdem`, before it compiles


def plan(requests: list[tuple[str, str]], workers: int,
         busy_seconds: float = 0.0) -> list[list[tuple[str, str]]]:
    """The requests split into this process's part and at most ``workers`` workers' parts,
    longest compilation first, each to the part that would finish first (a worker starts
    WORKER_START_SECONDS later, this process after ``busy_seconds`` of other work); the number
    of workers is the one that finishes soonest, fewest on a tie (none when the compilations
    are short). This process's part is the first, possibly empty."""
    ordered = sorted(requests, key=lambda request: -KERNELS[request[0]].compile_seconds)
    best = None
    for count in range(workers + 1):
        loads = [busy_seconds] + [WORKER_START_SECONDS] * count
        parts: list[list[tuple[str, str]]] = [[] for _ in range(count + 1)]
        for request in ordered:
            part = loads.index(min(loads))
            parts[part].append(request)
            loads[part] += KERNELS[request[0]].compile_seconds
        finish = max(load for index, load in enumerate(loads) if index == 0 or parts[index])
        if best is None or finish < best[0]:
            best = (finish, [parts[0]] + [part for part in parts[1:] if part])
    return best[1]


_done: set[tuple[str, str]] = set()
_early: tuple[list, list] | None = None   # (this process's part, workers) from start_early()
_lock = None   # the open lock file while this process compiles ahead
LOCK_WAIT_SECONDS = 300.0   # the longest wait for another process's compiling (a few minutes)


def _take_lock() -> bool:
    """One process at a time compiles ahead for one cache: runs started together on an empty
    cache (a parameter sweep) would otherwise each start workers for the same kernels. Waits
    while another process holds it (at most LOCK_WAIT_SECONDS, then goes on without it); True
    when it had to wait (the other process's kernels are then in the cache). Without fcntl
    (Windows) or a writable temporary folder: no lock. A process that holds it already keeps
    it (False): a second lock of the same file would wait for this very process."""
    global _lock
    if _lock is not None:
        return False
    try:
        import fcntl
        import hashlib
        key = hashlib.sha256(f"{Path(__file__).resolve()}|{numba.config.CACHE_DIR}|"
                             f"{numba.__version__}".encode()).hexdigest()[:16]
        handle = open(Path(tempfile.gettempdir()) / f"fragdem-compile-{key}.lock", "a")
    except (ImportError, OSError):
        return False
    waited_since = None
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except OSError:
            now = time.monotonic()
            waited_since = now if waited_since is None else waited_since
            if now - waited_since > LOCK_WAIT_SECONDS:
                # the holder is stuck (a stopped process, say): go on without the lock
                handle.close()
                return True
            time.sleep(0.1)
    _lock = handle
    return waited_since is not None


def _release_lock(handle=None) -> None:
    """Release the lock (``handle``: only if it is still that one)."""
    global _lock
    held = _lock
    if held is not None and (handle is None or held is handle):
        _lock = None
        held.close()   # (closing the file releases the lock)


def _missing_after_lock(requests: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """The requests not in the cache, once this process holds the lock."""
    missing = [request for request in requests if not load_cached(*request)]
    if missing and _take_lock():
        missing = [request for request in missing if not load_cached(*request)]
    if not missing:
        _release_lock()
    return missing


def _usable() -> bool:
    # (no jit; or a numba whose dispatchers this module does not know)
    return not numba.config.DISABLE_JIT and hasattr(dispatcher("pair_forces"), "_cache")


def start_early(simulation, busy_seconds: float) -> None:
    """Start the workers now, when this process has about ``busy_seconds`` of other
    compilation to do before the run (``fragdem run``: the case's particle insertion);
    :func:`ensure_compiled` at the run compiles this process's part and waits for them."""
    global _early
    if _early is None and _usable():
        _early = _launch(requests_for(simulation), busy_seconds)
        if _early is not None:
            # a simulation built and never run would hold the lock as long as this process
            # lives (other processes then wait LOCK_WAIT_SECONDS): it goes once the workers
            # are done
            _release_when_done(_early[1])


def _release_when_done(started: list) -> None:
    """Release the lock held now once the worker processes ``started`` have ended (in a
    background thread), unless it was released and taken again meanwhile."""
    handle = _lock

    def wait():
        for process, _, _ in started:
            process.wait()
        _release_lock(handle)

    threading.Thread(target=wait, name="fragdem-compile-lock", daemon=True).start()


def ensure_compiled(simulation) -> None:
    """Load, or compile in parallel, the kernel versions ``simulation`` will call."""
    global _early
    if _early is not None:
        (own, started), _early = _early, None
        _finish(own, started)
    if not _usable():
        return
    requests = [request for request in requests_for(simulation) if request not in _done]
    _done.update(requests)
    launched = _launch(requests, 0.0)
    if launched is not None:
        _finish(*launched)


def _launch(requests: list[tuple[str, str]], busy_seconds: float) -> tuple[list, list] | None:
    """(this process's part, started workers) for the requests missing from the cache, with
    the lock held; None (lock released) when there is nothing for workers to do: no workers,
    nothing missing, or too little to be worth a worker (it compiles at the first calls)."""
    workers = worker_count()
    if not requests or workers == 0:
        return None
    missing = _missing_after_lock(requests)
    if not missing:
        return None
    parts = plan(missing, workers, busy_seconds)
    if len(parts) == 1:
        _release_lock()
        return None
    return parts[0], _start_workers(parts[1:])


def _finish(own: list[tuple[str, str]], started: list) -> None:
    """Compile this process's part, wait for the workers, load what they compiled."""
    try:
        for name, arguments in own:
            if not load_cached(name, arguments):
                dispatcher(name).compile(signature(arguments))
        for process, output, _ in started:
            process.wait()
            if process.returncode != 0:
                output.seek(0)
                log.debug("compile worker failed (%s): %s", process.returncode,
                          output.read().decode(errors="replace")[-2000:])
    finally:
        for process, output, _ in started:
            if process.poll() is None:   # (interrupted here: the workers go too)
                process.kill()
                process.wait()
            output.close()
        _release_lock()
    for _, _, part in started:
        for request in part:
            if not load_cached(*request):
                log.debug("%s was not compiled by a worker: it compiles at its first call",
                          request[0])


def _start_workers(parts: list[list[tuple[str, str]]]) -> list:
    """[(process, output file, part)]; a worker that cannot be started (e.g. no Python
    executable in an embedded interpreter) is left out: its part compiles at the first calls."""
    started = []
    for part in parts:
        try:
            started.append(_start_worker(part) + (part,))
        except OSError as error:
            log.debug("no compile worker: %s", error)
    return started


def _start_worker(part: list[tuple[str, str]]):
    package = Path(__file__).resolve().parent
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(package.parent)] + ([environment["PYTHONPATH"]] if environment.get("PYTHONPATH")
                                 else []))
    if numba.config.CACHE_DIR:
        environment["NUMBA_CACHE_DIR"] = numba.config.CACHE_DIR
    output = tempfile.TemporaryFile()
    try:
        process = subprocess.Popen(
            [sys.executable, "-m", "fragdem._compile_worker", str(package), json.dumps(part)],
            env=environment, stdin=subprocess.DEVNULL, stdout=output, stderr=subprocess.STDOUT)
    except OSError:
        output.close()
        raise
    return process, output
