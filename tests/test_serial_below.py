"""The loops that run serially below a particle count (a parallel launch costs more than the
work of a few hundred particles) give the bits of their parallel versions, at every count."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fragdem import integrate
from fragdem.contact import mesh_kernels


def integration_state(count, seed):
    rng = np.random.default_rng(seed)
    positions, velocities, spins, forces, torques = (rng.normal(size=(count, 3))
                                                     for _ in range(5))
    masses = rng.uniform(1e-6, 1e-3, count)
    radii = rng.uniform(1e-4, 1e-3, count)
    reference_positions = positions + rng.normal(scale=1e-4, size=(count, 3))
    reference_radii = radii * rng.uniform(0.9, 1.0, count)
    moved = rng.uniform(0.0, 1e-4, count)
    return [positions, velocities, spins, forces, torques, masses, radii, 1e-5,
            reference_positions, reference_radii, bool(seed % 2), moved]


@settings(max_examples=30, deadline=None)
@given(count=st.integers(0, 2 * integrate.SERIAL_BELOW), seed=st.integers(0, 2**32 - 1))
def test_serial_and_parallel_integration_give_the_same_bits(count, seed):
    results = []
    # (the kernel's own loop is the serial one below SERIAL_BELOW)
    for kernel in (integrate.initial_integrate_and_displacement,
                   integrate._integrate_and_displacement_parallel):
        state = [np.copy(value) if isinstance(value, np.ndarray) else value
                 for value in integration_state(count, seed)]
        largest = kernel(count, *state)
        results.append((largest, [value for value in state if isinstance(value, np.ndarray)]))
    first_largest, first_arrays = results[0]
    for largest, arrays in results[1:]:
        assert largest == first_largest
        for first, other in zip(first_arrays, arrays):
            assert np.array_equal(first, other)


@settings(max_examples=30, deadline=None)
@given(count=st.integers(0, 2 * mesh_kernels.DRIFT_SERIAL_BELOW), meshes=st.integers(1, 3),
       seed=st.integers(0, 2**32 - 1))
def test_serial_and_parallel_candidate_drift_give_the_same_bits(count, meshes, seed):
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(count, 3))
    radii = rng.uniform(1e-4, 1e-3, count)
    ids = np.arange(count, dtype=np.int64)
    reference_ids = ids.copy()
    reference_ids[rng.random(count) < 0.1] = -1   # rows whose particle changed: infinite
    rotation = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(meshes)])
    translation = rng.normal(size=(meshes, 3))
    reference_body = rng.normal(size=(count, meshes, 3))
    reference_radii = radii * rng.uniform(0.9, 1.1, count)
    drifts = []
    for kernel in (mesh_kernels._candidate_drift_parallel, mesh_kernels.candidate_drift):
        drift = np.full(count, np.nan)
        kernel(count, positions, radii, ids, rotation, translation, reference_body,
               reference_radii, reference_ids, drift)
        drifts.append(drift)
    assert not np.isnan(drifts[0]).any()
    assert np.array_equal(drifts[0], drifts[1])
