"""Start-up time: from process start to the end of the first step of the 20k settled-bed case,
and to the end of a small breakage run (two spheres hit a plate and break, 50 steps after the
replacement: the kernels of model hertz/fragmentation/bruchmueller and of fragment replacement).

  python benchmarks/startup.py            # twice each: an empty numba cache, then the warm cache

Each measurement runs in a new process; the cold one gets an empty NUMBA_CACHE_DIR, so it
compiles every kernel the case uses (the first run after install), in parallel processes as
fragdem does on an empty cache (fragdem.compile_ahead); FRAGDEM_COMPILE_WORKERS=0 times the
compilation in one process, kernel after kernel at their first calls. The time is taken from
just before the process is started to the moment the child reaches the end of its first step
(or of the breakage run) and prints the clock; the interpreter's exit after that is reported
apart ("process"): with numba loaded, Python's last garbage collection at exit walks numba's
objects and takes about 0.4 s on its own, which is not start-up.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = """
import sys, time
sys.path.insert(0, {here!r})
from settle import build
sim = build({data!r}, 1, "hertz")
sim.run(1, progress=False)
print(time.time())
"""


BREAKAGE_CHILD = """
import fragdem
sim = fragdem.Simulation(timestep=2e-7, threads=1)
sim.add_material("rock", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                 breakage_e0_times_d=0.0, breakage_probability_param=1e9,
                 breakage_size_param=50.0)
sim.set_interaction("rock", "rock", restitution=0.5, friction=0.5)
sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                         fragmentation_interval=5)
sim.add_wall(fragdem.PlaneWall(point=(0, 0, 0), normal=(0, 0, 1), material="rock"))
sim.add_particles([[0, 0, 1.001e-3], [0.01, 0, 1.001e-3]], 1e-3, "rock",
                  velocities=[[0, 0, -3.0]])
for _ in range(2000):
    sim.run(1, progress=False)
    if sim.particles.count > 2:
        break
assert sim.particles.count > 2, "the spheres did not break"
sim.run(50, progress=False)
import time
print(time.time())
"""


def measure(data: Path, cache_dir: str | None, child: str = CHILD) -> tuple[float, float]:
    """(seconds from process start to the child's end of work, to the process's end); the
    child prints the wall clock (time.time, comparable between processes) at its end of work."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    started = time.time()
    result = subprocess.run([sys.executable, "-c",
                             child.format(here=str(HERE), data=str(data))],
                            check=True, env=env, capture_output=True, text=True)
    ended = time.time()
    return float(result.stdout.split()[-1]) - started, ended - started


def main():
    sys.path.insert(0, str(HERE))
    from run import data_file, reference_folder, work_folder
    data = data_file(work_folder(reference_folder(None if len(sys.argv) < 2 else sys.argv[1])),
                     "20k")
    for name, child in (("end of the first step after start-up", CHILD),
                        ("end of a small breakage run (resolved fragmentation)",
                         BREAKAGE_CHILD)):
        with tempfile.TemporaryDirectory() as cache:
            cold = measure(data, cache, child)
            warm = measure(data, cache, child)
        print(f"{name}: {cold[0]:.2f} s with an empty numba cache, {warm[0]:.2f} s with the "
              f"warm cache (process: {cold[1]:.2f} and {warm[1]:.2f} s with its exit)")


if __name__ == "__main__":
    main()
