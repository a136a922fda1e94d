"""Triangle-mesh walls: closest points, one contact on flat triangulations (= PlaneWall), no
leaks at high speed, the triangle grid and candidate lists, files, thread independence."""
import math

import numba
import numpy as np
import pytest

import fragdem
from fragdem.contact.mesh_kernels import closest_point_on_triangle
from fragdem.mesh import MeshWall
from helpers import YOUNGS, make_simulation

RADIUS = 1e-3
GRAVITY = (0.0, 0.0, -9.81)


# -- mesh builders (also used by test_moving_walls) ------------------------------------------------
def grid_plane(cells=8, size=0.5e-3, z=0.0, centre=(0.0, 0.0)):
    """The square [-cells/2 size, cells/2 size]^2 at height z, each cell split into two
    triangles along its diagonal: interior vertices are shared by six triangles."""
    coords = (np.arange(cells + 1) - cells / 2) * size
    x, y = np.meshgrid(coords + centre[0], coords + centre[1], indexing="ij")
    vertices = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)
    triangles = []
    for i in range(cells):
        for j in range(cells):
            a = i * (cells + 1) + j
            b, c = a + 1, a + cells + 1
            d = c + 1
            triangles += [(a, c, d), (a, d, b)]
    return vertices, np.array(triangles)


def box_mesh(lower, upper, divisions=1):
    """Closed box surface, each face a divisions x divisions grid of triangle pairs
    (outward normals)."""
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    vertices, triangles = [], []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for side, value in ((0, lower[axis]), (1, upper[axis])):
            su = np.linspace(lower[u], upper[u], divisions + 1)
            sv = np.linspace(lower[v], upper[v], divisions + 1)
            start = len(vertices)
            for a in su:
                for b in sv:
                    point = np.zeros(3)
                    point[axis], point[u], point[v] = value, a, b
                    vertices.append(point)
            for i in range(divisions):
                for j in range(divisions):
                    p = start + i * (divisions + 1) + j
                    q, r = p + 1, p + divisions + 1
                    s = r + 1
                    if side == 1:
                        triangles += [(p, r, s), (p, s, q)]
                    else:
                        triangles += [(p, s, r), (p, q, s)]
    return np.array(vertices), np.array(triangles)


def mesh_slots(sim):
    return sim.particles.wall_overlap[:, sim.mesh_walls.columns(0)]


def two_walls(kind, *, friction=0.5, restitution=0.5, timestep=5e-6, gravity=GRAVITY,
              cells=8, size=0.5e-3, threads=None):
    sim = make_simulation(timestep, restitution=restitution, friction=friction, gravity=gravity,
                          threads=threads)
    if kind == "plane":
        sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass", name="floor"))
    else:
        sim.add_mesh_wall(grid_plane(cells, size), "glass", name="floor")
    return sim


def trajectory(kind, position, velocity, omega, steps, every=10, **options):
    sim = two_walls(kind, **options)
    sim.add_particles([position], RADIUS, "glass", velocities=[velocity],
                      angular_velocities=[omega])
    rows, contacts = [], []

    def record(s):
        if kind == "mesh":
            contacts.append(int(np.count_nonzero(mesh_slots(s) > 0.0)))
        if s.step % every == 0:
            p = s.particles
            rows.append(np.concatenate([p.positions[0], p.velocities[0],
                                        p.angular_velocities[0], p.forces[0], p.torques[0]]))

    sim.stages.append(record)
    sim.run(steps, progress=False)
    return np.array(rows), np.array(contacts), sim


def assert_same_trajectory(plane, mesh, speed):
    scale = np.concatenate([[RADIUS] * 3, [speed] * 3, [speed / RADIUS] * 3,
                            [np.abs(plane[:, 9:12]).max()] * 3,
                            [np.abs(plane[:, 12:15]).max() + 1e-30] * 3])
    difference = np.abs(plane - mesh).max(axis=0) / scale
    assert difference.max() < 1e-9, difference


