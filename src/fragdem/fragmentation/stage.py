"""The fragmentation stage of a time step (model hertz/fragmentation/bruchmueller).

Runs after the second half kick of every step (see simulation.py for the order):

1. Criterion (both modes): damage from the impacts that completed in this step's force
   evaluation, breakage probability p, and marking of particles with p >= strength.
2. Unresolved mode: marked particles become fragmented, and fragmented particles whose p grew
   refine their PSD; energy dissipation rescales the unloading of those impacts.
3. Resolved mode, at steps that are multiples of ``fragmentation_interval``: marked particles are
   replaced by fragment spheres (see resolved.py).
4. Resolved mode: fragments grow or shrink towards their target radius by at most
   ``growth_rate`` of their volume per step (growth waits while a fragment overlaps a
   neighbour by more than ``growth_overlap_limit`` of its radius).
"""
from __future__ import annotations

import copy

import numpy as np

from ..contact.model import ContactModel
from ..parallel.fragments import merge_step_events, owned_only
from ..parallel.whole_system import whole_system
from ..state_dict import StateError, StateReader, plain_scalar
from . import resolved, unresolved
from .criterion import (breakage_probability, damage_of_flagged_particles, grow_fragments,
                        scale_unloading)
from .rng import strengths_for_ids

# Fragmentation (resolved or unresolved) is performed only when every particle is a sphere;
# with rigid clumps present only the damage is tracked (seed document; fragdem.clumps.damage,
# which after_step calls instead while the simulation has clumps).
ONLY_SPHERES = True


