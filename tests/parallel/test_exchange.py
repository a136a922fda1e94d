"""Packing of particles and history rows (fragdem.parallel.exchange): every field travels, by
name, and the history rows keep their keys."""
import numpy as np
import pytest

import fragdem.state as state
from fragdem.parallel.exchange import (append_packed, concatenate_packed, pack_history,
                                       pack_particles)
from fragdem.state import PARTICLE_FIELDS, PairHistory, ParticleArrays


def filled_particles(count, walls=3):
    particles = ParticleArrays(wall_count=walls)
    particles.set_impact_tracking(True)
    particles.set_contact_history(2)
    particles.enable_wall_loads()
    rng = np.random.default_rng(5)
    columns = {}
    for name, (dtype, trailing, _) in PARTICLE_FIELDS.items():
        shape = (count,) + particles._shape(name, 1)[1:]
        columns[name] = (rng.integers(0, 100, shape) if np.issubdtype(dtype, np.integer)
                         else rng.uniform(-1, 1, shape)).astype(dtype)
    columns["ids"] = np.arange(1, count + 1)
    particles.append(**columns)
    return particles


def test_every_field_travels():
    source = filled_particles(10)
    rows = np.array([7, 2, 5])
    packed = pack_particles(source, rows, {"order_key": np.arange(10) * 3})
    target = filled_particles(0)
    append_packed(target, packed)
    assert target.count == 3
    for name in PARTICLE_FIELDS:
        assert np.array_equal(target.field(name), source.field(name)[rows]), name
    assert np.array_equal(packed["order_key"], [21, 6, 15])


def test_a_new_field_travels_without_an_edit(monkeypatch):
    monkeypatch.setitem(state.PARTICLE_FIELDS, "test_only_field", (np.float64, (2,), 0.0))
    source = filled_particles(4)
    source.field("test_only_field")[:] = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]]
    target = filled_particles(0)
    append_packed(target, pack_particles(source, [3, 1]))
    assert np.array_equal(target.field("test_only_field"), [[7.0, 8.0], [3.0, 4.0]])


@pytest.mark.parametrize("tracked", [False, True])
def test_history_rows_travel_with_their_keys(tracked):
    history = PairHistory(track_impacts=tracked, contact_history_size=1)
    history.resize(5)
    history.shear[:] = np.arange(15.0).reshape(5, 3)
    history.overlap[:] = np.arange(5.0)
    history.contact_history[:, 0] = -np.arange(5.0)
    keys = (np.arange(5, dtype=np.int64) << 32) | 9
    first = pack_history(history, keys, [4, 1])
    second = pack_history(history, keys, [0])
    joined = concatenate_packed([first, second])
    assert np.array_equal(joined["keys"], keys[[4, 1, 0]])
    assert np.array_equal(joined["shear"], history.shear[[4, 1, 0]])
    assert np.array_equal(joined["contact_history"][:, 0], [-4.0, -1.0, 0.0])
    assert joined["impact_energy"].shape[0] == (3 if tracked else 0)
    assert set(joined) == {"keys", *PairHistory.HISTORY_FIELDS}


def test_ghost_rows_pack_and_unpack_into_the_rows_they_name():
    """The per-step ghost update (fragdem.parallel.ghosts): the state of the sent rows arrives
    in the receiving rows, and nothing else is written."""
    from fragdem.parallel.ghosts import COLUMNS, pack_ghost_rows, unpack_ghost_rows
    rng = np.random.default_rng(3)
    fields = [rng.uniform(-1, 1, (8, 3)) for _ in range(3)] + [rng.uniform(0, 1, 8)
                                                               for _ in range(2)]
    sent = np.array([6, 1, 3])
    buffer = np.empty((3, COLUMNS))
    pack_ghost_rows(sent, *fields, buffer)
    targets = [np.zeros((5, 3)) for _ in range(3)] + [np.zeros(5) for _ in range(2)]
    received = np.array([4, 0, 2])
    unpack_ghost_rows(received, buffer, *targets)
    for source, target in zip(fields, targets):
        assert np.array_equal(target[received], source[sent])
        assert not np.any(target[[1, 3]])


def test_largest_displacement_is_taken_over_the_owned_rows_only():
    """A ghost's displacement (drifted with forces that are not its own) never decides a
    build: its owner's does."""
    from fragdem.parallel.ghosts import largest_owned
    moved = np.array([0.1, 5.0, 0.3, 0.2])
    assert largest_owned(moved, np.array([True, False, True, True])) == 0.3
    assert largest_owned(moved, np.zeros(4, np.bool_)) == 0.0
