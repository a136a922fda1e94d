import io

import numpy as np
import pytest

from fragdem.errors import ValidationError
from fragdem.io.progress import Progress
from fragdem.io.thermo import DEFAULT_COLUMNS, ThermoTable, read_thermo


def row(step: int, **extra) -> dict:
    values = {
        "step": step, "time": step * 1e-6 / 3.0, "particles": 1000 - step // 10,
        "contacts": np.int64(2 * step), "kinetic_energy_translational": 0.1 + 0.2 + step,
        "kinetic_energy_rotational": np.float64(1.0 / 3.0) * 1e-300,
        "max_overlap_ratio": np.float32(0.0031), "deep_contacts": 0, "inserted_mass": 0.25 * step,
        "inserted_count": step // 4, "removed_mass": 0.0, "removed_count": 0,
        "wall_time": 1.5 * step,
    }
    values.update(extra)
    return values


def test_header_rows_and_full_precision(tmp_path):
    path = tmp_path / "thermo.csv"
    rows = [row(0), row(100), row(200)]
    with ThermoTable(path) as table:
        assert table.columns == DEFAULT_COLUMNS
        for values in rows:
            table.append(values)
    assert path.read_text().splitlines()[0] == ",".join(DEFAULT_COLUMNS)
    data = read_thermo(path)
    assert list(data) == list(DEFAULT_COLUMNS)
    assert data["step"].dtype == np.int64 and data["step"].tolist() == [0, 100, 200]
    assert data["contacts"].dtype == np.int64
    for name in ("time", "kinetic_energy_translational", "kinetic_energy_rotational",
                 "max_overlap_ratio", "wall_time"):
        expected = [float(values[name]) for values in rows]
        assert data[name].dtype == np.float64
        assert data[name].tolist() == expected, name  # exact round trip


def test_extra_columns_and_special_values(tmp_path):
    path = tmp_path / "t.csv"
    with ThermoTable(path, columns=["step", "time"], extra_columns=["broken", "flag"]) as table:
        table.append({"step": 1, "time": float("nan"), "broken": 3, "flag": True})
        table.append({"step": 2, "time": float("inf"), "broken": 4, "flag": False})
    data = read_thermo(path)
    assert np.isnan(data["time"][0]) and np.isinf(data["time"][1])
    assert data["flag"].tolist() == [1, 0]


def test_unknown_missing_and_bad_values(tmp_path):
    table = ThermoTable(tmp_path / "t.csv")
    with pytest.raises(ValidationError, match="unknown.*kinetic_energy"):
        table.append(row(1, kinetic_energy=1.0))
    incomplete = row(1)
    del incomplete["contacts"]
    with pytest.raises(ValidationError, match="misses.*contacts"):
        table.append(incomplete)
    with pytest.raises(ValidationError, match="real number"):
        table.append(row(1, particles="many"))
    table.close()
    assert read_thermo(tmp_path / "t.csv")["step"].size == 0  # nothing half-written
    with pytest.raises(ValidationError, match="closed"):
        table.append(row(2))
    with pytest.raises(ValidationError, match="twice"):
        ThermoTable(tmp_path / "u.csv", extra_columns=["time"])
    with pytest.raises(ValidationError, match="column name"):
        ThermoTable(tmp_path / "u.csv", columns=["step", "a,b"])


def test_resume_drops_later_rows_and_appends(tmp_path):
    path = tmp_path / "thermo.csv"
    with ThermoTable(path) as table:
        for step in (0, 100, 200, 300):
            table.append(row(step))
    with ThermoTable(path, resume=True, resume_step=150) as table:
        table.append(row(200, wall_time=99.0))
    data = read_thermo(path)
    assert data["step"].tolist() == [0, 100, 200]
    assert data["wall_time"].tolist() == [0.0, 150.0, 99.0]
    with ThermoTable(path, resume=True) as table:  # no step given: keep everything
        table.append(row(300))
    assert read_thermo(path)["step"].tolist() == [0, 100, 200, 300]
    with ThermoTable(path) as table:  # not resuming: a new table
        pass
    assert read_thermo(path)["step"].size == 0


