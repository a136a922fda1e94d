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
