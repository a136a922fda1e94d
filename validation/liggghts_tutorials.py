"""LIGGGHTS tutorials converted by ``fragdem convert`` and run side by side with LIGGGHTS 3.8.

    python validation/liggghts_tutorials.py TUTORIALS_FOLDER [NAME ...]
    python validation/liggghts_tutorials.py TUTORIALS_FOLDER --status

TUTORIALS_FOLDER holds the LIGGGHTS-PUBLIC folders ``examples/LIGGGHTS/Tutorials_public/*``
(packing, meshGran, movingMeshGran, ...). Each deck of TUTORIALS is converted and run by
fragdem, and run by ``liggghts`` (on the PATH) up to the same step with a thermo line of the
particle count, mass and centre-of-mass height added, each with three insertion seeds.
Printed: the mean and the spread (max - min) over the seeds of each code.

``--status``: every sphere tutorial (SPHERE_TUTORIALS), whether it converts, and whether the
case builds and runs STATUS_STEPS steps, with the reason where not.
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
             "movingMeshGran": ("in.movingMeshGran", 8000),
             "heatTransfer_1": ("in.heatGran", 20000)}
#: the decks of the public tutorials whose particles are spheres
SPHERE_TUTORIALS = (
    "packing/in.packing", "contactModels/in.newModels", "contactModels/in.oldModels",
    "cohesion/in.cohesion", "cohesion/in.noCohesion", "hysteresis/in.hysteresis",
    "hysteresis/in.noHysteresis", "meshGran/in.meshGran", "movingMeshGran/in.movingMeshGran",
    "conveyor/in.conveyor", "insert_stream/in.insert_stream",
    "insert_stream/in.insert_stream_reset_timestep", "chute_wear/in.chute_wear",
    "heatTransfer_1/in.heatGran", "heatTransfer_2/in.heatGran",
    "hydrogel_multicontact/in.hydrogel_default",
    "hydrogel_multicontact/in.hydrogel_multicontact", "mesh_tet/in.mesh_tet",
    "ParScale/heatTransferBed_paScal/in.liggghts",
    "ParScale/fluidizedBedTempParScale/in.liggghts_init",
    "ParScale/fluidizedBedTempParScale/in.liggghts_run",
    "ParScale/fluidizedBedTempParScale/in.DEM")
#: steps each converted sphere tutorial runs for --status
STATUS_STEPS = 300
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


def status(root: Path):
    """Whether each sphere tutorial converts, builds and runs STATUS_STEPS steps."""
    import warnings
    from fragdem.convert import DeckError
    for deck in SPHERE_TUTORIALS:
        with tempfile.TemporaryDirectory() as out:
            try:
                result = convert_deck(root / deck, out)
            except (DeckError, OSError) as error:
                print(f"{deck}: converts no: {error}")
                continue
            untranslated = len(result.untranslated)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    simulation, _ = fragdem.build_simulation(fragdem.load_case(result.case_path),
                                                             with_outputs=False)
                    simulation.run(STATUS_STEPS, progress=False)
            except fragdem.ValidationError as error:
                print(f"{deck}: converts yes ({untranslated} untranslated), runs no: {error}")
                continue
            print(f"{deck}: converts yes ({untranslated} untranslated), runs yes "
                  f"({simulation.particles.count} particles at step {simulation.step})")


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
    if sys.argv[2:] == ["--status"]:
        status(Path(sys.argv[1]))
    else:
        main(Path(sys.argv[1]), sys.argv[2:])
