"""Where fragdem's bytes per particle go: the NumPy arrays a settled-bed run keeps alive, by
owner (particle fields, neighbour list, pair history, force-compute scratch, ...), with their
capacity (the whole buffer, not only the live rows), in bytes per particle.

  python benchmarks/memory_tally.py DATAFILE [--settle 10000] [--model hertz] [--top 30]
         [--save SETTLED.h5 | --load SETTLED.h5]

DATAFILE: a data file of benchmarks/settled_bed/ (gen_packing.py), as benchmarks/settle.py
reads it; the bed settles ``--settle`` steps first (from ``--load``: a checkpoint that
``--save`` wrote, and DATAFILE is not read). Each buffer is counted once (a view counts
as its base array), under the first path it is found at from the Simulation. Prints a table,
largest first, and the total in bytes per particle; the transient arrays of a step (those
freed when it ends) are not here: compare the total with the peak RSS above the floor
(benchmarks/memory_floor.py, benchmarks/run.py).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def live_arrays(root, name="sim", depth=6):
    """(path, base array) of every NumPy array reachable from ``root`` through attributes,
    dict values, lists and tuples, each base once."""
    seen_objects = set()
    seen_buffers = {}

    def base_of(array):
        while isinstance(array.base, np.ndarray):
            array = array.base
        return array

    def visit(value, path, level):
        if isinstance(value, np.ndarray):
            base = base_of(value)
            seen_buffers.setdefault(id(base), (path, base))
            return
        if level == 0 or id(value) in seen_objects:
            return
        if isinstance(value, (str, bytes, int, float, bool, type(None))):
            return
        seen_objects.add(id(value))
        if isinstance(value, dict):
            items = value.items()
        elif isinstance(value, (list, tuple)):
            items = enumerate(value)
        elif hasattr(value, "__dict__") and type(value).__module__.startswith("fragdem"):
            items = vars(value).items()
        else:
            return
        for key, item in items:
            visit(item, f"{path}.{key}" if not isinstance(key, int) else f"{path}[{key}]",
                  level - 1)

    visit(root, name, depth)
    return list(seen_buffers.values())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("--settle", type=int, default=10000)
    parser.add_argument("--model", default="hertz")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--top", type=int, default=30)
    parser.add_argument("--save", help="write the settled bed's checkpoint here")
    parser.add_argument("--load", help="start from this checkpoint (of --save) instead")
    args = parser.parse_args(argv)
    if args.load:
        import fragdem
        sim = fragdem.Simulation.from_checkpoint(args.load, threads=args.threads)
    else:
        from settle import build
        sim = build(args.data, args.threads, args.model)
    sim.run(args.settle, progress=False)
    if args.save:
        sim.save_checkpoint(args.save)
    count = sim.particles.count
    arrays = sorted(live_arrays(sim), key=lambda item: -item[1].nbytes)
    total = sum(base.nbytes for _, base in arrays)
    pairs = sim.neighbors.pair_count
    print(f"{count} particles, {pairs} pairs in the neighbour list ({pairs / count:.2f} per "
          f"particle), {sim.neighbors.builds} builds, step {sim.step}")
    print(f"{'array (first path)':58s} {'dtype':>8s} {'shape':>18s} {'B/particle':>10s}")
    for path, base in arrays[:args.top]:
        print(f"{path:58s} {str(base.dtype):>8s} {str(base.shape):>18s} "
              f"{base.nbytes / count:10.1f}")
    rest = sum(base.nbytes for _, base in arrays[args.top:])
    print(f"{'(the other ' + str(max(len(arrays) - args.top, 0)) + ' arrays)':58s} "
          f"{'':8s} {'':18s} {rest / count:10.1f}")
    groups = {}
    for path, base in arrays:
        key = ".".join(path.split(".")[:2])
        groups[key] = groups.get(key, 0) + base.nbytes
    print("by owner:")
    for key, size in sorted(groups.items(), key=lambda item: -item[1]):
        print(f"  {key:40s} {size / count:10.1f} B/particle")
    print(f"total: {total / count:.1f} B/particle ({total / 2**20:.1f} MiB)")


if __name__ == "__main__":
    main()
