"""What the PSD and event tables (psd.csv, events.csv: fragdem.outputs) say while clumps
exist: that no fragmentation took place (the seed: with non-spherical particles present only
the damage is tracked). The columns of a run without clumps are unchanged.

* psd.csv gets a last column ``fragmentation_off``: 1 in a row written while the simulation
  has clumps (fragmentation off: non-spherical particles present), 0 in a row written before
  the first clump came (a feed of clumps). It is there when the writer starts with clumps in
  the simulation or a clump feed attached.
* events.csv gets a last column ``kind``: ``breakage`` for the events (one row per broken
  particle, as without clumps), and one row of kind ``fragmentation_off`` rewritten at the
  end of each run while clumps exist: the step and time of that end, ``parent_id`` -1 (no
  particle), ``p`` and ``damage`` the largest breakage probability and damage reached (over
  the free spheres and the clumps), ``fragment_count`` 0, the other cells empty.

Both stay tables that ``pandas.read_csv`` and the repository's readers
(:func:`fragdem.io.plots.read_psd_table`, :func:`fragdem.io.plots.plot_events`, which counts
the rows of kind ``breakage`` only) read.
"""
from __future__ import annotations

#: the PSD table's column while clumps may exist (1: fragmentation off)
PSD_COLUMN = "fragmentation_off"
#: the event table's column of the row kind, and its kinds
KIND_COLUMN = "kind"
BREAKAGE = "breakage"
FRAGMENTATION_OFF = "fragmentation_off"


def clumps_expected(simulation) -> bool:
    """Whether the simulation has clumps or a feed that inserts them."""
    from .feed import ClumpFeed
    return bool(simulation.clumps.count) or any(
        isinstance(operation, ClumpFeed) for operation in simulation.operations)


def psd_extra(simulation) -> dict:
    """The value of :data:`PSD_COLUMN` of a row written now."""
    return {PSD_COLUMN: 1 if simulation.clumps.count else 0}


def fragmentation_off_row(simulation, columns) -> list[str]:
    """The event table's row of kind ``fragmentation_off`` (see the module docstring), in
    the order of ``columns``."""
    import numpy as np
    particles = simulation.particles
    free = particles.clump < 0
    clumps = simulation.clumps
    probability = np.concatenate([particles.breakage_probability[free],
                                  clumps.breakage_probability])
    damage = np.concatenate([particles.damage[free], clumps.damage])
    values = {"step": str(simulation.step), "time": repr(float(simulation.time)),
              "parent_id": "-1", "fragment_count": "0", KIND_COLUMN: FRAGMENTATION_OFF,
              "p": repr(float(probability.max())) if probability.size else "0.0",
              "damage": repr(float(damage.max())) if damage.size else "0.0"}
    return [values.get(name, "") for name in columns]
