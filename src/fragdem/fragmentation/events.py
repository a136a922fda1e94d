"""The per-particle values a breakage event records (:meth:`fragdem.fragmentation.stage.
FragmentationStage.log_events`), taken by name, so that the parents of a step can be sent
between MPI ranks (:mod:`fragdem.parallel.fragments`)."""
from __future__ import annotations

EVENT_FIELDS = ("ids", "target_radii", "positions", "breakage_probability", "damage")


def event_columns(particles, rows, fields=EVENT_FIELDS) -> dict:
    """Copies of ``fields`` of the particle ``rows``, by name (the parents of events)."""
    return {name: particles.field(name)[rows] for name in fields}
