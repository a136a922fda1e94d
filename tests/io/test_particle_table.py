"""Tests of fragdem.io.particle_table: CSV particle tables."""
import os

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fragdem.errors import ValidationError
from fragdem.io.particle_table import read_particle_table, write_particle_table


def bits(array):
    """Bit pattern of a float array, so -0.0 and 0.0 (and every last digit) are told apart."""
    return np.ascontiguousarray(array, dtype=np.float64).view(np.int64)


def full_table(count, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "id": np.arange(10, 10 + count),
        "positions": rng.normal(size=(count, 3)) * 1e-2,
        "radii": rng.uniform(1e-4, 1e-3, count),
        "mass": rng.uniform(1e-6, 1e-5, count),
        "velocities": rng.normal(size=(count, 3)),
        "angular_velocities": rng.normal(size=(count, 3)) * 100.0,
        "material": [f"glass, type {index % 3} \"A\"" for index in range(count)],
    }


def test_round_trip_is_exact(tmp_path):
    table = full_table(500)
    table["positions"][0] = [-0.0, 5e-324, 1.7976931348623157e308]
    path = tmp_path / "particles.csv"
    write_particle_table(path, table)
    result = read_particle_table(path)
    assert np.array_equal(bits(result["positions"]), bits(table["positions"]))
    assert np.array_equal(bits(result["radii"]), bits(table["radii"]))
    assert np.array_equal(bits(result["masses"]), bits(table["mass"]))
    assert np.array_equal(bits(result["velocities"]), bits(table["velocities"]))
    assert np.array_equal(bits(result["angular_velocities"]), bits(table["angular_velocities"]))
    assert result["ids"].dtype == np.int64 and np.array_equal(result["ids"], table["id"])
    assert result["materials"] == table["material"]


def test_header_expands_vectors_in_fixed_order(tmp_path):
    path = tmp_path / "particles.csv"
    write_particle_table(path, full_table(3))
    header = path.read_text(encoding="utf-8").splitlines()[0]
    assert header == "id,x,y,z,radius,mass,vx,vy,vz,wx,wy,wz,material"


def test_read_result_writes_back_identically(tmp_path):
    first = tmp_path / "first.csv"
    second = tmp_path / "second.csv"
    write_particle_table(first, full_table(50))
    write_particle_table(second, read_particle_table(first))
    assert first.read_bytes() == second.read_bytes()


def test_minimal_columns_and_default_ids(tmp_path):
    path = tmp_path / "minimal.csv"
    write_particle_table(path, {"x": [0.0, 1.0], "y": [0.0, 2.0], "z": [0.5, 0.25],
                                "radius": [0.1, 0.2]})
    result = read_particle_table(path)
    assert np.array_equal(result["positions"], [[0.0, 0.0, 0.5], [1.0, 2.0, 0.25]])
    assert np.array_equal(result["ids"], [0, 1])
    assert set(result) == {"positions", "radii", "ids"}


def test_diameter_column_is_accepted(tmp_path):
    path = tmp_path / "by_diameter.csv"
    path.write_text(" x , y , z , diameter\n0,0,0,0.002\n1e-3,2e-3,3e-3,0.003\n\n",
                    encoding="utf-8")
    result = read_particle_table(path)
    assert np.array_equal(result["radii"], [0.001, 0.0015])
    assert result["positions"].shape == (2, 3)
    assert "ids" not in result and "velocities" not in result


def test_empty_table_round_trips(tmp_path):
    path = tmp_path / "empty.csv"
    write_particle_table(path, {"positions": np.empty((0, 3)), "radius": np.empty(0)})
    result = read_particle_table(path)
    assert result["positions"].shape == (0, 3) and result["radii"].shape == (0,)


def test_write_is_atomic_and_leaves_no_temporary_files(tmp_path):
    path = tmp_path / "particles.csv"
    write_particle_table(path, full_table(5))
    original = path.read_bytes()
    bad = full_table(5)
    bad["material"][2] = 7  # not a string: refused before anything is written
    with pytest.raises(ValidationError, match="material"):
        write_particle_table(path, bad)
    assert path.read_bytes() == original
    write_particle_table(path, full_table(6, seed=1))
    assert sorted(os.listdir(tmp_path)) == ["particles.csv"]


