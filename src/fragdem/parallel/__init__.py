"""One simulation on several MPI ranks: spatial domain decomposition with ghost particles.

One job per module:

* :mod:`.communicator`: the world communicator when the process was started under MPI
  (``mpirun``), a serial stand-in otherwise, so that nothing needs mpi4py installed;
* :mod:`.decomposition`: the sub-domains (recursive coordinate bisection by particle count),
  the owner of a position and the ranks a particle is a ghost on (NumPy functions);
* :mod:`.ghosts`: the ghost update after each drift (buffers of numbers, numba pack and
  unpack kernels, messages to the neighbouring ranks only);
* :mod:`.ordering`: each key's place among all ranks' keys (a sample sort), for the serial
  order at a spatial sort;
* :mod:`.exchange`: packing of particles (every field of ``fragdem.state.PARTICLE_FIELDS``, by
  name) and of contact-history rows, and their exchange between ranks;
* :mod:`.domain`: the per-rank state of a decomposed run (which rows are owned, each
  particle's place in the serial order, the ghosts) and the steps it adds to a time step;
* :mod:`.fragments`: fragmentation on several ranks (owners decide breakage; fragment ids,
  sizes, events and serial places as in the serial run);
* :mod:`.whole_system`: every rank's particles on rank 0 in the serial order, for outputs
  computed from all of them (PSD, the fragmentation summary);
* :mod:`.feeds`: feeds on several ranks (the particles near a feed from every rank, so that
  every rank draws the serial run's packet);
* :mod:`.support`: what a run on several ranks does not support yet (refused with an error).
"""
from .communicator import SerialCommunicator, started_under_mpi, world

__all__ = ["SerialCommunicator", "started_under_mpi", "world"]
