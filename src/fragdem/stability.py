"""The instability guard of a run: :class:`StabilityGuard`, owned and called by the Simulation
(``Simulation.check_stability``) every ``check_every`` steps and at neighbour rebuilds forced by
large displacements.

A run stops only on a real instability, with a message naming the step, the contact or the
particles and the cause:

* non-finite positions or velocities;
* a contact lost: an overlap of at least LOST_CONTACT_RATIO (1) x the smaller radius, where the
  smaller sphere's centre has reached the surface of the other body (the Hertz law, derived for
  overlaps much smaller than the radius, holds no longer and the sphere may pass through);
* an overlap above ``max_overlap_fraction`` x the smaller radius in a contact that the time step
  does not resolve: fewer than MIN_STEPS_PER_OSCILLATION steps per period of the contact's
  oscillation at its present stiffness (velocity Verlet diverges at 2 / pi steps per period and
  is inaccurate well before: the protection against a too large time step);
* the mechanical energy (kinetic + elastic + gravitational) growing, while deep contacts last,
  over ENERGY_GROWTH_CHECKS checks in a row by more than the kinetic and elastic energy it had,
  with no source of energy (no particles added or removed, no fragment growing, no moving wall,
  no user stage, no periodic axis along gravity).

Deeper overlaps than ``max_overlap_fraction`` in contacts the time step resolves are what fine
fragments squeezed between large spheres and walls show in a dense bed of soft material (the
energy of a large sphere goes into the small one's contacts): the run goes on, with one
:class:`OverlapWarning` per simulation that says how many contacts are deeper and of what sizes, and
the thermo column ``deep_contacts`` counts them at every row.

The guard also warns once per run when particles smaller than those of step 0 (fragments, fed
particles) make the time step exceed 20 % of their Rayleigh time.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from . import diagnostics
from .contact.hertz import rayleigh_time
from .errors import SimulationError, ValidationError
from .materials import PAIR_YOUNGS_EFFECTIVE
from .walls import wall_label

#: An overlap of this many smaller radii means the contact is lost.
LOST_CONTACT_RATIO = 1.0
#: A deep contact needs at least this many time steps per period of its oscillation.
MIN_STEPS_PER_OSCILLATION = 20.0
#: Checks in a row of energy growth without a source that stop a run.
ENERGY_GROWTH_CHECKS = 3


class OverlapWarning(UserWarning):
    """Contacts overlap deeper than ``max_overlap_fraction``; the run goes on."""


class StabilityGuard:
    """Checks of the running state; holds only what its in-run warnings need."""

    def __init__(self):
        self.time_step_checked_count = 0   # particle count at the last in-run time-step check
        self.time_step_warned = False
        self.overlap_warned = False        # the OverlapWarning was given (once per simulation)
        self._energy = None                # (key, energy, reference, checks with growth)

    def time_step_changed(self):
        """The next check compares the new time step with the Rayleigh time again."""
        self.time_step_checked_count = -1
        self.time_step_warned = False

    def check(self, simulation):
        """Stop with a clear message on a real instability (see the module docstring); warn
        once about deep contacts that the time step resolves. Nothing already written is
        touched."""
        particles = simulation.particles
        if particles.count != self.time_step_checked_count:
            self._check_time_step_of_new_particles(simulation)
        bad = np.zeros(5, np.int64)
        found = diagnostics.first_non_finite(particles.positions, particles.velocities,
                                             particles.angular_velocities, bad)
        if found:
            self._stop(simulation, f"non-finite positions or velocities of particles "
                       f"{particles.ids[bad[:found]].tolist()}", time_step=True)
        limit = simulation.max_overlap_fraction
        ratio = simulation.max_overlap_ratio(settled_only=True)
        if not ratio > limit:
            self._energy = None
            return
        contacts = self.deep_contacts(simulation)
        count, smallest, largest, deepest = contacts
        if deepest is None:   # (NaN overlaps: non-finite state of the contacts)
            self._stop(simulation, "non-finite contact overlaps", time_step=True)
        depth, name, steps = deepest["ratio"], deepest["name"], deepest["steps"]
        if depth >= LOST_CONTACT_RATIO:
            resolved = steps >= MIN_STEPS_PER_OSCILLATION
            self._stop(simulation,
                       f"the contact between {name} is lost: an overlap of {depth:.3g} of the "
                       f"smaller radius (at {LOST_CONTACT_RATIO:g} the smaller sphere's centre "
                       "reaches the other's surface)", time_step=not resolved, steps=steps)
        if steps < MIN_STEPS_PER_OSCILLATION:
            self._stop(simulation,
                       f"an overlap of {depth:.3g} of the radius (limit max_overlap_fraction "
                       f"= {limit:g}) between {name}, a contact that the time step resolves "
                       f"with {steps:.3g} steps per oscillation (fewer than "
                       f"{MIN_STEPS_PER_OSCILLATION:g})", time_step=True)
        self._check_energy(simulation)
        if not self.overlap_warned:
            self.overlap_warned = True
            warnings.warn(
                f"step {simulation.step}: {count} contact{'s' if count != 1 else ''} overlap "
                f"by more than max_overlap_fraction = {limit:g} of the smaller radius (deepest "
                f"{depth:.3g}, between {name}); the smaller spheres of these contacts have "
                f"diameters {2 * smallest:.3g} to {2 * largest:.3g} m. Likely cause: small "
                "particles squeezed between larger spheres or walls (the energy of a large "
                "sphere goes into the contacts of a small one), not the time step, which "
                f"resolves these contacts ({steps:.3g} steps per oscillation of the deepest). "
                "The run goes on; the thermo column deep_contacts counts them. Stiffer "
                "material or a larger min_breakage_diameter keeps them shallower",
                OverlapWarning, stacklevel=4)

    def deep_contacts(self, simulation):
        """(count, smallest and largest radius of their smaller spheres, deepest) of the
        settled contacts deeper than ``max_overlap_fraction``; ``deepest`` (None when there is
        none) has the ratio, the contact's name and its steps per oscillation."""
        particles = simulation.particles
        history = simulation.pair_history
        neighbors = simulation.neighbors
        empty = np.zeros(0, np.int64)
        pair_i, pair_j, overlap = empty, empty, np.zeros(0)
        if neighbors is not None and history.overlap.shape[0] == neighbors.pair_count:
            pair_i, pair_j, overlap = neighbors.pair_i, neighbors.pair_j, history.overlap
        slot = np.zeros(4)
        count, smallest, largest = diagnostics.deep_contacts(
            pair_i, pair_j, overlap, particles.wall_overlap, particles.radii,
            particles.target_radii, simulation.max_overlap_fraction, slot)
        if not count:
            return 0, math.nan, math.nan, None
        table = simulation.pair_table()
        if slot[1] == 0.0:
            k = int(slot[2])
            i, j = int(pair_i[k]), int(pair_j[k])
            name = (f"particles {int(particles.ids[i])} and {int(particles.ids[j])} "
                    f"(diameters {2 * particles.radii[i]:.3g} and "
                    f"{2 * particles.radii[j]:.3g} m)")
            youngs = table[particles.material[i], particles.material[j], PAIR_YOUNGS_EFFECTIVE]
            radius = particles.radii[i] * particles.radii[j] / (particles.radii[i]
                                                               + particles.radii[j])
            mass = particles.masses[i] * particles.masses[j] / (particles.masses[i]
                                                               + particles.masses[j])
            depth = float(overlap[k])
        else:
            row, column = int(slot[2]), int(slot[3])
            name = (f"particle {int(particles.ids[row])} (diameter "
                    f"{2 * particles.radii[row]:.3g} m) and "
                    f"{wall_column_name(simulation, column)}")
            wall_material = simulation._wall_column_materials()[column]
            youngs = table[particles.material[row], wall_material, PAIR_YOUNGS_EFFECTIVE]
            radius, mass = particles.radii[row], particles.masses[row]
            depth = float(particles.wall_overlap[row, column])
        # Hertz F = 4/3 Y* sqrt(R*) delta^(3/2): stiffness dF/d delta = 2 Y* sqrt(R* delta),
        # period of the oscillation 2 pi sqrt(m* / k) (m* the reduced mass)
        stiffness = 2.0 * youngs * math.sqrt(radius * depth)
        period = 2.0 * math.pi * math.sqrt(mass / stiffness) if stiffness > 0 else math.inf
        deepest = {"ratio": float(slot[0]), "name": name,
                   "steps": period / simulation.timestep}
        return count, smallest, largest, deepest

    def deep_contact_count(self, simulation) -> int:
        """Settled contacts deeper than ``max_overlap_fraction`` now (thermo deep_contacts)."""
        if simulation.max_overlap_ratio(settled_only=True) <= simulation.max_overlap_fraction:
            return 0
        return int(self.deep_contacts(simulation)[0])

    def _check_energy(self, simulation):
        """Stop when the mechanical energy grows, while deep contacts last and nothing
        supplies energy, by more than the kinetic and elastic energy it had at the first such
        check, at ENERGY_GROWTH_CHECKS checks in a row."""
        if simulation.comm.Get_size() > 1:
            # several MPI ranks: each sees its own deep contacts, and the energies are sums
            # over all ranks; the test of energy growth is not made there yet
            self._energy = None
            return
        particles = simulation.particles
        stage = simulation._fragmentation_stage
        gravity = np.asarray(simulation.gravity)
        sourced = (bool(simulation.stages) or (stage is not None and stage.growing)
                   or _walls_move(simulation)
                   or bool(np.any(simulation.periodic & (gravity != 0.0))))
        key = (particles.count, int(particles.ids.sum()) if particles.count else 0)
        if sourced:
            self._energy = None
            return
        kinetic = sum(simulation.kinetic_energy())
        potential = simulation.potential_energy()
        gravitational = -float(np.sum(particles.masses * (particles.positions @ gravity)))
        energy = kinetic + potential
        if self._energy is None or self._energy[0] != key:
            self._energy = (key, energy, max(kinetic + potential - gravitational, 1e-300),
                            energy, 0)
            return
        _, first, reference, last, growing = self._energy
        growing = growing + 1 if energy > last else 0
        self._energy = (key, first, reference, energy, growing)
        if growing >= ENERGY_GROWTH_CHECKS and energy - first > reference:
            self._stop(simulation,
                       f"the mechanical energy grows without a source: {energy:.4g} J, up by "
                       f"{energy - first:.3g} J since deep contacts appeared, more than the "
                       f"kinetic and elastic energy {reference:.3g} J then, at {growing} checks "
                       "in a row", time_step=True)

    def _stop(self, simulation, problem, time_step=False, steps=None):
        if time_step:
            try:
                report = str(simulation.timestep_report())
            except (ValidationError, ValueError, FloatingPointError):
                report = f"time step {simulation.timestep:g} s"
            cause = (f"the time step is too large for the stiffest contact ({report}); reduce "
                     "the time step")
        else:
            cause = ("a small particle squeezed between larger spheres or walls carries more "
                     f"load than its contact can at this stiffness (the time step resolves the "
                     f"contact: {steps:.3g} steps per oscillation); use a stiffer material "
                     "(youngs_modulus) or raise min_breakage_diameter")
        checkpoint = (f"; last good checkpoint: {simulation.last_checkpoint}"
                      if simulation.last_checkpoint else "; no checkpoint was written")
        raise SimulationError(f"step {simulation.step} (t = {simulation.time:.6g} s): "
                              f"{problem}. Likely cause: {cause}{checkpoint}")

    def _check_time_step_of_new_particles(self, simulation):
        """Fragments and fed particles can be smaller than those of step 0, and the time step
        may have been raised since: warn (once per run) when the time step exceeds 20 % of the
        Rayleigh time of the smallest final (target) size of any material now present."""
        from .simulation import TimestepWarning   # (simulation imports this module)
        particles = simulation.particles
        self.time_step_checked_count = particles.count
        if particles.count == 0 or self.time_step_warned:
            return
        rayleigh = min(rayleigh_time(radius, material.density, material.youngs_modulus,
                                     material.poissons_ratio)
                       for _, material, radius in
                       simulation._smallest_radius_per_material(particles.target_radii))
        if simulation.timestep > 0.2 * rayleigh:
            self.time_step_warned = True
            warnings.warn(f"step {simulation.step}: the smallest particles now present (with "
                          f"fragments or fed particles) have a Rayleigh time of "
                          f"{rayleigh:.3g} s; the time step {simulation.timestep:.3g} s is "
                          f"{100 * simulation.timestep / rayleigh:.0f} % of it (more than 20 "
                          "%): the run may become unstable; reduce the time step or raise "
                          "min_breakage_diameter", TimestepWarning, stacklevel=4)


def wall_column_name(simulation, column: int) -> str:
    """"wall 'x_lower'" for a plane's column, "mesh wall 'drum' (slot 2)" for a mesh
    slot's."""
    planes = simulation.walls.walls
    if column < len(planes):
        return wall_label(planes[column], column)
    start = len(planes)
    meshes = simulation.__dict__.get("mesh_walls")
    for mesh in (meshes.meshes if meshes is not None else []):
        if column < start + mesh.max_contacts:
            label = repr(mesh.name) if mesh.name else f"{meshes.meshes.index(mesh)}"
            return f"mesh wall {label} (slot {column - start})"
        start += mesh.max_contacts
    return f"wall column {column}"


def _walls_move(simulation) -> bool:
    from .mesh import mesh_walls
    meshes = mesh_walls(simulation)
    return simulation.walls.any_moving() or bool(
        meshes is not None and any(mesh.moves for mesh in meshes.meshes))
