import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from fragdem.errors import ValidationError
from fragdem.io import vtk as vtk_module
from fragdem.io.vtk import VTKSeries, write_particles_vtu, write_walls_vtu


def particle_data(n: int, seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    positions = rng.random((n, 3))
    data = {
        "id": np.arange(n, dtype=np.int64) + 1000,
        "material": rng.integers(0, 3, n).astype(np.int32),
        "radius": rng.random(n) * 1e-3,
        "velocity": rng.normal(size=(n, 3)),
        "angular_velocity": rng.normal(size=(n, 3)),
        "force": rng.normal(size=(n, 3)),
        "psd": rng.random((n, 5)),
    }
    return positions, data


def pvd_entries(path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


@pytest.mark.parametrize("compression", ["zlib", None])
def test_particles_round_trip(tmp_path, compression):
    positions, data = particle_data(17)
    path = write_particles_vtu(tmp_path / "frame.vtu", positions, data, compression=compression)
    mesh = meshio.read(path)
    np.testing.assert_array_equal(mesh.points, positions)
    assert [block.type for block in mesh.cells] == ["vertex"]
    np.testing.assert_array_equal(mesh.cells[0].data.ravel(), np.arange(17))
    assert set(mesh.point_data) == set(data)
    for name, array in data.items():
        read = mesh.point_data[name]
        assert read.dtype == array.dtype, name
        np.testing.assert_array_equal(read.reshape(array.shape), array, err_msg=name)


def test_bool_data_is_stored_as_uint8(tmp_path):
    path = write_particles_vtu(tmp_path / "b.vtu", np.zeros((2, 3)),
                               {"broken": np.array([True, False])})
    read = meshio.read(path).point_data["broken"]
    assert read.dtype == np.uint8 and read.tolist() == [1, 0]


def test_empty_frame_is_valid_vtk(tmp_path):
    positions, data = particle_data(0)
    path = write_particles_vtu(tmp_path / "empty.vtu", positions, data)
    root = ET.parse(path).getroot()
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == "0" and piece.get("NumberOfCells") == "0"
    names = {a.get("Name") for a in piece.iter("DataArray")}
    assert set(data) <= names and {"connectivity", "offsets", "types"} <= names
    # uncompressed base64 blocks of zero bytes: a 4-byte length header of 0
    for array in piece.iter("DataArray"):
        assert array.text.strip() == "AAAAAA=="


def test_particle_input_errors(tmp_path):
    with pytest.raises(ValidationError, match="shape"):
        write_particles_vtu(tmp_path / "x.vtu", np.zeros((3, 2)), {})
    with pytest.raises(ValidationError, match="radius"):
        write_particles_vtu(tmp_path / "x.vtu", np.zeros((3, 3)), {"radius": np.ones(4)})
    with pytest.raises(ValidationError, match="dtype"):
        write_particles_vtu(tmp_path / "x.vtu", np.zeros((1, 3)), {"name": np.array(["a"])})
    with pytest.raises(ValidationError, match=".vtu"):
        write_particles_vtu(tmp_path / "x.vtk", np.zeros((1, 3)), {})
    with pytest.raises(ValidationError, match="compression"):
        write_particles_vtu(tmp_path / "x.vtu", np.zeros((1, 3)), {}, compression="gzip")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_previous_frame(tmp_path, monkeypatch):
    positions, data = particle_data(5)
    path = write_particles_vtu(tmp_path / "frame.vtu", positions, data)
    before = path.read_bytes()

    def broken_write(filename, *args, **kwargs):
        with open(filename, "w") as handle:
            handle.write("<VTKFile")
        raise OSError("disk full")

    monkeypatch.setattr(vtk_module.meshio, "write", broken_write)
    with pytest.raises(OSError, match="disk full"):
        write_particles_vtu(path, positions * 2, data)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frame.vtu"]


def polygon_normal(corners: np.ndarray) -> np.ndarray:
    total = np.zeros(3)
    for i in range(1, len(corners) - 1):
        total += 0.5 * np.cross(corners[i] - corners[0], corners[i + 1] - corners[0])
    return total


def test_square_wall(tmp_path):
    centre, normal = np.array([1.0, 2.0, 3.0]), np.array([0.0, 3.0, 4.0])
    mesh = meshio.read(write_walls_vtu(tmp_path / "w.vtu", [(centre, normal, 0.5)]))
    assert [b.type for b in mesh.cells] == ["quad"]
    corners = mesh.points[mesh.cells[0].data[0]]
    unit = normal / 5.0
    np.testing.assert_allclose((corners - centre) @ unit, 0.0, atol=1e-12)
    np.testing.assert_allclose(corners.mean(axis=0), centre, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(corners - centre, axis=1), 0.5 * np.sqrt(2))
    area_vector = polygon_normal(corners)
    np.testing.assert_allclose(area_vector, 1.0 * unit, atol=1e-12)  # side 1, along the normal
    assert mesh.cell_data["wall_id"][0].tolist() == [0]


def test_walls_clipped_to_bounds_and_triangle_mesh(tmp_path):
    box = ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    walls = [
        ((0.0, 0.0, -1.0), (0.0, 0.0, 1.0), box),   # floor of the box: a 2 x 2 quad
        ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), box),    # oblique cut: regular hexagon
        ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), ((-1, 0, 0), (2, 0, 3))),  # flat bounds
        (np.eye(3), np.array([[0, 1, 2]])),
    ]
    mesh = meshio.read(write_walls_vtu(tmp_path / "walls.vtu", walls))
    blocks = {b.type: b.data for b in mesh.cells}
    ids = {b.type: d for b, d in zip(mesh.cells, mesh.cell_data["wall_id"])}
    assert ids["quad"].tolist() == [0, 2]
    floor = mesh.points[blocks["quad"][0]]
    np.testing.assert_allclose(floor[:, 2], -1.0)
    np.testing.assert_allclose(sorted(map(tuple, floor[:, :2].round(12))),
                               [(-1, -1), (-1, 1), (1, -1), (1, 1)])
    np.testing.assert_allclose(polygon_normal(floor), [0, 0, 4.0], atol=1e-12)
    flat = mesh.points[blocks["quad"][1]]
    np.testing.assert_allclose(np.linalg.norm(polygon_normal(flat)), 9.0)
    assert polygon_normal(flat)[1] > 0
    hexagon = ids["triangle"] == 1
    assert hexagon.sum() == 4
    area = sum(polygon_normal(mesh.points[t]) for t in blocks["triangle"][hexagon])
    np.testing.assert_allclose(area, 3 * np.sqrt(3) * np.ones(3) / np.sqrt(3), atol=1e-9)
    mesh_triangle = blocks["triangle"][ids["triangle"] == 3]
    np.testing.assert_allclose(mesh.points[mesh_triangle[0]], np.eye(3))


