"""Feeds on several MPI ranks: the same particles inserted for every number of ranks.

A :class:`fragdem.Feed` (and a :class:`fragdem.stream.StreamFeed`) places a packet by random
tries (seeded by the feed's seed and the step) among the particles already near its region.
Here every rank receives those particles from all ranks, in the serial run's row order
(:func:`particles_near`), and counts the particles in the region over all ranks
(:func:`count_in_region`), so every rank draws the same packet as the serial run does, keeps
the feed's counters as it does, and adds the same particles with the same ids; each rank then
keeps those in its box
(:meth:`fragdem.parallel.domain.DecomposedRun.particles_added`), which come after every other
particle in the serial order, as the serial run appends them.
"""
from __future__ import annotations

import numpy as np

from .communicator import allreduce_array


def particles_near(simulation, lower, upper, margin: float, radii_in_reach: float):
    """(positions, radii) of the particles of all ranks whose centre lies within ``margin`` +
    ``radii_in_reach`` x the largest particle radius of the box [``lower``, ``upper``] (open),
    in the serial row order, on every rank (collective): what the serial feeds look at
    (``Feed._nearby``: the largest diameter of the feed + 2 R_max; ``StreamFeed._place``: its
    largest radius + R_max; held particles included)."""
    decomposed = simulation._decomposition
    particles = simulation.particles
    owned = decomposed.owned
    largest = decomposed.maximum(float(particles.radii[owned].max(initial=-np.inf)))
    reach = float(margin) + (radii_in_reach * largest if np.isfinite(largest) else 0.0)
    near = owned & np.all((particles.positions > np.asarray(lower) - reach)
                          & (particles.positions < np.asarray(upper) + reach), axis=1)
    pieces = decomposed.comm.allgather((decomposed.order_key[near], particles.positions[near],
                                        particles.radii[near]))
    order = np.argsort(np.concatenate([keys for keys, _, _ in pieces]), kind="stable")
    positions = np.concatenate([piece[1] for piece in pieces]).reshape(-1, 3)[order]
    radii = np.concatenate([piece[2] for piece in pieces])[order]
    return positions, radii


def count_in_region(simulation, material_index: int, region) -> int:
    """Particles of all ranks of the material with the centre in ``region`` (collective)."""
    decomposed = simulation._decomposition
    particles = simulation.particles
    mine = decomposed.owned & (particles.material == material_index)
    inside = int(np.count_nonzero(region.contains(particles.positions[mine]))) \
        if mine.any() else 0
    return int(allreduce_array(decomposed.comm, np.array([inside], np.int64), "sum")[0])
