"""Checkpoints of simulations with clumps resume bit for bit."""
import numpy as np
import pytest

import fragdem
from fragdem.clumps import ClumpArrays, ClumpTemplate
from fragdem.io.checkpoint import load_checkpoint, save_checkpoint

from test_clump_simulation import RADIUS, simulation


def tumbling_clumps():
    overlapping = ClumpTemplate(centres=[[-6e-4, 0, 0], [6e-4, 0, 0], [0, 7e-4, 2e-4]],
                                radii=[RADIUS, 0.9 * RADIUS, 0.7 * RADIUS])
    apart = ClumpTemplate(centres=[[-1.2e-3, 0, 0], [1.2e-3, 0, 0]], radii=[RADIUS, RADIUS])
    sim = simulation(2e-6)
    rng = np.random.default_rng(8)
    for template, y in ((overlapping, 0.0), (apart, 4e-3)):
        positions = [[x, y, 2.4e-3] for x in (0.0, 4.6e-3)]
        orientations = rng.normal(size=(2, 4))
        orientations /= np.linalg.norm(orientations, axis=1)[:, None]
        velocities = rng.normal(scale=0.2, size=(2, 3))
        velocities[:, 2] = -0.3   # onto the floor
        sim.add_clumps(template=template, positions=positions, orientations=orientations,
                       material="glass", velocities=velocities,
                       angular_velocities=rng.normal(scale=50.0, size=(2, 3)))
    sim.add_particles([[2.3e-3, 2e-3, 1.05e-3]], RADIUS, "glass")   # and a free sphere
    return sim


def test_a_checkpoint_with_clumps_resumes_bit_for_bit(tmp_path):
    sim = tumbling_clumps()
    sim.run(600)
    path = save_checkpoint(sim, tmp_path / "clumps.h5")
    loaded = load_checkpoint(path)
    assert loaded.clumps.count == 4 and len(loaded.clumps.templates) == 2
    contacts = 0
    for _ in range(8):
        sim.run(100)
        loaded.run(100)
        contacts = max(contacts, sim.contact_count())
    assert contacts > 0   # (the clumps touch the floor, the sphere and each other after it)
    for name in ("positions", "orientations", "velocities", "angular_velocities",
                 "body_angular_momenta", "forces", "torques", "damage"):
        assert np.array_equal(getattr(sim.clumps, name), getattr(loaded.clumps, name)), name
    for name in ("positions", "velocities", "angular_velocities", "clump", "masses"):
        assert np.array_equal(getattr(sim.particles, name), getattr(loaded.particles, name))
    template, again = sim.clumps.templates[0], loaded.clumps.templates[0]
    assert again.volume == template.volume and again.overlapping
    assert np.array_equal(again.centres, template.centres)


def test_a_checkpoint_whose_clumps_do_not_match_the_particles_is_refused():
    sim = tumbling_clumps()
    state = sim.state_dict()
    state["clumps"]["member_ids"] = state["clumps"]["member_ids"] + 100
    with pytest.raises(fragdem.ValidationError, match="member_ids"):
        fragdem.Simulation.from_state_dict(state)


def test_every_attribute_of_the_clump_state_is_listed():
    clumps = tumbling_clumps().clumps
    for obj in (clumps, ClumpArrays()):
        assert set(vars(obj)) - (obj.STATE_ATTRIBUTES | obj.NOT_IN_STATE) == set()
    template = clumps.templates[0]
    assert set(vars(template)) == set(template.STATE_ARRAYS) | {
        name for name, _ in template.STATE_VALUES} | template.NOT_IN_STATE