def test_wall_errors(tmp_path):
    with pytest.raises(ValidationError, match="does not cut"):
        write_walls_vtu(tmp_path / "w.vtu", [((0, 0, 5), (0, 0, 1), ((0, 0, 0), (1, 1, 1)))])
    with pytest.raises(ValidationError, match="non-zero"):
        write_walls_vtu(tmp_path / "w.vtu", [((0, 0, 0), (0, 0, 0), 1.0)])
    with pytest.raises(ValidationError, match="half_size"):
        write_walls_vtu(tmp_path / "w.vtu", [((0, 0, 0), (0, 0, 1), -1.0)])
    with pytest.raises(ValidationError, match="outside"):
        write_walls_vtu(tmp_path / "w.vtu", [(np.eye(3), [[0, 1, 3]])])
    with pytest.raises(ValidationError, match="walls\\[0\\]"):
        write_walls_vtu(tmp_path / "w.vtu", ["floor"])


def test_series_writes_frames_and_valid_pvd(tmp_path):
    series = VTKSeries(tmp_path / "out", "particles")
    assert pvd_entries(series.pvd_path) == []
    times = [0.0, 1e-4, 2.5e-4]
    written = []
    for k, time in enumerate(times):
        positions, data = particle_data(4 + k, seed=k)
        written.append((positions, data))
        series.add_frame(time, positions, data)
        assert len(pvd_entries(series.pvd_path)) == k + 1  # valid after every frame
    names = [f"particles_{k:06d}.vtu" for k in range(3)]
    assert series.frames == list(zip(times, names))
    assert pvd_entries(series.pvd_path) == list(zip(times, names))
    for name, (positions, data) in zip(names, written):
        mesh = meshio.read(tmp_path / "out" / name)
        np.testing.assert_array_equal(mesh.points, positions)
        np.testing.assert_array_equal(mesh.point_data["psd"], data["psd"])
    with pytest.raises(ValidationError, match="must be >"):
        series.add_frame(2.5e-4, *particle_data(1))
    assert not any(".tmp" in p.name for p in (tmp_path / "out").iterdir())


