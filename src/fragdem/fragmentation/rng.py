"""Counter-based random numbers: one uniform value per (seed, particle id, stream).

A counter-based generator has no state that advances: the value for a particle is a fixed hash of
the simulation seed, the particle id and a stream number (e.g. stream 0 for a particle's strength,
other streams for other per-particle draws). Results therefore do not depend on the order in which
particles are processed, on the number of threads, or on restarts.

Hash (written here): the 64-bit words are absorbed one after the other, each followed by a full
SplitMix64-type finaliser (xor-shift / odd-multiply rounds; Steele, Lea & Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014, with the round constants of D. Stafford's "mix13").
Every absorption step is a bijection of the 64-bit state, so for a fixed seed distinct ids give
distinct hashes, and the finaliser's avalanche makes neighbouring ids / seeds / streams
uncorrelated. The top 52 bits ``u`` of the hash become ``(u + 0.5) * 2**-52``, which lies in
[2**-53, 1 - 2**-53]: never 0 and never 1, and exactly representable as a float64.

:func:`uniform_open01` is a numba ``@njit`` scalar function for use inside kernels;
:func:`strengths_for_ids` is an independent vectorised numpy implementation of the same hash (the
tests check that the two agree bit for bit).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import ValidationError

# Odd 64-bit constants. GOLDEN is 2**64 / golden ratio (the SplitMix64 increment); the two others
# are arbitrary odd constants chosen here to separate the id and stream absorptions.
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_ID_KEY = np.uint64(0xD1B54A32D192ED03)
_STREAM_KEY = np.uint64(0xCA5A826395121157)
# Finaliser multipliers ("mix13" of D. Stafford, used by SplitMix64).
_MIX_MULTIPLIER_1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX_MULTIPLIER_2 = np.uint64(0x94D049BB133111EB)
_SHIFT_30 = np.uint64(30)
_SHIFT_27 = np.uint64(27)
_SHIFT_31 = np.uint64(31)
_SHIFT_12 = np.uint64(12)
# 2**-52: the spacing of 52-bit fractions (u + 0.5) * 2**-52 in (0, 1).
_TWO_TO_MINUS_52 = 2.0 ** -52

INT64_MIN = -(2 ** 63)
INT64_MAX = 2 ** 63 - 1


@njit(cache=True, error_model="numpy")
def _finalise(state):
    """SplitMix64 finaliser on a uint64 (bijective avalanche mix); all arithmetic wraps mod 2**64."""
    state = (state ^ (state >> _SHIFT_30)) * _MIX_MULTIPLIER_1
    state = (state ^ (state >> _SHIFT_27)) * _MIX_MULTIPLIER_2
    return state ^ (state >> _SHIFT_31)


@njit(cache=True, error_model="numpy")
def hash_uint64(seed, particle_id, stream):
    """64-bit hash of (seed, particle_id, stream) as a uint64 (int64 inputs reinterpreted mod 2**64)."""
    state = _finalise(np.uint64(seed) + _GOLDEN)
    state = _finalise(state ^ (np.uint64(particle_id) + _ID_KEY))
    state = _finalise(state ^ (np.uint64(stream) + _STREAM_KEY))
    return _finalise(state + _GOLDEN)


@njit(cache=True, error_model="numpy")
def open01_from_uint64(bits):
    """Map a uint64 to (0, 1): the top 52 bits u give (u + 0.5) * 2**-52 (derived here: u < 2**52,
    so u + 0.5 needs 53 significant bits and is exact; the result lies in [2**-53, 1 - 2**-53])."""
    top_52_bits = bits >> _SHIFT_12
    return (np.float64(top_52_bits) + 0.5) * _TWO_TO_MINUS_52


@njit(cache=True, error_model="numpy")
def uniform_open01(seed, particle_id, stream):
    """Uniform float in the open interval (0, 1) for (seed, particle_id, stream), all int64.

    Deterministic and stateless; usable inside other numba kernels. The value lies in
    [2**-53, 1 - 2**-53] (see the module docstring).
    """
    return open01_from_uint64(hash_uint64(seed, particle_id, stream))


def _as_int64_array(name: str, value) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.integer):
        if array.size == 0 and array.dtype == np.float64:
            return array.astype(np.int64)
        raise ValidationError(f"{name} = {value!r} must be integers (int64)")
    if array.dtype == np.uint64 and array.size and array.max() > np.uint64(INT64_MAX):
        raise ValidationError(f"{name} = {value!r} is out of range: must be in "
                              f"[{INT64_MIN}, {INT64_MAX}] (int64)")
    return array.astype(np.int64)


def _as_int64_scalar(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValidationError(f"{name} = {value!r} must be an integer in "
                              f"[{INT64_MIN}, {INT64_MAX}] (int64)")
    if not INT64_MIN <= int(value) <= INT64_MAX:
        raise ValidationError(f"{name} = {value!r} is out of range: must be in "
                              f"[{INT64_MIN}, {INT64_MAX}] (int64)")
    return int(value)


def _finalise_array(state: np.ndarray) -> np.ndarray:
    """Vectorised :func:`_finalise` (numpy uint64 arrays wrap silently mod 2**64)."""
    state = (state ^ (state >> _SHIFT_30)) * _MIX_MULTIPLIER_1
    state = (state ^ (state >> _SHIFT_27)) * _MIX_MULTIPLIER_2
    return state ^ (state >> _SHIFT_31)


def strengths_for_ids(seed, ids, stream=0) -> np.ndarray:
    """Uniform values in (0, 1), one per particle id, equal bit for bit to :func:`uniform_open01`.

    Parameters
    ----------
    seed : int
        Simulation seed (any int64).
    ids : array_like of int
        Particle ids (any shape, int64 range).
    stream : int
        Stream number, to draw several independent values per particle (default 0).

    Returns
    -------
    numpy.ndarray of float64 with the shape of ``ids``.
    """
    seed = _as_int64_scalar("seed", seed)
    stream = _as_int64_scalar("stream", stream)
    id_array = _as_int64_array("ids", ids)
    shape = id_array.shape
    # int64 -> uint64 reinterprets the two's-complement bits (the same as numba's np.uint64(x)).
    seed_word = np.array([seed], dtype=np.int64).view(np.uint64)
    stream_word = np.array([stream], dtype=np.int64).view(np.uint64)
    id_words = np.ascontiguousarray(id_array.reshape(-1)).view(np.uint64)
    state = _finalise_array(seed_word + _GOLDEN)
    state = _finalise_array(state ^ (id_words + _ID_KEY))
    state = _finalise_array(state ^ (stream_word + _STREAM_KEY))
    state = _finalise_array(state + _GOLDEN)
    top_52_bits = state >> _SHIFT_12
    values = (top_52_bits.astype(np.float64) + 0.5) * _TWO_TO_MINUS_52
    return values.reshape(shape)
