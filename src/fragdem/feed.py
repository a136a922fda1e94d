"""Continuous insertion during a run: a feed of spheres into a region at a mass or particle rate.

:class:`Feed` is an operation (it runs every ``every`` steps): it inserts the particles that are
due by then, with sizes from a size distribution and an initial velocity, without overlapping the
particles already there or the walls (planes and meshes, where they are at that time). When the
region is too full to take what is due, the shortfall is carried over to the next insertion,
``shortfall`` says how many particles are due and not yet inserted, and a
:class:`FeedRateWarning` reports it once; nothing is silently dropped. The first insertion at or
after ``end_time`` inserts what is due up to ``end_time`` and is the feed's last (what still
does not fit then is reported with a warning).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from . import validation
from .errors import ValidationError
from .insertion import InsertionError, Region, SizeDistribution, fill_region, \
    size_distribution_from_dict, wall_obstacles
from .operation import Operation


class FeedRateWarning(UserWarning):
    """The feed could not insert all the particles that were due."""


class Feed(Operation):
    """Insert spheres of ``material`` into ``region`` at ``mass_rate`` [kg/s] or
    ``particle_rate`` [1/s] between ``start_time`` and ``end_time``; ``max_count`` /
    ``max_mass`` [kg] cap the total (LIGGGHTS nparticles / mass): the feed ends at the first
    sphere that would exceed them."""

    def __init__(self, region: Region, distribution, material: str, *, mass_rate=None,
                 particle_rate=None, velocity=(0.0, 0.0, 0.0), every: int = 100, seed: int = 0,
                 start_time: float = 0.0, end_time: float = math.inf,
                 max_attempts_per_particle: int = 200, max_count=None, max_mass=None,
                 name: str = "feed"):
        if not isinstance(region, Region):
            raise ValidationError(f"feed region = {region!r} must be a BoxRegion or "
                                  "CylinderRegion")
        if not isinstance(distribution, SizeDistribution):
            distribution = size_distribution_from_dict(distribution)
        if (mass_rate is None) == (particle_rate is None):
            raise ValidationError(f"feed mass_rate = {mass_rate!r}, particle_rate = "
                                  f"{particle_rate!r}: give exactly one of them")
        self.region = region
        self.distribution = distribution
        self.material = material
        self.mass_rate = None if mass_rate is None else validation.positive("feed mass_rate",
                                                                            mass_rate)
        self.particle_rate = None if particle_rate is None else validation.positive(
            "feed particle_rate", particle_rate)
        self.velocity = validation.vector3("feed velocity", velocity)
        self.every = validation.integer_at_least("feed every", every, 1)
        self.seed = validation.integer_at_least("feed seed", seed, 0)
        self.start_time = validation.non_negative("feed start_time", start_time)
        self.end_time = float(end_time)
        if not self.end_time > self.start_time:
            raise ValidationError(f"feed end_time = {end_time!r} must be after start_time = "
                                  f"{start_time!r}")
        self.max_attempts = validation.integer_at_least("feed max_attempts_per_particle",
                                                        max_attempts_per_particle, 1)
        self.max_count = None if max_count is None else validation.integer_at_least(
            "feed max_count", max_count, 1)
        self.max_mass = None if max_mass is None else validation.positive("feed max_mass",
                                                                          max_mass)
        self.name = str(name)
        # shortfall: particles due and not yet inserted (the backlog of the last insertion);
        # ended: the insertion at or after end_time has run
        self._counters = {"inserted_count": 0, "inserted_mass": 0.0, "shortfall": 0,
                          "ended": False}
        self._warned = False
        self._mean_mass = None

    # the counters live in simulation.operation_state, so checkpoints carry them
    @property
    def inserted_count(self) -> int:
        return self._counters["inserted_count"]

    @property
    def inserted_mass(self) -> float:
        return self._counters["inserted_mass"]

    @property
    def shortfall(self) -> int:
        return self._counters["shortfall"]

    def attach(self, simulation):
        key = f"feed:{self.name}"
        if key in simulation.operation_state:      # resumed from a checkpoint
            self._counters = simulation.operation_state[key]
        else:
            simulation.operation_state[key] = self._counters
        density = simulation.materials[self.material].density
        sample = self.distribution.sample(4096, np.random.default_rng([self.seed, 0]))
        # mean particle mass of the distribution (by number), to turn a mass rate into counts
        self._mean_mass = float(np.mean(density * math.pi / 6.0 * sample ** 3))
        self._density = density

    def due_count(self, time: float) -> int:
        """Particles due by ``time`` that have not been inserted yet."""
        elapsed = min(time, self.end_time) - self.start_time
        if elapsed <= 0.0:
            return 0
        if self.particle_rate is not None:
            return max(0, math.floor(self.particle_rate * elapsed + 1e-9) - self.inserted_count)
        due_mass = self.mass_rate * elapsed - self.inserted_mass
        return max(0, int(round(due_mass / self._mean_mass)))

    def _nearby(self, simulation):
        particles = simulation.particles
        lower, upper = self.region.bounding_box()
        reach = float(self.distribution.max_diameter()) + (
            2.0 * float(particles.radii.max()) if particles.count else 0.0)
        near = np.all((particles.positions > np.asarray(lower) - reach)
                      & (particles.positions < np.asarray(upper) + reach), axis=1)
        return particles.positions[near], particles.radii[near]

    def __call__(self, simulation):
        if self._counters.get("ended", False):
            return
        last = simulation.time >= self.end_time
        if last:
            self._counters["ended"] = True
        count = self.due_count(simulation.time)
        if self.max_count is not None:
            count = min(count, self.max_count - self.inserted_count)
        if count == 0:
            self._counters["shortfall"] = 0   # nothing due, so no backlog either
            return
        existing_positions, existing_radii = self._nearby(simulation)
        walls = wall_obstacles(simulation)   # new particles keep off the walls too
        seed = int(np.random.SeedSequence([self.seed, simulation.step]).generate_state(1)[0])
        placed = count
        while placed > 0:
            try:
                positions, radii = fill_region(self.region, self.distribution, count=placed,
                                               seed=seed, existing_positions=existing_positions,
                                               existing_radii=existing_radii,
                                               max_attempts_per_particle=self.max_attempts,
                                               walls=walls)
                break
            except InsertionError as error:
                placed = error.placed_count
        # (count already holds the backlog of earlier insertions: the shortfall is set, not
        # added to)
        self._counters["shortfall"] = count - placed
        if placed < count and last:
            warnings.warn(f"feed into {self.region!r}: it ended (end_time = {self.end_time:g} s)"
                          f" at step {simulation.step} with {count - placed} of its due "
                          "particles not inserted: the region had no room for them",
                          FeedRateWarning, stacklevel=2)
        elif placed < count and not self._warned:
            self._warned = True
            warnings.warn(f"feed into {self.region!r}: at step {simulation.step} only "
                          f"{placed} of {count} due particles fit; the rest is carried "
                          "over (see Feed.shortfall)", FeedRateWarning, stacklevel=2)
        if self.max_mass is not None and placed:
            # the cap: the spheres (largest first) up to the first that would take the total
            # above max_mass; the feed ends there
            masses = self._density * 4.0 / 3.0 * math.pi * radii ** 3
            keep = int(np.searchsorted(np.cumsum(masses),
                                       self.max_mass - self.inserted_mass, side="right"))
            if keep < placed:
                self._counters["ended"] = True
                self._counters["shortfall"] = 0
                placed, positions, radii = keep, positions[:keep], radii[:keep]
        if self.max_count is not None and self.inserted_count + placed >= self.max_count:
            self._counters["ended"] = True
            self._counters["shortfall"] = 0
        if placed == 0:
            return
        simulation.add_particles(positions, radii, self.material,
                                 velocities=np.repeat(self.velocity[None, :], placed, axis=0))
        self._counters["inserted_count"] += placed
        self._counters["inserted_mass"] += float(np.sum(self._density * 4.0 / 3.0 * math.pi
                                                        * radii ** 3))
