"""Continuous insertion during a run: a feed of spheres into a region at a mass or particle rate.

:class:`Feed` is an operation: from ``start_time`` on, every ``every`` steps, it inserts a
packet of spheres with sizes from a size distribution and an initial velocity, without
overlapping the particles already there or the walls (planes and meshes, where they are at that
time). As LIGGGHTS' ``fix insert/rate/region`` (measured with LIGGGHTS 3.8: a fix given at step
s inserts at steps s + 1, s + 1 + N, ...), the first packet comes at the start and each packet
holds what is due by the end of the interval it opens, so the mass inserted by time t follows
the rate from the start. With ``top_up_count`` instead of a rate, each packet tops the region
up to that many particles of the feed's material (centres inside), as ``fix insert/pack
insert_every N particles_in_region n``.

When the region is too full to take what is due, the shortfall is carried over to the next
insertion, ``shortfall`` says how many particles are due and not yet inserted, and a
:class:`FeedRateWarning` naming the feed and the counts reports it once; nothing is silently
dropped. The packet whose interval reaches ``end_time`` holds what is due up to ``end_time``
and is the feed's last (what still does not fit then is reported with a warning).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from . import validation
from .errors import ValidationError
from .insertion import InsertionError, Region, SizeDistribution, fill_region, \
    size_distribution_from_dict, top_up_tries, wall_obstacles
from .operation import Operation
from .parallel.feeds import count_in_region, particles_near


class FeedRateWarning(UserWarning):
    """The feed could not insert all the particles that were due."""


class PacketSchedule(Operation):
    """What the feeds (:class:`Feed`, :class:`fragdem.stream.StreamFeed`) share: their counters
    (in ``simulation.operation_state``, so checkpoints carry them: inserted_count,
    inserted_mass, shortfall, ended, next_step), their schedule (due at ``next_step`` until
    ended) and the particles a rate makes due. A subclass sets ``_counters``, ``start_time``,
    ``end_time``, ``particle_rate`` or ``mass_rate`` and ``_mean_mass``."""

    def _set_packets(self, region, *, mass_rate, particle_rate, top_up_count, velocity, every,
                     seed, start_time, end_time, max_count, max_mass, name):
        """Check and set what every region feed has: its region, the one of mass_rate,
        particle_rate and top_up_count given, velocity, every, seed, start and end time, the
        caps and the name; fresh counters."""
        if not isinstance(region, Region):
            raise ValidationError(f"feed region = {region!r} must be a BoxRegion or "
                                  "CylinderRegion")
        given = [value is not None for value in (mass_rate, particle_rate, top_up_count)]
        if sum(given) != 1:
            raise ValidationError(f"feed mass_rate = {mass_rate!r}, particle_rate = "
                                  f"{particle_rate!r}, top_up_count = {top_up_count!r}: give "
                                  "exactly one of them")
        self.region = region
        self.top_up_count = None if top_up_count is None else validation.integer_at_least(
            "feed top_up_count", top_up_count, 1)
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
        self.max_count = None if max_count is None else validation.integer_at_least(
            "feed max_count", max_count, 1)
        self.max_mass = None if max_mass is None else validation.positive("feed max_mass",
                                                                          max_mass)
        self.name = str(name)
        # shortfall: particles due and not yet inserted (the backlog of the last insertion);
        # ended: the packet that reaches end_time has been inserted; next_step: the step of
        # the next packet (None: not scheduled yet)
        self._counters = {"inserted_count": 0, "inserted_mass": 0.0, "shortfall": 0,
                          "ended": False, "next_step": None}
        self._warned = False
        self._mean_mass = None

    def _attach_counters(self, simulation):
        """The counters of a resumed run (from ``simulation.operation_state``, where
        checkpoints carry them) or these, and the first packet's step: the first at or after
        start_time (the present step when it has come)."""
        key = f"feed:{self.name}"
        if key in simulation.operation_state:      # resumed from a checkpoint
            self._counters = simulation.operation_state[key]
        else:
            simulation.operation_state[key] = self._counters
        if "next_step" not in self._counters:
            # a checkpoint of a version that inserted at the multiples of every: go on so
            self._counters["next_step"] = simulation.step + self.every - \
                simulation.step % self.every
        if self._counters["next_step"] is None:
            ahead = (self.start_time - simulation.time) / simulation.timestep
            self._counters["next_step"] = simulation.step + max(0, math.ceil(ahead - 1e-9))

    def _pooled_tries(self, count: int, in_region: int | None) -> int | None:
        """The tries a packet's ``count`` particles (spheres or clumps) share (None: count x
        max_attempts, or not pooled): topping up a region that holds ``in_region``,
        :func:`fragdem.insertion.top_up_tries` (LIGGGHTS' insert/pack). A subclass sets
        ``pooled_attempts``, ``max_attempts`` and ``top_up_count``."""
        if not self.pooled_attempts or in_region is None:
            return None
        return top_up_tries(count, self.max_attempts, in_region, self.top_up_count)

    def _report_shortfall(self, simulation, count: int, placed: int, last: bool, noun: str):
        """Set the shortfall of a packet of ``count`` due ``noun`` ("particles", "clumps") of
        which ``placed`` went in, and warn (FeedRateWarning) of what did not: at the feed's
        ``last`` packet, else once, at the first packet that fell short. (``count`` already
        holds the backlog of earlier packets: the shortfall is set, not added to.)"""
        self._counters["shortfall"] = count - placed
        if placed >= count:
            return
        what = (f"{noun} that top the region up to {self.top_up_count}"
                if self.top_up_count is not None else f"{noun} due")
        if last:
            warnings.warn(f"feed {self.name!r} into {self.region!r}: it ended (end_time = "
                          f"{self.end_time:g} s) at step {simulation.step} with {count - placed}"
                          f" of the {count} {what} not inserted: the region had no room for "
                          "them", FeedRateWarning, stacklevel=3)
        elif not self._warned:
            self._warned = True
            carried = ("the next packet tops up again" if self.top_up_count is not None
                       else f"the rest is carried over (see {type(self).__name__}.shortfall)")
            warnings.warn(f"feed {self.name!r} into {self.region!r}: at step {simulation.step} "
                          f"only {placed} of the {count} {what} fit; {carried}",
                          FeedRateWarning, stacklevel=3)

    @property
    def inserted_count(self) -> int:
        """Particles inserted so far (held ones included, as LIGGGHTS' f_ins[1])."""
        return self._counters["inserted_count"]

    @property
    def inserted_mass(self) -> float:
        """Mass inserted so far [kg] (held ones included, as LIGGGHTS' f_ins[2])."""
        return self._counters["inserted_mass"]

    @property
    def shortfall(self) -> int:
        """Particles due at the last packet that did not fit."""
        return self._counters["shortfall"]

    def due(self, simulation) -> bool:
        next_step = self._counters["next_step"]
        return (not self._counters["ended"] and next_step is not None
                and simulation.step >= next_step)

    def steps_until_due(self, simulation) -> int:
        # (the next insertion step; never once the feed ended)
        next_step = self._counters["next_step"]
        if self._counters["ended"] or next_step is None:
            return 1 << 62
        return max(1, next_step - simulation.step)

    def due_count(self, time: float) -> int:
        """Particles due by ``time`` that have not been inserted yet: rate x (time - start),
        a mass rate in particles of the distribution's mean mass."""
        elapsed = min(time, self.end_time) - self.start_time
        if elapsed <= 0.0:
            return 0
        if self.particle_rate is not None:
            return max(0, math.floor(self.particle_rate * elapsed + 1e-9) - self.inserted_count)
        due_mass = self.mass_rate * elapsed - self.inserted_mass
        return max(0, int(round(due_mass / self._mean_mass)))


class Feed(PacketSchedule):
    """Insert spheres of ``material`` into ``region`` at ``mass_rate`` [kg/s] or
    ``particle_rate`` [1/s], or up to ``top_up_count`` particles in the region at each packet,
    every ``every`` steps from ``start_time`` (the first packet at once) to ``end_time``;
    ``max_count`` / ``max_mass`` [kg] cap the total (LIGGGHTS nparticles / mass): the feed
    ends at the first sphere that would exceed them. ``pooled_attempts``: the spheres of a
    packet share its count x ``max_attempts_per_particle`` tries (LIGGGHTS' maxattempt, see
    :func:`fragdem.insertion.fill_region`); topping up, that many divided by the fraction of
    ``top_up_count`` still missing (as LIGGGHTS' insert/pack: see :func:`fragdem.insertion.top_up_tries`)."""

    def __init__(self, region: Region, distribution, material: str, *, mass_rate=None,
                 particle_rate=None, top_up_count=None, velocity=(0.0, 0.0, 0.0),
                 every: int = 100, seed: int = 0, start_time: float = 0.0,
                 end_time: float = math.inf, max_attempts_per_particle: int = 200,
                 pooled_attempts: bool = False, max_count=None, max_mass=None,
                 name: str = "feed"):
        self._set_packets(region, mass_rate=mass_rate, particle_rate=particle_rate,
                          top_up_count=top_up_count, velocity=velocity, every=every, seed=seed,
                          start_time=start_time, end_time=end_time, max_count=max_count,
                          max_mass=max_mass, name=name)
        if not isinstance(distribution, SizeDistribution):
            distribution = size_distribution_from_dict(distribution)
        self.distribution = distribution
        self.material = material
        self.pooled_attempts = bool(pooled_attempts)
        self.max_attempts = validation.integer_at_least("feed max_attempts_per_particle",
                                                        max_attempts_per_particle, 1)

    # the counters live in simulation.operation_state, so checkpoints carry them
    def attach(self, simulation):
        self._attach_counters(simulation)
        density = simulation.materials[self.material].density
        sample = self.distribution.sample(4096, np.random.default_rng([self.seed, 0]))
        # mean particle mass of the distribution (by number), to turn a mass rate into counts
        self._mean_mass = float(np.mean(density * math.pi / 6.0 * sample ** 3))
        self._density = density

    def _nearby(self, simulation):
        particles = simulation.particles
        lower, upper = self.region.bounding_box()
        if simulation._decomposition is not None:
            # several MPI ranks: those of every rank, on every rank (fragdem.parallel.feeds)
            return particles_near(simulation, lower, upper,
                                  float(self.distribution.max_diameter()), 2.0)
        reach = float(self.distribution.max_diameter()) + (
            2.0 * float(particles.radii.max()) if particles.count else 0.0)
        near = np.all((particles.positions > np.asarray(lower) - reach)
                      & (particles.positions < np.asarray(upper) + reach), axis=1)
        return particles.positions[near], particles.radii[near]

    def _count_in_region(self, simulation) -> int:
        """Particles of the feed's material whose centre is inside the region (the count
        LIGGGHTS' insert/pack tops up)."""
        particles = simulation.particles
        if simulation._decomposition is not None:
            # several MPI ranks: summed over them (fragdem.parallel.feeds)
            return count_in_region(simulation, simulation.materials.index(self.material),
                                   self.region)
        mine = particles.material == simulation.materials.index(self.material)
        if not mine.any():
            return 0
        return int(np.count_nonzero(self.region.contains(particles.positions[mine])))

    def __call__(self, simulation):
        if self._counters.get("ended", False):
            return
        timestep = simulation.timestep
        self._counters["next_step"] = simulation.step + self.every
        # (times within half a step of end_time count as reaching it: rounding of step x dt)
        if simulation.time >= self.end_time - 0.5 * timestep:
            self._counters["ended"] = True   # (LIGGGHTS' unfix at this step: no packet)
            return
        # the packet holds what is due by the end of the interval it opens
        horizon = simulation.time + self.every * timestep
        last = horizon >= self.end_time - 0.5 * timestep
        if last:
            self._counters["ended"] = True
        in_region = None
        if self.top_up_count is not None:
            in_region = self._count_in_region(simulation)
            count = max(0, self.top_up_count - in_region)
        else:
            count = self.due_count(horizon)
        if self.max_count is not None:
            count = min(count, self.max_count - self.inserted_count)
        if count == 0:
            self._counters["shortfall"] = 0   # nothing due, so no backlog either
            return
        existing_positions, existing_radii = self._nearby(simulation)
        walls = wall_obstacles(simulation)   # new particles keep off the walls too
        seed = int(np.random.SeedSequence([self.seed, simulation.step]).generate_state(1)[0])
        try:
            positions, radii = fill_region(self.region, self.distribution, count=count,
                                           seed=seed, existing_positions=existing_positions,
                                           existing_radii=existing_radii,
                                           max_attempts_per_particle=self.max_attempts,
                                           pooled_attempts=self.pooled_attempts,
                                           pooled_attempts_total=self._pooled_tries(
                                               count, in_region),
                                           walls=walls)
        except InsertionError as error:     # the spheres placed before the first that failed
            positions, radii = error.positions, error.radii
        placed = radii.shape[0]
        self._report_shortfall(simulation, count, placed, last, "particles")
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
