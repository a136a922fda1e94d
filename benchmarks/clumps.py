"""Speed of rigid clumps against free spheres: a bed of four-sphere clumps and a bed of four
times as many free spheres (the same sphere radius, the same box, the same steps).

  python benchmarks/clumps.py                        # 20,000 clumps against 80,000 spheres
  python benchmarks/clumps.py --clumps 2000          # 2,000 against 8,000 (about a minute)
  python benchmarks/clumps.py --threads 2 --settle 20000 --steps 2000 --json clumps.json

The case is the settled bed of benchmarks/settled_bed (spheres of radius 1 mm, 2500 kg/m^3,
Y = 1e7 Pa, nu = 0.3, e = 0.5, mu = 0.5, dt = 1e-5 s, skin 0.2 mm, model hertz + tangential
history, an open box of five planes). The clump is a regular tetrahedron of four spheres of
that radius whose centres lie 0.6 R from the clump's centre (neighbours 0.98 R apart: they
overlap), on a lattice of 3.3 R with random orientations; the spheres are on a lattice of
2.05 R over the same footprint (a sphere of 1.6 R bounds a clump). Both beds settle under
gravity for ``--settle`` steps from rest, then ``--steps`` steps are timed.

Printed for each: constituent sphere-steps per second and the time per sphere-step (a
clump's four spheres count four), and the ratio clumps / spheres of the time per
sphere-step (the target: within 1.5). Tests never assert on time; this script only reports.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

RADIUS = 1e-3
DENSITY = 2500.0
CLUMP_OFFSET = 0.6 * RADIUS      # the spheres' centres from the clump's centre
CLUMP_SPACING = 3.3 * RADIUS     # the clumps' lattice
SPHERE_SPACING = 2.05 * RADIUS   # the spheres' lattice


def tetrahedron_template():
    import fragdem
    corners = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3.0)
    return fragdem.ClumpTemplate(centres=CLUMP_OFFSET * corners, radii=[RADIUS] * 4)


def footprint(clumps: int) -> tuple[int, float]:
    """Clumps per lattice row (a square footprint about 0.92 of a cube's side) and the side."""
    side = max(2, math.ceil(0.92 * clumps ** (1.0 / 3.0)))
    return side, side * CLUMP_SPACING


def lattice(count: int, per_row: int, spacing: float, first: float) -> np.ndarray:
    index = np.arange(count)
    cells = np.column_stack([index % per_row, index // per_row % per_row,
                             index // per_row ** 2])
    return first + cells * spacing


def simulation(threads, side_length, height):
    import fragdem
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0.0, 0.0, -9.81), skin=2e-4,
                             threads=threads)
    sim.add_material("glass", density=DENSITY, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_box((0.0, 0.0, 0.0), (side_length, side_length, height), "glass", open_top=True)
    return sim


def build(kind: str, clumps: int, threads: int):
    from fragdem.clumps import random_orientations
    per_row, side_length = footprint(clumps)
    layers = math.ceil(clumps / per_row ** 2)
    height = (layers + 2) * CLUMP_SPACING
    sim = simulation(threads, side_length, height)
    if kind == "clumps":
        positions = lattice(clumps, per_row, CLUMP_SPACING, 0.5 * CLUMP_SPACING)
        sim.add_clumps(template=tetrahedron_template(), positions=positions,
                       orientations=random_orientations(clumps, seed=1), material="glass")
    else:
        spheres_per_row = int(side_length / SPHERE_SPACING)
        positions = lattice(4 * clumps, spheres_per_row, SPHERE_SPACING, 0.5 * SPHERE_SPACING)
        sim.add_particles(positions, RADIUS, "glass")
    return sim


def timed(kind: str, clumps: int, threads: int, settle: int, steps: int) -> dict:
    sim = build(kind, clumps, threads)
    started = time.perf_counter()
    sim.run(1, progress=False)
    first_step = time.perf_counter() - started
    sim.run(settle - 1, progress=False)
    builds = sim.neighbors.builds
    start = time.perf_counter()
    sim.run(steps, progress=False)
    elapsed = time.perf_counter() - start
    spheres = sim.particles.count
    return {"kind": kind, "spheres": spheres, "clumps": sim.clumps.count,
            "threads": sim.threads, "settle": settle, "steps": steps,
            "seconds": elapsed, "first_step_s": first_step,
            "sphere_steps_per_s": spheres * steps / elapsed,
            "ns_per_sphere_step": 1e9 * elapsed / (spheres * steps),
            "contacts": sim.contact_count(), "neighbor_builds": sim.neighbors.builds,
            "timed_neighbor_builds": sim.neighbors.builds - builds,
            "kinetic_energy": sum(sim.kinetic_energy()),
            "max_z": float(sim.particles.positions[:, 2].max())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clumps", type=int, default=20000,
                        help="clumps in the clump bed; the sphere bed has four times as many")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--settle", type=int, default=20000)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--json", help="write the results to this file as well")
    args = parser.parse_args(argv)
    if args.clumps < 1 or args.settle < 1 or args.steps < 1:
        parser.error(f"--clumps = {args.clumps}, --settle = {args.settle}, --steps = "
                     f"{args.steps}: each must be at least 1")
    results = [timed(kind, args.clumps, args.threads, args.settle, args.steps)
               for kind in ("spheres", "clumps")]
    spheres, clumps = results
    ratio = clumps["ns_per_sphere_step"] / spheres["ns_per_sphere_step"]
    for result in results:
        print(f"{result['kind']:8s} {result['spheres']:7d} spheres ({result['clumps']} clumps)"
              f"  {result['ns_per_sphere_step']:8.1f} ns per sphere-step"
              f"  {result['sphere_steps_per_s'] / 1e6:7.3f} M sphere-steps/s"
              f"  contacts {result['contacts']}, builds {result['neighbor_builds']} "
              f"({result['timed_neighbor_builds']} timed)")
    print(f"ratio clumps / spheres (time per sphere-step): {ratio:.3f}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"results": results, "ratio": ratio}, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
