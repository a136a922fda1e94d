"""Start-up time: from process start to the end of the first step of the 20k settled-bed case,
and to the end of a small breakage run (two spheres hit a plate and break, 50 steps after the
replacement: the kernels of model hertz/fragmentation/bruchmueller and of fragment replacement).

  python benchmarks/startup.py            # twice each: an empty numba cache, then the warm cache

Each measurement runs in a new process; the cold one gets an empty NUMBA_CACHE_DIR, so it
compiles every kernel the case uses (the first run after install).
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
started = time.perf_counter()
sys.path.insert(0, {here!r})
from settle import build
sim = build({data!r}, 1, "hertz")
sim.run(1, progress=False)
print(time.perf_counter() - started)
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
"""


def measure(data: Path, cache_dir: str | None, child: str = CHILD) -> float:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", child.format(here=str(HERE), data=str(data))],
                   check=True, env=env, capture_output=True, text=True)
    return time.perf_counter() - started


def main():
    sys.path.insert(0, str(HERE))
    from run import data_file, reference_folder, work_folder
    data = data_file(work_folder(reference_folder(None if len(sys.argv) < 2 else sys.argv[1])),
                     "20k")
    with tempfile.TemporaryDirectory() as cache:
        cold = measure(data, cache)
        warm = measure(data, cache)
    print(f"first step after start-up: {cold:.2f} s with an empty numba cache, "
          f"{warm:.2f} s with the warm cache")
    with tempfile.TemporaryDirectory() as cache:
        cold = measure(data, cache, BREAKAGE_CHILD)
        warm = measure(data, cache, BREAKAGE_CHILD)
    print(f"small breakage run (resolved fragmentation): {cold:.2f} s with an empty numba "
          f"cache, {warm:.2f} s with the warm cache")


if __name__ == "__main__":
    main()