def test_series_resume_and_truncate(tmp_path):
    first = VTKSeries(tmp_path, "run")
    for time in (0.0, 0.1, 0.2, 0.3):
        first.add_frame(time, *particle_data(3))
    resumed = VTKSeries(tmp_path, "run", resume=True)
    assert resumed.frames == first.frames and resumed.next_index == 4
    resumed.add_frame(0.4, *particle_data(2))
    assert resumed.frames[-1] == (0.4, "run_000004.vtu")

    # restart from a checkpoint at t = 0.2: frames at 0.2 and later go away
    again = VTKSeries(tmp_path, "run", resume=True)
    assert again.truncate_after(0.2) == 3
    assert again.frames == [(0.0, "run_000000.vtu"), (0.1, "run_000001.vtu")]
    assert not (tmp_path / "run_000003.vtu").exists()
    again.add_frame(0.2, *particle_data(5))
    entries = pvd_entries(tmp_path / "run.pvd")
    assert entries == [(0.0, "run_000000.vtu"), (0.1, "run_000001.vtu"), (0.2, "run_000002.vtu")]
    assert len(meshio.read(tmp_path / "run_000002.vtu").points) == 5
    assert again.truncate_after(0.1, inclusive=False) == 1 and len(again) == 2


def test_series_without_resume_starts_fresh(tmp_path):
    series = VTKSeries(tmp_path, "p")
    series.add_frame(1.0, *particle_data(2))
    fresh = VTKSeries(tmp_path, "p", resume=False)
    assert fresh.frames == [] and pvd_entries(tmp_path / "p.pvd") == []
    assert VTKSeries(tmp_path, "new", resume=True).frames == []  # nothing to resume


def test_series_rejects_bad_pvd_and_prefix(tmp_path):
    (tmp_path / "bad.pvd").write_text("<VTKFile")
    with pytest.raises(ValidationError, match="not valid XML"):
        VTKSeries(tmp_path, "bad", resume=True)
    with pytest.raises(ValidationError, match="prefix"):
        VTKSeries(tmp_path, "a/b")


# -- walls of a simulation: static once, moving per frame ----------------------------------------


def test_walls_ids_materials_velocities_and_fallback(tmp_path):
    walls = [
        ((0.0, 0.0, 0.5), (0.0, 0.0, 1.0), ((-1, -1, -1), (1, 1, 1)), 0.25),  # cuts: box section
        ((0.0, 0.0, 5.0), (0.0, 0.0, 1.0), ((-1, -1, -1), (1, 1, 1)), 0.25),  # outside: square
        (np.eye(3), np.array([[0, 1, 2]])),
    ]
    field = ((1.0, 0.0, 0.0), (0.0, 0.0, 2.0), (0.0, 0.0, 0.0))   # v = (1, 0, 0) + 2 e_z x x
    path = write_walls_vtu(tmp_path / "w.vtu", walls, wall_ids=[7, 8, 9], materials=[2, 2, 1],
                           velocities=[(0.0, 0.0, -1.0), None, field])
    mesh = meshio.read(path)
    blocks = {b.type: b.data for b in mesh.cells}
    data = {name: {b.type: d for b, d in zip(mesh.cells, arrays)}
            for name, arrays in mesh.cell_data.items()}
    assert data["wall_id"]["quad"].tolist() == [7, 8] and data["wall_id"]["triangle"].tolist() \
        == [9]
    assert data["material"]["quad"].tolist() == [2, 2]
    assert data["material"]["triangle"].tolist() == [1]
    section, square = (mesh.points[q] for q in blocks["quad"])
    np.testing.assert_allclose(section[:, 2], 0.5)
    np.testing.assert_allclose(np.abs(section[:, :2]), 1.0)
    np.testing.assert_allclose(square.mean(axis=0), [0, 0, 5.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(square - [0, 0, 5.0], axis=1), 0.25 * np.sqrt(2))
    np.testing.assert_allclose(data["velocity"]["quad"], [[0, 0, -1.0], [0, 0, 0]])
    centre = np.ones(3) / 3.0
    np.testing.assert_allclose(data["velocity"]["triangle"][0],
                               np.array([1.0, 0, 0]) + np.cross([0, 0, 2.0], centre))
    with pytest.raises(ValidationError, match="velocities\\[1\\]"):
        write_walls_vtu(tmp_path / "x.vtu", walls, velocities=[None, (1.0, 2.0), None])
    with pytest.raises(ValidationError, match="wall_ids"):
        write_walls_vtu(tmp_path / "x.vtu", walls, wall_ids=[0, 1])
    with pytest.raises(ValidationError, match="does not cut"):
        write_walls_vtu(tmp_path / "x.vtu", [walls[1][:3]])


def drum_mesh(segments=12, radius=0.1, height=0.05):
    """Open cylinder about the z axis: 2 * segments triangles."""
    angles = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(segments)], 1)
    vertices = np.concatenate([ring, ring + [0.0, 0.0, height]])
    triangles = []
    for k in range(segments):
        a, b = k, (k + 1) % segments
        triangles += [(a, b, b + segments), (a, b + segments, a + segments)]
    return vertices, np.array(triangles)


