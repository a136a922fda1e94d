"""ParticleArrays: the public field attributes are views of the live rows of the buffers."""
import copy
import pickle

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fragdem.state import PARTICLE_FIELDS, PairHistory, ParticleArrays


def filled(count=5):
    particles = ParticleArrays(capacity=2, wall_count=3)
    particles.append(ids=np.arange(count), positions=np.arange(3.0 * count).reshape(count, 3),
                     radii=np.full(count, 1e-3))
    return particles


def test_views_follow_appends_removals_and_new_dimensions():
    particles = filled()
    assert particles.positions.shape == (5, 3) and particles.wall_shear.shape == (5, 3, 3)
    particles.remove(np.array([True, False, False, True, False]))
    assert particles.ids.tolist() == [1, 2, 4]
    particles.set_dimension("W", 4)
    assert particles.wall_overlap.shape == (3, 4)
    particles.enable_wall_loads()
    assert particles.wall_force.shape == (3, 4, 3)
    particles.set_impact_tracking(True)
    assert particles.wall_impact_energy.shape == (3, 4)
    particles.set_contact_history(3)
    assert particles.wall_contact_history.shape == (3, 4, 3)
    for name in PARTICLE_FIELDS:
        assert np.shares_memory(getattr(particles, name), particles._buffers[name]), name
    assert all(getattr(particles, name).size for name in PARTICLE_FIELDS)


def test_impact_fields_have_wall_columns_only_while_tracked():
    particles = filled()
    impact_fields = [name for name, (_, trailing, _) in PARTICLE_FIELDS.items()
                     if "I" in trailing]
    assert sorted(impact_fields) == sorted(["wall_impact_energy", "wall_impact_state",
                                            "wall_previous_force", "wall_unloading_scale",
                                            "wall_completed_energy"])
    assert all(getattr(particles, name).shape == (5, 0) for name in impact_fields)
    particles.set_impact_tracking(True)
    assert all(getattr(particles, name).shape == (5, 3) for name in impact_fields)
    assert np.all(particles.wall_unloading_scale == 1.0)    # fresh values
    particles.wall_impact_energy[2, 1] = 4.0
    particles.set_dimension("W", 5)                          # the columns follow W
    assert particles.wall_impact_energy.shape == (5, 5)
    assert particles.wall_impact_energy[2, 1] == 4.0 and particles.wall_unloading_scale[0, 4] == 1
    particles.set_impact_tracking(False)
    assert all(getattr(particles, name).shape == (5, 0) for name in impact_fields)
    particles.set_dimension("W", 6)
    assert particles.wall_impact_energy.shape == (5, 0) and particles.wall_shear.shape == (5, 6, 3)


def test_copies_keep_views_of_their_own_buffers():
    original = filled()
    original.enable_wall_loads()   # (so that no field is empty: empty arrays share no memory)
    original.set_impact_tracking(True)
    original.set_contact_history(3)
    for duplicate in (copy.deepcopy(original), pickle.loads(pickle.dumps(original))):
        for name in PARTICLE_FIELDS:
            view = getattr(duplicate, name)
            assert np.shares_memory(view, duplicate._buffers[name]), name
            assert not np.shares_memory(view, original._buffers[name]), name
            assert np.array_equal(view, getattr(original, name)), name
        duplicate.positions[0, 0] = -1.0
        assert duplicate.field("positions")[0, 0] == -1.0 and original.positions[0, 0] == 0.0


def test_replace_puts_new_particles_into_rows_and_appends_the_rest():
    particles = filled()
    particles.wall_overlap[:] = 7.0
    particles.marked[:] = 1
    written = particles.replace(np.array([3, 1]), ids=np.array([10, 11, 12]),
                                radii=np.array([1.0, 2.0, 3.0]))
    assert written.tolist() == [3, 1, 5]
    assert particles.ids.tolist() == [0, 11, 2, 10, 4, 12]
    assert particles.radii.tolist() == [1e-3, 2.0, 1e-3, 1.0, 1e-3, 3.0]
    # the other rows are untouched; the new ones get the fill value of every other field
    np.testing.assert_array_equal(particles.positions[[0, 2, 4]],
                                  np.arange(15.0).reshape(5, 3)[[0, 2, 4]])
    np.testing.assert_array_equal(particles.positions[[1, 3, 5]], 0.0)
    assert particles.marked.tolist() == [1, 0, 1, 0, 1, 0]
    assert np.all(particles.wall_overlap[[1, 3, 5]] == 0.0)
    assert np.all(particles.wall_overlap[[0, 2, 4]] == 7.0)


def test_a_rebuild_flips_the_contact_history_columns_that_reverse_with_the_pair():
    """Where a pair's owner and partner swap, the tangential spring and the columns declared
    to reverse (the rolling spring) change sign; the largest overlap of hooke/hysteresis does
    not. A fresh row (-1) is zero."""
    history = PairHistory()
    history.resize(3)
    history.set_contact_history([False, True, True, True])
    history.shear[:] = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]
    history.contact_history[:] = [[1e-5, 0.1, 0.2, 0.3], [2e-5, 0.4, 0.5, 0.6],
                                  [3e-5, 0.7, 0.8, 0.9]]
    history.overlap[:] = [1e-5, 2e-5, 3e-5]
    history.remap(np.array([2, 0, -1]), flipped=np.array([True, False, False]))
    assert history.shear.tolist() == [[-7.0, -8.0, -9.0], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]
    assert history.contact_history.tolist() == [[3e-5, -0.7, -0.8, -0.9],
                                                [1e-5, 0.1, 0.2, 0.3], [0.0, 0.0, 0.0, 0.0]]


