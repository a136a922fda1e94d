"""Speed benchmark of fragdem against LIGGGHTS on the settled-bed case (benchmarks/settled_bed/).

  python benchmarks/run.py                       # 20k spheres, 1 thread, plain hertz
  python benchmarks/run.py --sizes 20k 100k --threads 1 2 --liggghts
  python benchmarks/run.py --models hertz bruchmueller breaking --sizes 20k
  python benchmarks/run.py --sizes 100k --ranks 1 2 --liggghts   # MPI ranks, 1 thread each

Each fragdem case runs in a fresh process (benchmarks/settle.py) so peak memory is its own; with
--liggghts the LIGGGHTS Debian package runs the same data file in the same invocation (serial for
1 thread, mpirun -np 2 for 2), and the table shows the ratio of particle-steps per second.
With --ranks, fragdem runs under the MPI launcher of this Python (the mpich wheel's mpiexec
beside it, else mpiexec or mpirun on PATH) with one thread per rank, LIGGGHTS on as many ranks,
and the table's "thr" column is the ranks; with 1 among them, the speed-up of each rank count
over one rank follows, for both codes.

Memory: "B/part" is the peak RSS above the code's own floor (the same kernels running 3
spheres: benchmarks/memory_floor.py; for LIGGGHTS in.liggghts on 3 spheres) per particle, for
both codes (on several ranks: the largest process over the particles of a rank, against the
serial floor, which leaves out what an MPI library adds to a process;
benchmarks/memory_tally.py says where fragdem's go). Tests never assert on time; this script
only reports.

On a shared host whose speed drifts (the development VM's ran at half speed for minutes at a
time), ``--repeat R`` runs each LIGGGHTS/fragdem pair R times, one right after the other: the
table then shows the medians, the ratio is the median of the R paired ratios, and "range" their
smallest and largest.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# lattice sites (NX, NY, NZ) of gen_packing.py. 20k and 100k are the reference case's; every size
# is a bed 10 spheres deep, so that the cost per particle compares like with like (a bed twice as
# deep has twice the pressure at its floor and, after the 10,000 settling steps, twice the kinetic
# energy: 100,000 spheres 20 deep made 308 neighbour builds while settling against 225 10 deep)
DIMENSIONS = {"10k": (50, 20, 10), "20k": (50, 40, 10), "50k": (100, 50, 10),
              "100k": (100, 100, 10), "1m": (400, 250, 10)}
LIGGGHTS_SIZES = ("20k", "100k")   # the sizes that run_one.sh of the reference case knows


def reference_folder(path: str | None) -> Path:
    candidates = [Path(path)] if path else [HERE / "settled_bed"]
    for candidate in candidates:
        if (candidate / "gen_packing.py").exists():
            return candidate
    raise SystemExit(f"settle reference case not found in {candidates}; pass --reference DIR")


def work_folder(reference: Path) -> Path:
    """A writable copy of the reference folder (run_one.sh writes beside itself)."""
    work = HERE / "work" / "settle"
    if not work.exists():
        shutil.copytree(reference, work)
        for item in work.rglob("*"):
            item.chmod(item.stat().st_mode | 0o200)
        work.chmod(work.stat().st_mode | 0o200)
    return work


def data_file(work: Path, size: str) -> Path:
    """The data file of a size: the reference case's name for the sizes LIGGGHTS runs (its
    run_one.sh reads that file), the lattice in the name for the others, so that a file from an
    earlier geometry of the same size is not taken."""
    name = (f"n{size}.data" if size in LIGGGHTS_SIZES
            else f"n{size}_{'x'.join(map(str, DIMENSIONS[size]))}.data")
    path = work / "work" / name
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, str(work / "gen_packing.py"), *map(str, DIMENSIONS[size]),
                        str(path)], check=True, stdout=subprocess.DEVNULL)
    return path


def fragdem_floor_mb() -> float:
    """fragdem's own floor of peak RSS [MiB]: the same kernels running 3 spheres
    (benchmarks/memory_floor.py, in a fresh process; run twice, the second with numba's cache
    filled, so that no compilation is counted)."""
    for _ in range(2):
        output = subprocess.run([sys.executable, str(HERE / "memory_floor.py")], check=True,
                                capture_output=True, text=True).stdout
    return float(re.search(r"3 spheres.*: (\d+(?:\.\d+)?) MB peak RSS", output).group(1))


def liggghts_floor_mb(work: Path) -> float:
    """LIGGGHTS' own floor of peak RSS [MiB]: in.liggghts on a lattice of 3 spheres (200
    settling steps), serial, under GNU time."""
    data = work / "work" / "n3.data"
    if not data.exists():
        data.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, str(work / "gen_packing.py"), "3", "1", "1", str(data)],
                       check=True, stdout=subprocess.DEVNULL)
    timing = work / "results" / "time_lig_floor.txt"
    timing.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["/usr/bin/time", "-v", "-o", str(timing), "liggghts", "-in", "in.liggghts",
                    "-var", "data", str(data.relative_to(work)), "-var", "nsettle", "200",
                    "-var", "nrun", "0", "-log", "results/log_lig_floor.txt", "-screen",
                    "none"], check=True, capture_output=True, cwd=work)
    match = re.search(r"Maximum resident set size \(kbytes\): (\d+)", timing.read_text())
    return int(match.group(1)) / 1024.0


def bytes_per_particle(peak_mb: float, floor_mb: float, particles: float) -> float:
    """Bytes per particle of a process above its floor: (peak RSS - floor) / particles, with
    1 MiB = 2**20 bytes (both codes' RSS as the kernel reports it, in kB)."""
    return (peak_mb - floor_mb) * 2.0 ** 20 / particles


def mpi_launcher(ranks: int) -> list[str]:
    """The command that starts ``ranks`` processes of this Python under MPI: the mpiexec beside
    it (the mpich wheel of ``fragdem[mpi]``), else mpiexec or mpirun on PATH, with the options
    Open MPI needs as root and for more ranks than cores."""
    beside = Path(sys.executable).parent / "mpiexec"
    found = str(beside) if beside.exists() else (shutil.which("mpiexec") or shutil.which("mpirun"))
    if found is None:
        raise SystemExit("--ranks: no MPI launcher found (pip install \"fragdem[mpi]\")")
    command = [found, "-n", str(ranks)]
    version = subprocess.run([found, "--version"], capture_output=True, text=True)
    if "Open MPI" in version.stdout + version.stderr:
        command += ["--oversubscribe"] + (["--allow-run-as-root"] if os.geteuid() == 0 else [])
    return command


def run_fragdem(data: Path, threads: int, model: str, settle: int, steps: int,
                ranks: int = 1) -> dict:
    """settle.py in a fresh process (``ranks`` > 1: that many MPI processes of one thread)."""
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(threads, 1)))
    launcher = mpi_launcher(ranks) if ranks > 1 else []
    output = subprocess.run(launcher + [sys.executable, str(HERE / "settle.py"), str(data),
                                        "--threads", str(threads), "--model", model, "--settle",
                                        str(settle), "--steps", str(steps)],
                            check=True, capture_output=True, text=True, env=env)
    return json.loads(output.stdout.strip().splitlines()[-1])


