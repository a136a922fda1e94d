"""The settled-bed case (benchmarks/settled_bed/, model hertz) as a case file, for
``fragdem run`` on one or several MPI ranks:

    python benchmarks/settle_to_case.py DATAFILE OUTDIR [--steps 1000]
    fragdem run OUTDIR/case.toml                  # one process
    mpirun -n 2 fragdem run OUTDIR/case.toml      # two MPI ranks (pip install "fragdem[mpi]")

Writes OUTDIR/particles.csv (from the LIGGGHTS data file) and OUTDIR/case.toml: the settings
of benchmarks/settle.py (Hertz + tangential history, five plane walls, gravity, time step
1e-5 s, skin 0.2 mm), thermo every 100 steps, no VTK and no checkpoints (not supported on
several ranks yet).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from settle import read_lammps_data

CASE = """\
# the settled-bed benchmark (benchmarks/settled_bed/), model hertz
[simulation]
timestep = 1e-5
gravity = [0.0, 0.0, -9.81]
skin = 2e-4
steps = {steps}

[contact_model]
normal = "hertz"
tangential = "history"

[[materials]]
name = "glass"
density = {density!r}
youngs_modulus = 1e7
poissons_ratio = 0.3

[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5

[[walls]]
type = "box"
lower = {lower}
upper = {upper}
material = "glass"
open_top = true

[[particles]]
material = "glass"
file = "particles.csv"

[output]
directory = "output"
vtk_every = 0
thermo_every = 100
checkpoint_every = 0
"""


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("outdir")
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args(argv)
    from fragdem.io.particle_table import write_particle_table
    positions, radii, density, lower, upper = read_lammps_data(args.data)
    out = Path(args.outdir)
    out.mkdir(parents=True, exist_ok=True)
    ids = np.arange(1, positions.shape[0] + 1)
    write_particle_table(out / "particles.csv", {"id": ids, "positions": positions,
                                                 "radius": radii})
    (out / "case.toml").write_text(CASE.format(
        steps=args.steps, density=float(density), lower=[float(x) for x in lower],
        upper=[float(x) for x in upper]), encoding="utf-8")
    print(out / "case.toml")


if __name__ == "__main__":
    main()
