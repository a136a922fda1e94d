"""Continuous insertion: particle and mass rates are met, nothing overlaps, shortfalls are
reported and carried over."""
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fragdem.feed import Feed, FeedRateWarning
from fragdem.insertion import BoxRegion, Monodisperse, Uniform
from fragdem.operation import Operation
from helpers import DENSITY, make_simulation

RADIUS = 1e-3


def hopper(timestep=2e-5):
    sim = make_simulation(timestep, gravity=(0, 0, -9.81))
    sim.add_box((0, 0, 0), (0.04, 0.04, 0.2), "glass", open_top=True)
    return sim


def test_particle_rate_is_met_without_overlaps():
    sim = hopper()
    feed = sim.add_operation(Feed(BoxRegion((0.002, 0.002, 0.15), (0.038, 0.038, 0.19)),
                                  Monodisperse(2 * RADIUS), "glass", particle_rate=20000.0,
                                  velocity=(0, 0, -1.0), every=50, seed=3))
    sim.run(2000)
    # packets at steps 0, 50, ..., 2000, each with what is due by the end of its interval
    # (as LIGGGHTS, the first at the start): 0.041 s x 20000 /s
    assert feed.inserted_count == sim.particles.count == 820
    assert feed.shortfall == 0
    positions = sim.particles.positions
    # no overlap beyond the contacts that formed after insertion
    assert sim.max_overlap_ratio() < 0.1
    assert np.all(positions[:, 2] < 0.2)


def test_mass_rate_is_met_on_average():
    sim = hopper()
    mass_rate = 0.05   # kg/s
    feed = sim.add_operation(Feed(BoxRegion((0.002, 0.002, 0.12), (0.038, 0.038, 0.19)),
                                  Uniform(1.6e-3, 2.4e-3), "glass", mass_rate=mass_rate,
                                  every=100, seed=1))
    sim.run(2500)          # 0.05 s -> 2.5 g due
    mean_mass = DENSITY * math.pi / 6 * np.mean(np.random.default_rng(0).uniform(
        1.6e-3, 2.4e-3, 100000) ** 3)
    assert feed.inserted_mass == pytest.approx(sim.particles.masses.sum())
    # the packet at step 2500 holds what is due by the end of its interval, step 2600
    assert abs(feed.inserted_mass - mass_rate * (sim.time + 100 * sim.timestep)) < 3 * mean_mass


def overfull_feed(sim):
    """A feed whose small region cannot take its rate of 1e6 particles per second."""
    region = BoxRegion((0.002, 0.002, 0.17), (0.012, 0.012, 0.19))
    return sim.add_operation(Feed(region, Monodisperse(2 * RADIUS), "glass",
                                  particle_rate=1e6, every=10, seed=2))


def test_full_region_reports_shortfall():
    sim = hopper()
    feed = overfull_feed(sim)
    with pytest.warns(FeedRateWarning) as caught:
        sim.run(20)
    assert feed.shortfall > 0
    assert feed.inserted_count == sim.particles.count > 0
    # the warning names the feed, what went in and what was due (the first packet: 10 steps of
    # 1e6 /s)
    assert re.match(r"feed 'feed' into BoxRegion\(.*\): at step 0 only \d+ of the 200 "
                    r"particles due fit; the rest is carried over", str(caught[0].message))
    assert sim.max_overlap_ratio() < 0.1


def test_feed_counters_survive_a_checkpoint(tmp_path):
    def build():
        sim = hopper()
        feed = sim.add_operation(Feed(BoxRegion((0.002, 0.002, 0.15), (0.038, 0.038, 0.19)),
                                      Monodisperse(2 * RADIUS), "glass", particle_rate=20000.0,
                                      every=50, seed=3))
        return sim, feed
    reference, _ = build()
    reference.run(1000)
    sim, _ = build()
    sim.run(400)
    sim.save_checkpoint(tmp_path / "feed.h5")
    import fragdem
    resumed = fragdem.Simulation.from_checkpoint(tmp_path / "feed.h5")
    feed = resumed.add_operation(Feed(BoxRegion((0.002, 0.002, 0.15), (0.038, 0.038, 0.19)),
                                      Monodisperse(2 * RADIUS), "glass", particle_rate=20000.0,
                                      every=50, seed=3))
    assert feed.inserted_count == 180     # packets at steps 0, 50, ..., 400 of 20 each
    resumed.run(600)
    for name, values in reference.particles.snapshot().items():
        assert np.array_equal(values, resumed.particles.field(name)), name


