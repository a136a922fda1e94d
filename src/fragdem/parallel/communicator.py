"""The communicator of a run: MPI's world communicator when the process was started by an MPI
launcher (``mpirun``, ``mpiexec``, ``srun``), else a serial stand-in with the same methods.

mpi4py is imported only when a launcher started the process (importing it initialises MPI),
so a serial run needs neither mpi4py nor an MPI library. The methods used are those of
mpi4py's ``Comm`` for Python objects: ``Get_rank``, ``Get_size``, ``allreduce``,
``allgather``, ``gather``, ``alltoall``, ``bcast``, ``Barrier`` and ``Abort``.
"""
from __future__ import annotations

import os

# environment variables that MPI launchers set in the processes they start (Open MPI, MPICH's
# hydra and PMI-2, PMIx launchers, Slurm's srun with an MPI plugin)
LAUNCHER_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK",
                      "MPI_LOCALNRANKS")


def started_under_mpi(environment=None) -> bool:
    """Whether an MPI launcher started this process (one of LAUNCHER_VARIABLES is set)."""
    environment = os.environ if environment is None else environment
    return any(name in environment for name in LAUNCHER_VARIABLES)


class SerialCommunicator:
    """A communicator of one rank: every collective returns what this rank gives."""

    def Get_rank(self) -> int:   # noqa: N802 (mpi4py's names)
        return 0

    def Get_size(self) -> int:   # noqa: N802
        return 1

    def allreduce(self, value, op=None):
        return value

    def allgather(self, value):
        return [value]

    def gather(self, value, root: int = 0):
        return [value]

    def alltoall(self, values):
        if len(values) != 1:
            raise ValueError(f"alltoall on one rank takes 1 value, got {len(values)}")
        return list(values)

    def bcast(self, value, root: int = 0):
        return value

    def Barrier(self):   # noqa: N802
        pass

    def Abort(self, errorcode: int = 1):   # noqa: N802
        raise SystemExit(errorcode)


def world():
    """MPI.COMM_WORLD when started under an MPI launcher, else a :class:`SerialCommunicator`.

    Started under a launcher without mpi4py installed: a SerialCommunicator would make each
    of the P processes run the whole case alone, so this is refused."""
    if not started_under_mpi():
        return SerialCommunicator()
    try:
        from mpi4py import MPI
    except ImportError as error:
        from ..errors import ValidationError
        raise ValidationError(
            "this process was started by an MPI launcher (mpirun), but mpi4py is not "
            "installed: pip install \"fragdem[mpi]\" (or mpi4py built against your system "
            "MPI)") from error
    return MPI.COMM_WORLD


def allreduce_array(comm, values, operation: str):
    """The element-wise "sum", "max" or "min" of a NumPy array over the ranks (a copy of
    ``values`` on one rank)."""
    import numpy as np
    values = np.ascontiguousarray(values)
    if comm.Get_size() == 1:
        return values.copy()
    from mpi4py import MPI
    result = np.empty_like(values)
    comm.Allreduce(values, result, op={"sum": MPI.SUM, "max": MPI.MAX, "min": MPI.MIN}[operation])
    return result


def threads_per_rank(comm) -> int | None:
    """The numba threads a rank takes when none are asked for: the CPU cores shared among the
    ranks on this machine (MPI_LOCALNRANKS or OMPI_COMM_WORLD_LOCAL_SIZE, else all ranks), at
    least 1; None on one rank (numba's own default). More threads than cores makes the ranks
    wait for each other at every exchange."""
    size = comm.Get_size()
    if size == 1:
        return None
    local = os.environ.get("MPI_LOCALNRANKS") or os.environ.get("OMPI_COMM_WORLD_LOCAL_SIZE")
    local = int(local) if local and local.isdigit() else size
    return max(1, (os.cpu_count() or 1) // max(local, 1))
