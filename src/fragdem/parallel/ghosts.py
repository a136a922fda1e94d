"""The update of the ghosts after each drift: between two neighbour builds the rows a rank
sends to each other rank, and those it receives, are fixed, so the update is one message of
numbers per neighbouring rank, packed into and read from buffers made at the build.

A ghost's row carries what the contact kernels read of a particle that moves: position,
velocity, angular velocity, its displacement (and radius growth) since the build, and its
radius (which the growth of a fragment changes). Eleven float64 numbers per ghost, sent with
mpi4py's buffer methods (``Isend``/``Irecv`` of NumPy arrays, no pickling), to the neighbouring
ranks only. Whether any rank's particle moved more than skin / 2 since the build (then every
rank rebuilds, and the update is not used) is one ``Allreduce`` of one number, made while the
messages travel.

The pack and unpack kernels take flat arrays (rows, fields, buffer), as the contact kernels do.
"""
from __future__ import annotations

import numpy as np
from numba import njit

#: numbers per ghost row: position (3), velocity (3), angular velocity (3), displacement since
#: the build (1), radius (1)
COLUMNS = 11
#: the MPI tag of the ghost update's messages (messages between two ranks arrive in the order
#: they were sent, and each update completes before the next one starts)
TAG = 11


@njit(cache=True, error_model="numpy")
def pack_ghost_rows(rows, positions, velocities, angular_velocities, moved, radii, buffer):
    """buffer[k] = the state of particle rows[k] (see COLUMNS)."""
    for k in range(rows.shape[0]):
        row = rows[k]
        for axis in range(3):
            buffer[k, axis] = positions[row, axis]
            buffer[k, 3 + axis] = velocities[row, axis]
            buffer[k, 6 + axis] = angular_velocities[row, axis]
        buffer[k, 9] = moved[row]
        buffer[k, 10] = radii[row]


@njit(cache=True, error_model="numpy")
def unpack_ghost_rows(rows, buffer, positions, velocities, angular_velocities, moved, radii):
    """The state of buffer[k] into particle rows[k] (the inverse of pack_ghost_rows)."""
    for k in range(rows.shape[0]):
        row = rows[k]
        for axis in range(3):
            positions[row, axis] = buffer[k, axis]
            velocities[row, axis] = buffer[k, 3 + axis]
            angular_velocities[row, axis] = buffer[k, 6 + axis]
        moved[row] = buffer[k, 9]
        radii[row] = buffer[k, 10]


@njit(cache=True, error_model="numpy")
def largest_owned(moved, owned):
    """The largest entry of ``moved`` over the rows where ``owned`` is true (0 without one)."""
    largest = 0.0
    for row in range(moved.shape[0]):
        if owned[row] and moved[row] > largest:
            largest = moved[row]
    return largest


class GhostUpdate:
    """The buffers of one neighbour list's ghost update: ``send_rows[r]``, the rows this rank
    sends to rank r, and ``receive_rows[r]``, those it takes from r (ranks without rows have
    no message)."""

    def __init__(self, comm, send_rows: dict, receive_rows: dict):
        self.comm = comm
        self._rows = (send_rows, receive_rows)
        self.sends = [(rank, np.ascontiguousarray(rows, np.int64),
                       np.empty((rows.shape[0], COLUMNS)))
                      for rank, rows in sorted(send_rows.items()) if rows.shape[0]]
        self.receives = [(rank, np.ascontiguousarray(rows, np.int64),
                          np.empty((rows.shape[0], COLUMNS)))
                         for rank, rows in sorted(receive_rows.items()) if rows.shape[0]]

    def serves(self, send_rows: dict, receive_rows: dict) -> bool:
        """Whether these are the row tables it was made for (the same objects: a build makes
        new ones)."""
        return self._rows[0] is send_rows and self._rows[1] is receive_rows

    def __call__(self, particles, moved, owned, half_skin: float) -> bool:
        """After a drift: True where a particle of any rank moved more than ``half_skin``
        since the build (every rank then rebuilds, and the ghosts keep their rows as they
        are); else the ghosts take their owners' new state. Collective."""
        from mpi4py import MPI
        requests = [self.comm.Irecv([buffer, MPI.DOUBLE], source=rank, tag=TAG)
                    for rank, _, buffer in self.receives]
        for rank, rows, buffer in self.sends:
            pack_ghost_rows(rows, particles.positions, particles.velocities,
                            particles.angular_velocities, moved, particles.radii, buffer)
            requests.append(self.comm.Isend([buffer, MPI.DOUBLE], dest=rank, tag=TAG))
        local = np.array([largest_owned(moved, owned)])
        largest = np.empty(1)
        self.comm.Allreduce(local, largest, op=MPI.MAX)
        MPI.Request.Waitall(requests)
        if largest[0] > half_skin:
            return True
        for _, rows, buffer in self.receives:
            unpack_ghost_rows(rows, buffer, particles.positions, particles.velocities,
                              particles.angular_velocities, moved, particles.radii)
        return False