def run_liggghts(work: Path, size: str, ranks: int, settle: int, steps: int) -> dict:
    if shutil.which("liggghts") is None:
        raise SystemExit("liggghts not found: apt-get install -y liggghts time openmpi-bin")
    # the system's mpirun (Open MPI, which the Debian package is built against), not the MPI
    # launcher of a virtual environment this script may run in
    bin_folder = str(Path(sys.executable).parent)
    path = os.pathsep.join(folder for folder in os.environ.get("PATH", "").split(os.pathsep)
                           if folder != bin_folder)
    subprocess.run(["bash", str(work / "run_one.sh"), "lig", size, str(ranks), str(settle),
                    str(steps)], check=True, capture_output=True, env=dict(os.environ, PATH=path))
    tag = f"lig_{size}_np{ranks}"
    log = (work / "results" / f"log_{tag}.txt").read_text()
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms",
                       log)
    seconds, timed_steps, atoms = float(loops[-1][0]), int(loops[-1][1]), int(loops[-1][2])
    rss = []
    for time_file in (work / "results").glob(f"time_{tag}*.txt"):
        match = re.search(r"Maximum resident set size \(kbytes\): (\d+)", time_file.read_text())
        if match:
            rss.append(int(match.group(1)) / 1024.0)
    return {"N": atoms, "ms_per_step": 1e3 * seconds / timed_steps,
            "particle_steps_per_s": atoms * timed_steps / seconds,
            "peak_rss_mb": max(rss) if rss else float("nan"), **final_thermo(log)}


