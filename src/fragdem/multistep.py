"""Several time steps in one compiled loop, while nothing on the Python side is due.

A step of :meth:`fragdem.Simulation._advance` called its kernels one by one from Python: for a
few hundred spheres the calls (the dispatcher types each of the pair kernel's 59 arguments at
every call, and a parallel launch) and the building of their arguments cost as much as the
kernels' work. :func:`advance_quiet_steps` runs the same kernels, with the same arguments, in
the same order, for up to ``steps`` steps, so a run of them is bit-identical to the steps done
one by one from Python (tested): per step the pending closing half kick of the step before,
the half kick and drift with the neighbour-list displacement test
(:func:`fragdem.integrate.initial_integrate_and_displacement`), the test of the moving mesh
walls' candidate lists (:func:`fragdem.contact.mesh_kernels.candidate_drift`), the pair and
plane kernel (:func:`fragdem.contact.kernels.pair_forces`), the mesh walls
(:func:`fragdem.contact.mesh_kernels.mesh_wall_forces`) and the loads on the plane walls
(:func:`fragdem.contact.mesh_kernels.plane_wall_loads`; only read after the loop, so
evaluated at its last step, and at the steps before only the copy of the springs that each
evaluation starts from is kept, :func:`copy_plane_springs`); the closing half kick of each step is
left pending to the next, as ``_advance`` does when nothing looks at the particles in between.
With rigid clumps (``clump_arguments``) the first pass is that of
:func:`fragdem.clumps.step.initial_integrate_step`: the pending closing kick of the spheres
(:func:`fragdem.integrate.final_integrate`), the half kick and drift of the spheres
(:func:`fragdem.integrate.initial_integrate`), the pending kick, half kick and drift of the
clumps, which place their spheres (:func:`fragdem.clumps.integrate.initial_integrate_clumps`),
then the displacement test
(:func:`fragdem.clumps.integrate.displacement_since_build`).

The simulation chooses ``steps`` so that nothing is due before the last of them (no output, no
operation, no guard check, no end of the run) and calls this only where nothing changes
between the steps but the particles' motion, their contact history and the walls' prescribed
motions (fragdem.motion's, evaluated here at each step as in Python): no fragmentation stage,
no user stage, no particle held in a stream. What this loop does not do, it leaves to Python by
stopping (see the ``STOPPED_*`` codes): in the middle of a step when the neighbour list or a
mesh's candidate lists must be rebuilt, after a step whose mesh contacts overflowed their slots.

The kernels stay flat (arrays in, arrays out); this is only their loop. The argument groups are
tuples, the exact arguments of the kernel they are for (None: that kernel is not called).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit

from . import integrate, motion, neighbor
from .contact import kernel_cache
from .contact.kernels import ALL_WALLS, pair_forces
from .clumps import integrate as clump_integrate
from .clumps import rotation as clump_rotation
from .clumps.integrate import displacement_since_build, initial_integrate_clumps
from .contact.mesh_kernels import candidate_drift, mesh_wall_forces, plane_wall_loads
from .integrate import final_integrate, initial_integrate, initial_integrate_and_displacement
from .motion import mesh_motion_arrays, plane_motion_arrays

#: all ``steps`` steps done; the last one's closing half kick is pending
COMPLETED = 0
#: stopped in step ``done`` after its drift: its neighbour list must be rebuilt (Python goes on
#: from there; the half kick that was pending is done)
STOPPED_FOR_NEIGHBOR_BUILD = 1
#: stopped in step ``done`` after its drift: a mesh's candidate lists must be rebuilt
STOPPED_FOR_MESH_CANDIDATES = 2
#: stopped after step ``done`` (counted in it) whose mesh contacts overflowed their slots: its
#: closing half kick is pending, Python counts and warns
STOPPED_FOR_MESH_OVERFLOW = 3


@njit(cache=True, error_model="numpy")
def advance_quiet_steps(steps, count, positions, velocities, angular_velocities, forces,
                        torques, masses, radii, timestep, reference_positions, reference_radii,
                        kick_pending, moved, neighbor_half_skin, pair_arguments,
                        plane_load_arguments, drift_arguments, mesh_half_skin,
                        mesh_arguments, first_step, origin_step, origin_time,
                        mesh_motion_arguments, plane_motion_arguments, clump_arguments):
    """Up to ``steps`` time steps (see the module docstring); returns (done, code): the steps
    completed and why it returned (``COMPLETED`` or a ``STOPPED_*`` code).

    ``kick_pending``: the closing half kick of the step before is still to do. The arrays of
    the argument tuples are the ones named here (positions, forces, ...), so every kernel sees
    what the one before it wrote. ``drift_arguments`` (its drift array, the 10th argument, is
    tested against ``mesh_half_skin``) is None without ``mesh_arguments``, and where every mesh
    is static with candidate lists built on the neighbour list's reference positions (the
    neighbour test is then theirs, fragdem.mesh.MeshWallSet.quiet_step_arguments); the
    overflow counts are the 52nd argument of ``mesh_arguments``.

    Moving walls (``mesh_motion_arguments``, ``plane_motion_arguments``: the arguments of
    :func:`fragdem.motion.mesh_motion_arrays` and :func:`fragdem.motion.plane_motion_arrays`
    after the time, None where none moves) are placed at the time of each step's force
    evaluation, t(first_step + done + 1) = origin_time + (step - origin_step) dt as
    ``Simulation._time_at`` computes it, after the neighbour test, in the arrays the kernels'
    tuples hold.

    ``clump_arguments``: None without clumps, else the arguments of
    :func:`fragdem.clumps.integrate.initial_integrate_clumps` but the first (the pending
    kick), whose particle arrays are the ones named here."""
    pending = kick_pending
    for done in range(steps):
        if clump_arguments is not None:
            # (fragdem.clumps.step.initial_integrate_step, call for call)
            if pending:
                final_integrate(count, velocities, angular_velocities, forces, torques, masses,
                                radii, timestep)
            initial_integrate(count, positions, velocities, angular_velocities, forces,
                              torques, masses, radii, timestep)
            initial_integrate_clumps(pending, *clump_arguments)
            largest = displacement_since_build(count, positions, reference_positions, radii,
                                               reference_radii, moved)
        else:
            largest = initial_integrate_and_displacement(
                count, positions, velocities, angular_velocities, forces, torques, masses,
                radii, timestep, reference_positions, reference_radii, pending, moved)
        # from now on the kick of the step before is pending (a bool that is no constant, so
        # that the kernel is the version Python calls)
        pending = steps > 0
        if largest > neighbor_half_skin:
            return done, STOPPED_FOR_NEIGHBOR_BUILD
        if mesh_motion_arguments is not None or plane_motion_arguments is not None:
            time = origin_time + (first_step + done + 1 - origin_step) * timestep
            if mesh_motion_arguments is not None:
                (rows, body_vertices, body_normals, body_belt, vertex_start, triangle_start,
                 vertices, normals, belt, rotation, translation, linear, omega,
                 point) = mesh_motion_arguments
                mesh_motion_arrays(rows, time, body_vertices, body_normals, body_belt,
                                   vertex_start, triangle_start, vertices, normals, belt,
                                   rotation, translation, linear, omega, point)
            if plane_motion_arguments is not None:
                (rows, origins, constant_velocities, points,
                 plane_velocities) = plane_motion_arguments
                plane_motion_arrays(rows, time, origins, constant_velocities, points,
                                    plane_velocities)
        if drift_arguments is not None:
            candidate_drift(*drift_arguments)
            if count and drift_arguments[9].max() > mesh_half_skin:
                return done, STOPPED_FOR_MESH_CANDIDATES
        pair_forces(*pair_arguments)
        overflowed = False
        if mesh_arguments is not None:
            mesh_wall_forces(*mesh_arguments)
            overflowed = mesh_arguments[51].sum() > 0
        if plane_load_arguments is not None:
            # the loads on the planes are read only after the loop: evaluated at the last
            # step it completes; the steps before only keep the copy of the springs each
            # evaluation starts from (what plane_wall_loads leaves besides the loads)
            if overflowed or done == steps - 1:
                plane_wall_loads(*plane_load_arguments)
            else:
                copy_plane_springs(plane_load_arguments[7].shape[0], plane_load_arguments[29],
                                   plane_load_arguments[30],
                                   plane_load_arguments[15], plane_load_arguments[16],
                                   plane_load_arguments[25], plane_load_arguments[17])
        if overflowed:
            return done + 1, STOPPED_FOR_MESH_OVERFLOW
    return steps, COMPLETED


@njit(cache=True, error_model="numpy")
def copy_plane_springs(wall_count, rows, masks, load_shear, load_history, shear,
                       contact_history):
    """What :func:`fragdem.contact.mesh_kernels.plane_wall_loads` leaves for the next
    evaluation besides the loads: the copy of each plane contact's springs (``shear``,
    ``contact_history``, as the pair kernel left them) that the next evaluation of the loads
    starts from, for the plane candidates (``rows``, ``masks``: those the pair kernel
    evaluates; the springs of the others do not change until the next neighbour build) and
    the first ``wall_count`` wall columns (the planes')."""
    for near in range(rows.shape[0]):
        a = rows[near]
        mask = masks[near]
        for w in range(wall_count):
            if mask != ALL_WALLS and (mask >> w) & 1 == 0:
                continue
            for axis in range(3):
                load_shear[a, w, axis] = shear[a, w, axis]
            for column in range(load_history.shape[2]):
                load_history[a, w, column] = contact_history[a, w, column]


#: the files of the kernels the loop compiles in, beside the contact package (whose files
#: fragdem.contact.kernel_cache covers)
LOOP_SOURCES = (Path(integrate.__file__), Path(neighbor.__file__), Path(motion.__file__),
                Path(clump_integrate.__file__), Path(clump_rotation.__file__))


def loop_sources_digest() -> str:
    """SHA-256 of every source the compiled loop is made of but this file: the contact package
    and :data:`LOOP_SOURCES`."""
    digest = hashlib.sha256(kernel_cache.sources_digest().encode())
    for path in LOOP_SOURCES:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_loop() -> None:
    """numba checks only this file for the loop's cache, but the loop holds the code of the
    kernels it calls (compiled in with it): remove its cache files when they were made from
    other sources of those kernels (as fragdem.contact.kernel_cache does for the contact
    kernels)."""
    kernel_cache.drop_cache_unless(advance_quiet_steps, "multistep",
                                   "multistep.kernel-sources.sha256", loop_sources_digest())


drop_stale_loop()