# -- closest point ---------------------------------------------------------------------------------
def test_closest_point_on_triangle_faces_edges_vertices():
    a, b, c = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    cases = [((0.2, 0.2, 0.7), (0.2, 0.2, 0.0), 0), ((0.5, -0.3, 0.1), (0.5, 0.0, 0.0), 1),
             ((-0.5, -0.5, 0.2), a, 2), ((2.0, -0.1, -1.0), b, 2),
             ((0.8, 0.8, 0.0), (0.5, 0.5, 0), 1),
             ((-0.2, 0.5, -0.3), (0.0, 0.5, 0.0), 1), ((-0.1, 1.5, 0.0), c, 2)]
    for point, expected, feature in cases:
        result = closest_point_on_triangle(*point, *a, *b, *c)
        np.testing.assert_allclose(result[:3], expected, atol=1e-15)
        assert result[3] == feature
    # brute force over a dense sampling of a random triangle
    rng = np.random.default_rng(1)
    tri = rng.normal(size=(3, 3))
    s, t = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    inside = s + t <= 1.0
    samples = (tri[0] + s[inside][:, None] * (tri[1] - tri[0])
               + t[inside][:, None] * (tri[2] - tri[0]))
    for point in rng.normal(size=(20, 3)) * 2:
        q = np.array(closest_point_on_triangle(*point, *tri[0], *tri[1], *tri[2])[:3])
        brute = np.linalg.norm(samples - point, axis=1).min()
        assert np.linalg.norm(q - point) <= brute + 1e-12
        assert np.linalg.norm(q - point) >= brute - 1e-2


# -- a flat triangulated plane is a PlaneWall ------------------------------------------------------
def test_resting_sphere_on_triangulated_plane_equals_plane_wall():
    # released slightly above a vertex shared by six triangles: bounces, then rests
    start = (0.0, 0.0, 1.01 * RADIUS)
    plane, _, _ = trajectory("plane", start, (0, 0, 0), (0, 0, 0), 3000)
    mesh, contacts, sim = trajectory("mesh", start, (0, 0, 0), (0, 0, 0), 3000)
    assert_same_trajectory(plane, mesh, 0.05)
    assert contacts.max() == 1 and contacts[-1] == 1
    # the load on the floor is minus its contact force on the sphere; nearly at rest: the weight
    load = sim.wall_loads()[0]
    mass = sim.particles.masses[0]
    weight = mass * 9.81
    assert load.kind == "mesh" and load.contacts == 1
    contact_force = sim.particles.forces[0] - mass * np.array(GRAVITY)
    np.testing.assert_allclose(load.force, -contact_force, rtol=1e-14, atol=1e-14 * weight)
    np.testing.assert_allclose(load.force, (0, 0, -weight), rtol=1e-3, atol=1e-9 * weight)


@pytest.mark.parametrize("path", ["along_edges", "diagonal"])
def test_rolling_across_edges_and_vertices_equals_plane_wall(path):
    """The contact point runs along the edge line y = 0 through vertices, or obliquely across
    edges and vertices; always one contact, the same force, spring and torque as a plane."""
    speed = 0.15
    if path == "along_edges":
        start, velocity, omega = (-1.2e-3, 0.0, 0.9995 * RADIUS), (speed, 0, 0), (0, 30.0, 0)
    else:
        # passes through the vertices (k, k) size: over the diagonal edges and vertices
        start = (-1.0e-3, -1.0e-3, 0.9995 * RADIUS)
        velocity = (speed / math.sqrt(2), speed / math.sqrt(2), 0.0)
        omega = (-60.0, 90.0, 5.0)
    plane, _, _ = trajectory("plane", start, velocity, omega, 3000)
    mesh, contacts, sim = trajectory("mesh", start, velocity, omega, 3000)
    assert_same_trajectory(plane, mesh, speed)
    assert np.all(contacts == 1)
    # it crossed several cells of the triangulation
    assert abs(mesh[-1, 0] - start[0]) > 3 * 0.5e-3
    assert np.abs(mesh[:, 9:12]).max() > 0.0


def test_oblique_impact_with_friction_on_a_vertex_equals_plane_wall():
    # aims at the shared vertex (0, 0, 0); sliding then sticking, with spin
    velocity = np.array([0.6, -0.4, -0.8])
    time_to_contact = 40 * 5e-6
    start = -velocity * time_to_contact + (0, 0, RADIUS)
    plane, _, _ = trajectory("plane", start, velocity, (100.0, 50.0, -20.0), 400, every=2,
                             gravity=(0, 0, 0), friction=0.3)
    mesh, contacts, _ = trajectory("mesh", start, velocity, (100.0, 50.0, -20.0), 400, every=2,
                                   gravity=(0, 0, 0), friction=0.3)
    assert_same_trajectory(plane, mesh, 1.0)
    assert contacts.max() == 1 and contacts.sum() > 10
    assert mesh[-1, 5] > 0.0     # rebounded


