import numpy as np
import pytest

from fragdem.errors import ValidationError
from fragdem.io.plots import (PSDTable, plot_calibration, plot_events, plot_psd, plot_thermo,
                              psd_column_names, read_psd_table, write_psd_table)
from fragdem.io.thermo import ThermoTable

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 1024
    assert not any(".tmp" in p.name for p in path.parent.iterdir())


EDGES = [1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3]


def test_psd_table_round_trip_and_normalisation(tmp_path):
    path = tmp_path / "psd.csv"
    masses = [[0.0, 0.0, 1.0, 3.0], [0.5, 0.5, 1.0, 2.0], [1.0, 1.0, 1.0, 1.0]]
    with PSDTable(path, EDGES) as table:
        for k, mass in enumerate(masses):
            table.append(100 * k, 0.01 * k, mass)
    header = path.read_text().splitlines()[0].split(",")
    assert header == psd_column_names(EDGES)
    assert header[:4] == ["step", "time", "total_mass", "mass_fraction_0.0001_0.0002"]
    times, edges, fractions = read_psd_table(path)
    assert times.tolist() == [0.0, 0.01, 0.02]
    assert edges.tolist() == EDGES
    expected = np.array(masses) / np.array(masses).sum(axis=1, keepdims=True)
    np.testing.assert_allclose(fractions, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fractions.sum(axis=1), 1.0)


def test_psd_table_resume_and_errors(tmp_path):
    path = tmp_path / "psd.csv"
    write_psd_table(path, EDGES, [0, 10, 20], [0.0, 1.0, 2.0], np.ones((3, 4)))
    with PSDTable(path, EDGES, resume=True, resume_step=10) as table:
        table.append(20, 2.5, [1, 2, 3, 4])
    times, _, fractions = read_psd_table(path)
    assert times.tolist() == [0.0, 1.0, 2.5] and fractions[-1].tolist() == [0.1, 0.2, 0.3, 0.4]
    with pytest.raises(ValidationError, match="differ"):
        PSDTable(path, [1e-4, 1e-3], resume=True)
    table = PSDTable(tmp_path / "other.csv", EDGES)
    with pytest.raises(ValidationError, match="shape"):
        table.append(0, 0.0, [1.0, 2.0])
    with pytest.raises(ValidationError, match="sums to 0"):
        table.append(0, 0.0, [0, 0, 0, 0])
    with pytest.raises(ValidationError, match=">= 0"):
        table.append(0, 0.0, [1, -1, 0, 0])
    table.close()
    with pytest.raises(ValidationError, match="increase"):
        PSDTable(tmp_path / "x.csv", [1e-3, 1e-4])
    (tmp_path / "gap.csv").write_text("step,time,mass_fraction_1.0_2.0,mass_fraction_3.0_4.0\n")
    with pytest.raises(ValidationError, match="upper edge"):
        read_psd_table(tmp_path / "gap.csv")


def test_plot_thermo(tmp_path):
    csv_path = tmp_path / "thermo.csv"
    with ThermoTable(csv_path) as table:
        for step in range(20):
            table.append({"step": step * 10, "time": step * 1e-5, "particles": 100 + 3 * step,
                          "contacts": step, "kinetic_energy_translational": np.exp(-step / 5),
                          "kinetic_energy_rotational": 0.1 * np.exp(-step / 7),
                          "max_overlap_ratio": 0.001, "deep_contacts": 0,
                          "inserted_mass": 0.0, "inserted_count": 0, "removed_mass": 0.0,
                          "removed_count": 0, "wall_time": 0.1 * step})
    assert_png(plot_thermo(csv_path, tmp_path / "thermo.png"))
    ThermoTable(tmp_path / "empty.csv").close()
    assert_png(plot_thermo(tmp_path / "empty.csv", tmp_path / "empty.png"))
    with pytest.raises(ValidationError, match="energy"):
        ThermoTable(tmp_path / "no_energy.csv", columns=["step", "time"]).close()
        plot_thermo(tmp_path / "no_energy.csv", tmp_path / "x.png")


def test_plot_psd(tmp_path):
    rng = np.random.default_rng(1)
    edges = np.geomspace(1e-5, 1e-2, 10)
    masses = np.cumsum(rng.random((6, 9)), axis=0)
    write_psd_table(tmp_path / "psd.csv", edges, range(6), np.linspace(0, 1, 6), masses)
    assert_png(plot_psd(tmp_path / "psd.csv", tmp_path / "psd.png", max_curves=4))
    write_psd_table(tmp_path / "zero.csv", [0.0, 1.0, 2.0], [0], [0.0], [[1.0, 1.0]])
    assert_png(plot_psd(tmp_path / "zero.csv", tmp_path / "zero.png"))


