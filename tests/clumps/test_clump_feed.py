"""A feed of clumps (fragdem.clumps.feed.ClumpFeed): packets on the schedule of a sphere feed,
no overlap at insertion, a fed clump starts from its weight alone, and the run through the
compiled loop equals the run from Python and a run split in pieces."""
import math

import numpy as np
import pytest

import fragdem
from fragdem.clumps.feed import ClumpFeed
from fragdem.insertion import BoxRegion

from test_clump_insertion import TETRAHEDRON, closest_gap
from test_clump_multistep import assert_same_bits
from test_clump_simulation import RADIUS, simulation

GRAVITY = -9.81


def fed_box(compiled=True, **feed):
    sim = simulation(2e-6, floor=False)
    sim.use_compiled_steps = compiled
    sim.add_box((0.0, 0.0, 0.0), (0.01, 0.01, 0.03), "glass", open_top=True)
    settings = dict(particle_rate=10000.0, every=150, seed=2, velocity=(0.0, 0.0, -0.5))
    settings.update(feed)
    sim.add_operation(ClumpFeed(BoxRegion((0.0, 0.0, 0.012), (0.01, 0.01, 0.03)), TETRAHEDRON,
                                "glass", **settings))
    return sim


def test_packets_come_on_schedule_and_overlap_nothing():
    sim = fed_box()
    feed = sim.operations[0]
    sim.run(1, progress=False)   # the first packet at step 0: what is due by 150 dt
    first = sim.clumps.count
    assert first == math.floor(10000.0 * 150 * 2e-6 + 1e-9) == 3
    for _ in range(4):
        # each packet, right after it: no sphere of a clump overlaps another clump's or a wall
        sim.run(150, progress=False)
        particles = sim.particles
        assert closest_gap(particles.positions, particles.radii, particles.clump) > -1e-3 * RADIUS
    assert feed.inserted_count == sim.clumps.count == math.floor(10000.0 * 750 * 2e-6 + 1e-9)
    assert feed.inserted_mass == pytest.approx(sim.clumps.masses.sum(), rel=1e-12)
    assert feed.shortfall == 0


def test_a_clump_fed_during_a_run_starts_from_its_weight():
    # one clump fed at step 0 falls freely: velocity Verlet under a constant force gives
    # v = g t exactly (the first half kick too: its loads are M g, not zero)
    sim = fed_box(max_count=1, velocity=(0.0, 0.0, 0.0), particle_rate=1e6)
    sim.run(1, progress=False)
    assert sim.clumps.count == 1
    sim.run(99, progress=False)
    assert sim.clumps.velocities[0, 2] == pytest.approx(GRAVITY * 100 * 2e-6, rel=1e-12)
    assert np.abs(sim.clumps.angular_velocities).max() == 0.0


def test_a_clump_feed_through_the_compiled_loop_equals_python_and_split_runs():
    compiled = fed_box(True)
    compiled.run(700, progress=False)
    plain = fed_box(False)
    plain.run(700, progress=False)
    pieces = fed_box(True)
    for length in (1, 149, 151, 3, 296, 100):
        pieces.run(length, progress=False)
    assert compiled.clumps.count == plain.clumps.count == pieces.clumps.count > 10
    assert_same_bits(compiled, plain)
    assert_same_bits(compiled, pieces)


def test_bad_clump_feeds_are_refused_naming_the_parameter():
    region = BoxRegion((0.0, 0.0, 0.0), (0.01, 0.01, 0.01))
    with pytest.raises(fragdem.ValidationError, match="give exactly one of them"):
        ClumpFeed(region, TETRAHEDRON, "glass")
    with pytest.raises(fragdem.ValidationError, match="feed every = 0"):
        ClumpFeed(region, TETRAHEDRON, "glass", particle_rate=10.0, every=0)
    with pytest.raises(fragdem.ValidationError, match="must be a fragdem.ClumpTemplate"):
        ClumpFeed(region, "tetrahedron", "glass", particle_rate=10.0)
    with pytest.raises(fragdem.ValidationError, match="cannot hold a clump"):
        ClumpFeed(BoxRegion((0, 0, 0), (0.002, 0.01, 0.01)), TETRAHEDRON, "glass",
                  particle_rate=10.0)