def test_sphere_in_a_mesh_box_corner_equals_three_planes():
    """Three face contacts at once (concave corner), and the convex edges of a box seen from
    outside give one contact."""
    results = []
    for kind in ("plane", "mesh"):
        sim = make_simulation(5e-6, gravity=(-3.0, -4.0, -9.81))
        if kind == "plane":
            for axis in range(3):
                normal = np.zeros(3)
                normal[axis] = 1.0
                sim.add_wall(fragdem.PlaneWall((0, 0, 0), normal, "glass"))
        else:
            sim.add_mesh_wall(box_mesh((0, 0, 0), (0.004, 0.004, 0.004), divisions=3), "glass")
        sim.add_particles([(0.9998 * RADIUS, 0.9997 * RADIUS, 0.9996 * RADIUS)], RADIUS, "glass",
                          velocities=[(0.0, -0.02, 0.0)])
        sim.run(2000, progress=False)
        p = sim.particles
        results.append(np.concatenate([p.positions[0], p.velocities[0], p.forces[0]]))
        if kind == "mesh":
            assert np.count_nonzero(mesh_slots(sim) > 0) == 3
    scale = np.array([RADIUS] * 3 + [0.1] * 3 + [np.abs(results[0][6:]).max()] * 3)
    assert (np.abs(results[0] - results[1]) / scale).max() < 1e-9


def test_convex_edge_from_outside_gives_one_contact():
    """A sphere dropped onto the top edge of a block (outside the box) along the bisector: one
    contact whose normal is the bisector, rebounding straight back."""
    sim = make_simulation(5e-6, gravity=(0, 0, 0), restitution=0.8, friction=0.3)
    sim.add_mesh_wall(box_mesh((-0.004, -0.004, -0.004), (0.0, 0.004, 0.0), divisions=2),
                      "glass")
    direction = np.array([1.0, 0.0, 1.0]) / math.sqrt(2)
    sim.add_particles([direction * 1.3 * RADIUS + (0, 0.5e-3, 0)], RADIUS, "glass",
                      velocities=[-0.5 * direction])
    counts = []
    sim.stages.append(lambda s: counts.append(int(np.count_nonzero(mesh_slots(s) > 0))))
    sim.run(600, progress=False)
    assert max(counts) == 1 and sum(counts) > 10
    velocity = sim.particles.velocities[0]
    np.testing.assert_allclose(velocity / np.linalg.norm(velocity), direction, atol=1e-9)


def test_a_contact_keeps_its_slot_and_spring_when_it_is_its_triangles_last_candidate():
    """A sphere starts against a wall triangle (its first contact, slot 0) and on a floor
    triangle (slot 1), then slides away from the wall along the floor. Once the wall is no
    candidate any more the floor is the sphere's only candidate triangle (the kernel's
    one-candidate path): the floor contact must stay in slot 1 with its tangential spring,
    which does not jump while the sphere slides on."""
    sim = make_simulation(5e-6, gravity=GRAVITY, friction=0.5)
    wall = [(0.0, -4 * RADIUS, 0.0), (0.0, 4 * RADIUS, 0.0), (0.0, 0.0, 4 * RADIUS)]
    floor = [(-RADIUS, -20 * RADIUS, 0.0), (80 * RADIUS, 0.0, 0.0), (-RADIUS, 20 * RADIUS, 0.0)]
    sim.add_mesh_wall((np.array(wall + floor), np.array([(0, 1, 2), (3, 4, 5)])), "glass")
    sim.add_particles([(0.9905 * RADIUS, 0.0, 0.999 * RADIUS)], RADIUS, "glass",
                      velocities=[(0.3, 0.0, 0.0)])
    columns = sim.mesh_walls.columns(0)
    springs, slots = [], []

    def record(s):
        overlaps = s.particles.wall_overlap[0, columns]
        slots.append(tuple(np.flatnonzero(overlaps > 0)))
        floor_column = columns.start + 1
        springs.append(float(np.linalg.norm(s.particles.wall_shear[0, floor_column])))

    sim.stages.append(record)
    # 3,000 steps: still sliding (rolling sets in after 2 v / (7 mu g) = 17 ms), with the spring
    # at the Coulomb limit mu |F_n| / k_t
    sim.run(3000, progress=False)
    assert slots[0] == (0, 1)                  # wall and floor at the start
    assert all(slot == (1,) for slot in slots[50:])   # then the floor alone, in its slot
    assert sim.particles.positions[0, 0] > 3 * RADIUS   # far from the wall's candidacy
    springs = np.array(springs)
    assert (springs[1:] / springs[:-1]).min() > 0.9