def wall_simulation():
    import fragdem
    from fragdem.mesh import MeshWall
    from fragdem.motion import Rotation, Vibration
    from fragdem.walls import PlaneWall

    sim = fragdem.Simulation(timestep=1e-5)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e9, poissons_ratio=0.25)
    sim.add_material("steel", density=7800.0, youngs_modulus=2e11, poissons_ratio=0.3)
    sim.add_particles([[0.0, 0.0, 0.02], [0.03, 0.0, 0.02]], 0.005, "glass")
    floor = sim.add_wall(PlaneWall((0.0, 0.0, -0.01), (0.0, 0.0, 1.0), "steel", name="floor"))
    lid = sim.add_wall(PlaneWall((0.0, 0.0, 0.2), (0.0, 0.0, -1.0), "glass", name="lid",
                                 velocity=(0.0, 0.0, -0.1)))
    shaker = sim.add_wall(PlaneWall((0.3, 0.0, 0.0), (-1.0, 0.0, 0.0), "steel", name="shaker",
                                    motion=Vibration((0.01, 0.0, 0.0), 5.0)))
    drum = sim.add_mesh_wall(MeshWall(*drum_mesh(), "steel", name="drum",
                                      motion=Rotation((0.01, 0.02, 0.0), (0.0, 0.3, 1.0), 2.0)))
    chute = sim.add_mesh_wall(MeshWall(np.array([[0, 0, 0.1], [0.1, 0, 0.1], [0, 0.1, 0.1],
                                                 [0.1, 0.1, 0.1]]),
                                       np.array([[0, 1, 2], [1, 3, 2]]), "glass", name="chute"))
    return sim, dict(floor=floor, lid=lid, shaker=shaker, drum=drum, chute=chute)


def cells_of(mesh, wall_id):
    """{cell type: (connectivity, velocity)} of the cells of one wall in a walls file."""
    found = {}
    for block, ids, velocity in zip(mesh.cells, mesh.cell_data["wall_id"],
                                    mesh.cell_data["velocity"]):
        rows = ids == wall_id
        if rows.any():
            found[block.type] = (block.data[rows], velocity[rows])
    return found