@pytest.mark.parametrize("columns, expected", [
    ({"x": [0.0], "y": [0.0], "radius": [1.0]}, r"missing \['z'\]"),
    ({"radius": [1.0]}, "x, y, z"),
    ({"positions": [[0.0, 0.0, 0.0]]}, "radius or diameter"),
    ({"positions": [[0.0, 0.0, 0.0]], "radius": [1.0], "diameter": [2.0]}, "both"),
    ({"positions": [[0.0, 0.0, 0.0]], "radius": [-1.0]}, "'radius'"),
    ({"positions": [[0.0, 0.0, 0.0]], "radius": [1.0, 2.0]}, "'radius'"),
    ({"positions": [[0.0, 0.0, 0.0]], "radius": [1.0], "vx": [0.0]}, "vy"),
    ({"positions": [[0.0, 0.0, 0.0]], "radius": [1.0], "radus": [1.0]}, "did you mean 'radius'"),
    ({"positions": [[0.0, 0.0, 0.0]], "x": [1.0], "radius": [1.0]}, "twice"),
    ({"positions": [[0.0, 0.0]], "radius": [1.0]}, "positions"),
    ({"positions": [[float("nan"), 0.0, 0.0]], "radius": [1.0]}, "'x'"),
    ({"positions": [[0.0, 0.0, 0.0]], "radius": [1.0], "id": [1.5]}, "'id'"),
])
def test_write_rejects_bad_columns(tmp_path, columns, expected):
    with pytest.raises(ValidationError, match=expected):
        write_particle_table(tmp_path / "bad.csv", columns)
    assert not os.listdir(tmp_path)


def test_write_rejects_missing_folder(tmp_path):
    with pytest.raises(ValidationError, match="does not exist"):
        write_particle_table(tmp_path / "missing" / "p.csv", {"positions": [[0, 0, 0]],
                                                              "radius": [1.0]})


@pytest.mark.parametrize("text, expected", [
    ("", "empty"),
    ("x,y,radius\n0,0,1\n", r"missing \['z'\]"),
    ("id,radius\n0,1\n", "x, y, z"),
    ("x,y,z\n0,0,0\n", "radius or diameter"),
    ("x,y,z,radius\n0,0,0,1\n0,zero,0,1\n", r"line 3, column 'y': value 'zero' is not a number"),
    ("x,y,z,radius\n0,0,0,1\n0,0,0\n", "line 3 has 3 values"),
    ("x,y,z,radius\n0,0,0,0\n", "line 2, column 'radius'.*> 0"),
    ("x,y,z,radius\n0,nan,0,1\n", "line 2, column 'y'.*finite"),
    ("id,x,y,z,radius\n1.5,0,0,0,1\n", "line 2, column 'id'.*integer"),
    ("x,y,z,radius,vx\n0,0,0,1,0\n", "vy"),
    ("x,y,z,radius,colour\n0,0,0,1,red\n", "'colour' is not known"),
    ("x,y,z,radius,x\n0,0,0,1,0\n", "twice"),
])
def test_read_rejects_bad_files(tmp_path, text, expected):
    path = tmp_path / "table.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValidationError, match=expected) as caught:
        read_particle_table(path)
    assert str(path) in str(caught.value)


def test_read_missing_file_names_the_path(tmp_path):
    with pytest.raises(ValidationError, match="nothere.csv"):
        read_particle_table(tmp_path / "nothere.csv")


finite_floats = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(values=st.lists(st.tuples(finite_floats, finite_floats, finite_floats,
                                 st.floats(min_value=5e-324, allow_infinity=False),
                                 finite_floats, st.text(max_size=8)),
                       min_size=1, max_size=20))
@example(values=[(0.0, -0.0, 1e-300, 5e-324, -1.5, "\r"),
                 (1.0, 2.0, 3.0, 1.0, 0.0, "a\nb,\"c\"\x00")])
def test_round_trip_property(tmp_path_factory, values):
    path = tmp_path_factory.mktemp("tables") / "particles.csv"
    array = np.array([row[:5] for row in values], dtype=np.float64)
    materials = [row[5] for row in values]
    write_particle_table(path, {"positions": array[:, :3], "radius": array[:, 3],
                                "vx": array[:, 4], "vy": array[:, 4], "vz": array[:, 4],
                                "material": materials})
    result = read_particle_table(path)
    assert np.array_equal(bits(result["positions"]), bits(array[:, :3]))
    assert np.array_equal(bits(result["radii"]), bits(array[:, 3]))
    assert np.array_equal(bits(result["velocities"][:, 0]), bits(array[:, 4]))
    assert result["materials"] == materials