def test_reorder_moves_every_field_as_a_whole_gather_would():
    """reorder copies a few columns at a time: every field of every shape (walls, wall loads,
    impact and history columns, size classes, and fields of no columns) ends as the gather of
    its rows."""
    rng = np.random.default_rng(7)
    particles = ParticleArrays(capacity=4, wall_count=5, size_classes=3)
    particles.enable_wall_loads()
    particles.set_contact_history(3)
    particles.append(ids=np.arange(40))
    particles.set_dimension("I", 0)   # (the impact fields: no columns)
    for name in PARTICLE_FIELDS:
        values = getattr(particles, name)
        values[...] = rng.integers(0, 100, values.shape).astype(values.dtype)
    before = particles.snapshot()
    order = rng.permutation(40)
    particles.reorder(order)
    for name in PARTICLE_FIELDS:
        assert np.array_equal(getattr(particles, name), before[name][order]), name
        assert (not before[name].size
                or np.shares_memory(getattr(particles, name), particles._buffers[name])), name


def _random_fields(seed, count=40):
    rng = np.random.default_rng(seed)
    particles = ParticleArrays(capacity=4, wall_count=5, size_classes=3)
    particles.enable_wall_loads()
    particles.set_contact_history(3)
    particles.append(ids=np.arange(count))
    particles.set_dimension("I", 0)   # (the impact fields: no columns)
    for name in PARTICLE_FIELDS:
        values = getattr(particles, name)
        values[...] = rng.integers(0, 100, values.shape).astype(values.dtype)
    return particles


def _stretches(draw, count):
    """A permutation of range(count) made of a few stretches of consecutive rows (as the
    rows of a rank at a build: ghosts and migrants moved in blocks), or any permutation."""
    from hypothesis import strategies as st
    if draw(st.booleans()):
        return np.random.default_rng(draw(st.integers(0, 2**32 - 1))).permutation(count)
    cuts = sorted(set(draw(st.lists(st.integers(1, count - 1), max_size=5))))
    pieces = np.split(np.arange(count), cuts)
    order = draw(st.permutations(range(len(pieces))))
    return np.concatenate([pieces[k] for k in order])


@settings(max_examples=60, deadline=None)
@given(data=st.data(), count=st.integers(2, 60))
def test_reorder_and_remove_of_stretches_equal_the_gathers(data, count):
    """reorder and remove move stretches of rows in place where there are few
    (ParticleArrays.reorder, ParticleArrays.remove): every field ends as the gather of its
    rows, for permutations of a few stretches and any other, and for masks of any kind."""
    particles = _random_fields(data.draw(st.integers(0, 1000)), count)
    before = particles.snapshot()
    order = _stretches(data.draw, count)
    particles.reorder(order)
    for name in PARTICLE_FIELDS:
        assert np.array_equal(getattr(particles, name), before[name][order]), name
    removed = np.array(data.draw(st.lists(st.booleans(), min_size=count, max_size=count)))
    if data.draw(st.booleans()):   # (a block: ghosts at the start or the end of the rows)
        first = data.draw(st.integers(0, count))
        removed = np.zeros(count, np.bool_)
        removed[first:first + data.draw(st.integers(0, count))] = True
    particles.remove(removed)
    for name in PARTICLE_FIELDS:
        assert np.array_equal(getattr(particles, name), before[name][order][~removed]), name
        assert (np.shares_memory(particles._buffers[name], getattr(particles, name))
                or not getattr(particles, name).size), name


def test_remap_lets_each_old_field_go_before_the_next_is_made(monkeypatch):
    """The history transfer holds the old table and one new field at a time: when a field is
    written, the old arrays of the fields before it are gone (the peak of a neighbour build);
    the impact fields move with their rows, fresh where a contact is new."""
    import gc
    import weakref

    from fragdem import state

    history = PairHistory(track_impacts=True)
    history.resize(3)
    history.shear[:] = np.arange(9.0).reshape(3, 3)
    history.overlap[:] = [1.0, 2.0, 3.0]
    history.impact_energy[:] = [4.0, 5.0, 6.0]
    history.impact_state[:] = [1, 2, 3]
    history.unloading_scale[:] = [0.5, 0.6, 0.7]
    history.previous_force[:] = [7.0, 8.0, 9.0]
    history.completed_energy[:] = 1.0
    old = {name: weakref.ref(getattr(history, name)) for name in ("shear", "overlap")}
    alive = []
    kernel = state._take_spring_rows

    def recording(*arguments):
        gc.collect()
        alive.append(sorted(name for name, ref in old.items() if ref() is not None))
        kernel(*arguments)

    monkeypatch.setattr(state, "_take_spring_rows", recording)
    history.remap(np.array([2, -1, 0, 1]))
    # shear, overlap, contact_history: old shear gone before the overlap is written
    assert alive == [["overlap", "shear"], ["overlap"], []]
    assert history.shear.tolist() == [[6.0, 7.0, 8.0], [0.0] * 3, [0.0, 1.0, 2.0],
                                      [3.0, 4.0, 5.0]]
    assert history.overlap.tolist() == [3.0, 0.0, 1.0, 2.0]
    assert history.impact_energy.tolist() == [6.0, 0.0, 4.0, 5.0]
    assert history.impact_state.tolist() == [3, 0, 1, 2]
    assert history.unloading_scale.tolist() == [0.7, 1.0, 0.5, 0.6]
    assert history.previous_force.tolist() == [9.0, 0.0, 7.0, 8.0]
    assert history.completed_energy.tolist() == [0.0] * 4
