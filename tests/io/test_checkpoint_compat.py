"""Checkpoints written before the contact sub-models (no rolling springs, no pair parameters
beyond restitution and friction, no particle attribute R) still load and resume exactly, and so
do those written before the contact history was generic (the rolling spring as /particles R,
wall_rolling_history and /pair_history/rolling_history)."""
import sys
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_checkpoint import assert_same_state, box_case  # noqa: E402

from fragdem.io.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402

ADDED_DATASETS = ("pair_history/contact_history", "particles/wall_contact_history",
                  "particles/wall_torque",
                  "interactions/rolling_friction", "interactions/rolling_viscous_damping",
                  "interactions/cohesion_energy_density",
                  "interactions/max_elastic_stiffness_ratio",
                  "interactions/adhesion_stiffness_ratio", "interactions/plasticity_depth")


def test_a_checkpoint_without_the_sub_model_data_resumes_exactly(tmp_path):
    reference = box_case("hertz")
    reference.run(300)
    sim = box_case("hertz")
    sim.run(200)
    path = tmp_path / "old.h5"
    save_checkpoint(sim, path)
    with h5py.File(path, "r+") as file:   # what a checkpoint of the earlier layout lacks
        for name in ADDED_DATASETS:
            assert name in file, name
            del file[name]
        del file["particles"].attrs["H"]
    loaded = load_checkpoint(path)
    assert_same_state(sim, loaded)
    assert loaded.pair_history.contact_history.shape == (loaded.neighbors.pair_count, 0)
    loaded.run(100)
    assert_same_state(reference, loaded)
    assert np.array_equal(loaded.particles.positions, reference.particles.positions)


def test_a_checkpoint_with_the_rolling_spring_under_its_earlier_names_resumes_exactly(tmp_path):
    """Before the contact history was generic, the rolling spring of epsd was its whole
    history, stored as /particles attribute R, particles/wall_rolling_history and
    pair_history/rolling_history: such a file loads it as the contact history and resumes
    bit for bit."""
    reference = box_case("rolling")
    reference.run(300)
    sim = box_case("rolling")
    sim.run(200)
    assert np.any(sim.pair_history.contact_history != 0.0)
    assert np.any(sim.particles.wall_contact_history != 0.0)
    path = tmp_path / "earlier.h5"
    save_checkpoint(sim, path)
    with h5py.File(path, "r+") as file:
        file["particles"].attrs["R"] = file["particles"].attrs["H"]
        del file["particles"].attrs["H"]
        file.move("particles/wall_contact_history", "particles/wall_rolling_history")
        file.move("pair_history/contact_history", "pair_history/rolling_history")
    loaded = load_checkpoint(path)
    assert_same_state(sim, loaded)
    loaded.run(100)
    assert_same_state(reference, loaded)
