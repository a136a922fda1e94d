"""A feed of rigid clumps during a run: :class:`ClumpFeed`, the clump counterpart of
:class:`fragdem.feed.Feed` (the same schedule, counters, shortfall and warnings: LIGGGHTS'
``fix insert/rate/region`` and ``fix insert/pack``), whose packets are filled with
:func:`fragdem.clumps.insertion.fill_region_with_clumps`: clumps of one template at random
orientations, none of their spheres overlapping the particles already there or the walls
where they are at that time.

A clump inserted during a run starts from the loads of a body that touches nothing, its
weight M g (fragdem.clumps.step.add_clumps); a sphere fed during a run starts from zero
force (fragdem.Simulation.add_particles).
"""
from __future__ import annotations

import math

import numpy as np

from .. import validation
from ..errors import ValidationError
from ..feed import PacketSchedule
from ..insertion import InsertionError, Region, wall_obstacles
from .insertion import bounding_radius, fill_region_with_clumps
from .template import ClumpTemplate


class ClumpFeed(PacketSchedule):
    """Insert clumps of ``template`` and ``material`` into ``region`` at ``mass_rate``
    [kg/s] or ``particle_rate`` [clumps/s], or up to ``top_up_count`` clumps of the feed's
    material in the region (centres of mass inside) at each packet, every ``every`` steps
    from ``start_time`` (the first packet at once) to ``end_time``, with ``velocity`` [m/s];
    ``max_count`` (clumps) / ``max_mass`` [kg] cap the total. Each clump has
    ``max_attempts_per_clump`` tries (:func:`fragdem.clumps.fill_region_with_clumps`), or,
    with ``pooled_attempts``, a packet's clumps share count x ``max_attempts_per_clump``
    tries; topping up, that many divided by the fraction of ``top_up_count`` still missing
    (LIGGGHTS' insert/pack, :func:`fragdem.insertion.top_up_tries`), as
    :class:`fragdem.feed.Feed` does for spheres."""

    def __init__(self, region: Region, template: ClumpTemplate, material: str, *,
                 mass_rate=None, particle_rate=None, top_up_count=None,
                 velocity=(0.0, 0.0, 0.0), every: int = 100, seed: int = 0,
                 start_time: float = 0.0, end_time: float = math.inf,
                 max_attempts_per_clump: int = 200, pooled_attempts: bool = False,
                 max_count=None, max_mass=None, name: str = "clump_feed"):
        self._set_packets(region, mass_rate=mass_rate, particle_rate=particle_rate,
                          top_up_count=top_up_count, velocity=velocity, every=every, seed=seed,
                          start_time=start_time, end_time=end_time, max_count=max_count,
                          max_mass=max_mass, name=name)
        if not isinstance(template, ClumpTemplate):
            raise ValidationError(f"feed template = {template!r} must be a "
                                  "fragdem.ClumpTemplate")
        self.template = template
        self.material = material
        self.max_attempts = validation.integer_at_least("feed max_attempts_per_clump",
                                                        max_attempts_per_clump, 1)
        self.pooled_attempts = bool(pooled_attempts)
        if bounding_radius(template) > region.max_margin():
            raise ValidationError(f"feed region {region!r} cannot hold a clump of bounding "
                                  f"radius {bounding_radius(template):.6g} m: use a larger "
                                  "region")

    def attach(self, simulation):
        self._attach_counters(simulation)
        # every clump has the template's mass (a mass rate in clumps of that mass)
        self._mean_mass = self.template.mass(simulation.materials[self.material].density)

    def _count_in_region(self, simulation) -> int:
        clumps = simulation.clumps
        mine = clumps.material == simulation.materials.index(self.material)
        if not mine.any():
            return 0
        return int(np.count_nonzero(self.region.contains(clumps.positions[mine])))

    def _nearby(self, simulation):
        particles = simulation.particles
        lower, upper = self.region.bounding_box()
        reach = 2.0 * float(self.template.radii.max()) + (
            2.0 * float(particles.radii.max()) if particles.count else 0.0)
        near = np.all((particles.positions > np.asarray(lower) - reach)
                      & (particles.positions < np.asarray(upper) + reach), axis=1)
        return particles.positions[near], particles.radii[near]

    def __call__(self, simulation):
        if self._counters.get("ended", False):
            return
        timestep = simulation.timestep
        self._counters["next_step"] = simulation.step + self.every
        if simulation.time >= self.end_time - 0.5 * timestep:
            self._counters["ended"] = True
            return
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
        if self.max_mass is not None:
            # the cap: the clumps up to the first that would take the total above max_mass
            room = math.floor((self.max_mass - self.inserted_mass) / self._mean_mass + 1e-9)
            if room < count:
                count = max(0, room)
                self._counters["ended"] = True
        if count == 0:
            self._counters["shortfall"] = 0
            return
        existing_positions, existing_radii = self._nearby(simulation)
        seed = int(np.random.SeedSequence([self.seed, simulation.step]).generate_state(1)[0])
        try:
            positions, orientations = fill_region_with_clumps(
                self.region, self.template, count=count, seed=seed,
                existing_positions=existing_positions, existing_radii=existing_radii,
                max_attempts_per_clump=self.max_attempts, pooled_attempts=self.pooled_attempts,
                pooled_attempts_total=self._pooled_tries(count, in_region),
                walls=wall_obstacles(simulation))
        except InsertionError as error:     # the clumps placed before the first that failed
            positions, orientations = error.positions, error.orientations
        placed = positions.shape[0]
        self._report_shortfall(simulation, count, placed, last, "clumps")
        if self.max_count is not None and self.inserted_count + placed >= self.max_count:
            self._counters["ended"] = True
            self._counters["shortfall"] = 0
        if placed == 0:
            return
        simulation.add_clumps(template=self.template, positions=positions,
                              orientations=orientations, material=self.material,
                              velocities=self.velocity)
        self._counters["inserted_count"] += placed
        self._counters["inserted_mass"] += placed * self._mean_mass