# -- no leaks --------------------------------------------------------------------------------------
def fast_spheres(count, seed, speed, half):
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-half, half, size=(count, 3))
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return positions, speed * directions


@pytest.mark.parametrize("shape", ["box", "icosphere"])
def test_no_leaks_at_high_speed(shape):
    """Stiff spheres thrown at 20 m/s at the inside of a closed mesh (faces, edges, vertices):
    all stay inside. dt = 10 % of the Rayleigh time."""
    import trimesh
    youngs = 1e8
    sim = fragdem.Simulation(timestep=2.7e-6, gravity=(0, 0, 0))
    sim.add_material("glass", density=2500.0, youngs_modulus=youngs, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.9, friction=0.3)
    size = 0.01
    if shape == "box":
        sim.add_mesh_wall(box_mesh((-size,) * 3, (size,) * 3, divisions=2), "glass")
    else:
        # near a concave vertex a sphere touches up to six faces (all genuine contacts)
        ball = trimesh.creation.icosphere(subdivisions=2, radius=size)
        sim.add_mesh_wall((ball.vertices, ball.faces), "glass", max_contacts=6)
    half = 0.5 * size
    positions, velocities = fast_spheres(60, 7, 20.0, half)
    keep = np.ones(len(positions), bool)
    for i in range(len(positions)):     # no initial overlaps between the spheres
        keep[i] = np.all(np.linalg.norm(positions[:i][keep[:i]] - positions[i], axis=1)
                         > 2.05 * RADIUS)
    sim.add_particles(positions[keep], RADIUS, "glass", velocities=velocities[keep])
    count = sim.particles.count
    assert sim.timestep_report().fraction_of_rayleigh < 0.2
    touched = np.zeros(count, bool)

    def record(s):
        touched[:] |= (mesh_slots(s) > 0).any(axis=1)

    sim.stages.append(record)
    for _ in range(6):
        sim.run(300, progress=False)
        positions = sim.particles.positions
        if shape == "box":
            assert np.all(np.abs(positions) < size)
        else:
            # inside the polyhedron: the inscribed distance is at least 0.95 size here
            assert np.all(np.linalg.norm(positions, axis=1) < size)
    assert sim.particles.count == count
    assert touched.mean() > 0.9          # (nearly) every sphere hit the mesh


def test_thin_sheet_stops_spheres_from_both_sides():
    sim = make_simulation(2e-6, gravity=(0, 0, 0), restitution=0.5)
    sim.add_mesh_wall(grid_plane(cells=6, size=2e-3), "glass")
    rng = np.random.default_rng(3)
    count = 16
    xy = (rng.uniform(-3.5e-3, 3.5e-3, size=(count, 2)) // 2.2e-3) * 2.2e-3
    xy = np.unique(np.round(xy, 6), axis=0)
    count = len(xy)
    side = np.where(np.arange(count) % 2 == 0, 1.0, -1.0)
    positions = np.column_stack([xy, side * 1.5 * RADIUS])
    velocities = np.column_stack([rng.uniform(-3, 3, size=(count, 2)), -side * 10.0])
    sim.add_particles(positions, RADIUS, "glass", velocities=velocities)
    sim.run(500, progress=False)
    z = sim.particles.positions[:, 2]
    assert np.all(np.sign(z) == side)
    assert np.all(sim.particles.velocities[:, 2] * side > 0)     # all bounced back


# -- triangle grid and candidate lists -------------------------------------------------------------
def test_candidate_lists_equal_brute_force():
    import trimesh
    rng = np.random.default_rng(5)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.01)   # 1280 triangles
    sim = make_simulation(5e-6)
    wall = sim.add_mesh_wall((ball.vertices, ball.faces), "glass")
    axis = np.arange(-0.0088, 0.0089, 2.05 * RADIUS)
    lattice = np.array([(x, y, z) for x in axis for y in axis for z in axis])
    positions = lattice[np.linalg.norm(lattice, axis=1) < 0.0094 - RADIUS]
    positions += rng.uniform(-0.02, 0.02, size=positions.shape) * RADIUS
    radii = rng.uniform(0.3, 1.0, len(positions)) * RADIUS
    sim.add_particles(positions, radii, "glass")
    sim.run(0, progress=False)
    meshes = sim.mesh_walls
    lists = meshes._candidates
    a, b, c = (wall._vertices[wall._triangles[:, k]] for k in range(3))
    total = 0
    for row in range(sim.particles.count):
        point = sim.particles.positions[row]
        reach = sim.particles.radii[row] + sim.skin
        distances = np.array([np.linalg.norm(point - np.array(closest_point_on_triangle(
            *point, *a[t], *b[t], *c[t])[:3])) for t in range(len(a))])
        expected = np.flatnonzero(distances < reach)
        found = lists["candidates"][lists["offsets"][row]:lists["offsets"][row + 1]]
        assert np.array_equal(found, expected)
        total += len(found)
    assert total < 0.05 * sim.particles.count * wall.triangle_count   # not all pairs
    grid = meshes._grid
    assert int(np.prod(grid["dims"][0])) > 100


