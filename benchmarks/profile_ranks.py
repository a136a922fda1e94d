"""Where the time of a step goes on several MPI ranks (docs/performance.md, "Several MPI
ranks"): per rank, the work of a quiet step and the wait at the ghost update, and the
neighbour builds under cProfile.

  mpiexec -n 2 python benchmarks/profile_ranks.py CHECKPOINT [--steps 600] [--top 15]
          [--kernel-calls 40]

CHECKPOINT: a settled bed (``benchmarks/ranks.py`` makes them under benchmarks/work/ranks/).
The quiet steps (no build at or after them) are timed around the ghost update
(``perf_counter`` and ``os.times``, whose user and system seconds come in clock ticks: means
over many steps); the builds are profiled on rank 0 and printed by their own time. With
``--kernel-calls``, first the pair kernel alone (the history not updated) that many times on
every rank at once; run without mpiexec for the whole bed in one process. Tests never assert
on time.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time

import numpy as np


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--kernel-calls", type=int, default=0)
    args = parser.parse_args(argv)
    import fragdem
    from fragdem.parallel import ghosts

    sim = fragdem.Simulation.from_checkpoint(args.checkpoint, threads=1)
    sim.run(20, progress=False)
    rank = sim.comm.Get_rank()
    if args.kernel_calls:
        from fragdem.contact.kernels import pair_forces
        arguments = sim.force_compute.pair_force_arguments(sim, False)
        pair_forces(*arguments)
        sim.comm.Barrier()
        started = time.perf_counter()
        for _ in range(args.kernel_calls):
            pair_forces(*arguments)
        per_call = 1e3 * (time.perf_counter() - started) / args.kernel_calls
        pairs = sim.neighbors.pair_count
        lines = sim.comm.gather(f"rank {rank}: pair kernel {per_call:.3f} ms per call, "
                                f"{pairs} pairs, {sim.particles.count} rows", root=0)
        if rank == 0:
            print("\n".join(lines))
        if sim.comm.Get_size() == 1:
            return 0
    record = []   # (work wall, wait wall, rebuilt, work user, work sys, wait user, wait sys)
    update = ghosts.GhostUpdate.__call__
    last = [time.perf_counter(), os.times()]

    def timed_update(self, *arguments):
        started, cpu = time.perf_counter(), os.times()
        rebuild = update(self, *arguments)
        ended, cpu_end = time.perf_counter(), os.times()
        record.append((started - last[0], ended - started, rebuild,
                       cpu.user - last[1].user, cpu.system - last[1].system,
                       cpu_end.user - cpu.user, cpu_end.system - cpu.system))
        last[0], last[1] = ended, cpu_end
        return rebuild

    profile = cProfile.Profile()
    build = type(sim)._rebuild_neighbors

    def profiled_build(self):
        profile.enable()
        build(self)
        profile.disable()

    ghosts.GhostUpdate.__call__ = timed_update
    type(sim)._rebuild_neighbors = profiled_build
    started = time.perf_counter()
    sim.run(args.steps, progress=False)
    elapsed = time.perf_counter() - started
    builds = sim._decomposition.statistics["builds"]
    rows = np.array(record)[1:]
    quiet = (rows[:, 2] == 0) & (np.roll(rows[:, 2], 1) == 0)
    line = (f"rank {rank}: {1e3 * elapsed / args.steps:.3f} ms/step, {sim.particles.count} rows;"
            " quiet step: work wall %.3f user %.3f sys %.3f, wait at the ghost update wall "
            "%.3f user %.3f sys %.3f ms" % tuple(1e3 * rows[quiet][:, k].mean()
                                                  for k in (0, 3, 4, 1, 5, 6)))
    lines = sim.comm.gather(line, root=0)
    if rank == 0:
        print("\n".join(lines))
        text = io.StringIO()
        stats = pstats.Stats(profile, stream=text)
        profiled = _calls(stats)
        print(f"{profiled} builds profiled on rank 0 ({builds} since the run started): "
              f"{1e3 * stats.total_tt / max(1, profiled):.1f} ms each")
        stats.sort_stats("tottime").print_stats(args.top)
        print(text.getvalue())
    return 0


def _calls(stats) -> int:
    """How many builds the profile holds (calls of Simulation._rebuild_neighbors)."""
    return sum(value[1] for key, value in stats.stats.items()
               if key[2] == "_rebuild_neighbors")


if __name__ == "__main__":
    main()
