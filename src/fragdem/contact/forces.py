"""The force computation of a step: the one object that calls the contact kernels, owns their
scratch arrays and turns the simulation's state into their flat arguments.

This is the seam for another backend (MPI ranks, a GPU): the simulation asks for
:meth:`ForceCompute.compute` and never sees a kernel argument. Order of one evaluation: the
pairs and the plane walls (one kernel, :func:`fragdem.contact.kernels.pair_forces`), then the
loads on the plane walls and the mesh walls (:mod:`fragdem.mesh`).
"""
from __future__ import annotations

import numba
import numpy as np

from . import kernels

#: the plane candidates of a run without plane walls (no rows)
NO_PLANE_ROWS = np.zeros(0, np.int64)
#: the partner list of a split without shared partners (never read)
_NO_PARTNERS = np.zeros(0, np.int64)


class ForceCompute:
    """Contact forces of a :class:`fragdem.Simulation` on the CPU (numba kernels)."""

    def __init__(self):
        # scratch of the pair kernel: partner sums and impact flags per particle (zero between
        # calls)
        self._partner_sums = np.zeros((0, 6))
        self._partner_completed = np.zeros(0, np.bool_)
        # (rows, plane bit masks) of the particles near a plane, and the build they belong to
        self._wall_candidates = (np.zeros(0, np.int64), np.zeros(0, np.int64))
        self._wall_candidates_key = None
        # the plane candidates after which the wall-load kernel made its pass over every row
        self._loads_every_row_key = None

    def compute(self, sim, update_history: bool):
        """Forces and torques of every contact into ``sim.particles.forces/torques`` (m g
        included); with ``update_history`` the contact history advances by one step."""
        kernels.pair_forces(*self.pair_force_arguments(sim, update_history))
        if len(sim.walls) or "mesh_walls" in sim.__dict__:
            from ..mesh import after_plane_walls
            after_plane_walls(sim, update_history)

    @staticmethod
    def quiet_steps_possible(sim) -> bool:
        """A quick test, at every step, before :meth:`quiet_step_arguments`: every moving plane
        or mesh wall follows a motion of fragdem.motion (which the loop places at each of its
        steps; a mesh's arrays made once), and no particle is held in a stream at the next
        evaluation (their release is tested against the time of each force evaluation,
        which the loop does not advance in the arguments it is given: once none is held, none
        is at any later time)."""
        if sim._holds_particles and sim._particles_held_after(sim.time):
            return False
        if len(sim.walls) and sim.walls.any_moving() and sim.walls.motion_arguments() is None:
            return False
        meshes = sim.__dict__.get("mesh_walls")
        if meshes is None or not meshes.meshes:
            return True
        arrays = meshes._arrays
        return arrays is not None and (arrays["static"] or arrays["motion_rows"] is not None)

    def quiet_step_arguments(self, sim):
        """The argument groups of :func:`fragdem.multistep.advance_quiet_steps` after
        the pair kernel's: (plane loads, mesh drift, mesh skin / 2, mesh walls, mesh motion,
        plane motion), each None where that kernel is not called; None where the compiled
        loop cannot take the walls (a motion that is not compiled, or the mesh lists are not
        those of these particles)."""
        walls = sim.walls
        loads = drift = meshes_arguments = mesh_motion = plane_motion = None
        half_skin = 0.0
        if len(walls):
            time = sim._force_time(True)
            points, _, velocities, _ = walls.arrays(sim.materials.index, time)
            if not walls.static_arrays():
                motion = walls.motion_arguments()
                if motion is None:
                    return None
                # (the arrays of this time, which the pair and load kernels are given too)
                plane_motion = (*motion, points, velocities)
        from ..mesh import mesh_walls, plane_load_arguments, plane_loads_tracked
        meshes = mesh_walls(sim)
        if meshes is not None and meshes.meshes:
            mesh_arguments = meshes.quiet_step_arguments(sim)
            if mesh_arguments is None:
                return None
            drift, half_skin, meshes_arguments, mesh_motion = mesh_arguments
        if plane_loads_tracked(sim):
            if not getattr(walls, "loads_tracked", False):
                return None   # (first tracked at the next evaluation: done in Python)
            loads = plane_load_arguments(sim, True)
        return loads, drift, half_skin, meshes_arguments, mesh_motion, plane_motion

    def reset_pairs_open_at_build(self, sim):
        """After a neighbour build: clean the history of the pairs apart at the build."""
        neighbors = sim.neighbors
        history = sim.pair_history
        kernels.reset_pairs_open_at_build(
            neighbors.owned_start, neighbors.touching_end, neighbors.build_gap, history.shear,
            history.contact_history, history.impact_energy, history.impact_state,
            history.previous_force, history.unloading_scale, history.overlap,
            history.completed_energy, sim.contact_model.fragmentation)

    def pair_force_arguments(self, sim, update_history: bool) -> tuple:
        """The arguments of :func:`fragdem.contact.kernels.pair_forces` for the current state,
        with the owners cut into one chunk per numba thread (the results do not depend on the
        chunks). Used by :meth:`compute` and by the stage profile in ``benchmarks/``."""
        particles = sim.particles
        count = particles.count
        history = sim.pair_history
        neighbors = sim.neighbors
        model = sim.contact_model
        threads = numba.get_num_threads()
        chunk_start, shared_start, partner_early, late_partners = \
            neighbors.partner_split(threads)
        shared_rows = int(shared_start[-1])
        # nothing shared (one thread, or no contact across the chunks): an empty partner list,
        # and the kernel reads no shared block; an empty array, not None, so that one compiled
        # version serves every thread count (the same results either way)
        unshared = shared_rows == 0
        if self._partner_sums.shape[0] < count:
            size = max(count, 2 * self._partner_sums.shape[0])
            self._partner_sums = np.zeros((size, 6))
            self._partner_completed = np.zeros(size, np.bool_)
        return (count, chunk_start, neighbors.owned_start, neighbors.touching_end,
                neighbors.build_gap, sim._moved_since_build(), neighbors.pair_j,
                particles.positions, particles.velocities, particles.angular_velocities,
                particles.radii, particles.masses, particles.material, sim.pair_table(),
                *model.kernel_arguments, sim.gravity, sim._box_length(),
                sim.periodic, history.shear, history.contact_history, history.impact_energy,
                history.impact_state, history.previous_force, history.unloading_scale,
                sim.timestep, model.limit_force, model.tangential_damping, model.fragmentation,
                sim._unloading_scaled, update_history, history.overlap,
                history.completed_energy, neighbors.partner_offsets,
                _NO_PARTNERS if unshared else neighbors.partner_pairs, shared_start,
                history.partner_rows_for(shared_rows), partner_early, late_partners,
                self._partner_sums, self._partner_completed,
                *self._plane_wall_arguments(sim, update_history), particles.forces,
                particles.torques, particles.impact_completed,
                *sim._release_arguments(update_history))

    def _plane_wall_arguments(self, sim, update_history: bool) -> tuple:
        """The plane-wall arguments of the pair kernel: the particles that may touch a plane
        and their candidate masks (empty without planes: one version of the pair kernel serves
        runs with and without planes, 35 s of compilation less where both occur), the planes
        at the time the force evaluation sees, and the wall history."""
        particles = sim.particles
        if len(sim.walls):
            points, normals, velocities, materials = sim.walls.arrays(
                sim.materials.index, sim._force_time(update_history))
            shapes = sim.walls.shapes()
            rows, masks = self.plane_wall_candidates(sim, points, normals, shapes)
        else:
            points = normals = velocities = np.zeros((0, 3))
            shapes = np.zeros((0, 4))
            materials = np.zeros(0, np.int32)
            rows = masks = NO_PLANE_ROWS
        return (rows, masks, points, normals, velocities, shapes, materials,
                particles.wall_shear,
                particles.wall_contact_history, particles.wall_impact_energy,
                particles.wall_impact_state, particles.wall_previous_force,
                particles.wall_unloading_scale, particles.wall_overlap,
                particles.wall_completed_energy)

    def plane_load_rows(self, sim, update_history: bool) -> tuple:
        """(rows, masks, every row) for :func:`fragdem.contact.mesh_kernels.plane_wall_loads`:
        the plane candidates of the pair kernel's last evaluation, and whether to pass over
        every row instead: at the first tracked evaluation after they were made (and at a
        set-up evaluation, and where loads were not tracked at the last one), so that the
        contacts that are no candidates are clean there and need no pass until the next."""
        key = self._wall_candidates_key
        every_row = (not update_history or key is None or key != self._loads_every_row_key
                     or not getattr(sim.walls, "loads_tracked", False))
        if update_history:
            self._loads_every_row_key = key
        rows, masks = self._wall_candidates
        return rows, masks, every_row

    def loads_pass_pending(self):
        """The next evaluation of the plane loads passes over every row (the compiled loop
        stopped before it evaluated the loads of the candidates it was given)."""
        self._loads_every_row_key = None

    def plane_wall_candidates(self, sim, points, normals, shapes):
        """(rows, plane bit masks) of the particles that may touch a plane before the next
        neighbour build (kernels.plane_wall_candidates), computed once per build."""
        particles = sim.particles
        neighbors = sim.neighbors
        key = (neighbors.builds, particles.count, sim.walls.version)
        if self._wall_candidates_key == key:
            return self._wall_candidates
        if (len(sim.walls) > kernels.WALL_MASK_BITS
                or neighbors.reference_positions.shape[0] != particles.count):
            masks = np.full(particles.count, kernels.ALL_WALLS, np.int64)
        else:
            masks = np.zeros(particles.count, np.int64)
            kernels.plane_wall_candidates(
                neighbors.reference_positions, neighbors.reference_radii, points, normals,
                shapes, sim.walls.moving(), neighbors.skin, particles.wall_shear,
                particles.wall_contact_history, particles.wall_impact_energy,
                particles.wall_impact_state, particles.wall_previous_force,
                particles.wall_unloading_scale, particles.wall_overlap,
                particles.wall_completed_energy, sim.contact_model.fragmentation, masks)
        rows = np.flatnonzero(masks)
        self._wall_candidates = (rows, masks[rows])
        self._wall_candidates_key = key
        return self._wall_candidates
