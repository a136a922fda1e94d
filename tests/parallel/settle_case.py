"""A small settling bed (jittered lattice in a box with five plane walls, gravity), run for some
steps and written as one .npz of every particle, in ascending id (rank 0 on several ranks).

    [mpirun -n P] python settle_case.py OUT.npz [--steps N] [--nx 6 --ny 6 --nz 8]
        [--sort-every K] [--threads T] [--multilevel auto|on|off] [--periodic]
        [--save-at K --checkpoint FILE.h5] [--resume FILE.h5]
        [--breaking resolved|unresolved] [--feed] [--stream] [--walls] [--outputs DIR]
        [--drift V] [--rebalance-threshold X|none]
        [--fail-saving-at K --fail-rank R --fail-how kill|raise]

``--breaking``: every sphere breaks on its first impact; ``--feed``, ``--stream``: a region
feed and a stream feed above the bed; ``--walls``: mesh walls (one static, one moving) and a
moving plane; ``--drift``: the bed slides to one side of a longer box; ``--outputs``:
events.csv, psd.csv (breaking) and thermo.csv with the wall loads (walls, drift) there.
The .npz also holds the events, the fines ledger, the breakage events of each rank's
particles, the ids in the serial row order and the balance of the ranks.

Used by test_mpi_run.py: the same script on one rank and under mpirun -n 2.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


def build(nx, ny, nz, sort_every, threads, multilevel=None, periodic=False, breaking=None,
          drift=0.0, rebalance_threshold=None):
    import fragdem
    diameter = 2e-3
    spacing = 1.15 * diameter
    rng = np.random.default_rng(12345)
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"),
                    axis=-1).reshape(-1, 3)
    positions = (grid + 0.5) * spacing + rng.uniform(-0.02, 0.02, grid.shape) * diameter
    positions[:, 2] += 0.2 * diameter
    radii = 0.5 * diameter * rng.uniform(0.9, 1.1, grid.shape[0])
    lower = np.zeros(3)
    upper = np.array([nx * spacing, ny * spacing, (nz + 4) * spacing])
    if drift:
        upper[0] *= 2.0   # room along x for the bed to slide into
    sim = fragdem.Simulation(timestep=1e-5, gravity=(0, 0, -9.81), skin=2e-4, threads=threads,
                             sort_every=sort_every or 1000)
    if rebalance_threshold is not None:
        sim.rebalance_threshold = None if rebalance_threshold == "none" \
            else float(rebalance_threshold)
    # breaking: every sphere breaks on its first impact (benchmarks/settle.py's breaking case)
    breakage = {} if breaking is None else dict(
        breakage_e0_times_d=1e-12, breakage_probability_param=1e9, breakage_size_param=40.0)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3,
                     **breakage)
    if breaking is not None:
        # fragments below 1.5 mm do not break again (benchmarks/settle.py)
        sim.contact_model = fragdem.ContactModel(
            normal="hertz/fragmentation/bruchmueller", max_fragments=8,
            min_breakage_diameter=1.5e-3, fragmentation_interval=10,
            unresolved_fragmentation=breaking == "unresolved")
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    if periodic:
        # periodic along x and y, a floor at z = 0
        sim.set_domain(lower - [0.0, 0.0, spacing], upper, (True, True, False))
        sim.add_wall(fragdem.PlaneWall(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                                       material="glass"))
    else:
        sim.add_box(lower, upper, "glass", open_top=True)
    velocities = rng.uniform(-0.5, 0.5, positions.shape)
    velocities[:, 0] += drift
    sim.add_particles(positions, radii, "glass", velocities=velocities)
    if multilevel is not None:
        from fragdem.neighbor import NeighborList
        sim.neighbors = NeighborList(sim.skin, multilevel=multilevel)
    return sim


def add_operations(sim, args, resume=False):
    """The feeds and writers of the options (operations are not stored in checkpoints: a
    resumed run adds them again)."""
    import fragdem
    if args.feed:
        spacing = 1.15 * 2e-3
        # just above the bed's top layer: the fed spheres meet the bed within a packet
        bed_top = args.nz * spacing
        sim.add_operation(fragdem.Feed(
            fragdem.insertion.BoxRegion((0.0, 0.0, bed_top + 0.6 * spacing),
                                        (args.nx * spacing, args.ny * spacing,
                                         bed_top + 2.6 * spacing)),
            fragdem.insertion.Uniform(1.8e-3, 2.2e-3), "glass",
            top_up_count=8, every=100, velocity=(0.0, 0.0, -1.0), seed=3))
    if args.stream:
        spacing = 1.15 * 2e-3
        height = (args.nz + 1) * spacing
        width, depth = args.nx * spacing, args.ny * spacing
        from fragdem.stream import StreamFeed
        sim.add_operation(StreamFeed(
            ([[0.0, 0.0, height], [width, 0.0, height], [width, depth, height],
              [0.0, depth, height]], [[0, 1, 2], [0, 2, 3]]),
            fragdem.insertion.Uniform(1.8e-3, 2.2e-3), "glass", velocity=(0.0, 0.0, -1.0),
            particle_rate=10000.0, every=100, seed=5))
    if args.outputs:
        from pathlib import Path

        from fragdem.outputs import EventWriter, PSDWriter, ThermoWriter
        if args.breaking:
            sim.add_operation(EventWriter(Path(args.outputs, "events.csv"), resume=resume))
            sim.add_operation(PSDWriter(Path(args.outputs, "psd.csv"), every=50, resume=resume))
        if args.walls or args.drift:
            sim.add_operation(ThermoWriter(Path(args.outputs, "thermo.csv"), every=50,
                                           wall_loads=args.walls, resume=resume))


def fail_next_save(sim, rank, how):
    """The next checkpoint fails on ``rank``: "kill": the rank kills itself (SIGKILL) in the
    middle of writing the file (rank 0, the writer) or as it sends its part (another rank);
    "raise": rank 0 cannot write the file (an OSError in the middle of it)."""
    import os
    import signal

    from fragdem.io import checkpoint
    if sim.comm.Get_rank() != rank:
        return
    if rank != 0:
        sim._decomposition.gathered_state = lambda *_: os.kill(os.getpid(), signal.SIGKILL)
        return
    write_group = checkpoint._write_group
    calls = []

    def failing(*arguments):
        calls.append(None)
        if len(calls) == 3:   # (the materials and their interactions are in the file)
            if how == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            raise OSError(28, "No space left on device (the test's)")
        return write_group(*arguments)

    checkpoint._write_group = failing


FIELDS = ("ids", "positions", "velocities", "angular_velocities", "radii", "masses",
          "strength", "parent_ids", "damage", "fragmented", "psd")


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--nx", type=int, default=6)
    parser.add_argument("--ny", type=int, default=6)
    parser.add_argument("--nz", type=int, default=8)
    parser.add_argument("--sort-every", type=int, default=0,
                        help="sort every K steps, also below SORT_MIN_PARTICLES (0: the "
                        "default, every 1000 steps from SORT_MIN_PARTICLES particles on)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--multilevel", choices=("auto", "on", "off"), default="auto")
    parser.add_argument("--periodic", action="store_true", help="periodic along x and y")
    parser.add_argument("--save-at", type=int, default=0,
                        help="write a checkpoint (--checkpoint) after this many steps")
    parser.add_argument("--checkpoint", default="checkpoint.h5")
    parser.add_argument("--resume", help="go on from this checkpoint to --steps")
    parser.add_argument("--breaking", choices=("resolved", "unresolved"),
                        help="every sphere breaks on its first impact (fragmentation mode)")
    parser.add_argument("--outputs", help="write events.csv and psd.csv (every 50 steps) here")
    parser.add_argument("--stream", action="store_true",
                        help="a stream feed sends 1.8 mm to 2.2 mm spheres down through a face "
                        "above the bed every 100 steps (10 a packet)")
    parser.add_argument("--walls", action="store_true",
                        help="a static mesh floor (tilted), a mesh lid coming down over half "
                        "the bed, a side plane moving in, and the wall loads in the thermo "
                        "row (--outputs: thermo.csv)")
    parser.add_argument("--feed", action="store_true",
                        help="a feed tops a region just above the bed up to 8 spheres of 1.8 mm "
                        "to 2.2 mm every 100 steps")
    parser.add_argument("--drift", type=float, default=0.0,
                        help="every sphere starts with this velocity [m/s] along +x too, in a "
                        "box twice as long along x: the bed slides to one side (--outputs: "
                        "thermo.csv)")
    parser.add_argument("--cut-sample", type=int, default=0,
                        help="DecomposedRun.CUT_SAMPLE (0: as it is): re-cut from a sample")
    parser.add_argument("--rebalance-threshold",
                        help="Simulation.rebalance_threshold (a number, or none)")
    parser.add_argument("--fail-saving-at", type=int, default=0,
                        help="after --save-at, run to this step and write --checkpoint again, "
                        "which fails on --fail-rank (--fail-how); exits 3 where it raises")
    parser.add_argument("--fail-rank", type=int, default=0)
    parser.add_argument("--fail-how", choices=("kill", "raise"), default="kill")
    args = parser.parse_args(argv)
    import fragdem
    import fragdem.simulation
    if args.sort_every:
        # the spatial sort of a large bed, on a small one (the serial run and the ranks alike)
        fragdem.simulation.SORT_MIN_PARTICLES = 0
    if args.cut_sample:
        from fragdem.parallel.domain import DecomposedRun
        DecomposedRun.CUT_SAMPLE = args.cut_sample
    initial_positions = np.zeros((0, 3))   # (the built simulation's, in id order)
    if args.resume:
        sim = fragdem.Simulation.from_checkpoint(args.resume, threads=args.threads)
        add_operations(sim, args, resume=True)
        sim.run(args.steps - sim.step, progress=False)
    else:
        sim = build(args.nx, args.ny, args.nz, args.sort_every, args.threads,
                    {"auto": None, "on": True, "off": False}[args.multilevel], args.periodic,
                    args.breaking, args.drift, args.rebalance_threshold)
        if args.walls:
            from fragdem.motion import ConstantVelocity
            spacing = 1.15 * 2e-3
            width, depth = args.nx * spacing, args.ny * spacing
            lid = args.nz * spacing + 0.7 * spacing
            sim.add_mesh_wall(([[0.0, 0.0, 1e-4], [width, 0.0, 1e-4 + 0.01 * width],
                                [width, depth, 1e-4 + 0.01 * width], [0.0, depth, 1e-4]],
                               [[0, 1, 2], [0, 2, 3]]), "glass", name="floor")
            sim.add_mesh_wall(([[0.0, 0.0, lid], [0.5 * width, 0.0, lid],
                                [0.5 * width, depth, lid], [0.0, depth, lid]],
                               [[0, 2, 1], [0, 3, 2]]), "glass", name="lid",
                              motion=ConstantVelocity((0.0, 0.0, -0.3)))
            sim.add_wall(fragdem.PlaneWall(point=(0.0, depth, 0.0), normal=(0.0, -1.0, 0.0),
                                           material="glass", name="piston",
                                           motion=ConstantVelocity((0.0, -0.2, 0.0))))
        initial_positions = sim.particles.positions.copy()
        add_operations(sim, args)
        if args.save_at:
            sim.run(args.save_at, progress=False)
            sim.save_checkpoint(args.checkpoint)
        if args.fail_saving_at:
            sim.run(args.fail_saving_at - sim.step, progress=False)
            fail_next_save(sim, args.fail_rank, args.fail_how)
            try:
                sim.save_checkpoint(args.checkpoint)
            except Exception as error:
                print(f"rank {sim.comm.Get_rank()}: {type(error).__name__}: {error}",
                      flush=True)
                sys.exit(3)
            raise AssertionError("the checkpoint was written")
        sim.run(args.steps - sim.step, progress=False)
    thermo = sim.thermo()
    # builds, migrated, history rows brought, ghosts, re-balances
    statistics = np.zeros(5, np.int64)
    # re-balances above the threshold, the largest and the mean owned count after the last
    # build (several ranks)
    balance = np.zeros(3)
    events_per_rank = np.zeros(1, np.int64)
    if sim.comm.Get_size() > 1:
        counts = sim._decomposition.statistics
        mine = np.array([counts[name] for name in ("builds", "migrated_in", "history_rows_in",
                                                   "ghosts", "rebalances")], np.int64)
        statistics = sim.comm.allreduce(mine)
        balance = np.array([counts["imbalance_rebalances"], counts["owned_largest"],
                            counts["owned_mean"]])
        # the breakage events of each rank's particles
        events_per_rank = np.array(sim.comm.allgather(counts["breakage_events"]), np.int64)
        state = sim._decomposition.gather(sim, FIELDS)
        # the ids in the order the rows have in the serial run
        row_ids = sim._decomposition.gather_rows({"ids": sim.particles.ids})
        if state is not None:
            state["row_ids"] = row_ids["ids"]
    else:
        order = np.argsort(sim.particles.ids)
        state = {name: sim.particles.field(name)[order] for name in FIELDS}
        state["row_ids"] = sim.particles.ids.copy()
    stage = sim._fragmentation_stage
    if state is not None:
        if stage is not None:
            # every event, in the order of the log, and the fines ledger
            state["events"] = np.array([repr(sorted(event.items())) for event in stage.events])
            state["fines"] = np.array([stage.fines_mass, *stage.fines_momentum,
                                       sim.next_id], np.float64)
        np.savez(args.out, ranks=sim.comm.Get_size(),
                 kinetic=np.array([thermo["kinetic_energy_translational"],
                                   thermo["kinetic_energy_rotational"]]),
                 contacts=thermo["contacts"], statistics=statistics, balance=balance,
                 initial_positions=initial_positions,
                 inserted=thermo["inserted_count"],
                 events_per_rank=events_per_rank, **state)


if __name__ == "__main__":
    main()