def test_candidate_lists_follow_moving_particles():
    """Verlet rebuilds: a sphere sliding over a large triangulated floor meets every triangle
    it must (its trajectory equals the plane's, with rebuilds)."""
    speed = 0.5
    start = (-3.5e-3, 0.2e-3, 0.999 * RADIUS)
    plane, _, _ = trajectory("plane", start, (speed, 0.1, 0), (0, 0, 0), 2500, friction=0.0,
                             cells=16)
    mesh, contacts, sim = trajectory("mesh", start, (speed, 0.1, 0), (0, 0, 0), 2500,
                                     friction=0.0, cells=16)
    assert_same_trajectory(plane, mesh, speed)
    assert sim.mesh_walls.candidate_builds > 3
    assert np.all(contacts == 1)


# -- files and scale -------------------------------------------------------------------------------
def triangle_set(vertices, triangles):
    return sorted(tuple(sorted(tuple(np.round(vertices[i], 12)) for i in tri))
                  for tri in triangles)


@pytest.mark.parametrize("file_type,suffix", [("stl", ".stl"), ("stl_ascii", ".stl"),
                                              ("obj", ".obj")])
def test_mesh_files_round_trip_with_scale(tmp_path, file_type, suffix):
    import trimesh
    vertices_mm, triangles = box_mesh((0, 0, 0), (20.0, 10.0, 5.0), divisions=2)
    path = tmp_path / f"box_{file_type}{suffix}"
    trimesh.Trimesh(vertices_mm, triangles, process=False).export(path, file_type=file_type)
    if file_type == "stl_ascii":
        assert path.read_text().startswith("solid")
    elif file_type == "stl":
        assert not path.read_bytes()[:5] == b"solid"
    wall = MeshWall.from_file(path, "glass", scale=1e-3)
    assert wall.name == f"box_{file_type}"
    assert wall.triangle_count == len(triangles)
    assert triangle_set(wall.vertices, wall.triangles) == \
        triangle_set(vertices_mm * 1e-3, triangles)
    np.testing.assert_allclose(wall.vertices.max(axis=0), (0.02, 0.01, 0.005), rtol=1e-12)
    # and it works as a wall
    sim = make_simulation(5e-6, gravity=GRAVITY)
    sim.add_mesh_wall(path, "glass", scale=1e-3)
    sim.add_particles([(0.01, 0.005, RADIUS)], RADIUS, "glass")
    sim.run(200, progress=False)
    assert sim.particles.positions[0, 2] > 0.9 * RADIUS
    assert sim.wall_loads()[0].contacts == 1


def test_mesh_wall_validation(tmp_path):
    vertices, triangles = grid_plane(2)
    with pytest.raises(fragdem.ValidationError, match="shape"):
        MeshWall(vertices[:, :2], triangles, "glass")
    with pytest.raises(fragdem.ValidationError, match="outside"):
        MeshWall(vertices, triangles + 100, "glass")
    with pytest.raises(fragdem.ValidationError, match="scale"):
        MeshWall(vertices, triangles, "glass", scale=0.0)
    with pytest.raises(fragdem.ValidationError, match="zero area"):
        MeshWall([(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)], "glass")
    with pytest.raises(fragdem.ValidationError, match="does not exist"):
        MeshWall.from_file(tmp_path / "missing.stl", "glass")
    (tmp_path / "bad.stl").write_text("this is not a mesh")
    with pytest.raises(fragdem.ValidationError):
        MeshWall.from_file(tmp_path / "bad.stl", "glass")
    degenerate = np.vstack([triangles, [(0, 0, 1)]])
    assert MeshWall(vertices, degenerate, "glass").removed_triangles == 1
    sim = make_simulation(1e-6)
    with pytest.raises(fragdem.ValidationError, match="not defined"):
        sim.add_mesh_wall((vertices, triangles), "steel")
    with pytest.raises(fragdem.ValidationError, match="material"):
        sim.add_mesh_wall((vertices, triangles))
    # particles starting inside the mesh surface are refused
    sim.add_mesh_wall((vertices, triangles), "glass")
    sim.add_particles([(0.0, 0.0, 0.5 * RADIUS)], RADIUS, "glass")
    with pytest.raises(fragdem.ValidationError, match="overlap mesh wall"):
        sim.run(1, progress=False)


