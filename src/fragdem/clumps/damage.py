"""Damage when the simulation has clumps (seed document: "Actual fragmentation is performed if
and only if the simulation exclusively contains spheres. If nonspherical particles are
present, only the damage energy per particle is tracked.").

The fragmentation stage calls :func:`track_damage` instead of its own step while clumps
exist. Every impact that completed in this step adds its surplus E_impact - E_0 over the
particle's threshold E_0 = breakage_e0_times_d / d (or the mass-specific surplus) to the
particle's damage, with the material's criterion (fragdem.fragmentation.criterion), and the
breakage probability follows, p = 1 - exp(-beta D d). A particle is a free sphere (d its
diameter) or a clump: the impacts of all its spheres count, each against the clump's
threshold (d: the diameter of the sphere of the clump's volume, m: the clump's mass), and the
clump's damage is their sum. Nothing is marked and nothing breaks; a clump's spheres carry
their clump's damage and probability (for the outputs).
"""
from __future__ import annotations

import numpy as np

from ..fragmentation.criterion import breakage_probability, damage_of_flagged_particles


def track_damage(sim, stage):
    """The damage of this step's completed impacts (see the module docstring)."""
    particles = sim.particles
    clumps = sim.clumps
    arrays = stage.material_arrays
    neighbors = sim.neighbors
    flagged = particles.impact_completed
    clump_of = particles.clump
    # the size of the criterion: a free sphere's own, a clump's equivalent sphere's
    size_radii = particles.target_radii.copy()
    inside = clump_of >= 0
    size_radii[inside] = 0.5 * clumps.size_diameters[clump_of[inside]]
    damaged = damage_of_flagged_particles(
        flagged, size_radii, particles.material, arrays["e0_times_d"], arrays["takes_damage"],
        stage.model.min_breakage_diameter, arrays["mass_specific"], particles.masses,
        neighbors.owned_start, neighbors.partner_offsets, neighbors.partner_pairs,
        sim.pair_history.completed_energy, particles.wall_completed_energy,
        particles.damage_increment)
    if not damaged:
        return
    rows = np.flatnonzero(flagged)
    rows = rows[particles.damage_increment[rows] > 0.0]
    increments = particles.damage_increment[rows]
    particles.damage_increment[rows] = 0.0
    owner = clump_of[rows]
    free = rows[owner < 0]
    if free.size:
        particles.damage[free] += increments[owner < 0]
        beta = arrays["beta"][particles.material[free]]
        particles.breakage_probability[free] = breakage_probability(
            particles.damage[free], 2.0 * particles.target_radii[free], beta)
    if np.any(owner >= 0):
        # the clumps' sums, in ascending row order (np.bincount adds in input order)
        sums = np.bincount(owner[owner >= 0], weights=increments[owner >= 0],
                           minlength=clumps.count)
        hit = np.flatnonzero(sums > 0.0)
        clumps.damage[hit] += sums[hit]
        beta = arrays["beta"][clumps.material[hit]]
        clumps.breakage_probability[hit] = breakage_probability(
            clumps.damage[hit], clumps.size_diameters[hit], beta)
        spheres = np.flatnonzero(np.isin(clump_of, hit))
        particles.damage[spheres] = clumps.damage[clump_of[spheres]]
        particles.breakage_probability[spheres] = clumps.breakage_probability[
            clump_of[spheres]]