def final_thermo(log: str) -> dict:
    """The last thermo row of a LIGGGHTS log of in.liggghts (Step Atoms KinEng rke zmax CPU):
    the state at the end, to set beside fragdem's."""
    header = re.findall(r"^\s*Step\s+Atoms\s+KinEng\s+rke\s+zmax\s+CPU\s*$", log, re.MULTILINE)
    rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s*$", log,
                      re.MULTILINE)
    if not header or not rows:
        return {}
    _, _, translational, rotational, max_z, _ = rows[-1]
    return {"translational_energy": float(translational),
            "rotational_energy": float(rotational), "max_z": float(max_z)}


def summary(runs: list[tuple[dict, dict | None]], size: str) -> dict:
    """One table row from the repeats of a case: medians, and the paired ratios."""
    middle = len(runs) // 2

    def median(values):
        values = sorted(values)
        return values[middle] if len(values) % 2 else 0.5 * (values[middle - 1] + values[middle])

    keys = ("ms_per_step", "particle_steps_per_s", "peak_rss_mb", "bytes_per_particle")

    def medians(results):
        return dict(results[0], **{key: median([result[key] for result in results])
                                   for key in keys})

    row = medians([result for result, _ in runs])
    row["size"] = size
    row["repeats"] = [result for result, _ in runs]
    if runs[0][1] is not None:
        ratios = [result["particle_steps_per_s"] / reference["particle_steps_per_s"]
                  for result, reference in runs]
        row["liggghts"] = medians([reference for _, reference in runs])
        row["liggghts_repeats"] = [reference for _, reference in runs]
        row["ratio"] = median(ratios)
        row["ratio_range"] = (min(ratios), max(ratios))
    return row


def print_row(row: dict, model: str, threads: int, repeat: int):
    reference = row.get("liggghts")
    lig = f"{reference['ms_per_step']:11.3f}" if reference else f"{'-':>11s}"
    ratio = f"{row['ratio']:6.2f}" if reference else f"{'-':>6s}"
    spread = ""
    if repeat > 1:
        spread = (f" {row['ratio_range'][0]:5.2f}-{row['ratio_range'][1]:<5.2f}" if reference
                  else f" {'-':>11s}")
    print(f"{model:13s} {row['N']:8d} {threads:3d} {row['ms_per_step']:9.3f} "
          f"{row['particle_steps_per_s']:10.3g} {row['peak_rss_mb']:7.0f} "
          f"{row['bytes_per_particle']:7.0f} {lig} {ratio}{spread}", flush=True)
    if reference:
        # memory: the peak RSS above each code's own floor (the same kernels on 3 spheres),
        # per particle (on several LIGGGHTS ranks, per particle of a rank: its largest
        # process over N / ranks)
        print(f"{'':13s}   memory, fragdem / LIGGGHTS: peak RSS {row['peak_rss_mb']:.0f} / "
              f"{reference['peak_rss_mb']:.0f} MiB, floor {row['floor_mb']:.0f} / "
              f"{reference['floor_mb']:.0f} MiB, {row['bytes_per_particle']:.0f} / "
              f"{reference['bytes_per_particle']:.0f} bytes per particle", flush=True)
    if reference and "max_z" in reference and model != "breaking":
        # the same physics? Both beds at the end of the timed phase (one repeat each): a settled
        # bed's kinetic energy fluctuates by tens of percent from one 1,000 steps to the next,
        # its height by a fraction of a diameter
        ours, theirs = row["repeats"][0], row["liggghts_repeats"][0]
        print(f"{'':13s}   end state, fragdem / LIGGGHTS: translational energy "
              f"{ours['translational_energy']:.3g} / {theirs['translational_energy']:.3g} J, "
              f"rotational {ours['rotational_energy']:.3g} / {theirs['rotational_energy']:.3g} J,"
              f" highest centre {ours['max_z']:.6f} / {theirs['max_z']:.6f} m", flush=True)


