"""What a run on several MPI ranks does not support yet: refused at the start of every run,
naming it, rather than run wrongly."""
from __future__ import annotations

from ..errors import ValidationError


def unsupported(sim) -> list[str]:
    """What this simulation uses that a run on several ranks does not support yet."""
    found = []
    model = sim.contact_model
    if (model.fragmentation and model.unresolved_fragmentation
            and any(material.energy_dissipation_coeff not in (None, 1.0)
                    for material in sim.materials.materials)):
        # the unloading of a contact with a ghost would need the ghost's refinement
        found.append("energy_dissipation_coeff != 1 with unresolved fragmentation")
    if sim.stages:
        found.append("user stages (they would see one rank's particles)")
    if sim.clumps.count:
        found.append("rigid clumps (fragdem.clumps)")
    from ..feed import Feed
    from ..outputs import CheckpointWriter, EventWriter, PSDWriter, ThermoWriter, VTKWriter
    from ..stream import StreamFeed
    supported = (ThermoWriter, CheckpointWriter, VTKWriter, EventWriter, PSDWriter, Feed,
                 StreamFeed)
    for operation in sim.operations:
        if type(operation) not in supported:
            found.append(f"the operation {type(operation).__name__} (only "
                         + ", ".join(kind.__name__ for kind in supported)
                         + " run on several ranks)")
    return found


def refuse_unsupported(sim):
    """Raise ValidationError naming everything of ``sim`` that several ranks do not support."""
    found = unsupported(sim)
    if found:
        ranks = sim.comm.Get_size()
        raise ValidationError(f"not supported on several MPI ranks yet ({ranks} ranks): "
                              + "; ".join(found) + ". Run this case on one rank (without "
                              "mpirun), or leave these out")
