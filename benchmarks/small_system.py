"""Small systems: 500 spheres against LIGGGHTS with a plane floor and a mesh floor, and the
Python cost of a step.

  python benchmarks/small_system.py                  # both floors, LIGGGHTS if installed
  python benchmarks/small_system.py --repeat 3 --json small.json
  python benchmarks/small_system.py --overhead-only
  python benchmarks/small_system.py --kernels        # + the kernels of the mesh floor per call

The case is the settled bed of benchmarks/settled_bed at a 10 x 10 x 5 lattice (500 spheres of
2 mm, model hertz + tangential history, one thread): 10,000 settling steps, then 20,000 timed.
The floor is the plane z = 0 of the reference deck, or ("mesh") a 2-triangle STL mesh of the
same plane (LIGGGHTS: fix mesh/surface + fix wall/gran mesh); the four side walls stay planes.
LIGGGHTS (the Debian package, serial) runs the same data file in the same invocation, each
fragdem run right after its LIGGGHTS run; the ratio is LIGGGHTS' time per step over fragdem's
(particle-steps per second of fragdem over LIGGGHTS'), the median of ``--repeat`` pairs.

The Python cost of a step: three spheres resting apart on the floor (nothing to compute in the
kernels), the fastest of five runs of 4,000 steps with nothing due (no output, no operation,
no fragmentation), in configurations of plane walls, a mesh floor, a moving (rotating) mesh and
an idle feed; the time per step is what the step costs beyond the kernels' work. Tests never
assert on time; this script only reports.

``--kernels`` also times the kernels of the settled mesh-floor bed one call at a time, inside a
compiled loop (the fastest of 7 runs of 3,000 calls, in this process, after the settling):
``pair_forces`` (the pairs and the four side planes), ``mesh_wall_forces``, and
``mesh_wall_forces`` without candidate rows (its launch and set-up alone).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from settle import read_lammps_data  # noqa: E402

LATTICE = (10, 10, 5)
FLOORS = ("plane", "mesh")
OVERHEAD_CASES = ("planes", "mesh_floor", "moving_mesh", "idle_feed")


def write_floor_stl(path: Path, length_x: float, length_y: float):
    """The plane z = 0 over [0, Lx] x [0, Ly] as two triangles (normal +z), ASCII STL (the
    format LIGGGHTS reads)."""
    import trimesh
    vertices = [[0.0, 0.0, 0.0], [length_x, 0.0, 0.0], [length_x, length_y, 0.0],
                [0.0, length_y, 0.0]]
    mesh = trimesh.Trimesh(vertices=vertices, faces=[[0, 1, 2], [0, 2, 3]], process=False)
    Path(path).write_text(trimesh.exchange.stl.export_stl_ascii(mesh))


def liggghts_deck(floor: str) -> str:
    """The reference deck (benchmarks/settled_bed/in.liggghts) with the floor as a plane or a
    mesh; variables data, nsettle, nrun."""
    deck = (HERE / "settled_bed" / "in.liggghts").read_text()
    plane_floor = ("fix wz0 all wall/gran model hertz tangential history primitive type 1 "
                   "zplane 0.0")
    if plane_floor not in deck:
        raise SystemExit("benchmarks/settled_bed/in.liggghts has no plane floor line to replace")
    if floor == "mesh":
        deck = deck.replace(plane_floor,
                            "fix floor all mesh/surface file floor.stl type 1\n"
                            "fix wz0 all wall/gran model hertz tangential history mesh "
                            "n_meshes 1 meshes floor")
    return deck


def run_liggghts(folder: Path, data: Path, floor: str, settle: int, steps: int) -> float:
    """LIGGGHTS' ms per step of the timed run (its "Loop time" line)."""
    deck = folder / f"in.{floor}"
    deck.write_text(liggghts_deck(floor))
    log = folder / f"log.{floor}"
    # (the screen goes to /dev/null: LIGGGHTS 3.8 crashes in mesh/surface with -screen none)
    subprocess.run(["liggghts", "-in", deck.name, "-var", "data", str(data), "-var", "nsettle",
                    str(settle), "-var", "nrun", str(steps), "-log", log.name], cwd=folder,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps",
                       log.read_text())
    seconds, timed_steps = float(loops[-1][0]), int(loops[-1][1])
    return 1e3 * seconds / timed_steps