def test_plot_events(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "events.csv"
    lines = ["step,time,particle_id,energy,material"]
    for k in range(200):
        lines.append(f"{k * 5},{rng.random() * 0.01!r},{k},{rng.random()!r},\"glass, soda\"")
    path.write_text("\n".join(lines) + "\n")
    assert_png(plot_events(path, tmp_path / "events.png"))
    assert_png(plot_events(path, tmp_path / "steps.png", column="step", interval=100))
    (tmp_path / "none.csv").write_text("step\n")
    assert_png(plot_events(tmp_path / "none.csv", tmp_path / "none.png"))
    with pytest.raises(ValidationError, match="did you mean 'time'"):
        plot_events(path, tmp_path / "x.png", column="tme")
    (tmp_path / "bad.csv").write_text("id\n1\n")
    with pytest.raises(ValidationError, match="'time' or 'step'"):
        plot_events(tmp_path / "bad.csv", tmp_path / "x.png")


def test_plot_calibration(tmp_path):
    energies = np.geomspace(1e-6, 1e-3, 8)
    probabilities = 1 - np.exp(-(energies / 1e-4) ** 0.8)
    x = np.geomspace(1e-6, 1e-3, 100)
    assert_png(plot_calibration(energies, probabilities, x, 1 - np.exp(-(x / 1e-4) ** 0.8),
                                tmp_path / "calibration.png"))
    with pytest.raises(ValidationError, match=r"\[0, 1\]"):
        plot_calibration([1.0], [1.5], [1.0], [1.0], tmp_path / "x.png")
    with pytest.raises(ValidationError, match="same length"):
        plot_calibration([1.0, 2.0], [0.5], [1.0], [1.0], tmp_path / "x.png")
    with pytest.raises(ValidationError, match=".png"):
        plot_calibration([1.0], [0.5], [1.0], [1.0], tmp_path / "x.pdf")


def _thermo_with_power(path, rows=60):
    from fragdem.io.thermo import DEFAULT_COLUMNS
    extra = ("mesh_drum_tx", "mesh_drum_ty", "mesh_drum_tz", "mesh_drum_power",
             "wall_floor_power")
    rng = np.random.default_rng(3)
    with ThermoTable(path, DEFAULT_COLUMNS, extra) as table:
        for step in range(rows):
            torque = -2.0 - 0.5 * rng.random()
            table.append({"step": step * 100, "time": step * 1e-3, "particles": 50,
                          "contacts": 80, "kinetic_energy_translational": 1e-3,
                          "kinetic_energy_rotational": 1e-4, "max_overlap_ratio": 0.01,
                          "deep_contacts": 0, "inserted_mass": 0.0, "inserted_count": 0,
                          "removed_mass": 0.0, "removed_count": 0,
                          "wall_time": 0.01 * step, "mesh_drum_tx": 0.0, "mesh_drum_ty": torque,
                          "mesh_drum_tz": 0.0, "mesh_drum_power": -torque * 6.0,
                          "wall_floor_power": 0.0})


def test_plot_power_writes_png_and_refuses_tables_without_power(tmp_path):
    from fragdem.io.plots import plot_power, power_columns
    from fragdem.io.thermo import read_thermo
    path = tmp_path / "thermo.csv"
    _thermo_with_power(path)
    assert power_columns(read_thermo(path)) == ["mesh_drum_power", "wall_floor_power"]
    assert_png(plot_power(path, tmp_path / "power.png"))
    assert_png(plot_power(path, tmp_path / "raw.png", window=1))
    # the thermo plot gets a power panel when the columns exist
    assert_png(plot_thermo(path, tmp_path / "thermo.png"))
    # a table without <wall>_power columns: a clear error, no PNG
    plain = tmp_path / "plain.csv"
    with ThermoTable(plain) as table:
        table.append({"step": 0, "time": 0.0, "particles": 1, "contacts": 0,
                      "kinetic_energy_translational": 0.0, "kinetic_energy_rotational": 0.0,
                      "max_overlap_ratio": 0.0, "deep_contacts": 0, "inserted_mass": 0.0,
                      "inserted_count": 0, "removed_mass": 0.0, "removed_count": 0,
                      "wall_time": 0.0})
    with pytest.raises(ValidationError, match=r"no wall power column.*_power.*wall_loads=True"):
        plot_power(plain, tmp_path / "plain_power.png")
    assert not (tmp_path / "plain_power.png").exists()
    with pytest.raises(ValidationError, match="window"):
        plot_power(path, tmp_path / "x.png", window=0)


def test_cli_plot_power(tmp_path):
    from click.testing import CliRunner
    from fragdem.cli import main
    runner = CliRunner()
    _thermo_with_power(tmp_path / "thermo.csv")
    result = runner.invoke(main, ["plot", "power", str(tmp_path)])
    assert result.exit_code == 0, result.output
    png = tmp_path / "thermo_power.png"
    assert result.stdout.strip() == str(png)
    assert_png(png)
    result = runner.invoke(main, ["plot", "power", str(tmp_path / "thermo.csv"), "--window", "5"])
    assert result.exit_code == 0, result.output
    # thermo table without power columns: exit 2 with the message
    plain = tmp_path / "plain"
    plain.mkdir()
    ThermoTable(plain / "thermo.csv").close()
    result = runner.invoke(main, ["plot", "power", str(plain)])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: ") and "no wall power column" in result.stderr
    assert not (plain / "thermo_power.png").exists()
    result = runner.invoke(main, ["plot", "power", str(tmp_path / "missing")])
    assert result.exit_code == 2 and "no thermo table" in result.stderr
