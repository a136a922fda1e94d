"""Where the time of a step goes on the settled-bed case (see docs/performance.md).

  python benchmarks/profile_stages.py DATAFILE [--settle 10000] [--repeat 500] [--threads 1]

Settles the bed, then times each stage of the step separately by calling it ``repeat`` times.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from settle import build

from fragdem.contact import kernels
from fragdem.integrate import final_integrate, initial_integrate_and_displacement


def timed(label, function, repeat, results):
    function()
    started = time.perf_counter()
    for _ in range(repeat):
        function()
    results[label] = 1e3 * (time.perf_counter() - started) / repeat


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("data")
    parser.add_argument("--settle", type=int, default=10000)
    parser.add_argument("--repeat", type=int, default=500)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--model", default="hertz")
    args = parser.parse_args()
    sim = build(args.data, args.threads, args.model)
    sim.run(args.settle, progress=False)
    p = sim.particles
    nb = sim.neighbors
    results = {}
    moved = np.zeros(p.count)
    timed("integration + displacement test", lambda: initial_integrate_and_displacement(
        p.count, p.positions, p.velocities, p.angular_velocities, p.forces * 0, p.torques * 0,
        p.masses, p.radii, 0.0, nb.reference_positions, nb.reference_radii, False, moved),
        args.repeat, results)
    timed("neighbor_build (per build)", lambda: sim._rebuild_neighbors(), 20, results)
    pair_arguments = sim.pair_force_arguments(update_history=False)
    timed("pair_forces (pairs and planes)", lambda: kernels.pair_forces(*pair_arguments), args.repeat, results)
    timed("final_integrate", lambda: final_integrate(
        p.count, p.velocities, p.angular_velocities, p.forces * 0, p.torques * 0, p.masses,
        p.radii, 0.0), args.repeat, results)
    timed("whole step (sim.run(1))", lambda: sim.run(1, progress=False), args.repeat, results)
    print(f"N = {p.count}, candidate pairs = {nb.pair_count}, contacts = {sim.contact_count()}, "
          f"builds so far = {nb.builds}")
    for label, ms in results.items():
        print(f"{label:32s} {ms:8.3f} ms")


if __name__ == "__main__":
    main()