def test_resume_needs_same_columns(tmp_path):
    path = tmp_path / "thermo.csv"
    ThermoTable(path).close()
    with pytest.raises(ValidationError, match="differ"):
        ThermoTable(path, extra_columns=["psd_d50"], resume=True)
    with pytest.raises(ValidationError, match="resume=True"):
        ThermoTable(path, resume_step=3)


def test_incomplete_last_line_is_ignored(tmp_path):
    path = tmp_path / "thermo.csv"
    with ThermoTable(path, columns=["step", "time"]) as table:
        table.append({"step": 0, "time": 0.0})
        table.append({"step": 1, "time": 0.5})
    with open(path, "a") as handle:  # a writer killed in the middle of a line
        handle.write("2,0.7")
    assert read_thermo(path)["step"].tolist() == [0, 1]
    with ThermoTable(path, columns=["step", "time"], resume=True, resume_step=5) as table:
        table.append({"step": 2, "time": 1.0})
    assert read_thermo(path)["time"].tolist() == [0.0, 0.5, 1.0]
    path.write_text("step,time\n1,2,3\n")
    with pytest.raises(ValidationError, match="line 2"):
        read_thermo(path)


# -- progress display (fragdem.io.progress) --------------------------------------------------


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_progress_is_quiet_when_not_a_terminal(capsys):
    progress = Progress(100, lambda: 10)  # stderr is captured: not a terminal
    assert not progress.enabled
    for done in (10, 50, 100):
        progress.update(done)
    progress.close()
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_progress_shows_rate_and_eta():
    stream, clock = io.StringIO(), FakeClock()
    count = {"n": 1000}
    progress = Progress(200, lambda: count["n"], enabled=True, file=stream, clock=clock)
    clock.now = 1.0
    progress.update(50)
    clock.now = 2.0
    count["n"] = 2000
    progress.update(100)
    assert progress.particle_steps_per_second == pytest.approx((50 * 1000 + 50 * 2000) / 2.0)
    progress.update(120, particle_count=10)
    progress.close()
    progress.close()
    text = stream.getvalue()
    assert "particle-steps/s=" in text and "N=" in text and "/200" in text
    with pytest.raises(ValidationError, match="steps_done"):
        Progress(10, enabled=False).update(-1)


def test_progress_rejects_going_backwards_and_bad_totals():
    progress = Progress(10, enabled=False, initial_step=5)
    with pytest.raises(ValidationError, match=">= 5"):
        progress.update(4)
    with pytest.raises(ValidationError, match="initial_step"):
        Progress(10, enabled=False, initial_step=11)


def test_a_table_without_deep_contacts_resumes_without_it(tmp_path):
    """thermo.csv of a run from before the deep_contacts column: a resumed ThermoWriter keeps
    its header (a changed header would refuse to resume) and appends rows."""
    from fragdem.outputs import ThermoWriter
    from helpers import make_simulation
    old_columns = tuple(name for name in DEFAULT_COLUMNS if name != "deep_contacts")
    path = tmp_path / "thermo.csv"
    with ThermoTable(path, old_columns) as table:
        values = row(0)
        values.pop("deep_contacts")
        table.append(values)
    sim = make_simulation(1e-6)
    sim.add_particles([[0.0, 0.0, 0.0]], 1e-3, "glass")
    sim.add_operation(ThermoWriter(path, every=5, resume=True))
    sim.run(10, progress=False)
    data = read_thermo(path)
    assert tuple(data) == old_columns and data["step"].tolist()[-2:] == [5, 10]
    fresh = tmp_path / "fresh.csv"
    sim.add_operation(ThermoWriter(fresh, every=5))
    sim.run(5, progress=False)
    assert "deep_contacts" in read_thermo(fresh)
