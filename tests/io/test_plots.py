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
                          "max_overlap_ratio": 0.001, "wall_time": 0.1 * step})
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