class FragmentationStage:
    """State and work of Bruchmueller fragmentation: settings, fines ledger, event log."""

    def __init__(self, model: ContactModel):
        self.model = model
        self.events: list[dict] = []           # every breakage event (resolved) or fragmentation
        self.unwritten_events = 0              # events not yet handed to a writer
        self.fines_mass = 0.0                  # ledger of mass removed as unresolved fines [kg]
        self.fines_momentum = np.zeros(3)      # momentum that left the DEM with the fines
        self.fines_class_diameters: list[float] = []
        self.fines_class_masses: list[float] = []
        self.growing = False
        self._growing_rows = None
        self.material_arrays = None
        self.feed_diameter = None

    # -- set-up ---------------------------------------------------------------------------------
    def prepare(self, simulation):
        materials = simulation.materials.materials
        self.material_arrays = {
            # the threshold x d and the rate of each material's energy basis
            "e0_times_d": np.array([m.breakage_threshold_times_d or 0.0 for m in materials]),
            "beta": np.array([m.breakage_rate or 0.0 for m in materials]),
            "mass_specific": np.array([m.mass_specific for m in materials], dtype=np.bool_),
            "size_param": np.array([m.breakage_size_param or 0.0 for m in materials]),
            "dissipation": np.array([m.energy_dissipation_coeff or 1.0 for m in materials]),
            "takes_damage": np.array([m.takes_damage for m in materials], dtype=np.bool_),
            "density": np.array([m.density for m in materials]),
        }
        simulation.particles.set_dimension("K", self.model.fragment_size_classes)
        particles = simulation.particles
        self.growing = bool(np.any(particles.radii != particles.target_radii))
        self._growing_rows = None   # (key, rows) of the particles still growing, see _grow
        if self.feed_diameter is None:
            # mass-weighted mean diameter of the feed, the reference size of the population t10
            # (several MPI ranks: of every rank's particles, on rank 0, sent to all)
            system = whole_system(simulation)
            if system is not None and system.particles.count:
                feed = system.particles
                self.feed_diameter = float(np.sum(feed.masses * 2.0 * feed.target_radii)
                                           / feed.masses.sum())
            self.feed_diameter = simulation.comm.bcast(self.feed_diameter, root=0)

    def initialise_particles(self, simulation, rows: slice):
        """New particles: strength b in (0, 1) from (seed, id), zero damage, generation 0."""
        particles = simulation.particles
        particles.strength[rows] = strengths_for_ids(self.model.seed, particles.ids[rows])

    @property
    def fragmentation_performed(self) -> bool:
        return ONLY_SPHERES

    # -- the stage ------------------------------------------------------------------------------
    def after_step(self, simulation):
        if simulation.clumps.count:
            # non-spherical particles: only the damage is tracked (seed document)
            from ..clumps.damage import track_damage
            track_damage(simulation, self)
            return
        particles = simulation.particles
        arrays = self.material_arrays
        neighbors = simulation.neighbors
        decomposed = simulation._decomposition   # (several MPI ranks: fragdem.parallel)
        first_event = len(self.events)
        # only particles with an impact that completed this step can take damage (on several
        # ranks only the owned ones: fragdem.parallel.fragments)
        flagged = owned_only(decomposed, particles.impact_completed)
        damaged = damage_of_flagged_particles(
            flagged, particles.target_radii, particles.material, arrays["e0_times_d"],
            arrays["takes_damage"], self.model.min_breakage_diameter, arrays["mass_specific"],
            particles.masses, neighbors.owned_start,
            neighbors.partner_offsets, neighbors.partner_pairs,
            simulation.pair_history.completed_energy, particles.wall_completed_energy,
            particles.damage_increment)
        if damaged:
            rows = np.flatnonzero(flagged)
            self._apply_damage(simulation, rows)
            # the increment is zero between steps (where nothing was damaged, the kernel wrote
            # only zeros)
            particles.damage_increment[rows] = 0.0
        if not self.fragmentation_performed:
            return
        if self.model.unresolved_fragmentation:
            if decomposed is not None:
                merge_step_events(simulation, self, first_event)   # (collective)
            return
        count_changed = False
        if simulation.step % self.model.fragmentation_interval == 0 and (
                decomposed is not None or particles.marked.any()):
            # (several ranks: every rank takes part, whichever holds the marked particles)
            parents, fragments = resolved.replace_marked(simulation, self)
            if parents:
                self.growing = True
            # the particle set changed on some rank: every rank's list is rebuilt first (the
            # serial run's _grow sees the count change and waits likewise)
            count_changed = decomposed is not None and fragments != parents
        if self.growing and not count_changed:
            self._grow(simulation)

    def may_scale_unloading(self) -> bool:
        """Whether this stage may rescale the unloading of contacts (unresolved mode, a
        material with energy_dissipation_coeff != 1; after :meth:`prepare`)."""
        return bool(self.model.unresolved_fragmentation and self.fragmentation_performed
                    and self.material_arrays is not None
                    and np.any(self.material_arrays["dissipation"] != 1.0))

    def may_change_particles(self, simulation) -> bool:
        """Whether :meth:`after_step` at the current step may replace or resize particles
        (fragment replacement at an interval step, fragment growth); damage and unresolved
        refinement do not touch positions, velocities, masses or radii."""
        if (not self.fragmentation_performed or self.model.unresolved_fragmentation
                or simulation.clumps.count):
            return False
        return self.growing or simulation.step % self.model.fragmentation_interval == 0

    def _apply_damage(self, simulation, candidates):
        particles = simulation.particles
        rows = candidates[particles.damage_increment[candidates] > 0.0]
        particles.damage[rows] += particles.damage_increment[rows]
        beta = self.material_arrays["beta"][particles.material[rows]]
        diameter = 2.0 * particles.target_radii[rows]
        previous = particles.breakage_probability[rows].copy()
        probability = breakage_probability(particles.damage[rows], diameter, beta)
        particles.breakage_probability[rows] = probability
        newly = rows[(probability >= particles.strength[rows]) & (particles.marked[rows] == 0)]
        particles.marked[newly] = 1
        if self.model.unresolved_fragmentation and self.fragmentation_performed:
            grown = rows[(particles.marked[rows] == 1) & (probability > previous)]
            unresolved.refine(simulation, self, grown, newly)
            coefficient = self.material_arrays["dissipation"][particles.material[grown]]
            if np.any(coefficient != 1.0):
                scale = np.ones(particles.count)
                scale[grown] = coefficient
                history = simulation.pair_history
                scale_unloading(simulation.neighbors.pair_i, simulation.neighbors.pair_j,
                                history.completed_energy, scale, history.unloading_scale,
                                particles.wall_completed_energy, particles.wall_unloading_scale)

    def _grow(self, simulation):
        particles = simulation.particles
        neighbors = simulation.neighbors
        if neighbors.owned_start.shape[0] != particles.count + 1:
            return  # the particle set just changed: the next step rebuilds the lists first
        key = (neighbors.builds, particles.count)
        if self._growing_rows is None or self._growing_rows[0] != key:
            # the rows off their target radius, once per build: between two builds no particle
            # changes its row and none starts to grow (fragments and fed particles come with a
            # build, and every run starts afresh in prepare()); 5 % of the rows in the
            # breakage-heavy state, where a pass over every row per step would cost more
            # (several ranks: the owned ones; their owners send the ghosts their radii)
            self._growing_rows = (key, np.flatnonzero(owned_only(
                simulation._decomposition, particles.radii != particles.target_radii)))
        remaining = grow_fragments(self._growing_rows[1], particles.radii, particles.target_radii,
                                   self.model.growth_rate, self.model.growth_overlap_limit,
                                   neighbors.owned_start, neighbors.partner_offsets,
                                   neighbors.partner_pairs, simulation.pair_history.overlap,
                                   particles.wall_overlap)
        self.growing = remaining > 0

    def summary(self, simulation) -> dict:
        """End-of-run numbers: events, particles broken / fragmented, mass-weighted mean Sauter
        diameter, and the population t10 (mass fraction finer than a tenth of the feed's
        mass-weighted mean diameter, ledger fines classes included by their diameters)."""
        particles = simulation.particles
        masses = particles.masses
        diameters = 2.0 * particles.target_radii
        total = float(masses.sum()) + self.fines_mass
        feed = self.feed_diameter
        if self.model.unresolved_fragmentation:
            classes = self.model.fragment_size_classes
            ratio = 2.0 ** -np.arange(1, classes + 1, dtype=np.float64)
            fragmented = particles.fragmented == 1
            class_mass = masses[fragmented, None] * particles.psd[fragmented] * ratio ** 3
            class_size = diameters[fragmented, None] * ratio
            fine = float(class_mass[class_size < feed / 10.0].sum())
            fine += float(masses[~fragmented][diameters[~fragmented] < feed / 10.0].sum())
        else:
            fine = float(masses[diameters < feed / 10.0].sum())
            # the ledger's classes by their diameters: many are coarser than feed / 10
            ledger_diameters = np.asarray(self.fines_class_diameters)
            ledger_masses = np.asarray(self.fines_class_masses)
            fine += float(ledger_masses[ledger_diameters < feed / 10.0].sum())
        return {
            "events": len(self.events),
            "fragmented_particles": int(np.count_nonzero(particles.fragmented)),
            "mean_sauter_diameter": float(np.sum(masses * particles.d_sauter) / masses.sum())
            if particles.count else 0.0,
            "population_t10": fine / total if total > 0 else 0.0,
            "fines_mass": self.fines_mass,
            "particles": particles.count,
        }

    def log_events(self, simulation, parents, requested_t10, realised_t10, fragment_counts,
                   first_fragment_ids):
        """One event record per particle of ``parents`` (:func:`event_columns`) that broke
        (resolved: its fragments got the ids first .. first + count - 1) or became fragmented
        (unresolved: count 0), with the particle's state before the event."""
        step, time = simulation.step, simulation.time
        self.events.extend(
            {"step": step, "time": time, "parent_id": parent_id, "diameter": 2.0 * radius,
             "x": x, "y": y, "z": z, "p": p, "damage": damage, "requested_t10": requested,
             "realised_t10": realised, "fragment_count": count,
             "fragment_ids": " ".join(map(str, range(first, first + count)))}
            for parent_id, radius, (x, y, z), p, damage, requested, realised, count, first
            in zip(parents["ids"].tolist(), parents["target_radii"].tolist(),
                   parents["positions"].tolist(), parents["breakage_probability"].tolist(),
                   parents["damage"].tolist(), np.asarray(requested_t10).tolist(),
                   np.asarray(realised_t10).tolist(), np.asarray(fragment_counts).tolist(),
                   np.asarray(first_fragment_ids).tolist()))
        self.unwritten_events += len(parents["ids"])

    def take_unwritten_events(self) -> list[dict]:
        if not self.unwritten_events:
            return []
        fresh = self.events[-self.unwritten_events:]
        self.unwritten_events = 0
        return fresh

    # -- state ----------------------------------------------------------------------------------
    STATE_ATTRIBUTES = frozenset({"events", "unwritten_events", "fines_mass", "fines_momentum",
                                  "fines_class_diameters", "fines_class_masses", "growing"})
    # the contact model (the stage is made for it); from prepare(); a cache of the growing
    # rows, found again after a load. Any other attribute holding None, a bool, a number or a
    # string (feed_diameter, ...) is state, under "extra".
    NOT_IN_STATE = frozenset({"model", "material_arrays", "_growing_rows"})

    def state_dict(self) -> dict:
        """``unwritten_events``, ``fines_mass``, ``growing``, ``fines_momentum`` (float64
        3-vector), ``fines_class_diameters`` and ``fines_class_masses`` (float64 arrays),
        ``events`` (the list of event dicts) and ``extra`` (the stage's other scalar
        attributes by name, e.g. feed_diameter)."""
        extra = {name: value.item() if isinstance(value, np.generic) else value
                 for name, value in vars(self).items()
                 if name not in self.STATE_ATTRIBUTES and name not in self.NOT_IN_STATE
                 and plain_scalar(value)}
        return {"unwritten_events": int(self.unwritten_events),
                "fines_mass": float(self.fines_mass), "growing": bool(self.growing),
                "fines_momentum": np.asarray(self.fines_momentum, dtype=np.float64),
                "fines_class_diameters": np.asarray(self.fines_class_diameters, np.float64),
                "fines_class_masses": np.asarray(self.fines_class_masses, dtype=np.float64),
                "events": self.events, "extra": extra}

    def load_state_dict(self, state):
        """Take the state of a :meth:`state_dict` (after :meth:`prepare`: an ``extra`` value
        None marks one set lazily by prepare(), which keeps what prepare() computed from the
        same particles, as the next run of the saved simulation would have done)."""
        state = StateReader.of(state)
        unwritten = state.value("unwritten_events", "int")
        fines_mass = state.value("fines_mass", "float")
        growing = state.value("growing", "bool")
        momentum = state.array("fines_momentum", np.float64, (3,))
        diameters = state.array("fines_class_diameters", np.float64, (None,))
        masses = state.array("fines_class_masses", np.float64, (None,))
        events = state.json("events")
        if not isinstance(events, list) or not all(isinstance(event, dict) for event in events):
            raise StateError(f"{state.name('events', 'group')} must be a list of event dicts")
        if not 0 <= unwritten <= len(events):
            raise StateError(f"unwritten_events = {unwritten} with {len(events)} events")
        extra = state.json("extra")
        if not isinstance(extra, dict):
            raise StateError(f"{state.name('extra')} is not a dict")
        for name, value in extra.items():
            if name in self.STATE_ATTRIBUTES or name in self.NOT_IN_STATE \
                    or not hasattr(self, name) or not plain_scalar(value):
                raise StateError(f"{state.name('extra')}: stage attribute {name!r} = "
                                 f"{value!r} is unknown")
        self.unwritten_events = unwritten
        self.fines_mass = fines_mass
        self.growing = growing
        self.fines_momentum = momentum
        self.fines_class_diameters = [float(value) for value in diameters]
        self.fines_class_masses = [float(value) for value in masses]
        self.events = copy.deepcopy(list(events))
        for name, value in extra.items():
            if value is not None:
                setattr(self, name, value)

    def fines_ledger(self, diameters, masses):
        """Record fines classes (diameter [m], mass [kg]) that left the DEM."""
        self.fines_class_diameters.extend(np.asarray(diameters, dtype=np.float64).tolist())
        self.fines_class_masses.extend(np.asarray(masses, dtype=np.float64).tolist())
