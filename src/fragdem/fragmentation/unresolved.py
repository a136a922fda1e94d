"""Unresolved fragmentation (seed document, unresolved_fragmentation on).

A particle whose breakage probability reaches its strength becomes *fragmented*: it stays one
DEM particle (same mass, same contact radius) and carries the size distribution of its fragments
in halving classes d/2, d/4, ..., d/2^K (``particles.psd``, numbers of fragments per class) and
their Sauter diameter (``particles.d_sauter``). Later impacts keep adding damage; whenever p
grows the PSD is recomputed from the new p. Since t10 = A p / 100 grows with p and the
cumulative distribution finer than any size grows with t10, the PSD only ever gets finer: a
particle can crack further but its fragments never re-join.
"""
from __future__ import annotations


import numpy as np
from numba import njit, prange

from .events import event_columns
from .size_distribution import halving_class_edges, halving_numbers_into


@njit(parallel=True, cache=True, error_model="numpy")
def refine_rows(rows, target_radii, material, breakage_probability, size_param, edges, psd,
                d_sauter, fragmented):
    """PSD (halving-class numbers) and Sauter diameter of each of ``rows`` from its p, with
    t10 = A p / 100 (seed document); marks them fragmented."""
    for k in prange(rows.shape[0]):
        row = rows[k]
        t10 = size_param[material[row]] * breakage_probability[row] / 100.0
        d_sauter[row] = halving_numbers_into(2.0 * target_radii[row], t10, edges, psd[row])
        fragmented[row] = 1
    return rows


def refine(simulation, stage, rows, newly_fragmented):
    """Set fragmented = 1 and recompute PSD and Sauter diameter of ``rows`` from their p; log an
    event for each of ``newly_fragmented``."""
    particles = simulation.particles
    size_param = stage.material_arrays["size_param"]
    rows = np.asarray(rows, dtype=np.int64)
    refine_rows(rows, particles.target_radii, particles.material,
                particles.breakage_probability, size_param,
                halving_class_edges(stage.model.fragment_size_classes), particles.psd,
                particles.d_sauter, particles.fragmented)
    newly = np.asarray(newly_fragmented, dtype=np.int64)
    newly = newly[np.isin(newly, rows)]
    t10 = size_param[particles.material[newly]] * particles.breakage_probability[newly] / 100.0
    # an unresolved event has no fragment spheres; its realised t10 is the requested one
    stage.log_events(simulation, event_columns(particles, newly), t10, t10,
                     np.zeros(newly.size, np.int64),
                     np.zeros(newly.size, np.int64))
