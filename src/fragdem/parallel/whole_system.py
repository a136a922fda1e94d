"""The whole system on rank 0, for what is computed from every particle at once: the
population PSD (``psd.csv``), the feed's mean diameter and the end-of-run summary of the
fragmentation stage.

On several ranks :func:`whole_system` gathers every field of every rank's owned particles on
rank 0 in the serial run's row order (``DecomposedRun.gather_rows``), so that sums over the
particles add the same numbers in the same order as the serial run: the results are its
bits. It returns the simulation itself on one rank.
"""
from __future__ import annotations

from ..state import PARTICLE_FIELDS


class GatheredParticles:
    """Read-only particle arrays by field name (``field(name)`` and attributes), ``count``."""

    def __init__(self, arrays: dict):
        self._arrays = arrays
        self.count = int(arrays["ids"].shape[0])

    def field(self, name: str):
        return self._arrays[name]

    def __getattr__(self, name: str):
        try:
            return self.__dict__["_arrays"][name]
        except KeyError:
            raise AttributeError(name) from None


class WholeSystem:
    """The simulation with ``particles`` of every rank (everything else is the simulation's)."""

    def __init__(self, simulation, particles: GatheredParticles):
        self._simulation = simulation
        self.particles = particles

    def __getattr__(self, name: str):
        return getattr(self.__dict__["_simulation"], name)


def whole_system(simulation):
    """The simulation itself on one rank; on several (collective) a :class:`WholeSystem` on
    rank 0 and None on the others."""
    decomposed = simulation._decomposition
    if decomposed is None:
        return simulation
    particles = simulation.particles
    arrays = decomposed.gather_rows({name: particles.field(name) for name in PARTICLE_FIELDS})
    return None if arrays is None else WholeSystem(simulation, GatheredParticles(arrays))
