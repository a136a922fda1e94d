"""The state of the rigid clumps of a simulation, as NumPy struct-of-arrays (``sim.clumps``).

Per clump: ``ids``, ``positions`` (centre of mass) [m], ``orientations`` (unit quaternions
(w, x, y, z) rotating the principal frame into the world frame), ``velocities`` [m/s],
``angular_velocities`` (world frame) [rad/s], ``masses`` [kg], ``inertia`` (principal
moments) [kg m^2], ``damage`` [J, or J/kg in the mass-specific basis],
``breakage_probability``, and ``body_angular_momenta`` (pi, principal frame) [kg m^2/s],
``forces`` / ``torques`` (the loads of the last kick) [N, N m], ``material``, ``template``
(index into ``templates``), ``size_diameters`` (the diameter of the sphere of the clump's
volume, the size d of the breakage criterion) [m].

The constituent spheres are ordinary particles (``sim.particles``): every contact model and
wall acts on them unchanged. A particle's ``clump`` field is the row of its clump here (-1:
a free sphere); the spheres of clump c are ``member_ids[member_start[c]:member_start[c + 1]]``
in the template's order, with their centres ``member_body`` in the body frame. A constituent's
``masses`` entry is its clump's mass: the contact laws' effective mass of a sphere of a rigid
body is the body's (as LIGGGHTS' pair gran with fix multisphere); the clump counts the weight
m g that the contact kernels give each sphere once (fragdem.clumps.integrate._clump_loads).
"""
from __future__ import annotations

import numpy as np

from ..errors import SimulationError

#: name -> (dtype, trailing shape) of the per-clump arrays
CLUMP_FIELDS = {
    "ids": (np.int64, ()),
    "template": (np.int32, ()),
    "material": (np.int32, ()),
    "positions": (np.float64, (3,)),
    "velocities": (np.float64, (3,)),
    "orientations": (np.float64, (4,)),
    "angular_velocities": (np.float64, (3,)),
    "body_angular_momenta": (np.float64, (3,)),
    "masses": (np.float64, ()),
    "inertia": (np.float64, (3,)),
    "forces": (np.float64, (3,)),
    "torques": (np.float64, (3,)),
    "size_diameters": (np.float64, ()),
    "damage": (np.float64, ()),
    "breakage_probability": (np.float64, ()),
}


