"""A model of the time per step of a run on P MPI ranks, from costs measured on one and two
ranks, and the parallel efficiency it gives for N particles (docs/performance.md, "Several MPI
ranks"). It computes; it measures nothing.

  python benchmarks/mpi_model.py                      # 10^7 particles on 64 and 1,024 ranks
  python benchmarks/mpi_model.py --particles 1e6 --ranks 2 8 64 --bandwidth 5e9

Each rank owns n = N / P particles in a cube of side L = (n / density)^(1/3) diameters
(recursive bisection of a bed that fills space), and holds as ghosts those in a shell of the
pair reach c around it: g = density ((L + 2c)^3 - L^3). Per step, a rank

* computes its particles and, at ``ghost_weight`` of the cost, its ghosts (the pair kernel
  evaluates the pairs with a ghost too): t_p (n + w g);
* packs, sends and unpacks its ghosts' state: g (pack + unpack) + g bytes / bandwidth, one
  message to each of its 26 neighbouring boxes and one Allreduce (latency each);
* pays a fixed cost (the Python between the kernels, the kernel launches);
* at a neighbour build (every ``build_every`` steps) pays ``build_per_row`` per row on top of
  the serial build;
* at every build sends the particle counts of its occupied cells to the ranks that sum them
  (the crowding test of the neighbour grid; an alltoall, one message to every rank);
* at each spatial sort (every ``sort_every`` steps) places its particles in the serial order
  by a sample sort of their keys, and the re-balance that comes with it gathers at most
  ``cut_sample`` positions and bisects them.

The efficiency is t_p n / (time of a step), the share of a step spent on the rank's own
particles' physics. The re-cut's sample is the one part that does not shrink with n.
"""
from __future__ import annotations

import argparse
import math


def step_costs(particles: float, ranks: int, args) -> dict:
    """The parts of a step of one rank [s]."""
    owned = particles / ranks
    side = (owned / args.density) ** (1.0 / 3.0)
    ghosts = args.density * ((side + 2.0 * args.reach) ** 3 - side ** 3) if ranks > 1 else 0.0
    neighbours = min(26, ranks - 1)
    parts = {
        "own particles": args.particle_step * owned,
        "ghosts in the kernels": args.particle_step * args.ghost_weight * ghosts,
        "ghost update": (ghosts * args.pack_per_ghost + ghosts * args.ghost_bytes / args.bandwidth
                         + (neighbours + math.log2(max(ranks, 1))) * args.latency
                         if ranks > 1 else 0.0),
        "fixed per step": args.fixed if ranks > 1 else 0.0,
        "builds on ranks": (args.build_per_row * (owned + ghosts) / args.build_every
                            if ranks > 1 else 0.0),
    }
    if ranks > 1:
        # the sample sort of the keys (fragdem.parallel.ordering): P samples from every rank
        # gathered on every rank, a rank's keys (8 bytes) sent to their buckets and their
        # numbers back, two sorts of a rank's keys; the re-cut gathers the positions (24
        # bytes), all of them or a sample of CUT_SAMPLE, and sorts them once per level of the
        # bisection
        levels = math.ceil(math.log2(ranks))
        sample = min(particles, args.cut_sample)
        parts["sort keys"] = ((ranks * ranks * 8.0 + owned * 16.0) / args.bandwidth
                              + 2.0 * args.sort_per_key * owned) / args.sort_every
        parts["re-cut, O(sample)"] = (sample * 24.0 / args.bandwidth
                                      + levels * args.sort_per_key * sample) / args.sort_every
        # the crowding test: the counts of a rank's occupied cells (cell, count: 16 bytes,
        # cells of about one reach) sent to the ranks that sum them, at every build
        parts["crowding sum"] = (owned / args.density * 16.0 / args.bandwidth
                                 + (ranks - 1) * args.latency) / args.build_every
    parts["ghosts"] = ghosts
    return parts


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=float, default=1e7)
    parser.add_argument("--ranks", type=int, nargs="+", default=[2, 64, 1024])
    # measured on the 2-vCPU EPYC host (docs/performance.md, "Several MPI ranks")
    parser.add_argument("--particle-step", type=float, default=140e-9,
                        help="s per particle-step of one rank (settled 50k bed: 132-148 ns)")
    parser.add_argument("--ghost-weight", type=float, default=0.7,
                        help="a ghost's cost in the kernels over an owned particle's "
                        "(2 ranks: ghosts 1.8 %% of the rows, pairs +1.3 %%)")
    parser.add_argument("--pack-per-ghost", type=float, default=45e-9,
                        help="s to pack and unpack one ghost's 11 numbers (40 us per 920)")
    parser.add_argument("--ghost-bytes", type=float, default=88.0)
    parser.add_argument("--fixed", type=float, default=0.13e-3,
                        help="s per step of Python and launches on a rank (2,000 spheres on "
                        "2 ranks: 0.17-0.19 ms/step against 0.11 serial)")
    parser.add_argument("--build-per-row", type=float, default=0.9e-6,
                        help="s per row that a build on ranks costs beyond the serial build "
                        "(68 ms for 51k rows against 45 ms for 100k serial)")
    parser.add_argument("--build-every", type=float, default=77.0,
                        help="steps between builds (settled bed: 13 in 1,000)")
    parser.add_argument("--sort-every", type=float, default=1000.0)
    parser.add_argument("--cut-sample", type=float, default=2 ** 20,
                        help="positions a re-cut gathers at most (DecomposedRun.CUT_SAMPLE)")
    parser.add_argument("--sort-per-key", type=float, default=30e-9,
                        help="s per key of NumPy's sort at 10^7 keys (175k keys: 3.8 ms)")
    # assumed for a cluster
    parser.add_argument("--bandwidth", type=float, default=1e9,
                        help="bytes/s a rank sends or receives (a node's link shared by its "
                        "ranks; 1 GB/s: 200 Gb/s InfiniBand over 32 ranks, less the copies)")
    parser.add_argument("--latency", type=float, default=2e-6, help="s per message")
    parser.add_argument("--density", type=float, default=1.0,
                        help="particles per diameter cubed (the settled lattice bed: 1.0)")
    parser.add_argument("--reach", type=float, default=1.1,
                        help="pair reach 2 R + skin in diameters (the settled bed: 1.1)")
    args = parser.parse_args(argv)
    for ranks in args.ranks:
        parts = step_costs(args.particles, ranks, args)
        ghosts = parts.pop("ghosts")
        total = sum(parts.values())
        own = parts["own particles"]
        recut = parts.get("re-cut, O(sample)", 0.0)
        owned = args.particles / ranks
        print(f"N = {args.particles:.3g} on {ranks} ranks: {owned:,.0f} particles and "
              f"{ghosts:,.0f} ghosts per rank ({ghosts / owned:.1%})")
        for name, value in parts.items():
            print(f"  {name:24s} {1e3 * value:9.3f} ms/step  {value / own:7.1%} of the own")
        print(f"  efficiency {own / total:.1%}; without the re-cut {own / (total - recut):.1%}")


if __name__ == "__main__":
    main()