def test_writer_moving_walls_per_frame_static_once(tmp_path):
    from fragdem.outputs import VTKWriter

    sim, walls = wall_simulation()
    drum, lid, shaker, chute = walls["drum"], walls["lid"], walls["shaker"], walls["chute"]
    ids = dict(floor=0, lid=1, shaker=2, drum=3, chute=4)
    writer = sim.add_operation(VTKWriter(tmp_path, every=1, wall_extent=0.2))
    static_file = tmp_path / "walls.vtu"
    static_bytes = static_file.read_bytes()
    times = [0.0, 0.3]
    for time in times:
        sim.time = time
        writer(sim)
    names = ["walls_000000.vtu", "walls_000001.vtu"]
    assert pvd_entries(tmp_path / "walls.pvd") == list(zip(times, names))
    assert pvd_entries(tmp_path / "particles.pvd") == list(zip(times, ["particles_000000.vtu",
                                                                        "particles_000001.vtu"]))
    # static geometry: written once, the static plane and the static mesh only
    assert static_file.read_bytes() == static_bytes
    static = meshio.read(static_file)
    assert sorted(set(np.concatenate(static.cell_data["wall_id"]).tolist())) == [0, 4]
    chute_cells = cells_of(static, ids["chute"])
    assert list(chute_cells) == ["triangle"]
    connectivity, velocity = chute_cells["triangle"]
    assert len(connectivity) == chute.triangle_count
    np.testing.assert_array_equal(static.points[connectivity], chute.vertices[chute.triangles])
    np.testing.assert_array_equal(velocity, 0.0)
    assert set(static.cell_data_dict["material"]["quad"].tolist()) == {1}   # steel floor

    for time, name in zip(times, names):
        frame = meshio.read(tmp_path / name)
        assert sorted(set(np.concatenate(frame.cell_data["wall_id"]).tolist())) == [1, 2, 3]
        # the rotating mesh at the frame's time
        connectivity, velocity = cells_of(frame, ids["drum"])["triangle"]
        assert len(connectivity) == drum.triangle_count == 24
        np.testing.assert_allclose(frame.points[connectivity],
                                   drum.vertices_at(time)[drum.triangles], rtol=0, atol=1e-12)
        centres = drum.vertices_at(time)[drum.triangles].mean(axis=1)
        np.testing.assert_allclose(velocity, drum.motion.velocity_at(centres, time), atol=1e-12)
        # the moving planes: squares of half size wall_extent about their current point
        for wall, wall_id in ((lid, ids["lid"]), (shaker, ids["shaker"])):
            connectivity, velocity = cells_of(frame, wall_id)["quad"]
            corners = frame.points[connectivity[0]]
            np.testing.assert_allclose(corners.mean(axis=0), wall.position_at(time), atol=1e-12)
            np.testing.assert_allclose((corners - wall.position_at(time)) @ wall.unit_normal,
                                       0.0, atol=1e-12)
            np.testing.assert_allclose(polygon_normal(corners), 0.16 * wall.unit_normal,
                                       atol=1e-12)
            np.testing.assert_allclose(velocity[0], wall.velocity_at(time), atol=1e-12)
        assert cells_of(frame, ids["lid"])["quad"][0].shape == (1, 4)
        materials = frame.cell_data_dict["material"]
        assert set(materials["quad"].tolist()) == {0, 1} and set(materials["triangle"]) == {1}
    np.testing.assert_allclose(lid.position_at(0.3), [0.0, 0.0, 0.17])
    # the drum did rotate between the frames
    first, second = (meshio.read(tmp_path / name) for name in names)
    assert np.abs(first.points - second.points).max() > 1e-3
    # a frame at a time already written is skipped (as for the particles)
    writer(sim)
    assert len(pvd_entries(tmp_path / "walls.pvd")) == 2


def test_writer_moving_plane_in_domain(tmp_path):
    import fragdem
    from fragdem.outputs import VTKWriter
    from fragdem.walls import PlaneWall

    sim = fragdem.Simulation(timestep=1e-5)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e9, poissons_ratio=0.25)
    sim.set_domain((-1.0, -1.0, 0.0), (1.0, 1.0, 2.0))
    sim.add_wall(PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "glass"))
    piston = sim.add_wall(PlaneWall((0.0, 0.0, 1.5), (0.0, 0.0, -1.0), "glass",
                                    velocity=(0.0, 0.0, 1.0)))
    writer = sim.add_operation(VTKWriter(tmp_path, every=1, wall_extent=0.5))
    for time in (0.0, 0.25, 1.0):     # at t = 1 the piston is above the domain box
        sim.time = time
        writer(sim)
    entries = pvd_entries(tmp_path / "walls.pvd")
    assert [t for t, _ in entries] == [0.0, 0.25, 1.0]
    for time, name in entries:
        frame = meshio.read(tmp_path / name)
        assert frame.cell_data["wall_id"][0].tolist() == [1]
        corners = frame.points[frame.cells[0].data[0]]
        np.testing.assert_allclose(corners[:, 2], 1.5 + time, atol=1e-12)
        np.testing.assert_allclose(corners.mean(axis=0), piston.position_at(time), atol=1e-12)
        half = 1.0 if time < 0.5 else 0.5   # inside: the box section; outside: the square
        np.testing.assert_allclose(np.abs(corners[:, :2]), half, atol=1e-12)
    static = meshio.read(tmp_path / "walls.vtu")
    assert static.cell_data["wall_id"][0].tolist() == [0]