def test_slot_overflow_is_counted_and_warned():
    """More separate contacts than slots: the deepest are kept, the rest counted."""
    sim = make_simulation(5e-6, gravity=GRAVITY)
    sim.add_mesh_wall(box_mesh((0, 0, 0), (0.004, 0.004, 0.004)), "glass", max_contacts=2)
    sim.add_particles([(0.995 * RADIUS, 0.996 * RADIUS, 0.997 * RADIUS)], RADIUS, "glass")
    with pytest.warns(RuntimeWarning, match="max_contacts"):
        sim.run(5, progress=False)
    assert sim.mesh_walls.overflow_count > 0
    assert np.count_nonzero(mesh_slots(sim) > 0) == 2


# -- determinism -----------------------------------------------------------------------------------
def mesh_bed(threads):
    sim = make_simulation(5e-6, gravity=(1.0, 0.5, -9.81), threads=threads)
    sim.add_mesh_wall(box_mesh((-0.006, -0.006, 0), (0.006, 0.006, 0.02), divisions=4), "glass")
    rng = np.random.default_rng(2)
    grid = np.array([(x, y, z) for x in np.arange(-4.5e-3, 4.6e-3, 2.25e-3)
                     for y in np.arange(-4.5e-3, 4.6e-3, 2.25e-3)
                     for z in np.arange(1.2e-3, 8e-3, 2.25e-3)])
    sim.add_particles(grid, RADIUS, "glass", velocities=rng.normal(size=grid.shape) * 0.2,
                      angular_velocities=rng.normal(size=grid.shape) * 50)
    sim.run(800, progress=False)
    return sim.particles.snapshot(), sim.wall_loads()[0]


def test_mesh_results_identical_with_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    one, load_one = mesh_bed(1)
    two, load_two = mesh_bed(2)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for name in one:
        assert np.array_equal(one[name], two[name]), name
    assert np.array_equal(load_one.force, load_two.force)
    assert np.array_equal(load_one.torque, load_two.torque)
    assert load_one.contacts > 0


# -- fragmentation sees mesh impacts ---------------------------------------------------------------
@pytest.mark.parametrize("unresolved", [False, True])
def test_mesh_impacts_damage_and_break_like_plane_impacts(unresolved):
    """A breakable sphere hitting a triangulated plane next to a vertex gets the damage
    (impact energy) of the same impact on a PlaneWall; in the unresolved mode the rebound is
    rescaled by the energy dissipation coefficient the same way."""
    results = []
    for kind in ("plane", "mesh"):
        sim = fragdem.Simulation(timestep=2e-6)
        breakage = dict(breakage_e0_times_d=0.0, breakage_probability_param=1e5,
                        breakage_size_param=40.0)
        if unresolved:
            breakage["energy_dissipation_coeff"] = 0.7
        sim.add_material("rock", density=2500.0, youngs_modulus=YOUNGS, poissons_ratio=0.3,
                         **breakage)
        sim.set_interaction("rock", "rock", restitution=0.8, friction=0.5)
        sim.contact_model = fragdem.ContactModel(normal="hertz/fragmentation/bruchmueller",
                                                 unresolved_fragmentation=unresolved, seed=4)
        if kind == "plane":
            sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "rock"))
        else:
            sim.add_mesh_wall(grid_plane(8, 0.5e-3), "rock")
        sim.add_particles([(1e-5, 2e-5, 1.002 * RADIUS)], RADIUS, "rock",
                          velocities=[(0.3, 0.1, -2.0)])
        sim.run(150, progress=False)
        p = sim.particles
        results.append((p.damage[0], p.velocities[0].copy(), p.breakage_probability[0]))
    (damage_plane, velocity_plane, p_plane), (damage_mesh, velocity_mesh, p_mesh) = results
    mass = 2500.0 * 4 / 3 * math.pi * RADIUS ** 3
    assert damage_plane > 0.3 * 0.5 * mass * 2.0 ** 2
    assert damage_mesh == pytest.approx(damage_plane, rel=1e-9)
    assert p_mesh == pytest.approx(p_plane, rel=1e-9)
    np.testing.assert_allclose(velocity_mesh, velocity_plane, rtol=0, atol=1e-9)


