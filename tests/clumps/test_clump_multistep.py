"""Clumps in the compiled loop of quiet steps (fragdem.multistep): a run through the loop gives
the bits of the same steps run one at a time from Python (``use_compiled_steps = False``),
through neighbour builds, outputs and guard checks, and a run split at any step equals the
uninterrupted run."""
import numpy as np
import pytest

import fragdem
from fragdem import multistep
from fragdem.clumps import random_orientations
from fragdem.outputs import ThermoWriter

from test_clump_simulation import RADIUS, simulation


@pytest.fixture
def stops(monkeypatch):
    """The codes the compiled loop returned, call by call."""
    codes = []
    loop = multistep.advance_quiet_steps

    class Recording:
        def __call__(self, *arguments):
            done, code = loop(*arguments)
            codes.append(int(code))
            return done, code

        def __getattr__(self, name):
            return getattr(loop, name)
    monkeypatch.setattr(multistep, "advance_quiet_steps", Recording())
    return codes


def clumps_in_a_box(compiled, tmp_path=None, name="run", check_every=50):
    """Eight three-sphere clumps (overlapping, asymmetric) and six free spheres thrown into
    an open box: contacts of clumps with clumps, spheres and planes."""
    sim = simulation(2e-6, floor=False)
    sim.check_every = check_every
    sim.use_compiled_steps = compiled
    sim.add_box((-4e-3, -4e-3, 0.0), (8e-3, 4e-3, 0.012), "glass", open_top=True)
    template = fragdem.ClumpTemplate(centres=[[-6e-4, 0, 0], [6e-4, 0, 0], [0, 7e-4, 2e-4]],
                                     radii=[RADIUS, 0.9 * RADIUS, 0.7 * RADIUS])
    rng = np.random.default_rng(3)
    positions = [[x, y, z] for x in (-2e-3, 2e-3) for y in (-2e-3, 2e-3)
                 for z in (2.5e-3, 6e-3)]
    count = len(positions)
    sim.add_clumps(template=template, positions=positions,
                   orientations=random_orientations(count, seed=4), material="glass",
                   velocities=rng.normal(scale=0.3, size=(count, 3)),
                   angular_velocities=rng.normal(scale=50.0, size=(count, 3)))
    spheres = [[6e-3, y, z] for y in (-2e-3, 2e-3) for z in (2e-3, 5e-3, 8e-3)]
    sim.add_particles(spheres, 0.9 * RADIUS, "glass",
                      velocities=rng.normal(scale=0.3, size=(len(spheres), 3)))
    if tmp_path is not None:
        sim.add_operation(ThermoWriter(tmp_path / f"{name}.csv", every=37))
    return sim


def assert_same_bits(one, other):
    assert one.step == other.step and one.time == other.time
    for name, values in one.particles.snapshot().items():
        assert np.array_equal(values, other.particles.field(name)), name
    for name in ("positions", "orientations", "velocities", "angular_velocities",
                 "body_angular_momenta", "forces", "torques"):
        assert np.array_equal(getattr(one.clumps, name), getattr(other.clumps, name)), name
    assert np.array_equal(one.pair_history.shear, other.pair_history.shear)


def test_clumps_in_the_compiled_loop_give_the_bits_of_steps_from_python(tmp_path, stops):
    compiled = clumps_in_a_box(True, tmp_path, "compiled")
    compiled.run(1500, progress=False)
    assert multistep.COMPLETED in stops
    assert multistep.STOPPED_FOR_NEIGHBOR_BUILD in stops
    stops.clear()
    plain = clumps_in_a_box(False, tmp_path, "plain")
    plain.run(1500, progress=False)
    assert stops == []
    assert compiled.contact_count() > 0
    assert compiled.neighbors.builds == plain.neighbors.builds > 2
    assert_same_bits(compiled, plain)
    thermo = (tmp_path / "compiled.csv").read_text().splitlines()
    plain_thermo = (tmp_path / "plain.csv").read_text().splitlines()
    assert len(thermo) == len(plain_thermo) > 10
    wall_time = thermo[0].split(",").index("wall_time") if "wall_time" in thermo[0] else None
    for row, plain_row in zip(thermo, plain_thermo):
        row, plain_row = row.split(","), plain_row.split(",")
        if wall_time is not None:
            del row[wall_time], plain_row[wall_time]
        assert row == plain_row


def test_a_run_with_clumps_split_at_any_step_equals_one_run(stops):
    whole = clumps_in_a_box(True, check_every=30)
    whole.run(700, progress=False)
    assert multistep.COMPLETED in stops
    pieces = clumps_in_a_box(True, check_every=30)
    for length in (1, 2, 3, 61, 7, 100, 1, 250, 13, 262):
        pieces.run(length, progress=False)
        assert not pieces._kick_pending
    assert pieces.step == 700
    assert_same_bits(whole, pieces)
