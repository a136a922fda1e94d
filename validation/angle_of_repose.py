"""Angle of repose of a heap of rigid clumps against a heap of spheres (issue 28's proof: "a
heap of clumps poured in the same way as a heap of spheres stands steeper").

  python validation/angle_of_repose.py                  # 800 clumps, 800 spheres (minutes)
  python validation/angle_of_repose.py --count 200 --base-radius 0.012    # half a minute: a
      # look, too small to separate the two (flank fit 26.2 deg spheres, 24.6 deg clumps)
  python validation/angle_of_repose.py --json repose.json --vtk heaps/    # keep the heaps
  python validation/angle_of_repose.py --measure heaps/*.vtu              # measure them again

The pour. Both heaps are poured onto a pedestal, a closed cylinder (a mesh wall) of radius
``--base-radius`` whose top face is the plane z = 0, with a ring 2 mm high on its rim (a mesh
wall; it holds the bottom layer, which spheres without rolling friction roll off a flat disc
otherwise), standing on a floor (a plane wall) inside an open box, so the heap's footprint is
the pedestal's top disc and what runs over the ring falls to the floor, out of the heap. The
same feed serves both: a cylinder region of radius 6 mm and height 15 mm, 5 mm above the height
of a 45 degree cone on the pedestal (a narrow stream, so the heap grows from its apex),
``--count`` particles at ``--rate`` particles per second, a packet every 2 ms (what does not
fit is carried over to the next), each particle from rest: they fall 1.5 to 3 cm onto the
heap's top (particles leaving a region higher up at 1 m/s splashed both heaps flat). The
particles:

* clumps: the regular tetrahedron of four spheres of radius 1 mm whose centres lie 0.6 R from
  the clump's centre (benchmarks/clumps.py's template), at random orientations;
* spheres: of the clump's volume (the union of its four spheres, computed by
  fragdem.ClumpTemplate), so that equal counts are equal bulk volumes: a radius of about
  1.37 mm.

The material is that of benchmarks/clumps.py (2500 kg/m^3, Y = 1e7 Pa, nu = 0.3, e = 0.5,
mu = 0.5 between particles and with the walls), model hertz + tangential history, no rolling
friction (rolling friction is the stand-in for shape, so it stays off) and no cohesion,
dt = 1e-5 s (about 0.11 of the Rayleigh time of a 1 mm sphere). After the last packet the
heaps settle for at least 0.1 s and until the root-mean-square speed of the spheres above
the pedestal's top falls below ``--settled`` m/s (at most ``--settle-time`` s).

The measurement (:func:`angle_of_repose`). The heap is the spheres over the pedestal (the
centre's distance from the axis below the base radius, the top above the base); for a clump,
each of its spheres. Its surface: the horizontal plane is cut into square cells of 4 mm
(``--cell``: about 1.5 diameters of the sphere of a clump's volume, 1.25 of a clump's bounding
sphere; cells much smaller than a particle hold holes of the surface); in each cell over the
pedestal the highest sphere top (z + r) with its distance from the axis is one surface point. H
is the highest sphere top. The angle of repose is atan(-slope) of the least-squares line height
= a + slope x radius through the surface points between 0.2 H and 0.8 H (the flank, free of the
rounded apex and of the toe at the rim); the angle atan(H / R_base) of the cone of the heap's
height over the whole base is reported too.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

RADIUS = 1e-3
DENSITY = 2500.0
CLUMP_OFFSET = 0.6 * RADIUS       # the clump's spheres' centres from its centre
FEED_RADIUS = 6e-3
FEED_HEIGHT = 15e-3
FEED_SPEED = 0.0                  # m/s, downward: the particles start from rest
PACKET_EVERY = 200                # steps (2 ms)
TIMESTEP = 1e-5
LIP_HEIGHT = 2e-3                 # m, the ring on the pedestal's rim
MIN_SETTLE_TIME = 0.1             # s


def angle_of_repose(sphere_positions, sphere_radii, base_radius: float, *,
                    centre=(0.0, 0.0), base_height: float = 0.0, cell: float | None = None,
                    flank=(0.2, 0.8)) -> dict:
    """The angle of repose [degrees] of the heap the spheres (``sphere_positions`` (n, 3),
    ``sphere_radii`` (n,) [m]) make on a disc of ``base_radius`` [m] about ``centre`` (x, y)
    at height ``base_height`` (see the module docstring): the least-squares slope of the
    surface points (the highest sphere top in each square cell of side ``cell`` [m] of the
    horizontal plane, default two largest sphere diameters) between the ``flank`` fractions
    of the heap height, against their distance from the centre. Returns ``angle_deg``,
    ``height`` [m] (the highest top over the base), ``cone_angle_deg`` (atan(H /
    base_radius)), ``flank_points`` (the points fitted) and ``spheres`` (those over the
    base)."""
    positions = np.asarray(sphere_positions, dtype=np.float64)
    radii = np.asarray(sphere_radii, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3 or radii.shape != positions.shape[:1]:
        raise ValueError(f"sphere_positions has shape {positions.shape} and sphere_radii "
                         f"{radii.shape}: must be (n, 3) and (n,)")
    if not base_radius > 0.0:
        raise ValueError(f"base_radius = {base_radius!r} must be > 0")
    low, high = flank
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"flank = {flank!r} must be two fractions 0 <= low < high <= 1")
    dx = positions[:, 0] - centre[0]
    dy = positions[:, 1] - centre[1]
    distance = np.hypot(dx, dy)
    top = positions[:, 2] + radii - base_height
    over = (distance < base_radius) & (top > 0.0)
    if not over.any():
        raise ValueError("no sphere lies over the base: there is no heap to measure")
    distance, top, dx, dy = distance[over], top[over], dx[over], dy[over]
    side = float(4.0 * radii.max()) if cell is None else float(cell)
    if not side > 0.0:
        raise ValueError(f"cell = {cell!r} must be > 0")
    # the cell of each sphere centre: (column, row) of the square grid about the centre
    span = int(math.ceil(base_radius / side)) + 1
    column = np.floor(dx / side).astype(np.int64) + span
    row = np.floor(dy / side).astype(np.int64) + span
    key = column * (2 * span + 1) + row
    # the highest top of each cell: sort by (cell, top) and keep each cell's last
    order = np.lexsort((top, key))
    last = np.r_[key[order][1:] != key[order][:-1], True]
    surface_r, surface_h = distance[order][last], top[order][last]
    height = float(top.max())
    fitted = (surface_h >= low * height) & (surface_h <= high * height)
    if np.count_nonzero(fitted) < 3:
        raise ValueError(f"only {np.count_nonzero(fitted)} surface points lie on the flank "
                         f"({low} H to {high} H): the heap is too small to measure")
    # least squares h = a + s r (numpy.polyfit, degree 1)
    slope, _intercept = np.polyfit(surface_r[fitted], surface_h[fitted], 1)
    return {"angle_deg": math.degrees(math.atan(-slope)), "height": height,
            "cone_angle_deg": math.degrees(math.atan(height / base_radius)),
            "flank_points": int(np.count_nonzero(fitted)), "spheres": int(over.sum())}


def tetrahedron_template():
    import fragdem
    corners = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3.0)
    return fragdem.ClumpTemplate(centres=CLUMP_OFFSET * corners, radii=[RADIUS] * 4)


def pedestal(base_radius: float, height: float):
    """A closed cylinder mesh (trimesh) of ``base_radius`` whose top face is z = 0."""
    import trimesh
    mesh = trimesh.creation.cylinder(radius=base_radius, height=height, sections=64)
    mesh.apply_translation((0.0, 0.0, -0.5 * height))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def lip(base_radius: float, height: float, sections: int = 64):
    """A ring of ``height`` standing on the pedestal's rim (an open cylinder surface of
    triangles, from z = 0 to z = height)."""
    angle = np.linspace(0.0, 2.0 * math.pi, sections, endpoint=False)
    ring = np.column_stack([base_radius * np.cos(angle), base_radius * np.sin(angle),
                            np.zeros(sections)])
    vertices = np.vstack([ring, ring + (0.0, 0.0, height)])
    lower = np.arange(sections)
    following = (lower + 1) % sections
    triangles = np.vstack([np.column_stack([lower, following, lower + sections]),
                           np.column_stack([following, following + sections,
                                            lower + sections])])
    return vertices, triangles


def pour(kind: str, count: int, rate: float, base_radius: float, seed: int, threads: int,
         settle_time: float, settled: float, vtk: str | None, cell: float) -> dict:
    import fragdem
    from fragdem.clumps.feed import ClumpFeed
    from fragdem.feed import FeedRateWarning
    from fragdem.insertion import CylinderRegion, Monodisperse
    template = tetrahedron_template()
    pedestal_height = 0.02
    side = base_radius + 0.04
    sim = fragdem.Simulation(timestep=TIMESTEP, gravity=(0.0, 0.0, -9.81), skin=2e-4,
                             threads=threads)
    sim.add_material("glass", density=DENSITY, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.5)
    top_of_box = 0.1
    sim.set_domain((-side, -side, -pedestal_height - 0.01), (side, side, top_of_box))
    sim.add_box((-side, -side, -pedestal_height), (side, side, top_of_box), "glass",
                open_top=True)
    sim.add_mesh_wall(pedestal(base_radius, pedestal_height), "glass", name="pedestal")
    sim.add_mesh_wall(lip(base_radius, LIP_HEIGHT), "glass", name="lip")
    heap_top = base_radius * math.tan(math.radians(45.0))   # above any heap measured here
    region = CylinderRegion((0.0, 0.0, heap_top + 5e-3), "z", FEED_RADIUS, FEED_HEIGHT)
    common = dict(particle_rate=rate, velocity=(0.0, 0.0, -FEED_SPEED), every=PACKET_EVERY,
                  seed=seed, max_count=count)
    if kind == "clumps":
        feed = sim.add_operation(ClumpFeed(region, template, "glass", **common))
    else:
        # a sphere of the clump's volume: equal counts are equal bulk volumes
        diameter = 2.0 * (3.0 * template.volume / (4.0 * math.pi)) ** (1.0 / 3.0)
        feed = sim.add_operation(fragdem.Feed(region, Monodisperse(diameter), "glass",
                                              **common))
    started = time.perf_counter()
    chunk = 2000
    with warnings.catch_warnings():
        # (a packet that does not fit is carried over to the next: the pour just takes longer)
        warnings.simplefilter("ignore", FeedRateWarning)
        while feed.inserted_count < count:
            sim.run(chunk, progress=False)
    settle_steps = 0
    speed = math.inf
    while settle_steps * TIMESTEP < settle_time:
        sim.run(chunk, progress=False)
        settle_steps += chunk
        speed = heap_speed(sim)
        if speed < settled and settle_steps * TIMESTEP >= MIN_SETTLE_TIME:
            break
    elapsed = time.perf_counter() - started
    particles = sim.particles
    result = angle_of_repose(particles.positions, particles.radii, base_radius, cell=cell)
    bodies = sim.clumps.count if kind == "clumps" else particles.count
    result.update(kind=kind, particles=bodies, spheres_total=int(particles.count),
                  sphere_radius=float(particles.radii.max()), simulated_time=sim.time,
                  settle_time=settle_steps * TIMESTEP, steps=sim.step,
                  rms_speed=speed, wall_seconds=elapsed, seed=seed)
    if vtk:
        from fragdem.io.vtk import write_particles_vtu
        Path(vtk).mkdir(parents=True, exist_ok=True)
        write_particles_vtu(Path(vtk) / f"{kind}_seed{seed}.vtu", particles.positions,
                            {"radius": particles.radii, "clump_id": particles.clump})
    return result


def heap_speed(sim) -> float:
    """The root-mean-square speed [m/s] of the spheres above the pedestal's top, on the heap
    or still falling (those that ran off may roll on the floor for long: spheres without
    rolling friction roll on)."""
    particles = sim.particles
    over = particles.positions[:, 2] > 0.0
    if not over.any():
        return 0.0
    return float(np.sqrt(np.mean(np.sum(particles.velocities[over] ** 2, axis=1))))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=800, help="clumps, and spheres, poured")
    parser.add_argument("--rate", type=float, default=300.0, help="particles per second")
    parser.add_argument("--base-radius", type=float, default=0.025, help="pedestal radius [m]")
    parser.add_argument("--cell", type=float, default=4e-3,
                        help="side of the square cells of the heap's surface [m]")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--settle-time", type=float, default=0.6,
                        help="most simulated seconds of settling after the pour")
    parser.add_argument("--settled", type=float, default=2e-3,
                        help="root-mean-square speed of the spheres over the pedestal [m/s] "
                             "that ends the settling")
    parser.add_argument("--kinds", nargs="+", default=["spheres", "clumps"],
                        choices=["spheres", "clumps"])
    parser.add_argument("--json", help="write the results to this file as well")
    parser.add_argument("--measure", nargs="+", metavar="VTU",
                        help="measure heaps written by --vtk instead of pouring")
    parser.add_argument("--vtk", help="write each settled heap as a VTK file into this folder")
    args = parser.parse_args(argv)
    if args.count < 1 or args.rate <= 0.0 or args.base_radius <= 0.0:
        parser.error(f"--count = {args.count}, --rate = {args.rate}, --base-radius = "
                     f"{args.base_radius}: each must be positive")
    if args.measure:
        import meshio
        for path in args.measure:
            frame = meshio.read(path)
            result = angle_of_repose(frame.points, frame.point_data["radius"],
                                     args.base_radius, cell=args.cell)
            print(f"{path}: angle of repose {result['angle_deg']:5.1f} deg (flank fit, "
                  f"{result['flank_points']} points), atan(H/R) {result['cone_angle_deg']:5.1f}"
                  f" deg, H = {1e3 * result['height']:.1f} mm")
        return 0
    results = []
    for seed in args.seeds:
        for kind in args.kinds:
            result = pour(kind, args.count, args.rate, args.base_radius, seed, args.threads,
                          args.settle_time, args.settled, args.vtk, args.cell)
            results.append(result)
            print(f"{kind:8s} seed {seed}: angle of repose {result['angle_deg']:5.1f} deg "
                  f"(flank fit, {result['flank_points']} points), atan(H/R) "
                  f"{result['cone_angle_deg']:5.1f} deg, H = {1e3 * result['height']:.1f} mm,"
                  f" {result['spheres']} spheres over the base, settled "
                  f"{result['settle_time']:.2f} s (rms speed {result['rms_speed']:.2g}"
                  f" m/s), {result['wall_seconds']:.0f} s", flush=True)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"arguments": vars(args), "results": results}, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
