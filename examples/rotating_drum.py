"""Rotating drum with lifters, filled with weak granules that break as they cascade.

What it does
------------
A steel drum (a triangle mesh: a 48-sided cylinder with end caps from
trimesh.creation.cylinder plus six lifter bars, all one fragdem MeshWall) turns about its
horizontal axis (fragdem.motion.Rotation) at 75 % of the critical speed. It holds a bed of weak
granules; the lifters carry them up, they cascade and cataract down the bed surface, and the
impacts break some of them (model hertz/fragmentation/bruchmueller, resolved: a broken granule
is replaced by fragment spheres, which can break again while they are larger than
min_breakage_diameter).

Picture: side view (along the drum axis) of the particles at the end, coloured by diameter, with
the drum and lifter outline; and the number of breakage events and of particles over time.
The output folder also gets thermo.csv (with the drum's wall load columns), events.csv and
psd.csv, so ``fragdem plot thermo|power|events|psd DIR`` work on it.

Choices (all SI units)
----------------------
* Drum: diameter 0.30 m, length 0.06 m (a slice 4 granules long; the end caps rotate with the
  drum), six lifters 23 mm high and 12 mm wide. Critical speed omega_c = sqrt(g / R) = 8.1
  rad/s (77 rpm); running at 75 %: 6.07 rad/s (58 rpm), one revolution in 1.04 s.
* Granules: weak agglomerates (fertiliser granules, green pellets), diameter uniform in
  12-18 mm, density 1800 kg/m^3, Poisson's ratio 0.25, Young's modulus 5e7 Pa (real granules are
  ~10x stiffer; softer contacts allow a larger time step and change the contact duration, not
  the impact energies). Restitution 0.4, friction 0.6 (granule-granule and granule-steel).
* Breakage: breakage_e0_times_d = 2e-5 J m (a 15 mm granule needs 1.3 mJ, i.e. a wall impact
  at 0.9 m/s, a head-on granule-granule impact at 1.3 m/s: the speeds of the cascade),
  breakage_probability_param = 2e4 1/(J m), breakage_size_param A = 30 %.
* Fragmentation: resolved, max_fragments = 6 (smallest fragment ~0.34 d), fines lumped (mass
  conserved), min_breakage_diameter = 10 mm (fragments below 10 mm do not break again: this
  bounds the smallest sphere at ~3.4 mm and with it the time step), interval 20 steps, growth
  0.03 (seed defaults).
* Time step 9e-6 s: 16 % of the Rayleigh time of the smallest possible fragment (3.4 mm,
  5.6e-5 s), 5 % of that of the 12 mm feed. 2.5 s of rotation (278,000 steps);
  ``--small``: a thinner drum slice (one granule layer) for 0.15 s.
* Filling: a lattice in the lower half of the drum (no overlaps), which falls into a bed in the
  first ~0.2 s while the drum already turns.

Run:  python examples/rotating_drum.py [--out DIR] [--small]
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import fragdem
from fragdem.motion import Rotation, rotation_matrix
from fragdem.outputs import EventWriter, PSDWriter, ThermoWriter

NAME = "rotating_drum"
DRUM_RADIUS = 0.15           # m
DRUM_LENGTH = 0.06           # m
SECTIONS = 48
LIFTERS = 6
LIFTER_HEIGHT = 0.023        # m, radial, inside the shell
LIFTER_WIDTH = 0.012         # m
D_MIN, D_MAX = 12e-3, 18e-3  # m, feed diameters
DENSITY = 1800.0
YOUNGS = 5e7
GRAVITY = 9.81
OMEGA = 0.75 * math.sqrt(GRAVITY / DRUM_RADIUS)   # rad/s, 75 % of critical
TIMESTEP = 9e-6
RECORD_EVERY = 1000          # steps (9 ms)


def default_out() -> Path:
    return Path(__file__).resolve().parent / "output" / NAME


def drum_mesh(radius=DRUM_RADIUS, length=DRUM_LENGTH):
    """Vertices and triangles of the drum: closed cylinder (axis y) plus lifter bars."""
    import trimesh
    parts = [trimesh.creation.cylinder(radius=radius, height=length, sections=SECTIONS)]
    for k in range(LIFTERS):
        angle = 2.0 * math.pi * k / LIFTERS
        bar = trimesh.creation.box(extents=(LIFTER_HEIGHT + 0.004, LIFTER_WIDTH, length))
        transform = trimesh.transformations.rotation_matrix(angle, (0.0, 0.0, 1.0))
        centre = radius - 0.5 * LIFTER_HEIGHT + 0.002      # outer face 2 mm behind the shell
        transform[:3, 3] = (centre * math.cos(angle), centre * math.sin(angle), 0.0)
        bar.apply_transform(transform)
        parts.append(bar)
    mesh = trimesh.util.concatenate(parts)
    vertices = np.asarray(mesh.vertices)[:, [0, 2, 1]]     # cylinder axis z -> drum axis y
    vertices[:, 2] *= -1.0                                  # keep the triangles right-handed
    return vertices, np.asarray(mesh.faces)


def outline(angle):
    """2-D outline (x, z) of the shell and of each lifter turned by ``angle`` about +y."""
    rotation = rotation_matrix((0.0, 1.0, 0.0), angle)
    phi = (np.arange(SECTIONS + 1) + 0.5) * 2.0 * math.pi / SECTIONS
    shell = np.column_stack([DRUM_RADIUS * np.cos(phi), np.zeros_like(phi),
                             -DRUM_RADIUS * np.sin(phi)])
    bars = []
    for k in range(LIFTERS):
        a = 2.0 * math.pi * k / LIFTERS
        radial = np.array([math.cos(a), 0.0, -math.sin(a)])
        tangent = np.array([-math.sin(a), 0.0, -math.cos(a)])
        inner = DRUM_RADIUS - LIFTER_HEIGHT
        half = 0.5 * LIFTER_WIDTH * tangent
        corners = [DRUM_RADIUS * radial - half, inner * radial - half, inner * radial + half,
                   DRUM_RADIUS * radial + half]
        bars.append(np.array(corners))
    return (shell @ rotation.T)[:, [0, 2]], [(bar @ rotation.T)[:, [0, 2]] for bar in bars]


def initial_bed(length, rng):
    """Lattice positions in the lower half of the drum (clear of shell, lifters and caps)."""
    spacing = 1.05 * D_MAX
    r_free = DRUM_RADIUS * math.cos(math.pi / SECTIONS) - LIFTER_HEIGHT - 0.6 * D_MAX
    xs = np.arange(-r_free, r_free + 1e-9, spacing)
    ys = np.arange(-0.5 * length + 0.55 * D_MAX, 0.5 * length - 0.55 * D_MAX + 1e-9, spacing)
    zs = np.arange(-r_free, 0.03, spacing)
    grid = np.array([(x, y, z) for x in xs for y in ys for z in zs])
    grid = grid[np.hypot(grid[:, 0], grid[:, 2]) < r_free]
    diameters = rng.uniform(D_MIN, D_MAX, len(grid))
    return grid, 0.5 * diameters


class Recorder(fragdem.Operation):
    """Time, particle count, breakage events and drum power every ``every`` steps."""

    def __init__(self, every):
        self.every = every
        self.rows = []

    def __call__(self, sim):
        self.rows.append((sim.time, sim.particles.count, len(sim.breakage_events),
                          sim.wall_loads()[0].power))


def build(small=False, threads=None):
    length = D_MAX * 1.1 if small else DRUM_LENGTH
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, -GRAVITY), threads=threads)
    sim.add_material("granule", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=0.25,
                     breakage_e0_times_d=2e-5, breakage_probability_param=2e4,
                     breakage_size_param=30.0)
    sim.add_material("steel", density=7850.0, youngs_modulus=2e11, poissons_ratio=0.3)
    for a, b in (("granule", "granule"), ("granule", "steel"), ("steel", "steel")):
        sim.set_interaction(a, b, restitution=0.4, friction=0.6)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             unresolved_fragmentation=False, max_fragments=6,
                                             min_breakage_diameter=10e-3, fines="lump",
                                             fragmentation_interval=20, growth_rate=0.03, seed=3)
    sim.add_mesh_wall(drum_mesh(DRUM_RADIUS, length), "steel", name="drum", max_contacts=6,
                      motion=Rotation((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), OMEGA))
    positions, radii = initial_bed(length, np.random.default_rng(1))
    sim.add_particles(positions, radii, "granule")
    return sim, length


def plot(path, sim, rows, length):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection
    from matplotlib.patches import Polygon

    figure, (side, history) = plt.subplots(1, 2, figsize=(10.5, 4.6), layout="constrained",
                                           gridspec_kw={"width_ratios": [1.0, 1.25]})
    shell, bars = outline(OMEGA * sim.time)
    side.add_patch(Polygon(shell, closed=True, fill=False, lw=1.5, color="0.3"))
    for bar in bars:
        side.add_patch(Polygon(bar, closed=True, color="0.55"))
    particles = sim.particles
    order = np.argsort(particles.positions[:, 1])          # far ones first
    diameters = 2e3 * particles.target_radii[order]
    circles = EllipseCollection(diameters * 1e-3, diameters * 1e-3, 0.0, units="xy",
                                offsets=particles.positions[order][:, [0, 2]],
                                offset_transform=side.transData, cmap="viridis",
                                edgecolors="k", linewidths=0.2)
    circles.set_array(diameters)
    circles.set_clim(0.3 * D_MIN * 1e3, D_MAX * 1e3)
    side.add_collection(circles)
    figure.colorbar(circles, ax=side, label="particle diameter [mm]", shrink=0.8)
    side.annotate("", xy=(0.45 * DRUM_RADIUS, 1.12 * DRUM_RADIUS),
                  xytext=(-0.45 * DRUM_RADIUS, 1.12 * DRUM_RADIUS),
                  arrowprops={"arrowstyle": "->", "connectionstyle": "arc3,rad=-0.15",
                              "color": "0.3"})
    side.text(0.0, 1.2 * DRUM_RADIUS, "rotation", ha="center", fontsize="small", color="0.3")
    side.set_xlim(-1.05 * DRUM_RADIUS, 1.05 * DRUM_RADIUS)
    side.set_ylim(-1.05 * DRUM_RADIUS, 1.28 * DRUM_RADIUS)
    side.set_aspect("equal")
    side.set_xlabel("x [m]")
    side.set_ylabel("z [m]")
    side.set_title(f"t = {sim.time:.2f} s, {60 * OMEGA / (2 * math.pi):.0f} rpm "
                   f"(75 % critical)", fontsize="small")
    table = np.array(rows)
    history.plot(table[:, 0], table[:, 2], color="tab:red", label="breakage events (total)")
    history.plot(table[:, 0], table[:, 1], color="tab:blue",
                 label="particles in the drum (feed + fragments)")
    history.set_xlabel("time [s]")
    history.set_ylabel("count")
    history.grid(alpha=0.3)
    history.legend(loc="upper left", fontsize="small")
    history.set_title(f"drum D = {2 * DRUM_RADIUS:.2f} m x {length:.3f} m, granules "
                      f"{D_MIN * 1e3:.0f}-{D_MAX * 1e3:.0f} mm", fontsize="small")
    figure.savefig(path, dpi=80)
    plt.close(figure)


def main(out=None, small=False, threads=1, quiet=False) -> dict:
    out = Path(out) if out is not None else default_out()
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    sim, length = build(small, threads)
    feed_count = sim.particles.count
    feed_mass = float(sim.particles.masses.sum())
    every = 200 if small else RECORD_EVERY
    recorder = sim.add_operation(Recorder(every))
    sim.add_operation(ThermoWriter(out / "thermo.csv", every=every, wall_loads=True))
    sim.add_operation(EventWriter(out / "events.csv"))
    sim.add_operation(PSDWriter(out / "psd.csv", every=20 * every))
    steps = int(round((0.15 if small else 2.5) / TIMESTEP))
    if not quiet:
        print(f"{feed_count} granules, {steps} steps; {sim.timestep_report(impact_speed=2.0)}")
    sim.run(steps, progress=None if not quiet else False)
    png = out / f"{NAME}.png"
    plot(png, sim, recorder.rows, length)
    particles = sim.particles
    radial = np.hypot(particles.positions[:, 0], particles.positions[:, 2])
    smallest = float(particles.radii.min())
    from fragdem.contact.hertz import rayleigh_time
    fraction = TIMESTEP / rayleigh_time(smallest, DENSITY, YOUNGS, 0.25)
    result = {"simulation": sim, "png": png, "feed_count": feed_count, "feed_mass": feed_mass,
              "rows": recorder.rows, "radial": radial, "length": length,
              "events": len(sim.breakage_events),
              "timestep_fraction_of_rayleigh": fraction,
              "wall_seconds": time.perf_counter() - started}
    if not quiet:
        print(f"t = {sim.time:.2f} s: {particles.count} particles, {result['events']} breakage "
              f"events; mass {particles.masses.sum():.6g} of {feed_mass:.6g} kg; smallest "
              f"sphere {2e3 * smallest:.2f} mm (dt = {100 * fraction:.0f} % of its Rayleigh "
              f"time); lost {sim.lost_count}; {result['wall_seconds']:.0f} s; picture: {png}")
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
    arguments = parser.parse_args()
    main(arguments.out, arguments.small, arguments.threads)