def _mesh_floor_simulation(timestep, gravity):
    sim = fragdem.Simulation(timestep=timestep, gravity=gravity)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e7, poissons_ratio=0.3)
    sim.set_interaction("glass", "glass", restitution=0.5, friction=0.0)
    half = 1e-2
    vertices = np.array([[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0],
                         [-half, half, 0.0]])
    sim.add_mesh_wall((vertices, np.array([[0, 1, 2], [0, 2, 3]])), "glass", name="floor")
    return sim


def test_overlap_guard_covers_mesh_contacts_without_plane_walls():
    """A sphere at 20 m/s onto a mesh floor with a time step far too large, and no plane wall
    at all: the guard sees the mesh contact's overlap (before, only plane columns counted, so
    max_overlap_ratio read 0 and nothing stopped an overlap of 0.65 R)."""
    sim = _mesh_floor_simulation(2e-5, (0.0, 0.0, 0.0))
    sim.add_particles([[0.0, 0.0, 1.2e-3]], 1e-3, "glass", velocities=[[0.0, 0.0, -20.0]])
    sim.check_every = 1
    with pytest.warns(fragdem.TimestepWarning):
        with pytest.raises(fragdem.SimulationError, match="mesh wall 'floor'"):
            sim.run(300, progress=False)
    assert sim.max_overlap_ratio() > 0.5


def test_potential_energy_counts_the_elastic_energy_of_mesh_contacts():
    """A sphere resting on a mesh floor stores 8/15 Y* sqrt(R) delta^(5/2) in its contact,
    as on a plane wall."""
    radius, youngs, poisson, density = 1e-3, 1e7, 0.3, 2500.0
    mass = density * 4.0 / 3.0 * math.pi * radius ** 3
    effective_youngs = youngs / (2.0 * (1.0 - poisson ** 2))
    delta = (mass * 9.81 / (4.0 / 3.0 * effective_youngs * math.sqrt(radius))) ** (2.0 / 3.0)
    sim = _mesh_floor_simulation(1e-6, (0.0, 0.0, -9.81))
    sim.add_particles([[0.0, 0.0, radius - delta]], radius, "glass")
    sim.run(0, progress=False)
    gravitational = mass * 9.81 * (radius - delta)
    elastic = 8.0 / 15.0 * effective_youngs * math.sqrt(radius) * delta ** 2.5
    assert sim.potential_energy() - gravitational == pytest.approx(elastic, rel=1e-9)


def test_contacts_end_when_spheres_are_moved_off_the_walls_between_runs():
    """Spheres resting on a plane floor and on a mesh, moved high above both between runs
    (particles_edited): at the next run neither wall has a contact, a load or a spring left
    of them (their wall contacts are no candidates any more: the kernels that skip such
    contacts clean them at the first evaluation after the candidates are made)."""
    sim = make_simulation(2e-6, gravity=GRAVITY, threads=1)
    sim.add_wall(fragdem.PlaneWall((0, 0, 0), (0, 0, 1), "glass"))
    vertices, triangles = grid_plane(4, size=2e-3, z=1e-3, centre=(0.02, 0.0))
    sim.add_mesh_wall((vertices, triangles), "glass")
    sim.add_particles([[0.0, 0.0, RADIUS], [0.02, 0.0, 1e-3 + RADIUS]], RADIUS, "glass")
    sim.run(400, progress=False)
    loads = fragdem.mesh.wall_loads(sim)
    assert [load.contacts for load in loads] == [1, 1]
    assert loads[0].force[2] < 0 and loads[1].force[2] < 0
    sim.particles.positions[:, 2] += 0.01
    sim.particles.velocities[:] = 0.0
    sim.particles_edited()
    sim.run(50, progress=False)
    loads = fragdem.mesh.wall_loads(sim)
    assert [load.contacts for load in loads] == [0, 0]
    for load in loads:
        assert np.all(load.force == 0.0) and np.all(load.torque == 0.0)
    particles = sim.particles
    for name in ("wall_overlap", "wall_shear", "wall_force", "wall_contact_point",
                 "wall_contact_normal", "wall_load_shear"):
        assert not np.any(particles.field(name)), name


