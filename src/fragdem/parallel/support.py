"""What a run on several MPI ranks does not support yet: refused at the start of every run,
naming it, rather than run wrongly."""
from __future__ import annotations

from ..errors import ValidationError


def unsupported(sim) -> list[str]:
    """What this simulation uses that a run on several ranks does not support yet."""
    found = []
    if sim.contact_model.fragmentation:
        found.append(f"fragmentation (contact model {sim.contact_model.normal!r})")
    meshes = sim.__dict__.get("mesh_walls")
    if meshes is not None and meshes.meshes:
        found.append("mesh walls")
    if len(sim.walls) and sim.walls.any_moving():
        found.append("moving walls (their loads are not reduced over the ranks)")
    if sim.stages:
        found.append("user stages (they would see one rank's particles)")
    if sim._holds_particles:
        found.append("particles held in a stream (release_times, stream feeds)")
    if sim.clumps.count:
        found.append("rigid clumps (fragdem.clumps)")
    from ..outputs import CheckpointWriter, ThermoWriter, VTKWriter
    for operation in sim.operations:
        if type(operation) not in (ThermoWriter, CheckpointWriter, VTKWriter):
            found.append(f"the operation {type(operation).__name__} (only ThermoWriter, "
                         "VTKWriter and CheckpointWriter run on several ranks: events, PSD and "
                         "feeds do not yet)")
        elif isinstance(operation, ThermoWriter) and operation.wall_loads:
            found.append("wall loads in thermo.csv")
    return found


def refuse_unsupported(sim):
    """Raise ValidationError naming everything of ``sim`` that several ranks do not support."""
    found = unsupported(sim)
    if found:
        ranks = sim.comm.Get_size()
        raise ValidationError(f"not supported on several MPI ranks yet ({ranks} ranks): "
                              + "; ".join(found) + ". Run this case on one rank (without "
                              "mpirun), or leave these out")
