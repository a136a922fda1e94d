"""The fragdem command line (click's CliRunner)."""
import pytest
from click.testing import CliRunner

from fragdem.cli import main
from fragdem.io.thermo import read_thermo

TINY_CASE = """
[simulation]
timestep = 1e-5
gravity = [0.0, 0.0, -9.81]
steps = 300

[[materials]]
name = "glass"
density = 2500
youngs_modulus = 1e7
poissons_ratio = 0.3

[[materials]]
name = "steel"
density = 7850
youngsModulus = 2e11
poissonsRatio = 0.3

[[interactions]]
materials = ["glass", "glass"]
restitution = 0.5
friction = 0.5

[[interactions]]
materials = ["glass", "steel"]
restitution = 0.5
friction = 0.5

[[interactions]]
materials = ["steel", "steel"]
restitution = 0.5
friction = 0.5

[[walls]]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.01, 0.01, 0.02]
material = "steel"
open_top = true

[[particles]]
material = "glass"
[particles.insert]
count = 12
seed = 2
region = { type = "box", lower = [0.0, 0.0, 0.0], upper = [0.01, 0.01, 0.01] }
distribution = { kind = "monodisperse", diameter = 2e-3 }

[output]
directory = "never_used"
vtk_every = 100
thermo_every = 50
"""


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def case_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_CASE)
    return path


def test_validate_ok(runner, case_file):
    result = runner.invoke(main, ["validate", str(case_file)])
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"{case_file}: ok")
    assert "12 particles, 300 steps" in result.output


@pytest.mark.parametrize("change, expected", [
    (("youngs_modulus = 1e7", "youngs_modulus = -1e7"),
     "materials[0].youngs_modulus = -10000000.0 is out of range: must be > 0"),
    (("restitution = 0.5\nfriction = 0.5\n\n[[interactions]]\nmaterials = [\"steel\", \"steel\"]",
      "restitution = 0.5\nfriction = 0.5\n\n[[interactions]]\nmaterials = [\"glass\", \"glass\"]"),
     "repeats interactions[0]"),
    (("open_top = true", "open_tpo = true"), "did you mean 'open_top'?"),
    (("count = 12", "count = 1000"), "particles[0].insert: fill_region placed"),
])
def test_validate_errors_exit_2_with_message(runner, tmp_path, change, expected):
    path = tmp_path / "bad.toml"
    assert change[0] in TINY_CASE
    path.write_text(TINY_CASE.replace(change[0], change[1], 1))
    result = runner.invoke(main, ["validate", str(path)])
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert result.stderr.startswith(f"error: {path}: ")
    assert expected in result.stderr
    assert result.stdout == ""


def test_validate_missing_file(runner, tmp_path):
    result = runner.invoke(main, ["validate", str(tmp_path / "nope.toml")])
    assert result.exit_code == 2
    assert "does not exist" in result.stderr


def test_info(runner, case_file):
    result = runner.invoke(main, ["info", str(case_file)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "time step 1e-05 s" in out and "Rayleigh time" in out
    assert "particles: 12 (glass 12)" in out
    assert "glass: density 2500 kg/m^3, Young's modulus 1e+07 Pa, Poisson's ratio 0.3" in out
    assert "steel: density 7850 kg/m^3, Young's modulus 2e+11 Pa" in out
    assert "glass - steel: restitution 0.5, friction 0.5" in out
    assert "walls: 5 planes" in out and "z_lower" in out
    assert "contact model: normal = hertz, tangential = history, limit_force = false" in out


def test_run_then_plot_thermo(runner, case_file, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(main, ["run", str(case_file), "-o", str(out), "--threads", "1"])
    assert result.exit_code == 0, result.output
    stdout = result.stdout
    assert "particles: 12 (glass 12)" in stdout
    assert "Rayleigh time" in stdout
    assert "done: 300 steps" in stdout and "particle-steps/s" in stdout
    assert "final kinetic energy" in stdout
    assert f"output: {out}" in stdout
    assert read_thermo(out / "thermo.csv")["step"].tolist() == list(range(0, 301, 50))
    assert (out / "vtk" / "particles.pvd").is_file()
    assert (out / "case.toml").is_file()
    assert not (tmp_path / "never_used").exists()

    result = runner.invoke(main, ["plot", "thermo", str(out)])
    assert result.exit_code == 0, result.output
    png = out / "thermo.png"
    assert result.stdout.strip() == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # --steps overrides the case, --quiet drops the header
    again = tmp_path / "again"
    result = runner.invoke(main, ["run", str(case_file), "-o", str(again), "--steps", "20",
                                  "--quiet"])
    assert result.exit_code == 0, result.output
    assert "Rayleigh" not in result.stdout and "done: 20 steps" in result.stdout
    assert read_thermo(again / "thermo.csv")["step"].tolist() == [0]


def test_run_invalid_case_exit_2(runner, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TINY_CASE.replace("steps = 300", "steps = 300\nduration = 0.1"))
    result = runner.invoke(main, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "simulation.duration = 0.1 and simulation.steps = 300 are both given" in result.stderr
    assert not (tmp_path / "out").exists()


def test_plot_missing_tables(runner, tmp_path):
    for kind, name in (("thermo", "thermo.csv"), ("psd", "psd.csv"), ("events", "events.csv")):
        result = runner.invoke(main, ["plot", kind, str(tmp_path)])
        assert result.exit_code == 2
        assert result.stderr.startswith("error: no ") and name in result.stderr


def test_default_case_validates(runner):
    result = runner.invoke(main, ["validate"])
    assert result.exit_code == 0, result.output
    assert "built-in default_case.toml: ok" in result.stdout
