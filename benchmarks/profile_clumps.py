"""Where the time of a step goes in a bed of clumps (see docs/performance.md, "Clumps against
spheres"): each kernel called alone, inside a compiled loop, on a state read from a checkpoint.

  python benchmarks/profile_clumps.py CHECKPOINT [--resort] [--calls 20] [--rounds 3]

CHECKPOINT: a settled bed, e.g. ``benchmarks/clumps.py``'s ``build("clumps", 20000, 1)`` run
20,000 steps and saved with ``save_checkpoint`` (a bed of free spheres works too: then only the
pair kernel is timed). ``--resort``: sort the particle rows spatially first (as at the next
sort of a run). Prints the fastest of ``--rounds`` runs of ``--calls`` calls, in ns per sphere,
and the time per sphere-step of 200 steps. One thread. Tests never assert on time.
"""
from __future__ import annotations

import argparse
import time

from numba import njit


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--resort", action="store_true")
    parser.add_argument("--calls", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    if args.calls < 1 or args.rounds < 1:
        parser.error(f"--calls = {args.calls}, --rounds = {args.rounds}: each must be at least 1")
    import fragdem
    from fragdem.clumps import step as clump_step
    from fragdem.clumps.integrate import final_integrate_clumps, initial_integrate_clumps
    from fragdem.contact.kernels import pair_forces

    sim = fragdem.Simulation.from_checkpoint(args.checkpoint)
    sim.threads = 1
    if args.resort:
        sim._sort_particles()
        sim.neighbors.invalidate()
    sim.run(20, progress=False)
    spheres = sim.particles.count

    @njit
    def pair_calls(calls, arguments):
        for _ in range(calls):
            pair_forces(*arguments)

    @njit
    def first_pass_calls(calls, arguments):
        for _ in range(calls):
            initial_integrate_clumps(True, *arguments)

    @njit
    def closing_kick_calls(calls, arguments):
        for _ in range(calls):
            final_integrate_clumps(*arguments)

    kernels = [("pair kernel", pair_calls,
                sim.force_compute.pair_force_arguments(sim, False))]
    clump_arguments = clump_step.quiet_step_arguments(sim)
    if clump_arguments is not None:
        kernels += [("clumps' first pass (pending kick)", first_pass_calls, clump_arguments),
                    ("clumps' closing kick", closing_kick_calls, clump_arguments)]
    for label, calls, arguments in kernels:
        calls(1, arguments)
        fastest = float("inf")
        for _ in range(args.rounds):
            started = time.perf_counter()
            calls(args.calls, arguments)
            fastest = min(fastest, (time.perf_counter() - started) / args.calls)
        print(f"{label:36s} {1e9 * fastest / spheres:8.1f} ns per sphere")
    started = time.perf_counter()
    sim.run(200, progress=False)
    print(f"{'step':36s} {1e9 * (time.perf_counter() - started) / (200 * spheres):8.1f} "
          "ns per sphere-step")


if __name__ == "__main__":
    main()
