"""The settled-bed speed case of benchmarks/settled_bed/ run with fragdem.

  python benchmarks/settle.py DATAFILE [--threads N] [--settle 10000] [--steps 5000]
         [--model hertz|bruchmueller|breaking|rolling_cohesion]

Prints one JSON line: N, threads, ms/step and particle-steps/s of the timed phase, peak RSS.
Under an MPI launcher (``mpiexec -n P python benchmarks/settle.py ...``, as ``run.py --ranks``
starts it) the numbers are of the whole run: particles summed over the ranks, the largest
peak RSS of a rank ("ranks" says how many), printed by rank 0.
``bruchmueller`` uses model hertz/fragmentation/bruchmueller with a breakable material whose
threshold is never reached; ``breaking`` makes particles break (breakage-heavy case); ``rolling_cohesion`` adds rolling
friction epsd2 (mu_r = 0.05) and cohesion sjkr (1e4 J/m^3, a fifth of the weight of a sphere
at its resting overlap on the floor) to model hertz.
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time

import numpy as np


MODELS = ("hertz", "bruchmueller", "breaking", "rolling_cohesion")


def read_lammps_data(path):
    """Atoms of a LAMMPS/LIGGGHTS granular data file (id type diameter density x y z)."""
    with open(path) as handle:
        lines = handle.read().splitlines()
    bounds = {}
    for line in lines[:20]:
        parts = line.split()
        if len(parts) == 4 and parts[2].endswith("lo"):
            bounds[parts[2][0]] = (float(parts[0]), float(parts[1]))
    start = next(k for k, line in enumerate(lines) if line.strip() == "Atoms") + 2
    table = np.array([line.split() for line in lines[start:] if line.strip()], dtype=float)
    order = np.argsort(table[:, 0])
    table = table[order]
    lower = np.array([bounds[a][0] for a in "xyz"])
    upper = np.array([bounds[a][1] for a in "xyz"])
    return table[:, 4:7].copy(), table[:, 2] / 2.0, table[0, 3], lower, upper


def build(path, threads, model):
    import fragdem
    positions, radii, density, lower, upper = read_lammps_data(path)
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0, 0, -9.81), skin=2e-4, threads=threads)
    breakage = {}
    if model == "bruchmueller":
        # threshold E0 = breakage_e0_times_d / d far above any impact energy in a settling bed
        breakage = dict(breakage_e0_times_d=1.0, breakage_probability_param=1.0,
                        breakage_size_param=20.0)
    elif model == "breaking":
        breakage = dict(breakage_e0_times_d=1e-12, breakage_probability_param=1e9,
                        breakage_size_param=40.0)
    sim.add_material("glass", density=density, youngs_modulus=1e7, poissons_ratio=0.3,
                     **breakage)
    extra = {}
    if model == "rolling_cohesion":
        extra = dict(rolling_friction=0.05, cohesion_energy_density=1e4)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5, **extra)
    # five plane walls: x = 0, Lx; y = 0, Ly; z = 0 (open top)
    sim.add_box(lower, upper, "glass", open_top=True)
    if model == "bruchmueller":
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller")
    elif model == "rolling_cohesion":
        sim.contact_model = fragdem.ContactModel(normal="hertz", rolling_friction="epsd2",
                                                 cohesion="sjkr")
    elif model == "breaking":
        # every original sphere breaks on its first impact (into at most 8 fragments); fragments
        # below 1.5 mm do not break again, which keeps them within the time step's reach
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                                 max_fragments=8, min_breakage_diameter=1.5e-3)
    sim.add_particles(positions, radii, "glass")
    return sim


def particle_count(sim) -> int:
    """The particles of the whole run (on several MPI ranks: the owned ones summed)."""
    decomposed = sim._decomposition
    return sim.particles.count if decomposed is None else decomposed.owned_count()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--settle", type=int, default=10000)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--model", choices=MODELS, default="hertz")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    sim = build(args.data, args.threads, args.model)
    count = sim.particles.count
    sim.run(1, progress=False)
    first_step = time.perf_counter() - started
    sim.run(args.settle - 1, progress=False)
    timed_count = particle_count(sim)
    sim.comm.Barrier()   # (on several ranks: all start the timed phase together)
    timed_start = time.perf_counter()
    sim.run(args.steps, progress=False)
    elapsed = time.perf_counter() - timed_start
    # particles breaking change the count: use the mean of the timed phase's start and end
    end_count = particle_count(sim)
    mean_count = 0.5 * (timed_count + end_count)
    from fragdem.parallel.communicator import allreduce_array
    # (the largest over the ranks; on one rank the values themselves)
    peak_rss_mb, highest = (float(value) for value in allreduce_array(sim.comm, np.array([
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        sim.particles.positions[:, 2].max(initial=-1.0)]), "max"))
    translational, rotational = sim.kinetic_energy()
    result = {"case": args.model, "N": count, "threads": sim.threads,
              "ranks": sim.comm.Get_size(),
              "ms_per_step": 1e3 * elapsed / args.steps,
              "particle_steps_per_s": mean_count * args.steps / elapsed,
              "peak_rss_mb": peak_rss_mb, "first_step_s": first_step,
              "particles_end": end_count,
              "kinetic_energy": translational + rotational,
              # the state at the end, as LIGGGHTS' thermo output of in.liggghts prints it
              # (ke, c_rke, v_zmax): to see that both codes ran the same physics
              "translational_energy": translational,
              "rotational_energy": rotational,
              "max_z": highest,
              "neighbor_builds": sim.neighbors.builds}
    if sim.comm.Get_rank() != 0:
        return 0
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