class ClumpArrays:
    """The clumps of a simulation (see the module docstring). Clumps are only added (by
    :meth:`fragdem.Simulation.add_clumps`), never removed: a clump's row is its index."""

    def __init__(self):
        for name, (dtype, trailing) in CLUMP_FIELDS.items():
            setattr(self, name, np.zeros((0,) + trailing, dtype))
        self.templates: list = []
        self.member_start = np.zeros(1, np.int64)
        self.member_ids = np.zeros(0, np.int64)
        self.member_body = np.zeros((0, 3))
        self.next_id = 1
        # the particle row of each member (in member order) and the particle layout it was
        # found for: (neighbour builds, particle count); rows move only at a build (spatial
        # sort, removal) and when particles are added
        self._member_rows = np.zeros(0, np.int64)
        self._order = np.zeros(0, np.int64)
        self._rows_key = None
        self.fragmentation_warned = False

    @property
    def count(self) -> int:
        return int(self.ids.shape[0])

    def __len__(self) -> int:
        return self.count

    def append(self, template_index: int, member_ids: np.ndarray, body: np.ndarray,
               **columns) -> np.ndarray:
        """Append clumps of one template (``columns``: per-clump arrays of CLUMP_FIELDS but
        ``ids`` and ``template``); ``member_ids`` (clumps x spheres) are their spheres'
        particle ids, ``body`` the template's body-frame centres. Returns the new ids."""
        count = member_ids.shape[0]
        ids = np.arange(self.next_id, self.next_id + count, dtype=np.int64)
        self.next_id += count
        columns = dict(columns, ids=ids, template=np.full(count, template_index, np.int32))
        for name, (dtype, trailing) in CLUMP_FIELDS.items():
            values = columns.get(name)
            if values is None:
                values = np.zeros((count,) + trailing, dtype)
            setattr(self, name, np.concatenate([getattr(self, name),
                                                np.asarray(values, dtype).reshape(
                                                    (count,) + trailing)]))
        spheres = body.shape[0]
        starts = self.member_start[-1] + spheres * np.arange(1, count + 1, dtype=np.int64)
        self.member_start = np.concatenate([self.member_start, starts])
        self.member_ids = np.concatenate([self.member_ids, member_ids.reshape(-1)])
        self.member_body = np.concatenate([self.member_body, np.tile(body, (count, 1))])
        self._rows_key = None
        return ids

    def member_rows(self, sim) -> np.ndarray:
        """The particle row of every member sphere, in member order (found by id again after
        the particle rows changed); a clump whose sphere is gone (it left the domain) stops
        the run: removing clumps is not supported yet."""
        particles = sim.particles
        neighbors = sim.neighbors
        key = (None if neighbors is None else neighbors.builds, particles.count)
        if key == self._rows_key and self._member_rows.shape[0] == self.member_ids.shape[0]:
            return self._member_rows
        rows = np.flatnonzero(particles.clump >= 0)
        # member ids ascend (each clump's spheres get consecutive new ids)
        slots = np.searchsorted(self.member_ids, particles.ids[rows])
        member_rows = np.full(self.member_ids.shape[0], -1, np.int64)
        found = (slots < self.member_ids.shape[0]) & (
            self.member_ids[np.minimum(slots, self.member_ids.shape[0] - 1)]
            == particles.ids[rows])
        member_rows[slots[found]] = rows[found]
        if np.any(member_rows < 0):
            missing = self.member_ids[member_rows < 0]
            raise SimulationError(
                f"step {sim.step}: {missing.size} sphere(s) of clumps are gone (particle ids "
                f"{missing[:5].tolist()}; they left the domain): removing clumps is not "
                "supported yet; make the domain larger or remove it")
        self._member_rows = member_rows
        # the clumps in the order of their first sphere's row (the kernels' order)
        self._order = np.argsort(member_rows[self.member_start[:-1]], kind="stable")
        self._rows_key = key
        return member_rows

    def kernel_order(self, sim) -> np.ndarray:
        """The clumps in the order of their first sphere's particle row (the order the
        clump kernels take them in: see fragdem.clumps.integrate)."""
        self.member_rows(sim)
        return self._order

    # -- state (checkpoints) ----------------------------------------------------------------
    STATE_ATTRIBUTES = frozenset(CLUMP_FIELDS) | {"templates", "member_start", "member_ids",
                                                  "member_body", "next_id",
                                                  "fragmentation_warned"}
    # the member rows are found again by id after a load (the same rows)
    NOT_IN_STATE = frozenset({"_member_rows", "_order", "_rows_key"})

    def state_dict(self) -> dict:
        """``count``, ``next_id``, ``fragmentation_warned``, every per-clump array, the
        members (``member_start``, ``member_ids``, ``member_body``) and the templates (group
        ``templates`` of numbered groups, attribute ``count``)."""
        state = {"count": self.count, "next_id": int(self.next_id),
                 "fragmentation_warned": bool(self.fragmentation_warned)}
        state.update((name, getattr(self, name)) for name in CLUMP_FIELDS)
        state.update(member_start=self.member_start, member_ids=self.member_ids,
                     member_body=self.member_body)
        templates = {"count": len(self.templates)}
        templates.update((str(index), template.state_dict())
                         for index, template in enumerate(self.templates))
        state["templates"] = templates
        return state

    @classmethod
    def from_state_dict(cls, state) -> "ClumpArrays":
        """The clumps of a :meth:`state_dict`, checked for consistency."""
        from ..state_dict import StateError, StateReader
        from .template import ClumpTemplate
        state = StateReader.of(state)
        clumps = cls()
        count = state.value("count", "int")
        for name, (dtype, trailing) in CLUMP_FIELDS.items():
            setattr(clumps, name, state.array(name, dtype, (count,) + trailing))
        clumps.next_id = state.value("next_id", "int")
        clumps.fragmentation_warned = state.value("fragmentation_warned", "bool")
        clumps.member_start = state.array("member_start", np.int64, (count + 1,))
        members = int(clumps.member_start[-1]) if count + 1 else 0
        clumps.member_ids = state.array("member_ids", np.int64, (members,))
        clumps.member_body = state.array("member_body", np.float64, (members, 3))
        if clumps.member_start[0] != 0 or np.any(np.diff(clumps.member_start) < 1):
            raise StateError(f"{state.name('member_start', 'array')} is not a valid offset "
                             f"array of {count} clumps of one sphere or more")
        templates = state.group("templates")
        clumps.templates = [ClumpTemplate.from_state_dict(templates.group(str(index)))
                            for index in range(templates.value("count", "int"))]
        if count and not (0 <= clumps.template.min()
                          and clumps.template.max() < len(clumps.templates)):
            raise StateError(f"{state.name('template', 'array')} has entries outside [0, "
                             f"{len(clumps.templates)})")
        if count and clumps.next_id <= int(clumps.ids.max()):
            raise StateError(f"{state.name('next_id')} = {clumps.next_id} is not above the "
                             f"largest clump id {int(clumps.ids.max())}")
        return clumps

    def kinetic_energy(self) -> tuple[float, float]:
        """(translational 1/2 M V^2, rotational 1/2 sum pi_k^2 / I_k) of the clumps [J]."""
        translational = 0.5 * float(np.sum(self.masses * np.einsum(
            "ij,ij->i", self.velocities, self.velocities)))
        rotational = 0.5 * float(np.sum(self.body_angular_momenta ** 2 / self.inertia))
        return translational, rotational

    def world_angular_momenta(self) -> np.ndarray:
        """L = R(q) pi of each clump about its centre of mass [kg m^2/s]."""
        from .rotation import rotation_matrices
        return np.einsum("nab,nb->na", rotation_matrices(self.orientations),
                         self.body_angular_momenta)
