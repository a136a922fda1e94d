"""Single-particle impact test: breakable spheres fired at a rigid steel plate.

What it does
------------
A lab impact tester (rotor impact tester, air gun, drop weight) fires single particles at a
rigid target at a set speed and counts how many break. Here ``per_speed`` spheres of one size
are fired at a steel plate (a fragdem PlaneWall) at each of ``speeds``; all spheres of the test
sit side by side, far enough apart (3 diameters) that they and their fragments do not meet, and
hit the plate in the same instant. Fragmentation is resolved (model
``hertz/fragmentation/bruchmueller``): a broken sphere is replaced by fragment spheres.

The simulated breakage fraction is compared with the closed form fragdem uses
(fragdem.fragmentation.calibration.breakage_probability_model, docs/physics.md):

    P = 1 - exp(-beta d (E - E0)),  E = 1/2 m v^2,  E0 = breakage_e0_times_d / d,

which is the Vogel & Peukert (2003) / Bruchmueller (2011) master curve

    P = 1 - exp(-f_mat x k (W_m - W_m,min))

with x = d, k = 1 impact, W_m = E/m = v^2/2 the mass-specific impact energy and, for one
particle size, f_mat = beta m [kg/(J m)] and x W_m,min = breakage_e0_times_d / m [J m/kg].
(fragdem keeps E0 d constant across sizes, Vogel-Peukert keep x W_m,min constant: the two
forms agree for a single size, which is what this test uses.)

Picture: left, the broken fraction against W_m (and the speed) with the closed form; right, the
cumulative mass distribution of the fragment spheres of the broken particles at three speeds
against the t10 = A p distribution the criterion asked for.

Choices (all SI units)
----------------------
* Particles: limestone-like, d = 8 mm, density 2650 kg/m^3, Poisson's ratio 0.25. Young's
  modulus 5e8 Pa instead of the real ~50 GPa: the impact energy (and so the breakage
  probability) does not depend on the stiffness, only the contact duration does (x 6.3 longer
  here), and the time step may be 6.3 x larger.
* Breakage parameters: breakage_e0_times_d = 1.0e-4 J m (threshold speed ~5.9 m/s for 8 mm:
  W_m,min = 17.7 J/kg), breakage_probability_param = 1500 1/(J m) (f_mat = 1.06 kg/(J m), 50 %
  broken at ~14 m/s), breakage_size_param A = 40 % (largest t10). These put the breakage curve in
  the 5-25 m/s range of lab impact testers.
* Plate: steel, density 7850, Young's modulus 2e11 Pa (real), Poisson's ratio 0.3; restitution
  0.5 and friction 0.5 against the particles (normal impact: the friction does not matter).
* Speeds: 4 to 24 m/s in 11 steps, 400 spheres per speed (4400 spheres); binomial 95 % error
  bars (Wilson) on the simulated fractions. ``--small``: 3 speeds x 16 spheres.
* Contact model: hertz/fragmentation/bruchmueller, resolved, max_fragments = 12 (the smallest
  fragment is then ~0.27 d), fines lumped into the smallest fragments (mass conserved),
  fragmentation_interval 20 (seed default), growth_rate 0.03 (seed default).
* Time step 2e-6 s: 4 % of the Rayleigh time of the 8 mm spheres (4.98e-5 s) and 15 % of that of
  the smallest fragments (~0.27 d); 40 steps per contact at 24 m/s (Hertz contact time
  8.1e-5 s). No gravity (it does nothing in 0.6 ms). 300 steps: the impact, the replacement at
  the next multiple of 20 steps and the growth of the fragments (~50 steps).

Run:  python examples/drop_weight.py [--out DIR] [--small]
Output: DIR/drop_weight.png, DIR/drop_weight.csv (speed, energy, tested, broken, model).
"""
from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np

import fragdem
from fragdem.fragmentation.calibration import breakage_probability_model
from fragdem.fragmentation.size_distribution import cumulative_mass_fraction_finer

NAME = "drop_weight"
DIAMETER = 8e-3              # m
DENSITY = 2650.0             # kg/m^3
YOUNGS = 5e8                 # Pa (reduced from ~5e10 for speed, see above)
POISSON = 0.25
E0_TIMES_D = 1.0e-4          # J m
BETA = 1500.0                # 1/(J m)
SIZE_PARAM = 40.0            # %
TIMESTEP = 2e-6              # s
STEPS = 300