def print_rank_speedups(rows: list[dict]):
    """Each rank count's particle-steps per second over one rank's, for fragdem and (where it
    ran) LIGGGHTS, per model."""
    for row in rows:
        ranks = row["layout"]["ranks"]
        single = next((other for other in rows if other["layout"]["ranks"] == 1
                       and other["case"] == row["case"]), None)
        if ranks == 1 or single is None:
            continue
        line = (f"{row['case']:13s} {ranks} ranks / 1 rank: fragdem "
                f"{row['particle_steps_per_s'] / single['particle_steps_per_s']:.2f}x")
        if "liggghts" in row and "liggghts" in single:
            speedup = (row["liggghts"]["particle_steps_per_s"]
                       / single["liggghts"]["particle_steps_per_s"])
            line += f", LIGGGHTS {speedup:.2f}x"
        print(line, flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=["20k"], choices=sorted(DIMENSIONS))
    parser.add_argument("--threads", nargs="+", type=int, default=[1])
    parser.add_argument("--models", nargs="+", default=["hertz"],
                        choices=("hertz", "bruchmueller", "breaking"))
    parser.add_argument("--settle", type=int, default=10000)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--liggghts", action="store_true", help="run LIGGGHTS beside fragdem")
    parser.add_argument("--reference", help="folder of the settled-bed reference case "
                        "(default: benchmarks/settled_bed)")
    parser.add_argument("--ranks", nargs="+", type=int,
                        help="MPI ranks of one thread each instead of --threads (fragdem under "
                        "its MPI launcher, LIGGGHTS on as many ranks)")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    parser.add_argument("--repeat", type=int, default=1,
                        help="run each LIGGGHTS/fragdem pair this many times (medians)")
    args = parser.parse_args(argv)
    work = work_folder(reference_folder(args.reference))
    rows = []
    if args.ranks is not None and (min(args.ranks) < 1):
        parser.error(f"--ranks = {args.ranks}: each must be at least 1")
    if args.repeat < 1:
        parser.error(f"--repeat = {args.repeat} must be at least 1")
    if args.liggghts and set(args.sizes) - set(LIGGGHTS_SIZES):
        parser.error(f"--liggghts runs the sizes {', '.join(LIGGGHTS_SIZES)} of the reference "
                     f"case only, not {', '.join(sorted(set(args.sizes) - set(LIGGGHTS_SIZES)))}")
    header = (f"{'case':13s} {'N':>8s} {'thr':>3s} {'ms/step':>9s} {'p-steps/s':>10s} "
              f"{'RSS MB':>7s} {'B/part':>7s} {'LIGGGHTS ms':>11s} {'ratio':>6s}"
              + (f" {'range':>11s}" if args.repeat > 1 else ""))
    print(header)
    floor = fragdem_floor_mb()
    liggghts_floor = liggghts_floor_mb(work) if args.liggghts else None
    for size in args.sizes:
        data = data_file(work, size)
        # (threads, ranks) of each row: threads of one process, or ranks of one thread each
        layouts = ([(1, ranks) for ranks in args.ranks] if args.ranks is not None
                   else [(threads, 1) for threads in args.threads])
        for threads, ranks in layouts:
            runs = {model: [] for model in args.models}   # (fragdem, LIGGGHTS or None)
            for _ in range(args.repeat):
                reference = None
                if args.liggghts:
                    processes = max(threads, ranks)
                    reference = run_liggghts(work, size, processes, args.settle, args.steps)
                    reference.update(floor_mb=liggghts_floor, bytes_per_particle=(
                        bytes_per_particle(reference["peak_rss_mb"], liggghts_floor,
                                           reference["N"] / processes)))
                for model in args.models:
                    result = run_fragdem(data, threads, model, args.settle, args.steps, ranks)
                    # (on several ranks: the largest process over the particles of a rank)
                    result.update(floor_mb=floor, bytes_per_particle=bytes_per_particle(
                        result["peak_rss_mb"], floor, result["N"] / ranks))
                    runs[model].append((result, reference))
            for model in args.models:
                rows.append(summary(runs[model], size))
                rows[-1]["layout"] = {"threads": threads, "ranks": ranks}
                print_row(rows[-1], model, max(threads, ranks), args.repeat)
        if args.ranks is not None and 1 in args.ranks:
            print_rank_speedups([row for row in rows if row["size"] == size])
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