# -- a mesh that becomes a wall later (contacts_from) -----------------------------------------------
def _drop_on_late_floor(contacts_from, steps, compiled=True, split=None, tmp_path=None):
    """A sphere dropped from 1 mm above a two-triangle mesh floor (touching after 14.3 ms)
    whose contacts start at ``contacts_from`` [s]; (z, v_z) at the start of the run and after
    each step."""
    from fragdem.io.checkpoint import load_checkpoint, save_checkpoint
    sim = _mesh_floor_simulation(1e-5, GRAVITY)
    sim.mesh_walls.meshes[0].contacts_from = contacts_from
    sim.use_compiled_steps = compiled
    sim.add_particles([[0.0, 0.0, RADIUS + 1e-3]], RADIUS, "glass")
    rows = []

    class Record(fragdem.Operation):
        def __call__(self, s):
            rows.append((s.particles.positions[0, 2], s.particles.velocities[0, 2]))

    if split is None:
        sim.add_operation(Record())
        sim.run(steps, progress=False)
        return np.array(rows)
    sim.run(split, progress=False)
    path = save_checkpoint(sim, tmp_path / "split.h5")
    resumed = load_checkpoint(path)
    resumed.add_operation(Record())
    resumed.run(steps - split, progress=False)
    return np.array(rows)


def test_a_mesh_becomes_a_wall_at_contacts_from_as_if_it_had_been_one():
    """A floor whose contacts start at 10 ms or 14.2 ms, before the sphere reaches it (14.28 ms), stops
    the sphere exactly as a floor that is a wall from the start, bit for bit, also in the
    compiled loop of quiet steps (which must stop there for the grid to be made anew); a
    floor whose contacts start at 30 ms lets it fall through freely until then:
    z = z0 - g t^2 / 2 (velocity Verlet is exact for a constant force)."""
    always = _drop_on_late_floor(0.0, 2000)
    assert always[:, 1].max() > 0.05       # (it bounced)
    for contacts_from in (0.01, 0.0142):   # (the second 8 steps before the sphere touches)
        late = _drop_on_late_floor(contacts_from, 2000)
        python_steps = _drop_on_late_floor(contacts_from, 2000, compiled=False)
        assert np.array_equal(late, always)
        assert np.array_equal(python_steps, always)
    through = _drop_on_late_floor(0.03, 2000)
    times = 1e-5 * np.arange(2001)    # (the record before the first step, then after each)
    assert np.allclose(through[:, 0], RADIUS + 1e-3 - 0.5 * 9.81 * times ** 2, rtol=0.0,
                       atol=1e-12)
    assert np.allclose(through[:, 1], -9.81 * times, rtol=1e-12, atol=0.0)


def test_a_run_split_before_contacts_from_resumes_exactly(tmp_path):
    """A checkpoint at 5 ms (the floor no wall yet, contacts_from 10 ms is stored with the
    mesh) resumes to the uninterrupted run's bits, the floor becoming a wall at 10 ms."""
    whole = _drop_on_late_floor(0.01, 2000)
    resumed = _drop_on_late_floor(0.01, 2000, split=500, tmp_path=tmp_path)
    assert np.array_equal(resumed, whole[501:])    # (the resumed run records after its steps)


def test_inserted_particles_keep_off_a_mesh_only_once_it_is_a_wall():
    """As LIGGGHTS' insertion, which sees only the wall/gran meshes: wall_obstacles holds a
    mesh's triangles from contacts_from on."""
    from fragdem.insertion import wall_obstacles
    sim = _mesh_floor_simulation(1e-5, GRAVITY)
    floor = sim.mesh_walls.meshes[0]
    floor.contacts_from = 1e-4
    assert wall_obstacles(sim).triangles.shape[0] == 0
    sim.run(10, progress=False)
    assert wall_obstacles(sim).triangles.shape[0] == 2


def test_contacts_from_is_checked():
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(fragdem.ValidationError,
                       match=r"mesh wall 'lid': contacts_from = -1 is out of range: must be >= 0"):
        MeshWall(vertices, [[0, 1, 2]], "glass", name="lid", contacts_from=-1)
    mesh = MeshWall(vertices, [[0, 1, 2]], "glass", contacts_from=math.inf)
    with pytest.raises(fragdem.ValidationError, match="contacts_from = 'soon'"):
        mesh.contacts_from = "soon"
    assert not mesh.has_contacts(1e9, 1e-5)
