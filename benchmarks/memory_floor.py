"""Peak resident memory that does not depend on the particle count: the Python + numba runtime
(`import fragdem`) and the kernels a settled-bed run loads (3 spheres in a box of 5 planes, the
kernels of the settle case). Compare with the peak RSS of benchmarks/run.py.

  python benchmarks/memory_floor.py
"""
from __future__ import annotations

import resource


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # kB on Linux


def main():
    import fragdem
    print(f"import fragdem: {peak_mb():.0f} MB peak RSS")
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0.0, 0.0, -9.81), threads=1)
    sim.add_material("glass", density=2500.0, youngs_modulus=5e6, poissons_ratio=0.45)
    sim.set_interaction("glass", "glass", restitution=0.3, friction=0.5)
    sim.add_box((0.0, 0.0, 0.0), (0.01, 0.01, 0.01), "glass", open_top=True)
    sim.add_particles([(0.002, 0.002, 0.002), (0.005, 0.005, 0.002), (0.008, 0.008, 0.002)],
                      1e-3, "glass")
    sim.run(200, progress=False)
    print(f"3 spheres, 5 planes, 200 steps (the kernels of the settle case loaded): "
          f"{peak_mb():.0f} MB peak RSS")


if __name__ == "__main__":
    main()
