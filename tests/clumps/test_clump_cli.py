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
    # the tables say that no fragmentation took place, and the readers read them: plain CSV
    # with one header line and rows of its length (as pandas.read_csv reads it), the
    # repository's PSD reader and event plot (fragdem.clumps.tables)
    import csv

    import numpy as np

    from fragdem.io.plots import plot_events, read_psd_table
    with open(out / "psd.csv", newline="") as handle:
        psd = list(csv.DictReader(handle))
    assert len(psd) == 5 and [row["fragmentation_off"] for row in psd] == ["1"] * 5
    times, edges, fractions = read_psd_table(out / "psd.csv")
    assert times.shape == (5,) and np.allclose(fractions.sum(axis=1), 1.0)
    with open(out / "events.csv", newline="") as handle:
        lines = list(csv.reader(handle))
    assert len({len(line) for line in lines}) == 1
    events = [dict(zip(lines[0], line)) for line in lines[1:]]
    assert [row["kind"] for row in events] == ["fragmentation_off"]
    row = events[0]
    assert row["step"] == "200" and row["parent_id"] == "-1" and row["fragment_count"] == "0"
    # the largest breakage probability and damage reached, as the run says (none hit hard
    # enough in 200 steps)
    assert "largest breakage probability 0 (clumps)" in result.output
    assert float(row["p"]) == 0.0 and float(row["damage"]) == 0.0
    plot_events(out / "events.csv", tmp_path / "events.png")   # ("no breakage events")
