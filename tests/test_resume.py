"""Stop, crash and resume through the command line: SIGTERM writes a checkpoint and exits
non-zero; `fragdem run --resume` continues the output series without duplicated or missing
frames and ends bit-identical to an uninterrupted run."""
import signal
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest

import fragdem
from fragdem.io.thermo import read_thermo
from helpers import wait_for_a_later_checkpoint

CASE = """
[simulation]
timestep = 2e-6
gravity = [0.0, 0.0, -9.81]
steps = {steps}

[contact_model]
normal = "hertz/fragmentation/bruchmueller"
fragmentation_interval = 10
max_fragments = 8
seed = 4

[[materials]]
name = "ore"
density = 2500.0
youngs_modulus = 5e7
poissons_ratio = 0.3
breakage_e0_times_d = 5e-7
breakage_probability_param = 9e5
breakage_size_param = 40.0

[[interactions]]
materials = ["ore", "ore"]
restitution = 0.5
friction = 0.5

[[walls]]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.03, 0.03, 0.05]
material = "ore"
open_top = true

[[particles]]
material = "ore"
velocity = [0.0, 0.0, -3.0]
[particles.insert]
count = 40
seed = 2
[particles.insert.region]
type = "box"
lower = [0.002, 0.002, 0.004]
upper = [0.028, 0.028, 0.02]
[particles.insert.distribution]
kind = "monodisperse"
diameter = 4e-3

[output]
vtk_every = 500
thermo_every = 250
checkpoint_every = 1000
"""


def fragdem_command(*arguments):
    return [sys.executable, "-c", "from fragdem.cli import main; main()", *arguments]


def run_to_end(case: Path, out: Path, extra=()):
    subprocess.run(fragdem_command("run", str(case), "-o", str(out), "-q", *extra), check=True,
                   capture_output=True)


STEPS = 6000


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The case and its uninterrupted run (shared by the signals)."""
    folder = tmp_path_factory.mktemp("uninterrupted")
    case = folder / "case.toml"
    case.write_text(CASE.format(steps=STEPS))
    run_to_end(case, folder / "reference")
    return case, folder / "reference"


# SIGTERM (a batch system stopping the job) and SIGINT (Ctrl-C) take the same path: the
# step finishes, a checkpoint is written, and the command exits with 128 + the signal number
@pytest.mark.parametrize("signal_number, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_checkpoint_and_resume_match_an_uninterrupted_run(tmp_path, uninterrupted,
                                                                  signal_number, status):
    steps = STEPS
    case, reference = uninterrupted
    # interrupted with the signal part-way, then resumed
    out = tmp_path / "interrupted"
    process = subprocess.Popen(fragdem_command("run", str(case), "-o", str(out), "-q"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # (after the step-1000 checkpoint, so that the signal arrives mid-run)
    wait_for_a_later_checkpoint(out / "checkpoint.h5")
    process.send_signal(signal_number)
    _, stderr = process.communicate(timeout=120)
    if process.returncode == 0:
        pytest.skip(f"the run finished before {signal.Signals(signal_number).name} arrived")
    assert process.returncode == status
    assert "checkpoint written to" in stderr and "--resume" in stderr
    assert f"{signal.Signals(signal_number).name} received" in stderr
    stopped = fragdem.Simulation.from_checkpoint(out / "checkpoint.h5")
    assert 1000 <= stopped.step < steps
    subprocess.run(fragdem_command("run", "--resume", str(out), "-q"), check=True,
                   capture_output=True)
    # both runs end at the same step with the same state
    done = fragdem.Simulation.from_checkpoint(out / "checkpoint.h5")
    expected = fragdem.Simulation.from_checkpoint(reference / "checkpoint.h5")
    assert done.step == expected.step == steps
    for name, values in expected.particles.snapshot().items():
        assert np.array_equal(values, done.particles.field(name)), name
    # thermo rows and VTK frames: same steps as the uninterrupted run, none twice
    thermo = read_thermo(out / "thermo.csv")
    assert np.array_equal(thermo["step"], read_thermo(reference / "thermo.csv")["step"])
    frames = [entry.get("timestep") for entry in
              ElementTree.parse(out / "vtk" / "particles.pvd").getroot().iter("DataSet")]
    reference_frames = [entry.get("timestep") for entry in ElementTree.parse(
        reference / "vtk" / "particles.pvd").getroot().iter("DataSet")]
    assert frames == reference_frames
    assert (out / "events.csv").read_text() == (reference / "events.csv").read_text()
