"""Seconds numba takes to compile the pair kernel from an empty cache, one version at a time.

  python benchmarks/compile_time.py [--kernel pair_forces] [--rounds 1]
  python benchmarks/compile_time.py --log FOLDER [--top 25]

A cold test run or a user's first run spends most of its time compiling: each version of a
large parallel kernel (one per combination of argument types, e.g. an array or None) is
compiled whole. This script takes the pair kernel's arguments of a small settled case
(12 spheres on a plane, one thread), compiles the kernel for them in a fresh process with an
empty cache folder (NUMBA_CACHE_DIR), and prints the wall time of that compile and the
seconds of numba's largest compiler passes. Run it before and after a change of a kernel's
structure; the host's other work only adds time, so take the fastest of several rounds.

With ``--log``, it sums up what a test run compiled instead: run the tests with
``FRAGDEM_COMPILE_LOG=FOLDER python -m pytest`` (tests/conftest.py writes one table per test
process) and it prints the seconds each function took to compile (without its callees'
compiles), how many versions, in how many processes, and the first test that asked for it.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

PROBE = textwrap.dedent("""
    import time
    import numpy as np
    import fragdem
    from fragdem.contact import kernels

    sim = fragdem.Simulation(timestep=1e-6, gravity=(0.0, 0.0, -9.81), threads=1)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    sim.add_box(lower=(-0.01, -0.01, 0.0), upper=(0.02, 0.02, 0.02), material="glass")
    grid = np.array([(x, y, 0.0011) for x in range(4) for y in range(3)], dtype=float) * (
        (2.1e-3, 2.1e-3, 1.0))
    sim.add_particles(positions=grid, radii=np.full(len(grid), 1e-3), material="glass")
    kernel = getattr(kernels, "{kernel}")
    start = time.perf_counter()
    sim.run(steps=2)   # compiles every kernel a step of this case calls
    seconds = time.perf_counter() - start
    print(f"first two steps {{seconds:.2f}} s, {{len(kernel.overloads)}} version(s) of {kernel}")
    passes = {{}}
    for overload in kernel.overloads.values():
        for pipeline in overload.metadata.get("pipeline_times", {{}}).values():
            for name, timing in pipeline.items():
                passes[name] = passes.get(name, 0.0) + timing.run
    for name, run in sorted(passes.items(), key=lambda item: -item[1])[:6]:
        print(f"  {{run:6.2f}} s  {{name}}")
""")


def summarise(folder: Path, top: int) -> None:
    """Print the compile seconds per function of the tables of a test run in ``folder``."""
    seconds, versions, processes, first_test = {}, {}, {}, {}
    total = 0.0
    for table in sorted(folder.glob("compiles-*.tsv")):
        for line in table.read_text().splitlines():
            if not line:
                continue
            name, own, _, _, test = line.split("\t")
            seconds[name] = seconds.get(name, 0.0) + float(own)
            versions[name] = versions.get(name, 0) + 1
            processes.setdefault(name, set()).add(table.name)
            first_test.setdefault(name, test)
            total += float(own)
    print(f"{total:.0f} s of compiling in {len(list(folder.glob('compiles-*.tsv')))} "
          "test processes")
    print(f"{'seconds':>8} {'compiles':>8} {'processes':>9}  function (first test)")
    for name in sorted(seconds, key=lambda key: -seconds[key])[:top]:
        print(f"{seconds[name]:8.1f} {versions[name]:8d} {len(processes[name]):9d}  {name} "
              f"({first_test[name]})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kernel", default="pair_forces")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--log", type=Path, help="a folder of FRAGDEM_COMPILE_LOG tables")
    parser.add_argument("--top", type=int, default=25)
    options = parser.parse_args()
    if options.log:
        summarise(options.log, options.top)
        return
    for round_index in range(options.rounds):
        with tempfile.TemporaryDirectory() as cache:
            environment = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_NUM_THREADS="1")
            result = subprocess.run([sys.executable, "-c", PROBE.format(kernel=options.kernel)],
                                    env=environment, capture_output=True, text=True)
            print(f"round {round_index + 1}: {options.kernel}")
            print(result.stdout.rstrip() or result.stderr[-2000:])


if __name__ == "__main__":
    main()