def test_a_case_file_feeds_clumps():
    from fragdem.io.case import build_simulation, parse_case
    from test_clump_case import CASE
    shape = "clump = { centres = [[-5e-4, 0.0, 0.0], [5e-4, 0.0, 0.0]], radii = [1e-3, 1e-3] }\n"
    region = ("region = { type = \"box\", lower = [-0.01, -0.01, 0.005], upper = [0.01, 0.01, "
              "0.02] }\n")
    feed = ("\n[[feeds]]\nmaterial = \"glass\"\nparticle_rate = 1e6\nevery = 5\nmax_count = 4\n"
            + shape + region)
    sim, steps = build_simulation(parse_case(CASE + feed))
    clumps_at_start = sim.clumps.count
    sim.run(steps, progress=False)
    assert sim.clumps.count == clumps_at_start + 4
    assert any(isinstance(operation, ClumpFeed) for operation in sim.operations)
    pooled, _ = build_simulation(parse_case(CASE + feed + "pooled_attempts = true\n"))
    assert [operation.pooled_attempts for operation in pooled.operations
            if isinstance(operation, ClumpFeed)] == [True]
    with pytest.raises(fragdem.ValidationError, match="exactly one of distribution .* and clump"):
        build_simulation(parse_case(CASE + feed.replace(
            shape, "distribution = { kind = \"monodisperse\", diameter = 1e-3 }\n" + shape)))
    with pytest.raises(fragdem.ValidationError, match="stream feed .* not supported yet"):
        build_simulation(parse_case(CASE + feed.replace(region, "mode = \"stream\"\n")))


def test_topping_up_with_pooled_tries_grows_them_as_liggghts_insert_pack(monkeypatch):
    """A clump feed that tops its region up, with pooled tries: each packet's clumps share
    count x max_attempts / (1 - in_region / top_up_count) tries (fragdem.insertion.top_up_tries,
    LIGGGHTS 3.8 insert/pack), as the sphere feed's packets do."""
    from fragdem.clumps import feed as clump_feed
    from fragdem.feed import FeedRateWarning
    from fragdem.insertion import top_up_tries
    calls = []
    fill = clump_feed.fill_region_with_clumps

    def recording(region, template, **settings):
        calls.append(settings)
        return fill(region, template, **settings)

    monkeypatch.setattr(clump_feed, "fill_region_with_clumps", recording)
    # a region of 10 x 10 x 18 mm takes about 30 of these clumps in 30 tries each: the first
    # packet falls short of 60, the next tops up a region already partly full
    sim = fed_box(particle_rate=None, top_up_count=60, pooled_attempts=True,
                  max_attempts_per_clump=30, velocity=(0.0, 0.0, 0.0))
    feed = sim.operations[0]
    with pytest.warns(FeedRateWarning, match="only 3[0-9] of the 60 clumps that top the region "
                                             "up to 60 fit; the next packet tops up again"):
        sim.run(1, progress=False)
    first = sim.clumps.count
    assert 0 < first < 60
    sim.run(150, progress=False)
    assert len(calls) == 2
    in_region = [0, first]     # (the clumps barely moved in 150 steps of 2e-6 s)
    for settings, held in zip(calls, in_region):
        assert settings["pooled_attempts"] is True
        assert settings["count"] == 60 - held
        assert settings["pooled_attempts_total"] == top_up_tries(60 - held, 30, held, 60)
    assert calls[1]["pooled_attempts_total"] > calls[1]["count"] * 30
    assert feed.inserted_count == sim.clumps.count


def test_shortfall_warnings_name_the_clumps():
    # one packet method (PacketSchedule._report_shortfall) words the warnings of both feeds
    from fragdem.feed import FeedRateWarning
    sim = fed_box(particle_rate=1e7, max_attempts_per_clump=5)
    with pytest.warns(FeedRateWarning, match=r"feed 'clump_feed' into BoxRegion\(.*\): at step "
                      r"0 only \d+ of the 3000 clumps due fit; the rest is carried over "
                      r"\(see ClumpFeed.shortfall\)"):
        sim.run(1, progress=False)
    assert sim.operations[0].shortfall == 3000 - sim.clumps.count > 0


def test_clumps_in_a_periodic_domain_are_refused_at_the_start_of_the_run():
    """Periodic domains with clumps are not supported yet: clumps made periodic after they
    were added, and a clump feed whose first packet is still to come, are refused when the
    run starts (not at the feed's first packet, mid-run), saying so."""
    refusal = r"periodic = \[True, False, False\]: clumps in a periodic domain are not " \
              r"supported yet"
    fed = fed_box(start_time=1.0)
    fed.set_domain((-0.01, -0.01, -0.01), (0.02, 0.02, 0.04), (True, False, False))
    with pytest.raises(fragdem.ValidationError, match=refusal):
        fed.run(1, progress=False)
    assert fed.step == 0
    added = simulation(1e-6, floor=False)
    added.add_clumps(template=TETRAHEDRON, positions=[[0.0, 0.0, 0.0]], material="glass")
    added.set_domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01), (True, False, False))
    with pytest.raises(fragdem.ValidationError, match=refusal):
        added.run(1, progress=False)