def build_bed(data: Path, floor: str, folder: Path):
    import fragdem
    positions, radii, density, lower, upper = read_lammps_data(data)
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0, 0, -9.81), skin=2e-4, threads=1)
    sim.add_material("glass", density=density, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    for wall in fragdem.box_walls(lower, upper, "glass", open_top=True):
        if floor == "plane" or wall.name != "z_lower":
            sim.add_wall(wall)
    if floor == "mesh":
        write_floor_stl(folder / "floor.stl", upper[0] - lower[0], upper[1] - lower[1])
        sim.add_mesh_wall(fragdem.MeshWall.from_file(folder / "floor.stl", "glass"))
    sim.add_particles(positions, radii, "glass")
    return sim


def run_fragdem(data: Path, floor: str, folder: Path, settle: int, steps: int) -> float:
    """fragdem's ms per step of the timed run, in a fresh process (as LIGGGHTS runs)."""
    code = (f"import sys, time, json; sys.path.insert(0, {str(HERE)!r}); "
            f"from pathlib import Path; from small_system import build_bed; "
            f"sim = build_bed(Path({str(data)!r}), {floor!r}, Path({str(folder)!r})); "
            f"sim.run({settle}, progress=False); start = time.perf_counter(); "
            f"sim.run({steps}, progress=False); "
            f"print(json.dumps(1e3 * (time.perf_counter() - start) / {steps}))")
    output = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                            text=True, cwd=folder).stdout
    return json.loads(output.strip().splitlines()[-1])


def overhead_simulation(case: str, folder: Path):
    """Three spheres resting apart on a floor in each configuration of the Python cost."""
    import fragdem
    from fragdem.insertion import BoxRegion, Monodisperse
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0, 0, -9.81), threads=1)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    radius = 1e-3
    if case in ("planes", "idle_feed"):
        sim.add_box((0, 0, 0), (0.02, 0.02, 0.02), "glass", open_top=True)
    else:
        write_floor_stl(folder / "floor.stl", 0.02, 0.02)
        mesh = fragdem.MeshWall.from_file(folder / "floor.stl", "glass")
        if case == "moving_mesh":
            # a turntable, slow enough that the spheres stay on it
            mesh.motion = fragdem.Rotation(point=(0.01, 0.01, 0.0), axis=(0, 0, 1),
                                           angular_velocity=0.1)
        sim.add_mesh_wall(mesh)
    positions = [[0.005, 0.005, radius], [0.01, 0.01, radius], [0.015, 0.015, radius]]
    sim.add_particles(positions=positions, radii=radius, material="glass")
    if case == "idle_feed":
        # a feed whose start lies after the timed steps: it is asked every 100 steps
        sim.add_operation(fragdem.Feed(BoxRegion((0.002, 0.002, 0.015), (0.018, 0.018, 0.019)),
                                       Monodisperse(2 * radius), "glass", particle_rate=100.0,
                                       start_time=1e3))
    return sim


