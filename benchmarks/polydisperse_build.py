"""Neighbour-list build time for two sphere sizes far apart (as after breakage): one cell grid
against one grid per size class (the automatic choice of fragdem.neighbor.NeighborList), on
random packings of equal volumes of coarse (R = 1 mm) and fine spheres at a solid fraction of
0.3, skin 0.1 mm. Prints ms per build for each, their ratio, and the crowding of the one grid
(particles per cell as a particle sees it, sum n_c**2 / N) that the automatic choice reads.

  python benchmarks/polydisperse_build.py [--ratios 2.5 5 10] [--repeats 3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def packing(size_ratio: float, coarse: int, seed: int = 1):
    """Positions, radii and ids of ``coarse`` spheres of 1 mm and as many of 1 mm / ratio as
    make the same volume, uniformly random in a cube (overlaps allowed: only the build is
    timed), sorted by slabs as fragdem's spatial sort would leave them."""
    rng = np.random.default_rng(seed)
    fine = int(round(coarse * size_ratio ** 3))
    radii = np.concatenate([np.full(coarse, 1e-3), np.full(fine, 1e-3 / size_ratio)])
    side = ((4.0 / 3.0 * np.pi * radii ** 3).sum() / 0.3) ** (1.0 / 3.0)
    positions = rng.uniform(0.0, side, (radii.size, 3))
    order = np.lexsort((positions[:, 2], positions[:, 1], np.floor(positions[:, 0] / 2.2e-3)))
    return positions[order], radii[order], np.arange(1, radii.size + 1, dtype=np.int64)


def build_time(neighbors, positions, radii, ids, repeats: int) -> float:
    arguments = (positions, radii, ids, np.zeros(3), np.ones(3), np.zeros(3, bool))
    neighbors.build(*arguments)          # compile and size the buffers
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        neighbors.build(*arguments)
        best = min(best, time.perf_counter() - start)
    return best * 1e3


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ratios", type=float, nargs="+", default=[2.5, 5.0, 10.0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    import numba

    from fragdem import neighbor
    numba.set_num_threads(1)
    print(f"{'size ratio':>10} {'N':>8} {'crowding':>9} {'one grid ms':>12} "
          f"{'per class ms':>13} {'speed-up':>9} {'automatic':>10}")
    for ratio in args.ratios:
        coarse = max(200, int(8000 / ratio ** 3))
        positions, radii, ids = packing(ratio, coarse)
        one = neighbor.NeighborList(1e-4, multilevel=False)
        single = build_time(one, positions, radii, ids, args.repeats)
        grid = one._grids(positions, radii, np.zeros(3, bool), np.ones(3), np.zeros(3), 1)
        crowding = neighbor._crowding(neighbor._bin_particles(positions, *grid,
                                                              np.zeros(3, bool))[1], radii.size)
        levels = build_time(neighbor.NeighborList(1e-4, multilevel=True), positions, radii, ids,
                            args.repeats)
        automatic = "per class" if crowding > neighbor.CROWDED else "one grid"
        print(f"{ratio:>10.1f} {radii.size:>8d} {crowding:>9.1f} {single:>12.1f} "
              f"{levels:>13.1f} {single / levels:>9.2f} {automatic:>10}")


if __name__ == "__main__":
    main()