def test_writer_static_walls_only_keep_the_old_files(tmp_path):
    import fragdem
    from fragdem.mesh import MeshWall
    from fragdem.outputs import VTKWriter

    sim = fragdem.Simulation(timestep=1e-5)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e9, poissons_ratio=0.25)
    sim.add_box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), "glass", open_top=True)
    writer = sim.add_operation(VTKWriter(tmp_path / "planes", every=1))
    sim.time = 0.0
    writer(sim)
    assert sorted(p.name for p in (tmp_path / "planes").iterdir()) == \
        ["particles.pvd", "particles_000000.vtu", "walls.vtu"]
    planes = meshio.read(tmp_path / "planes" / "walls.vtu")
    assert planes.cell_data_dict["wall_id"]["quad"].tolist() == [0, 1, 2, 3, 4]

    # a static mesh only (added after the writer): written once into walls.vtu at the next frame
    sim = fragdem.Simulation(timestep=1e-5)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e9, poissons_ratio=0.25)
    writer = sim.add_operation(VTKWriter(tmp_path / "mesh", every=1))
    assert not (tmp_path / "mesh" / "walls.vtu").exists()
    vertices, triangles = drum_mesh(segments=5)
    mesh = sim.add_mesh_wall(MeshWall(vertices, triangles, "glass"))
    for time in (0.0, 1.0):
        sim.time = time
        writer(sim)
    assert sorted(p.name for p in (tmp_path / "mesh").iterdir()) == \
        ["particles.pvd", "particles_000000.vtu", "particles_000001.vtu", "walls.vtu"]
    read = meshio.read(tmp_path / "mesh" / "walls.vtu")
    assert [b.type for b in read.cells] == ["triangle"]
    assert len(read.cells[0].data) == mesh.triangle_count == 10
    np.testing.assert_array_equal(read.points[read.cells[0].data], vertices[triangles])


def test_writer_resume_truncates_the_wall_series(tmp_path):
    from fragdem.errors import ValidationError as Error
    from fragdem.outputs import VTKWriter

    sim, _ = wall_simulation()
    writer = sim.add_operation(VTKWriter(tmp_path, every=1))
    for time in (0.0, 0.1, 0.2, 0.3):
        sim.time = time
        writer(sim)
    sim.time = 0.1          # restart from a checkpoint at t = 0.1
    resumed = VTKWriter(tmp_path, every=1, resume=True)
    resumed.attach(sim)
    assert pvd_entries(tmp_path / "walls.pvd") == [(0.0, "walls_000000.vtu"),
                                                   (0.1, "walls_000001.vtu")]
    assert not (tmp_path / "walls_000002.vtu").exists()
    resumed(sim)            # the initial output at the restart time: already there
    sim.time = 0.15
    resumed(sim)
    assert pvd_entries(tmp_path / "walls.pvd")[-1] == (0.15, "walls_000002.vtu")
    assert pvd_entries(tmp_path / "particles.pvd")[-1] == (0.15, "particles_000002.vtu")
    with pytest.raises(Error, match="wall_prefix"):
        VTKWriter(tmp_path / "other", prefix="walls").attach(sim)


def test_writer_draws_cylinder_walls_as_their_surface(tmp_path):
    """A cylinder wall (no unit normal) is written as triangles on its surface, over the
    domain's extent along its axis; a turning one per frame with its surface velocity."""
    import fragdem
    from fragdem.outputs import CYLINDER_SEGMENTS, VTKWriter
    from fragdem.walls import CylinderWall

    sim = fragdem.Simulation(timestep=1e-5)
    sim.add_material("glass", density=2500.0, youngs_modulus=1e9, poissons_ratio=0.25)
    sim.set_domain((-0.1, -0.1, 0.0), (0.1, 0.1, 0.3))
    sim.add_wall(CylinderWall((0.01, 0.0, 0.0), "z", 0.05, "glass", name="pipe"))
    sim.add_wall(CylinderWall((0.0, 0.0, 0.0), "z", 0.08, "glass", name="drum",
                              angular_velocity=2.0))
    writer = sim.add_operation(VTKWriter(tmp_path, every=1))
    sim.time = 0.0
    writer(sim)
    static = meshio.read(tmp_path / "walls.vtu")
    [(connectivity, velocity)] = cells_of(static, 0).values()
    assert len(connectivity) == 2 * CYLINDER_SEGMENTS
    points = static.points[np.unique(connectivity)]
    np.testing.assert_allclose(np.hypot(points[:, 0] - 0.01, points[:, 1]), 0.05)
    np.testing.assert_allclose(sorted(set(np.round(points[:, 2], 12))), [0.0, 0.3])
    moving = meshio.read(tmp_path / "walls_000000.vtu")
    [(connectivity, velocity)] = cells_of(moving, 1).values()
    centres = moving.points[connectivity].mean(axis=1)
    np.testing.assert_allclose(velocity, np.cross([0.0, 0.0, 2.0], centres), atol=1e-12)
