"""`fragdem run` of a case with clumps and a fragmentation model: every output is written,
and the run says that fragmentation is off, with the damage it tracked."""
from click.testing import CliRunner

from fragdem.cli import main

from test_clump_case import CASE

BREAKAGE = CASE.replace('poissons_ratio = 0.3\n', 'poissons_ratio = 0.3\n'
                        'breakage_e0_times_d = 2e-8\nbreakage_probability_param = 5e6\n'
                        'breakage_size_param = 40.0\n', 1).replace(
    "steps = 10", "steps = 200") + '''
[contact_model]
normal = "hertz/fragmentation/bruchmueller"

[output]
vtk_every = 100
thermo_every = 50
'''


def test_a_run_with_clumps_writes_its_outputs_and_says_fragmentation_is_off(tmp_path):
    case = tmp_path / "clumps.toml"
    case.write_text(BREAKAGE)
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(case), "-o", str(out), "--threads", "1"])
    assert result.exit_code == 0, result.output
    assert "fragmentation is off" in result.output
    assert "2 clumps" in result.output
    assert "breakage events" not in result.output
    for name in ("thermo.csv", "psd.csv", "events.csv", "vtk/particles.pvd", "checkpoint.h5"):
        assert (out / name).is_file(), name