def python_cost(case: str, folder: Path, steps: int) -> float:
    """us per step of three spheres: the fastest of five runs of steps / 5 steps, after 2,000
    that load the kernels (the fastest, as the host's other work only adds time)."""
    sim = overhead_simulation(case, folder)
    sim.run(2000, progress=False)
    chunk = max(steps // 5, 1)
    fastest = math.inf
    for _ in range(5):
        start = time.perf_counter()
        sim.run(chunk, progress=False)
        fastest = min(fastest, (time.perf_counter() - start) / chunk)
    return 1e6 * fastest


def kernel_times(data: Path, folder: Path, settle: int) -> dict:
    """us per call of the mesh-floor bed's kernels, each in a compiled loop (``--kernels``)."""
    from numba import njit

    from fragdem.contact.kernels import pair_forces
    from fragdem.contact.mesh_kernels import mesh_wall_forces
    sim = build_bed(data, "mesh", folder)
    sim.run(settle, progress=False)
    pair_arguments = sim.force_compute.pair_force_arguments(sim, True)
    mesh_arguments = sim.force_compute.quiet_step_arguments(sim)[3]
    launch_only = list(mesh_arguments)
    launch_only[9] = mesh_arguments[9][:0].copy()   # candidate_rows: none

    @njit
    def call_pairs(calls, arguments):
        for _ in range(calls):
            pair_forces(*arguments)

    @njit
    def call_mesh(calls, arguments):
        for _ in range(calls):
            mesh_wall_forces(*arguments)

    def fastest(loop, arguments):
        loop(1, arguments)
        best = math.inf
        for _ in range(7):
            start = time.perf_counter()
            loop(3000, arguments)
            best = min(best, (time.perf_counter() - start) / 3000)
        return 1e6 * best

    return {"pair_forces": fastest(call_pairs, pair_arguments),
            "mesh_wall_forces": fastest(call_mesh, mesh_arguments),
            "mesh_wall_forces without candidate rows": fastest(call_mesh, tuple(launch_only)),
            "candidate rows": int(mesh_arguments[9].shape[0])}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settle", type=int, default=10000)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--floors", nargs="+", default=list(FLOORS), choices=FLOORS)
    parser.add_argument("--overhead-only", action="store_true",
                        help="only the Python cost of a step (no beds, no LIGGGHTS)")
    parser.add_argument("--kernels", action="store_true",
                        help="also time the kernels of the settled mesh-floor bed per call")
    parser.add_argument("--json", help="also write the result to this JSON file")
    args = parser.parse_args(argv)
    for name in ("settle", "steps", "repeat"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} = {getattr(args, name)} must be at least 1")
    result = {"lattice": LATTICE, "settle": args.settle, "steps": args.steps, "threads": 1}
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        result["python_us_per_step"] = {case: python_cost(case, folder, args.steps)
                                        for case in OVERHEAD_CASES}
        print("Python cost of a step (3 spheres, nothing due), us/step:")
        for case, value in result["python_us_per_step"].items():
            print(f"  {case:12s} {value:7.1f}")
        if not args.overhead_only:
            data = folder / "bed.data"
            subprocess.run([sys.executable, str(HERE / "settled_bed" / "gen_packing.py"),
                            *map(str, LATTICE), str(data)], check=True,
                           stdout=subprocess.DEVNULL)
            _, _, _, lower, upper = read_lammps_data(data)
            write_floor_stl(folder / "floor.stl", upper[0] - lower[0], upper[1] - lower[1])
            liggghts = shutil.which("liggghts") is not None
            if not liggghts:
                print("liggghts not found (apt-get install -y liggghts): fragdem only")
            result["floors"] = {}
            for floor in args.floors:
                pairs = []
                for _ in range(args.repeat):
                    reference = (run_liggghts(folder, data, floor, args.settle, args.steps)
                                 if liggghts else math.nan)
                    pairs.append((run_fragdem(data, floor, folder, args.settle, args.steps),
                                  reference))
                ratios = [reference / own for own, reference in pairs]
                row = {"fragdem_ms_per_step": float(np.median([own for own, _ in pairs])),
                       "liggghts_ms_per_step": float(np.median([ref for _, ref in pairs])),
                       "pairs": pairs, "ratio": float(np.median(ratios)),
                       "ratio_range": (min(ratios), max(ratios))}
                result["floors"][floor] = row
                print(f"500 spheres, {floor} floor: fragdem "
                      f"{1e3 * row['fragdem_ms_per_step']:.1f} us/step, LIGGGHTS "
                      f"{1e3 * row['liggghts_ms_per_step']:.1f} us/step: "
                      f"{row['ratio']:.2f}x LIGGGHTS' speed (median of {args.repeat}; range "
                      f"{row['ratio_range'][0]:.2f} to {row['ratio_range'][1]:.2f})")
            if args.kernels:
                result["kernels_us_per_call"] = kernel_times(data, folder, args.settle)
                print("Mesh-floor bed after the settling, us per call (fastest of 7 x 3,000):")
                for kernel, value in result["kernels_us_per_call"].items():
                    print(f"  {kernel:40s} {value:8.2f}" if isinstance(value, float)
                          else f"  {kernel:40s} {value:8d}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
