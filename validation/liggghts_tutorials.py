"""LIGGGHTS tutorials converted by ``fragdem convert`` and run side by side with LIGGGHTS 3.8.

    python validation/liggghts_tutorials.py TUTORIALS_FOLDER [NAME ...]

TUTORIALS_FOLDER holds the LIGGGHTS-PUBLIC folders ``examples/LIGGGHTS/Tutorials_public/*``
(packing, meshGran, movingMeshGran, ...). Each deck is converted and run by fragdem, and run
by ``liggghts`` (on the PATH) up to the same step with a thermo line of the particle count,
mass and centre-of-mass height added, each with three insertion seeds. Printed: one line per
code and seed, and the mean and the spread (max - min) over the seeds.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np

import fragdem
from fragdem.convert import convert_deck
from fragdem.io.case import parse_case

#: deck, the step the outcomes are read at
TUTORIALS = {"packing": ("in.packing", 1), "meshGran": ("in.meshGran", 10000),
             "movingMeshGran": ("in.movingMeshGran", 8000)}
#: insertion seeds of LIGGGHTS (primes, and none of them used by another fix of the decks)
LIGGGHTS_SEEDS = (49979687, 86028121, 104395301)


def liggghts_outcome(folder: Path, deck: str, steps: int, seed: int) -> tuple[int, float, float]:
    """(particles, mass, centre-of-mass z) of a LIGGGHTS run of the deck up to ``steps``."""
    lines = []
    for line in (folder / deck).read_text().splitlines():
        if line.strip().startswith(("dump", "thermo_style")):
            continue
        if line.strip().startswith("run"):
            break
        lines.append(line)
    text = "\n".join(lines)
    text = re.sub(r"(fix\s+ins\s+\S+\s+insert/\S+\s+seed\s+)\d+", rf"\g<1>{seed}", text)
    text += ("\nvariable mt equal mass(all)\nvariable mz equal xcm(all,z)\n"
             f"thermo_style custom step atoms v_mt v_mz\nthermo {steps}\nrun {steps} upto\n")
    with tempfile.TemporaryDirectory() as work:
        shutil.copytree(folder, work, dirs_exist_ok=True)
        Path(work, "in.side").write_text(text)
        subprocess.run(["liggghts", "-in", "in.side", "-log", "log.side"], cwd=work,
                       stdout=subprocess.DEVNULL, check=True)
        log = Path(work, "log.side").read_text()
    rows = re.findall(rf"^\s+{steps}\s+(\d+)\s+(\S+)\s+(\S+)\s*$", log, re.MULTILINE)
    count, mass, height = rows[-1]
    return int(count), float(mass), float(height)


def fragdem_outcome(case_path: Path, steps: int, seed: int) -> tuple[int, float, float]:
    data = tomllib.loads(case_path.read_text())
    for group in data.get("particles", []):
        if "insert" in group:
            group["insert"]["seed"] = seed
    for feed in data.get("feeds", []):
        feed["seed"] = seed
    data["simulation"]["steps"] = steps
    simulation, _ = fragdem.build_simulation(parse_case(data, base_dir=case_path.parent),
                                             with_outputs=False)
    if steps > 1:       # (LIGGGHTS inserts at step 1, fragdem's [[particles]] at step 0)
        simulation.run(steps, progress=False)
    particles = simulation.particles
    mass = float(particles.masses.sum())
    height = float(np.sum(particles.masses * particles.positions[:, 2]) / mass)
    return particles.count, mass, height


def main(root: Path, names: list[str]):
    for name in names or list(TUTORIALS):
        deck, steps = TUTORIALS[name]
        folder = root / name
        with tempfile.TemporaryDirectory() as out:
            case_path = convert_deck(folder / deck, out).case_path
            results = {"fragdem": [fragdem_outcome(case_path, steps, seed) for seed in (1, 2, 3)],
                       "LIGGGHTS": [liggghts_outcome(folder, deck, steps, seed)
                                    for seed in LIGGGHTS_SEEDS]}
        for code, rows in results.items():
            values = np.array(rows, dtype=float)
            print(f"{name} step {steps} {code}: particles {values[:, 0].mean():.0f} "
                  f"(spread {np.ptp(values[:, 0]):.0f}), mass {values[:, 1].mean():.4g} kg "
                  f"(spread {np.ptp(values[:, 1]):.2g}), centre of mass z "
                  f"{values[:, 2].mean():.4f} m (spread {np.ptp(values[:, 2]):.4f})")


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2:])
