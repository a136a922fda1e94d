"""Laboratory ball mill: steel balls grinding a brittle ore; power draw and size distribution.

What it does
------------
A lined mill drum (a MeshWall: 48-sided cylinder with end caps from trimesh.creation.cylinder
plus eight low lifter bars) turns at 75 % of the critical speed (fragdem.motion.Rotation). It
holds a charge of steel balls (a material without breakage properties: never breaks) and ore
particles that break after Bruchmueller in the UNRESOLVED mode: every ore particle stays one
sphere and carries the size distribution of its fragments (6 halving classes d/2 ... d/64) and
its Sauter diameter, refined at every further impact that raises its breakage probability.

Reported:
* the power the drive delivers, P = -T . omega, from the mill's wall loads
  (Simulation.wall_loads(), written by ThermoWriter(wall_loads=True) as mesh_mill_power),
  checked against the torque the charge's weight exerts about the axis, P_cg = -omega .
  sum(r_i x m_i g) (in steady state the drive torque balances the charge's gravity torque: the
  "torque-arm" estimate of mill power, here evaluated from the actual charge);
* the ore size distribution over time (ore only: the balls are left out), written as a fragdem
  PSD table (ore_psd.csv, ``fragdem plot psd`` reads it).

Why the unresolved mode: in a mill each ore particle is hit hundreds of times. Resolved
fragmentation would replace it by ever smaller spheres: the particle count explodes and the
time step (limited by the Rayleigh time of the smallest fragment) collapses, so a mill run
stops being feasible after a few breakage generations. The unresolved mode keeps the particle
count and the time step fixed and gives the product PSD directly; the price is that fragments
do not move separately (the fines do not percolate, the bed's volume does not change).

Choices (all SI units)
----------------------
* Mill: inner diameter 0.30 m, length 0.08 m, eight lifters 8 mm high, 15 mm wide. Critical
  speed sqrt(g / R) = 8.1 rad/s; 75 %: 6.07 rad/s (58 rpm). Liner: steel.
* Balls: 66 of 30 mm steel (7.3 kg, ~27 % of the mill volume as bulk), density 7850 kg/m^3,
  Poisson's ratio 0.3, Young's modulus 1e9 Pa (real 2e11: reduced 200x so that a ball-ball
  contact lasts ~45 time steps; the ball dynamics and the impact energies hardly depend on it).
* Ore: limestone-like, 330 particles of 8-12 mm (0.48 kg), density 2700 kg/m^3, Poisson's
  ratio 0.25, Young's modulus 5e7 Pa (reduced from ~5e10). Breakage: breakage_e0_times_d =
  4.5e-6 J m (a 10 mm particle needs 0.45 mJ in one contact: hit by a ball at ~0.8 m/s),
  breakage_probability_param = 3.5e4 1/(J m), breakage_size_param A = 50 % (finest possible
  product t10 = 50 %), energy_dissipation_coeff = 0.8 (a fragmenting impact rebounds with 80 %
  of its speed).
* Interactions: restitution 0.5 (ball-ball 0.6), friction 0.5.
* Time step 1.5e-5 s: 9 % of the Rayleigh time of the 8 mm ore (1.6e-4 s), 7 % of that of the
  balls (2.3e-4 s); the shortest contact (two 8 mm ore particles at 2 m/s) takes 26 steps, a
  ball-ball contact ~45. Unresolved fragments are not spheres: they do not limit the time step.
* Duration 3 s (~3 revolutions, 200,000 steps); the first ~0.5 s the charge falls from its
  initial lattice and takes its operating shape. ``--small``: fewer particles for 0.2 s.

Run:  python examples/ball_mill.py [--out DIR] [--small]
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

import fragdem
from fragdem.io.plots import read_psd_table
from fragdem.io.thermo import read_thermo
from fragdem.motion import Rotation
from fragdem.outputs import PSDWriter, ThermoWriter

NAME = "ball_mill"
MILL_RADIUS = 0.15
MILL_LENGTH = 0.08
SECTIONS = 48
LIFTERS = 8
LIFTER_HEIGHT = 0.008
LIFTER_WIDTH = 0.015
BALL_DIAMETER = 0.030
ORE_MIN, ORE_MAX = 8e-3, 12e-3
GRAVITY = 9.81
OMEGA = 0.75 * math.sqrt(GRAVITY / MILL_RADIUS)
TIMESTEP = 1.5e-5
CLASSES = 6                      # fragment_size_classes of the unresolved PSD


def default_out() -> Path:
    return Path(__file__).resolve().parent / "output" / NAME


def mill_mesh(radius=MILL_RADIUS, length=MILL_LENGTH):
    """Closed cylinder along y with lifter bars (vertices, triangles)."""
    import trimesh
    parts = [trimesh.creation.cylinder(radius=radius, height=length, sections=SECTIONS)]
    for k in range(LIFTERS):
        angle = 2.0 * math.pi * (k + 0.5) / LIFTERS
        bar = trimesh.creation.box(extents=(LIFTER_HEIGHT + 0.004, LIFTER_WIDTH, length))
        transform = trimesh.transformations.rotation_matrix(angle, (0.0, 0.0, 1.0))
        centre = radius - 0.5 * LIFTER_HEIGHT + 0.002
        transform[:3, 3] = (centre * math.cos(angle), centre * math.sin(angle), 0.0)
        bar.apply_transform(transform)
        parts.append(bar)
    mesh = trimesh.util.concatenate(parts)
    vertices = np.asarray(mesh.vertices)[:, [0, 2, 1]]
    vertices[:, 2] *= -1.0
    return vertices, np.asarray(mesh.faces)


def lattice(spacing, length, z_top, margin):
    r_free = MILL_RADIUS * math.cos(math.pi / SECTIONS) - LIFTER_HEIGHT - margin
    xs = np.arange(-r_free, r_free + 1e-9, spacing)
    ys = np.arange(-0.5 * length + margin, 0.5 * length - margin + 1e-9, spacing)
    zs = np.arange(-r_free, z_top, spacing)
    grid = np.array([(x, y, z) for x in xs for y in ys for z in zs])
    return grid[np.hypot(grid[:, 0], grid[:, 2]) < r_free]


def build(small=False, threads=None):
    length = 0.04 if small else MILL_LENGTH
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, -GRAVITY), threads=threads)
    sim.add_material("ore", density=2700.0, youngs_modulus=5e7, poissons_ratio=0.25,
                     breakage_e0_times_d=4.5e-6, breakage_probability_param=3.5e4,
                     breakage_size_param=50.0, energy_dissipation_coeff=0.8)
    sim.add_material("ball", density=7850.0, youngs_modulus=1e9, poissons_ratio=0.3)
    sim.add_material("liner", density=7850.0, youngs_modulus=1e9, poissons_ratio=0.3)
    for a, b, e in (("ore", "ore", 0.5), ("ore", "ball", 0.5), ("ore", "liner", 0.5),
                    ("ball", "ball", 0.6), ("ball", "liner", 0.6), ("liner", "liner", 0.6)):
        sim.set_interaction(a, b, restitution=e, friction=0.5)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             unresolved_fragmentation=True,
                                             fragment_size_classes=CLASSES, seed=5)
    sim.add_mesh_wall(mill_mesh(MILL_RADIUS, length), "liner", name="mill", max_contacts=6,
                      motion=Rotation((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), OMEGA))
    rng = np.random.default_rng(2)
    # balls: a lattice in the lower part; ore: a finer lattice above and between the columns
    balls = lattice(1.08 * BALL_DIAMETER, length, -0.02 if small else 0.04, 0.55 * BALL_DIAMETER)
    ore = lattice(1.08 * ORE_MAX, length, 0.12, 0.6 * ORE_MAX)
    clear = np.min(np.linalg.norm(ore[:, None, :] - balls[None, :, :], axis=2), axis=1) \
        > 0.5 * BALL_DIAMETER + 0.55 * ORE_MAX
    ore = ore[clear & (ore[:, 2] > balls[:, 2].min())]
    ore = ore[: (120 if small else 330)]
    sim.add_particles(balls, 0.5 * BALL_DIAMETER, "ball")
    sim.add_particles(ore, 0.5 * rng.uniform(ORE_MIN, ORE_MAX, len(ore)), "ore")
    return sim, length


def ore_psd_edges():
    """Log-spaced diameter classes from below the finest unresolved class to the feed top."""
    finest = ORE_MIN / 2.0 ** (CLASSES + 0.5)
    return np.concatenate([[0.0], np.geomspace(finest, ORE_MAX * 1.0001, 25)])


class GravityTorque(fragdem.Operation):
    """Power the drive needs to hold the charge's centre of gravity where it is:
    P_cg = -omega . sum(r_i x m_i g) (about the mill axis through the origin)."""

    def __init__(self, every):
        self.every = every
        self.rows = []

    def __call__(self, sim):
        particles = sim.particles
        torque = np.cross(particles.positions, particles.masses[:, None] * sim.gravity).sum(0)
        self.rows.append((sim.time, -float(torque[1]) * OMEGA))


def plot(path, thermo, gravity_rows, psd_csv, settle_time):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    time_, power = thermo["time"], thermo["mesh_mill_power"]
    figure, (left, right) = plt.subplots(1, 2, figsize=(11.0, 4.3), layout="constrained")
    window = max(1, len(power) // 40)
    smooth = np.convolve(power, np.ones(window) / window, mode="same")
    steady = time_ >= settle_time
    left.plot(time_, power, color="tab:blue", alpha=0.3, lw=0.7, label="drive power -T.omega")
    left.plot(time_[window:-window], smooth[window:-window], color="tab:blue",
              label=f"running mean ({window * (time_[1] - time_[0]) * 1e3:.0f} ms)")
    gravity = np.array(gravity_rows)
    g_smooth = np.convolve(gravity[:, 1], np.ones(window) / window, mode="same")
    left.plot(gravity[window:-window, 0], g_smooth[window:-window], "--", color="tab:orange",
              label="charge gravity torque x omega (running mean)")
    mean = float(power[steady].mean())
    left.axhline(mean, color="k", lw=0.8, ls=":")
    left.axvspan(0.0, settle_time, color="0.9")
    left.text(0.5 * settle_time, 0.97, "start-up", transform=left.get_xaxis_transform(),
              ha="center", va="top", fontsize="small")
    left.set_xlabel("time [s]")
    left.set_ylabel("power [W]")
    left.set_title(f"power draw: mean {mean:.1f} W after {settle_time:g} s "
                   f"({60 * OMEGA / (2 * math.pi):.0f} rpm)", fontsize="small")
    left.grid(alpha=0.3)
    left.legend(fontsize="small", loc="lower right")
    times, edges, fractions = read_psd_table(psd_csv)
    cumulative = np.cumsum(fractions, axis=1)
    colours = plt.get_cmap("viridis")
    picked = np.unique(np.linspace(0, len(times) - 1, min(6, len(times))).round().astype(int))
    for k in picked:
        right.plot(edges[1:] * 1e3, cumulative[k], marker=".",
                   color=colours(k / max(len(times) - 1, 1)), label=f"t = {times[k]:.1f} s")
    right.set_xscale("log")
    right.set_xlabel("size [mm]")
    right.set_ylabel("cumulative mass fraction finer (ore)")
    right.set_ylim(-0.02, 1.02)
    right.grid(alpha=0.3, which="both")
    right.legend(fontsize="small", loc="upper left")
    right.set_title("ore size distribution (unresolved fragmentation, classes d/2 ... d/64)",
                    fontsize="small")
    figure.savefig(path, dpi=85)
    plt.close(figure)


def main(out=None, small=False, threads=1, quiet=False) -> dict:
    out = Path(out) if out is not None else default_out()
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    sim, length = build(small, threads)
    duration = 0.2 if small else 3.0
    settle = 0.05 if small else 0.8
    every = 100 if small else 500                              # 7.5 ms
    ball_count = int(np.count_nonzero(sim.particles.material == sim.materials.index("ball")))
    ore_mass = float(sim.particles.masses[sim.particles.material
                                          == sim.materials.index("ore")].sum())
    sim.add_operation(ThermoWriter(out / "thermo.csv", every=every, wall_loads=True))
    gravity = sim.add_operation(GravityTorque(every))
    # the product PSD of the ore only (the balls are another material)
    sim.add_operation(PSDWriter(out / "ore_psd.csv", every=every * (4 if small else 40),
                                edges=ore_psd_edges(), materials=["ore"]))
    steps = int(round(duration / TIMESTEP))
    if not quiet:
        print(f"{ball_count} balls, {sim.particles.count - ball_count} ore particles "
              f"({ore_mass:.3g} kg), {steps} steps; {sim.timestep_report(impact_speed=2.0)}")
    sim.run(steps, progress=None if not quiet else False)
    thermo = read_thermo(out / "thermo.csv")
    png = out / f"{NAME}.png"
    plot(png, thermo, gravity.rows, out / "ore_psd.csv", settle)
    steady = thermo["time"] >= settle
    gravity_rows = np.array(gravity.rows)
    result = {"simulation": sim, "png": png, "thermo": thermo,
              "mean_power": float(thermo["mesh_mill_power"][steady].mean()),
              "mean_gravity_power": float(gravity_rows[gravity_rows[:, 0] >= settle, 1].mean()),
              "psd": read_psd_table(out / "ore_psd.csv"), "ore_mass": ore_mass,
              "ball_count": ball_count, "wall_seconds": time.perf_counter() - started}
    if not quiet:
        particles = sim.particles
        ore = particles.material == sim.materials.index("ore")
        sauter = np.average(particles.d_sauter[ore], weights=particles.masses[ore])
        print(f"mean power after {settle} s: {result['mean_power']:.2f} W (charge gravity "
              f"torque x omega: {result['mean_gravity_power']:.2f} W); ore fragmented: "
              f"{int(np.count_nonzero(particles.fragmented[ore]))} of {int(ore.sum())}; "
              f"mass-weighted Sauter diameter {1e3 * sauter:.2f} mm; "
              f"lost {sim.lost_count}; {result['wall_seconds']:.0f} s; picture: {png}")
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
