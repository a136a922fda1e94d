"""The pair kernel of this checkout against that of an earlier commit, call by call on one
settled-bed state, in one process.

  python benchmarks/kernel_versions.py --baseline REV [--size 20k] [--model rolling_cohesion]
         [--each epsd2] [--calls 300] [--settle 12000]

On a host whose speed drifts by tens of per cent within a minute, whole runs (versions.py)
cannot tell a few per cent apart. This script settles the bed once (benchmarks/settle.py's
case, with this checkout's fragdem), takes the arguments of the pair kernel
(``ForceCompute.pair_force_arguments``) and calls the kernel of this checkout and that of REV
in turn on copies of them, each call timed: a ratio of two calls a few milliseconds apart.
Both trees are copied into a temporary folder as packages of their own (``fragdem_this``,
``fragdem_baseline``, absolute imports rewritten) and compiled there, and so is a second copy
of the baseline (``fragdem_control``): two compiled copies of the same code differ by where
the machine code lands in memory, by several per cent on some hosts, and the control's ratio
to the baseline shows how large that floor is. The baseline's pair kernel must take the same
arguments as this checkout's. Prints the median of the paired ratios to the baseline and
their quartiles; tests never assert on time.
"""
from __future__ import annotations

import argparse
import importlib
import io
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from run import DIMENSIONS, data_file, reference_folder, work_folder  # noqa: E402
from settle import MODELS, build  # noqa: E402

PACKAGES = ("fragdem_this", "fragdem_baseline", "fragdem_control")
# ContactModel keywords on top of hertz + history, as benchmarks/submodels.py --each
EACH = {"epsd2": {"rolling_friction": "epsd2"}, "sjkr": {"cohesion": "sjkr"}}


def export(revision: str | None, folder: Path, package: str) -> None:
    """src/fragdem of ``revision`` (None: this working tree) as folder/package, its absolute
    imports renamed."""
    target = folder / package
    if revision is None:
        shutil.copytree(HERE.parent / "src" / "fragdem", target,
                        ignore=shutil.ignore_patterns("__pycache__"))
    else:
        archive = subprocess.run(
            ["git", "-C", str(HERE.parent), "archive", revision, "src/fragdem"], check=True,
            capture_output=True).stdout
        with tempfile.TemporaryDirectory() as unpack:
            with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
                tar.extractall(unpack, filter="data")
            shutil.move(str(Path(unpack, "src", "fragdem")), str(target))
    pattern = re.compile(r"\b(from|import) fragdem\b")
    for path in target.rglob("*.py"):
        path.write_text(pattern.sub(rf"\1 {package}", path.read_text()))


# arguments that earlier pair kernels took as None where they are empty arrays now
NONE_WHEN_EMPTY = ("partner_pairs", "release_time")


def as_taken_by(kernel, arguments: list) -> list:
    """``arguments`` as ``kernel`` takes them: None for an empty array of NONE_WHEN_EMPTY
    where its source tests that argument against None (an earlier revision)."""
    import inspect
    source = inspect.getsource(kernel.py_func)
    names = list(inspect.signature(kernel.py_func).parameters)
    for name in NONE_WHEN_EMPTY:
        index = names.index(name)
        if f"{name} is not None" in source and arguments[index].shape[0] == 0:
            arguments[index] = None
    return arguments


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="git revision to compare with")
    parser.add_argument("--size", default="20k", choices=sorted(DIMENSIONS))
    parser.add_argument("--model", default="hertz", choices=MODELS)
    parser.add_argument("--each", choices=sorted(EACH),
                        help="one sub-model on top of hertz (with --model rolling_cohesion's "
                             "material)")
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--settle", type=int, default=12000)
    parser.add_argument("--reference", help="folder of the settle reference case")
    args = parser.parse_args(argv)
    for name in ("calls", "settle"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1, got {getattr(args, name)}")
    import numba

    import fragdem
    numba.set_num_threads(1)
    data = data_file(work_folder(reference_folder(args.reference)), args.size)
    sim = build(data, 1, "rolling_cohesion" if args.each else args.model)
    if args.each:
        sim.contact_model = fragdem.ContactModel(normal="hertz", **EACH[args.each])
    sim.run(args.settle, progress=False)
    arguments = sim.force_compute.pair_force_arguments(sim, True)
    with tempfile.TemporaryDirectory() as folder:
        for package, revision in zip(PACKAGES, (None, args.baseline, args.baseline)):
            export(revision, Path(folder), package)
        sys.path.insert(0, folder)
        names = ["this checkout", args.baseline, "control"]
        versions = {name: importlib.import_module(f"{package}.contact.kernels").pair_forces
                    for name, package in zip(names, PACKAGES)}
        copies = {name: as_taken_by(kernel, [a.copy() if isinstance(a, np.ndarray) else a
                                             for a in arguments])
                  for name, kernel in versions.items()}
        for name, kernel in versions.items():   # compile
            kernel(*copies[name])
        times = {name: np.zeros(args.calls) for name in names}
        for call in range(args.calls):
            for name in (names if call % 2 else names[::-1]):
                start = time.perf_counter()
                versions[name](*copies[name])
                times[name][call] = time.perf_counter() - start
    label = f"hertz + {args.each}" if args.each else args.model
    print(f"{args.size} ({sim.particles.count} spheres, {sim.contact_count()} contacts), model "
          f"{label}, pair kernel, one thread, {args.calls} calls each:")
    for name in names:
        ratios = times[name] / times[args.baseline]
        print(f"  {name:15s} {1e3 * np.median(times[name]):.3f} ms per call (median), "
              f"/ {args.baseline} = {np.median(ratios):.3f} (median of the paired calls; "
              f"quartiles {np.percentile(ratios, 25):.3f} to {np.percentile(ratios, 75):.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