def test_fed_particles_keep_off_plane_and_mesh_walls():
    """A feed region cut by a triangulated sheet and touching a plane wall: no sphere is placed
    into either (they would be shot out by the overlap)."""
    import fragdem
    sim = make_simulation(1e-5, gravity=(0, 0, -9.81))
    sheet = (np.array([[-1, -1, 0.05], [1, -1, 0.05], [1, 1, 0.05], [-1, 1, 0.05]], float),
             np.array([[0, 1, 2], [0, 2, 3]]))
    sim.add_mesh_wall(sheet, "glass")
    sim.add_wall(fragdem.PlaneWall((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), "glass"))   # x >= 0
    feed = sim.add_operation(Feed(BoxRegion((-0.02, 0.0, 0.046), (0.1, 0.1, 0.054)),
                                  Monodisperse(2 * RADIUS), "glass", particle_rate=50000.0,
                                  every=100, seed=1))
    sim.run(100)
    positions = sim.particles.positions
    assert feed.inserted_count == sim.particles.count > 20
    assert np.all(np.abs(positions[:, 2] - 0.05) >= RADIUS * (1 - 1e-9))
    assert np.all(positions[:, 0] >= RADIUS * (1 - 1e-9))
    assert sim.max_overlap_ratio() < 0.01
    assert np.abs(sim.particles.velocities).max() < 0.1   # nothing was shot out


def test_shortfall_is_the_backlog_of_particles_due_and_not_inserted():
    """The region is too small for the rate: the shortfall is what is due by now minus what
    went in (before, each insertion added the whole backlog again: 2507 for 466)."""
    sim = hopper()
    feed = overfull_feed(sim)
    with pytest.warns(FeedRateWarning):
        sim.run(40)
    due = math.floor(1e6 * (sim.time + 10 * sim.timestep) + 1e-9)   # by the next packet
    assert feed.shortfall == due - feed.inserted_count > 0


def test_nothing_is_inserted_after_end_time():
    """A mass-rate feed draws its batches by count, so some mass is always left over: the
    insertion at or after end_time is its last (before, the remainder kept coming: 1-4
    particles at t = 0.026-0.027 s in 4 of 5 seeds of this case)."""
    from fragdem.insertion import LogNormal
    later = []
    for seed in range(5):
        sim = hopper(timestep=1e-5)
        feed = sim.add_operation(Feed(BoxRegion((0.002, 0.002, 0.12), (0.038, 0.038, 0.19)),
                                      LogNormal(2e-3, 0.3, basis="mass"), "glass",
                                      mass_rate=0.05, every=100, seed=seed, start_time=0.005,
                                      end_time=0.025))
        sim.run(2500)                 # to t = 0.025: the insertion there is the last one
        at_end = sim.particles.count
        sim.run(1500)
        later.append(sim.particles.count - at_end)
        assert feed.inserted_count == sim.particles.count
    assert later == [0] * 5


LIGGGHTS_INSERTION = json.loads((Path(__file__).parent / "data" / "liggghts_insertion.json")
                                .read_text())


class _CountRecorder(Operation):
    """Records (step, particle count) after every step and at the start of the run."""

    def __init__(self):
        self.rows = []

    def __call__(self, simulation):
        self.rows.append((simulation.step, simulation.particles.count))


def _packets(rows):
    """[(step, count)] of the steps after which particles were added."""
    packets, before = [], 0
    for step, count in rows:
        if count > before:
            packets.append((step, count - before))
        before = count
    return packets


@pytest.mark.parametrize("style", ["insert/rate/region", "insert/pack"])
def test_packets_come_when_liggghts_inserts_them(style):
    """As LIGGGHTS 3.8 (tests/data/liggghts_insertion.json, validation/liggghts_insertion.py):
    a fix given at step s inserts its first packet at once, at step s + 1, and then every N
    steps, each packet the count of its interval (insert/rate/region) or what tops the region
    up (insert/pack). fragdem inserts after step s, before step s + 1 (one step earlier, as
    its stream feeds)."""
    sim = make_simulation(1e-5)
    region = BoxRegion((0.01, 0.01, 0.01), (0.09, 0.09, 0.09))
    amounts = ([{"particle_rate": 10000.0}, {"particle_rate": 10000.0}]
               if style == "insert/rate/region" else
               [{"top_up_count": 400}, {"top_up_count": 800}])
    for position, (window, amount) in enumerate(zip(
            [{"end_time": 300 * 1e-5}, {"start_time": 300 * 1e-5}], amounts)):
        sim.add_operation(Feed(region, Monodisperse(0.004), "glass", every=100, seed=position,
                               max_attempts_per_particle=50, pooled_attempts=True,
                               name=f"ins{position}", **window, **amount))
    recorder = sim.add_operation(_CountRecorder())
    sim.run(599)     # (to the packets before LIGGGHTS' step 600, the last it runs)
    expected = [(row["step"] - 1, row["count"])
                for row in LIGGGHTS_INSERTION["timing"][style]["insertions"]]
    assert _packets(recorder.rows) == expected
