"""One rank, two MPI ranks and two threads in turns on the same settled bed, and the weak
scaling at a given number of spheres per rank (docs/performance.md, "Several MPI ranks").

  python benchmarks/ranks.py [--size 100k] [--rounds 3] [--steps 1000]

The settled beds are made once (``settle.py``'s case run 10,000 steps, saved with
``save_checkpoint`` under benchmarks/work/ranks/) and each timing starts from one in a fresh
process: 1 rank and 1 thread, ``mpiexec -n 2`` with 1 thread per rank, 1 rank and 2 threads,
and (weak scaling) 1 rank on the bed of half the size (the same depth, half the width), one
after the other in each round, so that the host's drift touches all of them alike. Prints
the ms per step of each, their medians, and the ratios. Tests never assert on time.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run  # noqa: E402 (the data files and the MPI launcher of run.py)
import settle  # noqa: E402

#: the bed of half the particles beside each size (weak scaling: the same spheres per rank)
HALF = {"20k": "10k", "100k": "50k"}


def settled_checkpoint(size: str) -> Path:
    """The bed of ``size`` settled for 10,000 steps, made once."""
    path = HERE / "work" / "ranks" / f"settled_{size}.h5"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        data = run.data_file(run.work_folder(run.reference_folder(None)), size)
        subprocess.run([sys.executable, __file__, "--make", str(data), str(path)], check=True)
    return path


def time_steps(checkpoint: Path, steps: int, threads: int, ranks: int) -> float:
    """ms per step of ``steps`` steps from the checkpoint, in a fresh process (or ``ranks``
    of them), after 20 steps that compile nothing new."""
    launcher = run.mpi_launcher(ranks) if ranks > 1 else []
    output = subprocess.run(launcher + [sys.executable, __file__, "--time", str(checkpoint),
                                        "--steps", str(steps), "--threads", str(threads)],
                            check=True, capture_output=True, text=True).stdout
    return json.loads(output.strip().splitlines()[-1])["ms_per_step"]


def child(args) -> int:
    import fragdem
    if args.make:
        sim = settle.build(args.make[0], 1, "hertz")
        sim.run(10000, progress=False)
        sim.save_checkpoint(args.make[1])
        return 0
    sim = fragdem.Simulation.from_checkpoint(args.time, threads=args.threads)
    sim.run(20, progress=False)
    sim.comm.Barrier()
    started = time.perf_counter()
    sim.run(args.steps, progress=False)
    elapsed = time.perf_counter() - started
    if sim.comm.Get_rank() == 0:
        print(json.dumps({"ms_per_step": 1e3 * elapsed / args.steps}))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="100k", choices=sorted(HALF))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--make", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--time", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.make or args.time:
        return child(args)
    if args.rounds < 1 or args.steps < 1:
        parser.error(f"--rounds = {args.rounds}, --steps = {args.steps}: each must be >= 1")
    whole, half = settled_checkpoint(args.size), settled_checkpoint(HALF[args.size])
    layouts = {"1 rank": (whole, 1, 1), "2 ranks": (whole, 1, 2), "2 threads": (whole, 2, 1),
               f"1 rank, {HALF[args.size]}": (half, 1, 1)}
    times = {name: [] for name in layouts}
    print("round " + " ".join(f"{name:>14s}" for name in layouts) + "   [ms/step]")
    for round_ in range(args.rounds):
        for name, (checkpoint, threads, ranks) in layouts.items():
            times[name].append(time_steps(checkpoint, args.steps, threads, ranks))
        print(f"{round_ + 1:5d} " + " ".join(f"{times[name][-1]:14.3f}" for name in layouts),
              flush=True)
    median = {name: statistics.median(values) for name, values in times.items()}
    print("median " + " ".join(f"{median[name]:13.3f}" for name in layouts))
    pairs = zip(times["1 rank"], times["2 ranks"], times["2 threads"],
                times[f"1 rank, {HALF[args.size]}"])
    ranks_speedup, threads_speedup, weak = zip(*[(one / two, one / threaded, small / two)
                                                 for one, two, threaded, small in pairs])
    print(f"2 ranks / 1 rank: {statistics.median(ranks_speedup):.2f}x "
          f"({min(ranks_speedup):.2f}-{max(ranks_speedup):.2f}); 2 threads / 1 thread: "
          f"{statistics.median(threads_speedup):.2f}x ({min(threads_speedup):.2f}-"
          f"{max(threads_speedup):.2f}); weak-scaling efficiency ({HALF[args.size]} per rank): "
          f"{statistics.median(weak):.2f} ({min(weak):.2f}-{max(weak):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