def default_out() -> Path:
    return Path(__file__).resolve().parent / "output" / NAME


def build(speeds, per_speed, threads=None):
    """The simulation: ``per_speed`` spheres per speed on a square grid above one plate."""
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, 0.0), threads=threads)
    sim.add_material("limestone", density=DENSITY, youngs_modulus=YOUNGS, poissons_ratio=POISSON,
                     breakage_e0_times_d=E0_TIMES_D, breakage_probability_param=BETA,
                     breakage_size_param=SIZE_PARAM)
    sim.add_material("steel", density=7850.0, youngs_modulus=2e11, poissons_ratio=0.3)
    for other in ("limestone", "steel"):
        sim.set_interaction("limestone", other, restitution=0.5, friction=0.5)
    sim.set_interaction("steel", "steel", restitution=0.5, friction=0.5)
    sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                             unresolved_fragmentation=False, max_fragments=12,
                                             fines="lump", fragmentation_interval=20,
                                             growth_rate=0.03, seed=7)
    sim.add_wall(fragdem.PlaneWall(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                                   material="steel", name="plate"))
    radius = 0.5 * DIAMETER
    total = len(speeds) * per_speed
    side = math.ceil(math.sqrt(total))
    spacing = 3.0 * DIAMETER
    index = np.arange(total)
    positions = np.column_stack([(index % side) * spacing, (index // side) * spacing,
                                 np.full(total, 1.05 * radius)])
    speed_of = np.repeat(np.asarray(speeds, float), per_speed)
    velocities = np.column_stack([np.zeros((total, 2)), -speed_of])
    ids = sim.add_particles(positions, radius, "limestone", velocities=velocities)
    return sim, ids, speed_of


def wilson(broken, tested, z=1.96):
    """95 % Wilson score interval of a binomial fraction."""
    p = broken / tested
    centre = (p + z * z / (2 * tested)) / (1 + z * z / tested)
    half = z * np.sqrt(p * (1 - p) / tested + z * z / (4 * tested ** 2)) / (1 + z * z / tested)
    return centre - half, centre + half


def plot(path, speeds, tested, broken, t10_mean, fragment_psd):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mass = DENSITY * math.pi / 6.0 * DIAMETER ** 3
    energy = 0.5 * np.asarray(speeds) ** 2                       # W_m [J/kg]
    fraction = broken / tested
    low, high = wilson(broken, tested)
    curve_w = np.linspace(0.0, 1.05 * energy.max(), 400)
    curve_p = breakage_probability_model(curve_w * mass, DIAMETER, E0_TIMES_D, BETA)
    figure, (left, right) = plt.subplots(1, 2, figsize=(10.0, 4.2), layout="constrained")
    left.plot(curve_w, curve_p, "k-",
              label=r"closed form $1-\exp(-f_{mat}\,x\,k\,(W_m-W_{m,min}))$")
    left.errorbar(energy, fraction, yerr=[fraction - low, high - fraction], fmt="o",
                  color="tab:red", capsize=3, label=f"fragdem, {int(tested[0])} spheres per speed")
    left.axvline(E0_TIMES_D / mass, color="0.5", ls=":", lw=1)
    left.text(E0_TIMES_D / mass, 0.95, r" $W_{m,min}$", color="0.4", va="top")
    left.set_xlabel(r"mass-specific impact energy $W_m = v^2/2$ [J/kg]")
    left.set_ylabel("breakage fraction")
    left.set_ylim(-0.02, 1.02)
    left.grid(alpha=0.3)
    left.legend(loc="lower right", fontsize="small")
    top = left.secondary_xaxis("top", functions=(lambda w: np.sqrt(2 * np.maximum(w, 0)),
                                                 lambda v: 0.5 * v ** 2))
    top.set_xlabel("impact speed [m/s]")
    left.set_title(f"d = {DIAMETER * 1e3:g} mm, f_mat = {BETA * mass:.2f} kg/(J m), "
                   f"x W_m,min = {E0_TIMES_D / mass * 1e-0:.3g} J m/kg", fontsize="small")
    colours = plt.get_cmap("viridis")
    ratio = np.geomspace(0.01, 1.0, 200)
    for k, (v, sizes, masses) in enumerate(fragment_psd):
        if masses.sum() <= 0.0:
            continue
        colour = colours(0.9 * k / max(len(fragment_psd) - 1, 1))
        t10 = t10_mean[list(speeds).index(v)]
        order = np.argsort(sizes)
        finer = np.cumsum(masses[order]) / masses.sum()
        right.step(np.concatenate([[0.01], sizes[order] / DIAMETER, [1.0]]),
                   np.concatenate([[0.0], finer, [1.0]]), where="post", color=colour,
                   label=f"{v:g} m/s: fragment spheres")
        right.plot(ratio, cumulative_mass_fraction_finer(ratio, t10), "--", color=colour,
                   label=f"{v:g} m/s: t10 = A p = {100 * t10:.0f} % family")
    right.set_xscale("log")
    right.set_xlabel("fragment diameter / feed diameter")
    right.set_ylabel("cumulative mass fraction finer")
    right.set_xlim(0.01, 1.0)
    right.set_ylim(-0.02, 1.02)
    right.grid(alpha=0.3, which="both")
    right.legend(fontsize="x-small", loc="upper left")
    right.set_title("fragments of the broken spheres: resolved with max_fragments = 12\n"
                    "(fines lumped into the smallest) vs the requested distribution",
                    fontsize="small")
    figure.savefig(path, dpi=90)
    plt.close(figure)


def main(out=None, small=False, threads=1, quiet=False) -> dict:
    out = Path(out) if out is not None else default_out()
    out.mkdir(parents=True, exist_ok=True)
    speeds = np.array([6.0, 14.0, 24.0]) if small else np.linspace(4.0, 24.0, 11)
    per_speed = 16 if small else 400
    started = time.perf_counter()
    sim, ids, speed_of = build(speeds, per_speed, threads)
    if not quiet:
        print(sim.timestep_report(impact_speed=float(speeds.max())))
    sim.run(STEPS, progress=False)
    # a sphere broke when its id is gone (replaced by fragments with new ids)
    surviving = np.isin(ids, sim.particles.ids)
    tested = np.array([per_speed] * len(speeds), dtype=float)
    broken = np.array([np.count_nonzero(~surviving[speed_of == v]) for v in speeds], float)
    events = sim.breakage_events
    by_parent = {event["parent_id"]: event for event in events}
    t10_mean = np.array([np.mean([by_parent[int(i)]["requested_t10"]
                                  for i in ids[(speed_of == v) & ~surviving]])
                         if np.any((speed_of == v) & ~surviving) else np.nan for v in speeds])
    # the fragments descended from each speed's spheres (fragments may break again)
    root = {}
    for event in events:
        for child in event["fragment_ids"].split():
            root[int(child)] = root.get(event["parent_id"], event["parent_id"])
    speed_of_id = dict(zip(ids.tolist(), speed_of.tolist()))
    particle_speed = np.array([speed_of_id.get(root.get(int(i), -1), np.nan)
                               for i in sim.particles.ids])
    fragment_psd = []
    for v in (speeds[[3, 6, 10]] if len(speeds) > 5 else speeds):
        mine = particle_speed == v
        fragment_psd.append((float(v), 2.0 * sim.particles.target_radii[mine],
                             sim.particles.masses[mine]))
    mass = DENSITY * math.pi / 6.0 * DIAMETER ** 3
    model = breakage_probability_model(0.5 * mass * speeds ** 2, DIAMETER, E0_TIMES_D, BETA)
    with open(out / f"{NAME}.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["speed", "impact_energy", "mass_specific_energy", "tested", "broken",
                         "fraction", "model"])
        for row in zip(speeds, 0.5 * mass * speeds ** 2, 0.5 * speeds ** 2, tested, broken,
                       broken / tested, model):
            writer.writerow([f"{value:.6g}" for value in row])
    png = out / f"{NAME}.png"
    plot(png, speeds, tested, broken, t10_mean, fragment_psd)
    mass_now = float(sim.particles.masses.sum())
    result = {"speeds": speeds, "tested": tested, "broken": broken, "fraction": broken / tested,
              "model": model, "png": png, "initial_mass": len(ids) * mass, "final_mass": mass_now,
              "wall_seconds": time.perf_counter() - started, "simulation": sim}
    if not quiet:
        for v, f, p in zip(speeds, broken / tested, model):
            print(f"v = {v:5.1f} m/s: broken {f:5.3f}, closed form {p:5.3f}")
        print(f"mass {mass_now:.6g} kg of {len(ids) * mass:.6g} kg; "
              f"{len(events)} breakage events; {result['wall_seconds']:.1f} s; picture: {png}")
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
