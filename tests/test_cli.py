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
    # size distributions: a boolean or a quoted number is not a diameter (true read as 1 m)
    (("diameter = 2e-3", "diameter = true"), "diameter = True is not a number"),
    (("diameter = 2e-3", 'diameter = "2e-3"'), "diameter = '2e-3' is not a number"),
    (("thermo_every = 50", 'thermo_every = 50\npsd_materials = ["glas"]'),
     "output.psd_materials[0] = 'glas' is not a defined material"),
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
    assert ("contact model: normal = hertz, tangential = history, rolling_friction = off, "
            "cohesion = off, limit_force = false") in out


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


def _resume_case(tmp_path, steps=250, checkpoint_every=100):
    """TINY_CASE for `steps` steps, checkpoints every `checkpoint_every`."""
    path = tmp_path / "resumable.toml"
    path.write_text(TINY_CASE.replace("steps = 300", f"steps = {steps}")
                    + f"checkpoint_every = {checkpoint_every}\n")
    return path


def test_a_finished_run_checkpoints_its_last_step_and_resumes_from_there(runner, tmp_path):
    """250 steps with checkpoints every 100: the run writes one at step 250 as well, so
    --resume of the finished run drops nothing; it says the run is complete, and with --steps
    it continues from step 250."""
    import fragdem
    case = _resume_case(tmp_path)
    out = tmp_path / "out"
    assert runner.invoke(main, ["run", str(case), "-o", str(out), "-q"]).exit_code == 0
    assert fragdem.Simulation.from_checkpoint(out / "checkpoint.h5").step == 250
    before = (out / "thermo.csv").read_text()
    complete = runner.invoke(main, ["run", "--resume", str(out), "-q"])
    assert complete.exit_code == 0 and "complete" in complete.output
    assert (out / "thermo.csv").read_text() == before
    more = runner.invoke(main, ["run", "--resume", str(out), "--steps", "50", "-q"])
    assert more.exit_code == 0, more.output
    steps = read_thermo(out / "thermo.csv")["step"]
    assert list(steps) == list(range(0, 301, 50))


def test_resume_refuses_another_output_folder(runner, tmp_path):
    case = _resume_case(tmp_path)
    out = tmp_path / "out"
    assert runner.invoke(main, ["run", str(case), "-o", str(out), "-q"]).exit_code == 0
    result = runner.invoke(main, ["run", "--resume", str(out), "-o", str(tmp_path / "else"),
                                  "-q"])
    assert result.exit_code == 2
    assert "continues in its own folder" in result.output
    assert not (tmp_path / "else").exists()


def test_resume_refuses_steps_that_would_drop_written_output(runner, tmp_path):
    """A checkpoint older than the output (a crash after it, here made by putting an older
    checkpoint back): --steps that end before the output does would drop its last rows."""
    import shutil
    case = _resume_case(tmp_path, steps=200)
    out = tmp_path / "out"
    assert runner.invoke(main, ["run", str(case), "-o", str(out), "-q"]).exit_code == 0
    shutil.copy(out / "checkpoint.h5", tmp_path / "step200.h5")
    assert runner.invoke(main, ["run", "--resume", str(out), "--steps", "100",
                                "-q"]).exit_code == 0
    shutil.copy(tmp_path / "step200.h5", out / "checkpoint.h5")
    before = (out / "thermo.csv").read_text()
    result = runner.invoke(main, ["run", "--resume", str(out), "--steps", "40", "-q"])
    assert result.exit_code == 2
    assert "reaches step 300" in result.output and "--steps 100 or more" in result.output
    assert (out / "thermo.csv").read_text() == before
    again = runner.invoke(main, ["run", "--resume", str(out), "--steps", "100", "-q"])
    assert again.exit_code == 0, again.output
    assert list(read_thermo(out / "thermo.csv")["step"]) == list(range(0, 301, 50))


def test_a_new_run_in_an_old_output_folder_replaces_it_with_a_warning(runner, case_file,
                                                                     tmp_path):
    """The second, shorter run into the same folder says it replaces the earlier output and
    leaves no VTK frame of the first one beside its own."""
    out = tmp_path / "out"
    first = runner.invoke(main, ["run", str(case_file), "-o", str(out), "-q"])
    assert first.exit_code == 0 and "warning" not in first.output
    assert len(list((out / "vtk").glob("particles_*.vtu"))) == 4   # steps 0, 100, 200, 300
    second = runner.invoke(main, ["run", str(case_file), "-o", str(out), "--steps", "100", "-q"])
    assert second.exit_code == 0
    assert "holds the output of an earlier run" in second.output
    assert len(list((out / "vtk").glob("particles_*.vtu"))) == 2   # steps 0 and 100
    assert list(read_thermo(out / "thermo.csv")["step"]) == [0, 50, 100]


# TINY_CASE with its particles replaced by a feed that inserts every one of them
FEED_ONLY_CASE = TINY_CASE[:TINY_CASE.index("[[particles]]")] + """[[feeds]]
material = "glass"
region = { type = "box", lower = [0.002, 0.002, 0.012], upper = [0.008, 0.008, 0.018] }
distribution = { kind = "monodisperse", diameter = 2e-3 }
particle_rate = 2000
every = 100

""" + TINY_CASE[TINY_CASE.index("[output]"):]


def test_a_case_whose_feeds_insert_every_particle_runs(runner, tmp_path):
    """No [[particles]] at all: validate and info say so, the run inserts the feed's spheres."""
    path = tmp_path / "feed_only.toml"
    path.write_text(FEED_ONLY_CASE)
    validated = runner.invoke(main, ["validate", str(path)])
    assert validated.exit_code == 0 and "ok (0 particles, 300 steps)" in validated.output
    described = runner.invoke(main, ["info", str(path)])
    assert described.exit_code == 0 and "none at the start" in described.output
    out = tmp_path / "out"
    result = runner.invoke(main, ["run", str(path), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.output
    particles = read_thermo(out / "thermo.csv")["particles"]
    # the first packet at step 0, as LIGGGHTS inserts at once: 2000 /s x 100 steps x 1e-5 s
    assert particles[0] == 2 and particles[-1] > 2
    without_feed = TINY_CASE[:TINY_CASE.index("[[particles]]")]
    path.write_text(without_feed)
    refused = runner.invoke(main, ["validate", str(path)])
    assert refused.exit_code == 2 and "creates no particles and has no [[feeds]]" in refused.output


def test_version_is_written_in_one_place():
    """`fragdem --version` prints fragdem.__version__, and the package metadata takes its
    version from there (pyproject.toml names no version of its own)."""
    import tomllib
    from pathlib import Path

    import fragdem
    result = CliRunner().invoke(main, ["--version"])
    assert result.exit_code == 0
    assert result.output == f"fragdem, version {fragdem.__version__}\n"
    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert "version" not in project["project"]
    assert project["project"]["dynamic"] == ["version"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "fragdem.__version__"}


def test_the_run_banner_counts_planes_cylinders_and_meshes_apart():
    import fragdem
    from fragdem.cli import _wall_count
    sim = fragdem.Simulation(timestep=1e-5)
    sim.add_material("steel", density=7800.0, youngs_modulus=2e11, poissons_ratio=0.3)
    assert _wall_count(sim) == "0 planes, 0 meshes"
    sim.add_box([0, 0, 0], [1, 1, 1], "steel")
    sim.add_cylinder_wall([0.5, 0.5, 0.0], [0.0, 0.0, 1.0], 0.4, "steel")
    assert _wall_count(sim) == "6 planes, 1 cylinder, 0 meshes"
