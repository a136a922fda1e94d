"""Transfer chute: lumps fed onto an inclined chute, thrown onto an impact plate, degraded.

What it does
------------
The geometry is two STL files in examples/geometry/ (in millimetres), written with trimesh by
:func:`write_geometry` when they are missing (``--rewrite-geometry`` writes them again):

* ``chute.stl``: an inclined trough (40 degrees, 0.60 m long, 0.12 m wide, 60 mm side walls,
  a back plate at the feed end);
* ``impact_plate.stl``: a steep deflector plate (73 degrees) in front of the chute's discharge.

Both are loaded with MeshWall.from_file(..., scale=1e-3) and added with add_mesh_wall. A Feed
operation inserts lumps at 1 kg/s above the top of the chute for 1.2 s; they slide and roll
down, fly off the end, hit the impact plate and fall out of the domain below it (removed and
counted in Simulation.lost_mass). The lumps can break (hertz/fragmentation/bruchmueller,
unresolved: each lump keeps its place and carries its fragment size distribution), so the run
also estimates the degradation at the transfer point.

Picture: side view of the particles on the chute and plate (coloured by speed), the mass flow
fed and discharged over time, and a histogram of the impact energies on the plate (per unit mass
of the lump, W_m = E/m) with the breakage threshold W_m,min.

Choices (all SI units)
----------------------
* Lumps: coal-like, diameter uniform 10-16 mm, density 1400 kg/m^3, Poisson's ratio 0.3, Young's
  modulus 5e7 Pa (real coal ~3e9: reduced for a 60x larger time step; the trajectories and the
  impact energies hardly depend on it). Restitution 0.4, friction 0.5 (lump-lump, lump-steel).
  Spheres without rolling resistance roll down the chute (faster than sliding lumps would).
* Breakage: breakage_e0_times_d = 4.8e-5 J m (a 12 mm lump breaks above W_m,min = 3.2 J/kg,
  a wall impact at 2.5 m/s), breakage_probability_param = 4.8e3 1/(J m) (half of the 12 mm
  lumps break at 5 m/s), breakage_size_param A = 30 %; unresolved, energy_dissipation_coeff 0.8.
* Steel chute and plate: density 7850, Young's modulus 2e11 Pa (the walls' modulus only enters
  the effective modulus, which the lumps' 5e7 Pa dominate), Poisson's ratio 0.3.
* Time step 1e-5 s: 7 % of the Rayleigh time of the 10 mm lumps (1.4e-4 s); a 4 m/s wall impact
  of a 10 mm lump takes ~28 steps. 1.8 s simulated (180,000 steps).
* Feed: 1 kg/s (~740 lumps/s), every 200 steps, initial velocity 1 m/s down the chute.
  ``--small``: 0.1 s of feed at 0.5 kg/s onto the lower end of the chute, 0.35 s in all.
* Domain: x in [-0.1, 1.0] m, y in [-0.2, 0.2] m, z in [-0.3, 0.8] m; lumps falling below
  z = -0.3 m (5 cm under the plate) leave it. Mass balance: fed = in the domain + left
  (exact: no fines ledger in the unresolved mode).

Run:  python examples/chute.py [--out DIR] [--small] [--rewrite-geometry]
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import fragdem
from fragdem.feed import Feed
from fragdem.insertion import BoxRegion, Uniform
from fragdem.mesh import MeshWall
from fragdem.outputs import ThermoWriter

NAME = "chute"
GEOMETRY = Path(__file__).resolve().parent / "geometry"
ANGLE = math.radians(40.0)        # chute inclination
CHUTE_LENGTH = 0.60               # m
CHUTE_TOP = 0.50                  # m, height of the floor at the feed end (x = 0)
WIDTH = 0.12                      # m
SIDE = 0.06                       # m, side wall height
PLATE_BOTTOM = (0.60, -0.25)      # (x, z) m
PLATE_TOP = (0.72, 0.15)
PLATE_WIDTH = 0.30
D_MIN, D_MAX = 10e-3, 16e-3
DENSITY = 1400.0
YOUNGS = 5e7
E0_TIMES_D = 4.8e-5
BETA = 4.8e3
TIMESTEP = 1e-5
DOMAIN = ((-0.1, -0.2, -0.3), (1.0, 0.2, 0.8))


def default_out() -> Path:
    return Path(__file__).resolve().parent / "output" / NAME


def _quad(vertices, faces, corners, divisions=(1, 1)):
    """Append a planar quad (corners in order) split into a grid of triangle pairs."""
    a, b, c, d = (np.asarray(p, float) for p in corners)
    nu, nv = divisions
    start = len(vertices)
    for i in range(nu + 1):
        for j in range(nv + 1):
            s, t = i / nu, j / nv
            vertices.append((1 - s) * (1 - t) * a + s * (1 - t) * b + s * t * c + (1 - s) * t * d)
    for i in range(nu):
        for j in range(nv):
            p = start + i * (nv + 1) + j
            q, r, s_ = p + nv + 1, p + nv + 2, p + 1
            faces += [(p, q, r), (p, r, s_)]


def chute_arrays():
    """Vertices [m] and triangles of the trough: floor, two side walls (60 mm, normal to the
    floor) and a vertical back plate (150 mm) at the feed end."""
    direction = np.array([math.cos(ANGLE), 0.0, -math.sin(ANGLE)])
    start = np.array([0.0, 0.0, CHUTE_TOP])
    end = start + CHUTE_LENGTH * direction
    up = np.array([math.sin(ANGLE), 0.0, math.cos(ANGLE)])        # normal of the floor
    half = np.array([0.0, 0.5 * WIDTH, 0.0])
    vertices, faces = [], []
    _quad(vertices, faces, [start - half, end - half, end + half, start + half], (12, 3))
    for side in (-half, half):
        _quad(vertices, faces, [start + side, end + side, end + side + SIDE * up,
                                start + side + SIDE * up], (12, 1))
    back = np.array([0.0, 0.0, 0.15])                             # vertical back plate
    _quad(vertices, faces, [start - half, start + half, start + half + back,
                            start - half + back], (3, 3))
    return np.array(vertices), np.array(faces)


def plate_arrays():
    bottom = np.array([PLATE_BOTTOM[0], 0.0, PLATE_BOTTOM[1]])
    top = np.array([PLATE_TOP[0], 0.0, PLATE_TOP[1]])
    half = np.array([0.0, 0.5 * PLATE_WIDTH, 0.0])
    vertices, faces = [], []
    _quad(vertices, faces, [bottom - half, top - half, top + half, bottom + half], (8, 6))
    return np.array(vertices), np.array(faces)


def write_geometry(folder=GEOMETRY):
    """Write chute.stl and impact_plate.stl (binary STL, millimetres) with trimesh."""
    import trimesh
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (vertices, faces) in (("chute", chute_arrays()), ("impact_plate", plate_arrays())):
        mesh = trimesh.Trimesh(vertices * 1e3, faces, process=False)
        path = folder / f"{name}.stl"
        mesh.export(path)
        paths.append(path)
    return paths


class Monitor(fragdem.Operation):
    """Every step: impact energies that completed on the plate; every ``every`` steps: fed
    and discharged mass."""

    def __init__(self, feed, every, plate_index, snapshot_time):
        self.feed, self.every, self.plate_index = feed, every, plate_index
        self.snapshot_time = snapshot_time
        self.snapshot = None       # (time, positions, velocities, radii) for the picture
        self.flow = []             # (time, fed mass, left mass, present mass)
        self.impacts = []          # (energy, mass) of the completed plate impacts

    def record_impacts(self, sim):
        particles = sim.particles
        if not particles.count or not particles.impact_completed.any():
            return
        energy = particles.wall_completed_energy[:, sim.mesh_walls.columns(self.plate_index)]
        rows, _ = np.nonzero(energy > 0.0)
        for row, value in zip(rows, energy[energy > 0.0]):
            self.impacts.append((float(value), float(particles.masses[row])))

    def __call__(self, sim):
        particles = sim.particles
        self.flow.append((sim.time, self.feed.inserted_mass, sim.lost_mass,
                          float(particles.masses.sum())))
        if self.snapshot is None and sim.time >= self.snapshot_time - 1e-12:
            self.snapshot = (sim.time, particles.positions.copy(), particles.velocities.copy(),
                             particles.radii.copy())


def build(small=False, threads=None, rewrite_geometry=False):
    if rewrite_geometry or not all((GEOMETRY / f"{n}.stl").is_file()
                                   for n in ("chute", "impact_plate")):
        write_geometry(GEOMETRY)
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, -9.81), threads=threads)
    sim.set_domain(*DOMAIN)
    sim.add_material("coal", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=0.3,
                     breakage_e0_times_d=E0_TIMES_D, breakage_probability_param=BETA,
                     breakage_size_param=30.0, energy_dissipation_coeff=0.8)
    sim.add_material("steel", density=7850.0, youngs_modulus=2e11, poissons_ratio=0.3)
    for a, b in (("coal", "coal"), ("coal", "steel"), ("steel", "steel")):
        sim.set_interaction(a, b, restitution=0.4, friction=0.5)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             unresolved_fragmentation=True, seed=11)
    sim.add_mesh_wall(MeshWall.from_file(GEOMETRY / "chute.stl", "steel", scale=1e-3,
                                         max_contacts=6))
    sim.add_mesh_wall(MeshWall.from_file(GEOMETRY / "impact_plate.stl", "steel", scale=1e-3))
    # full run: fed above the top of the chute; small run: above its lower end, so that lumps
    # reach the plate and leave the domain within 0.35 s
    x0 = 0.30 if small else 0.02
    floor_z = CHUTE_TOP - x0 * math.tan(ANGLE)          # the highest floor point below it
    region = BoxRegion((x0, -0.045, floor_z + 0.03), (x0 + 0.12, 0.045, floor_z + 0.11))
    feed = Feed(region, Uniform(D_MIN, D_MAX, basis="number"), "coal",
                mass_rate=0.5 if small else 1.0, velocity=(math.cos(ANGLE), 0.0, -math.sin(ANGLE)),
                every=200, seed=4, end_time=0.1 if small else 1.2)
    sim.add_operation(feed)
    return sim, feed


def plot(path, sim, monitor):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection, PolyCollection

    figure, (side, flow, histogram) = plt.subplots(
        1, 3, figsize=(14.0, 4.4), layout="constrained",
        gridspec_kw={"width_ratios": [1.25, 1.0, 1.0]})
    vertices, faces = chute_arrays()
    side.add_collection(PolyCollection(vertices[faces][:, :, [0, 2]], facecolors="0.75",
                                       edgecolors="none"))
    side.plot([PLATE_BOTTOM[0], PLATE_TOP[0]], [PLATE_BOTTOM[1], PLATE_TOP[1]],
              color="tab:brown", lw=3, solid_capstyle="butt")
    snapshot_time, positions, velocities, radii = monitor.snapshot
    speed = np.linalg.norm(velocities, axis=1)
    order = np.argsort(positions[:, 1])
    d = 2.0 * radii[order]
    circles = EllipseCollection(d, d, 0.0, units="xy", offsets=positions[order][:, [0, 2]],
                                offset_transform=side.transData, cmap="plasma",
                                edgecolors="k", linewidths=0.15)
    circles.set_array(speed[order])
    circles.set_clim(0.0, max(4.0, float(speed.max()) if speed.size else 4.0))
    side.add_collection(circles)
    figure.colorbar(circles, ax=side, label="speed [m/s]", shrink=0.8)
    side.set_xlim(-0.05, 0.85)
    side.set_ylim(-0.32, 0.7)
    side.set_aspect("equal")
    side.set_xlabel("x [m]")
    side.set_ylabel("z [m]")
    side.set_title(f"side view at t = {snapshot_time:.2f} s (chute.stl, impact_plate.stl)",
                   fontsize="small")
    table = np.array(monitor.flow)
    t = table[:, 0]
    coarse = table[::10] if len(table) > 40 else table          # 50 ms intervals
    middle, dt = 0.5 * (coarse[1:, 0] + coarse[:-1, 0]), np.diff(coarse[:, 0])
    flow.step(middle, np.diff(coarse[:, 1]) / dt, where="mid", color="tab:green", label="fed")
    flow.step(middle, np.diff(coarse[:, 2]) / dt, where="mid", color="tab:red",
              label="discharged below the plate")
    flow.plot(t, table[:, 3], color="tab:blue", ls="--", label="hold-up [kg]")
    flow.set_xlabel("time [s]")
    flow.set_ylabel("mass flow [kg/s]  /  hold-up [kg]")
    flow.grid(alpha=0.3)
    flow.legend(fontsize="small")
    balance = table[-1, 1] - table[-1, 2] - table[-1, 3]
    flow.set_title(f"fed {table[-1, 1]:.3f} kg = present {table[-1, 3]:.3f} + left "
                   f"{table[-1, 2]:.3f} (diff {balance:.1e})", fontsize="small")
    if monitor.impacts:
        impacts = np.array(monitor.impacts)
        specific = impacts[:, 0] / impacts[:, 1]
        bins = np.geomspace(max(specific.min(), 1e-3), specific.max() * 1.01, 30)
        histogram.hist(specific, bins=bins, color="tab:purple", alpha=0.8)
        threshold = E0_TIMES_D / (DENSITY * math.pi / 6.0 * ((D_MIN + D_MAX) / 2) ** 4)
        histogram.axvline(threshold, color="k", ls=":", label=f"W_m,min of a 13 mm lump "
                          f"({threshold:.1f} J/kg)")
        histogram.set_xscale("log")
        histogram.legend(fontsize="small")
    histogram.set_xlabel("impact energy per mass on the plate W_m = E/m [J/kg]")
    histogram.set_ylabel("impacts")
    histogram.grid(alpha=0.3)
    histogram.set_title(f"{len(monitor.impacts)} plate impacts; {len(sim.breakage_events)} lumps "
                        f"fragmented", fontsize="small")
    figure.savefig(path, dpi=75)
    plt.close(figure)


def main(out=None, small=False, threads=1, quiet=False, rewrite_geometry=False) -> dict:
    out = Path(out) if out is not None else default_out()
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    sim, feed = build(small, threads, rewrite_geometry)
    monitor = Monitor(feed, 500, plate_index=1, snapshot_time=0.3 if small else 0.9)
    sim.add_operation(monitor)
    sim.stages.append(monitor.record_impacts)
    sim.add_operation(ThermoWriter(out / "thermo.csv", every=500, wall_loads=True))
    steps = int(round((0.35 if small else 1.8) / TIMESTEP))
    sim.run(steps, progress=None if not quiet else False)
    png = out / f"{NAME}.png"
    plot(png, sim, monitor)
    present = float(sim.particles.masses.sum())
    result = {"simulation": sim, "png": png, "inserted_mass": feed.inserted_mass,
              "present_mass": present, "left_mass": sim.lost_mass,
              "inserted_count": feed.inserted_count, "present_count": sim.particles.count,
              "left_count": sim.lost_count, "impacts": np.array(monitor.impacts),
              "flow": np.array(monitor.flow), "wall_seconds": time.perf_counter() - started}
    if not quiet:
        print(f"fed {feed.inserted_count} lumps ({feed.inserted_mass:.4f} kg); present "
              f"{sim.particles.count} ({present:.4f} kg); left {sim.lost_count} "
              f"({sim.lost_mass:.4f} kg); {len(monitor.impacts)} plate impacts; "
              f"{len(sim.breakage_events)} lumps fragmented; "
              f"{result['wall_seconds']:.0f} s; picture: {png}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None,
                        help=f"output folder (default examples/output/{NAME}/)")
    parser.add_argument("--small", action="store_true", help="tiny run (smoke test)")
    parser.add_argument("--threads", type=int, default=1,
                        help="numba threads (default 1: faster than 2 for these few hundred "
                        "particles, where starting the parallel kernels costs more than they "
                        "save)")
    parser.add_argument("--rewrite-geometry", action="store_true",
                        help="write examples/geometry/*.stl again")
    arguments = parser.parse_args()
    main(arguments.out, arguments.small, arguments.threads,
         rewrite_geometry=arguments.rewrite_geometry)
