"""Start-up time: from process start to the end of the first step of the 20k settled-bed case.

  python benchmarks/startup.py            # twice: an empty numba cache, then the warm cache

Each measurement runs in a new process; the cold one gets an empty NUMBA_CACHE_DIR, so it
compiles every kernel the case uses (the first run after install).
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = """
import sys, time
started = time.perf_counter()
sys.path.insert(0, {here!r})
from settle import build
sim = build({data!r}, 1, "hertz")
sim.run(1, progress=False)
print(time.perf_counter() - started)
"""


def measure(data: Path, cache_dir: str | None) -> float:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", CHILD.format(here=str(HERE), data=str(data))],
                   check=True, env=env, capture_output=True, text=True)
    return time.perf_counter() - started


def main():
    sys.path.insert(0, str(HERE))
    from run import data_file, reference_folder, work_folder
    data = data_file(work_folder(reference_folder(None if len(sys.argv) < 2 else sys.argv[1])),
                     "20k")
    with tempfile.TemporaryDirectory() as cache:
        cold = measure(data, cache)
        warm = measure(data, cache)
    print(f"first step after start-up: {cold:.2f} s with an empty numba cache, "
          f"{warm:.2f} s with the warm cache")


if __name__ == "__main__":
    main()
