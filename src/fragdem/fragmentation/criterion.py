"""The Bruchmueller breakage criterion (seed document), shared by both fragmentation modes.

When an impact of a contact completes (the force kernel publishes its energy E_impact once),
each particle i in it of a material that takes damage (one with breakage properties) adds the
surplus E_impact - E_0,i (if positive) to its damage energy D_i, where
E_0,i = breakage_e0_times_d / d_i. Its breakage probability is
p_i = 1 - exp(-beta_i D_i d_i). A particle breaks when p_i reaches its strength b_i, a uniform
draw in (0, 1) made when it is created; over an ensemble the broken fraction after damage D is
therefore exactly p(D).

In the mass-specific basis (Vogel and Peukert; ``breakage_energy_basis = "mass_specific"``) the
same accumulation works on the impact energy per unit mass of the particle, W_m = E_impact / m_i
[J/kg], with the threshold W_m,min,i = breakage_min_specific_energy_times_d / d_i and f_Mat
(``breakage_fmat``) for beta: D_i is then the accumulated specific surplus [J/kg] and
p_i = 1 - exp(-f_Mat d_i D_i). The kernels take one threshold x d and one rate per material and
a per-material ``mass_specific`` flag; the energy of an absolute-basis particle is multiplied by
exactly 1.0, so its results do not change.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


# Flags are scanned in blocks of this many: a block with none set (nearly all of them in a bed
# at rest) costs one OR of its bytes.
FLAG_BLOCK = 16


@njit(cache=True, inline="always", error_model="numpy")
def _surplus_of_particle(a, radii_for_size, material, e0_times_d, takes_damage, min_diameter,
                         mass_specific, masses, owned_start, partner_offsets, partner_pairs,
                         pair_completed_energy, wall_completed_energy):
    """Sum of E_impact - E_0,a over the impacts of particle a completed this step whose energy
    exceeds its threshold E_0,a = e0_times_d / d_a (seed document): owned pairs, partner pairs,
    then walls, in a fixed order. For a material of the mass-specific basis every energy is
    taken per unit mass of the particle, E_impact / m_a (Vogel and Peukert), and the threshold
    is W_m,min = e0_times_d / d_a [J/kg]."""
    increment = 0.0
    kind = material[a]
    if takes_damage[kind] and 2.0 * radii_for_size[a] >= min_diameter:
        threshold = e0_times_d[kind] / (2.0 * radii_for_size[a])
        per_unit = 1.0 / masses[a] if mass_specific[kind] else 1.0
        for k in range(owned_start[a], owned_start[a + 1]):
            energy = pair_completed_energy[k] * per_unit
            if energy > threshold:
                increment += energy - threshold
        for slot in range(partner_offsets[a], partner_offsets[a + 1]):
            energy = pair_completed_energy[partner_pairs[slot]] * per_unit
            if energy > threshold:
                increment += energy - threshold
        for w in range(wall_completed_energy.shape[1]):
            energy = wall_completed_energy[a, w] * per_unit
            if energy > threshold:
                increment += energy - threshold
    return increment


@njit(cache=True, error_model="numpy")
def damage_of_flagged_particles(flagged, radii_for_size, material, e0_times_d, takes_damage,
                                min_diameter, mass_specific, masses, owned_start,
                                partner_offsets, partner_pairs, pair_completed_energy,
                                wall_completed_energy, damage_increment):
    """Surplus energy over the threshold of every impact that completed this step, for the
    particles the force kernels flagged in ``flagged`` (``impact_completed``; every other
    particle had no impact complete, so its increment is 0 and is not written).

    ``radii_for_size``: radius whose diameter is the particle size d of the criterion;
    particles smaller than ``min_diameter`` take no damage. ``e0_times_d`` per material is
    the threshold x d of its basis; ``mass_specific`` per material selects energies per unit
    mass (``masses`` per particle).
    Writes ``damage_increment`` of the flagged particles (0 where no impact exceeded the
    threshold); returns the number of particles with a positive increment.

    Serial, one call per step: only a few dozen particles of a settled bed are flagged per
    step, a NumPy scan of the flags runs on code and data cold after the pair kernel, and a
    parallel region for a few rows costs more than the rows (docs/performance.md, "The
    fragmentation stage").
    """
    damaged = 0
    count = flagged.shape[0]
    block_end = count - count % FLAG_BLOCK
    for block_start in range(0, count, FLAG_BLOCK):
        block_stop = min(block_start + FLAG_BLOCK, count)
        if block_start < block_end:
            any_flagged = False
            for b in range(FLAG_BLOCK):   # (a fixed count: LLVM ORs the bytes at once)
                any_flagged |= flagged[block_start + b]
            if not any_flagged:
                continue
        for a in range(block_start, block_stop):
            if flagged[a]:
                increment = _surplus_of_particle(
                    a, radii_for_size, material, e0_times_d, takes_damage, min_diameter,
                    mass_specific, masses, owned_start, partner_offsets, partner_pairs,
                    pair_completed_energy, wall_completed_energy)
                damage_increment[a] = increment
                if increment > 0.0:
                    damaged += 1
    return damaged


def breakage_probability(damage, diameter, beta):
    """p = 1 - exp(-beta D d) (seed document), for numbers or arrays (element by element); in
    the mass-specific basis p = 1 - exp(-f_Mat d D_m) with f_Mat for beta and the specific
    damage D_m (Vogel and Peukert)."""
    exponent = np.multiply(np.multiply(beta, damage), diameter)
    probability = np.where(exponent < 745.0, -np.expm1(-exponent), 1.0)
    return float(probability) if probability.ndim == 0 else probability


@njit(parallel=True, cache=True, error_model="numpy")
def scale_unloading(pair_i, pair_j, pair_completed_energy, particle_scale, pair_unloading_scale,
                    wall_completed_energy, wall_unloading_scale):
    """Energy dissipation of unresolved fragmentation: for the contacts whose impact completed
    this step, the unloading force is rescaled by the product of the coefficients of the
    particles in it that fragmented or refined their PSD (``particle_scale`` = c there, else 1).
    """
    for k in prange(pair_i.shape[0]):
        if pair_completed_energy[k] > 0.0:
            pair_unloading_scale[k] = (pair_unloading_scale[k] * particle_scale[pair_i[k]]
                                       * particle_scale[pair_j[k]])
    for a in prange(wall_completed_energy.shape[0]):
        if particle_scale[a] != 1.0:
            for w in range(wall_completed_energy.shape[1]):
                if wall_completed_energy[a, w] > 0.0:
                    wall_unloading_scale[a, w] *= particle_scale[a]


@njit(parallel=True, cache=True, error_model="numpy")
def grow_fragments(rows, radii, target_radii, growth_rate, overlap_limit, owned_start,
                   partner_offsets, partner_pairs, pair_overlap, wall_overlap):
    """Move the radii of ``rows`` (every particle off its target among them) toward their
    targets by at most ``growth_rate`` of the volume per step (seed document: 3 %),
    r <- min(target, r (1+g)^(1/3)) or max(target, r (1-g)^(1/3)).
    A fragment only grows while its largest overlap is below ``overlap_limit`` x radius, so
    growing into its siblings and neighbours never stores more elastic energy than contacts at
    that overlap hold; shrinking is never held back. Returns the number still off target."""
    grow_factor = (1.0 + growth_rate) ** (1.0 / 3.0)
    shrink_factor = (1.0 - growth_rate) ** (1.0 / 3.0)
    remaining = 0
    wall_count = wall_overlap.shape[1]
    for index in prange(rows.shape[0]):
        a = rows[index]
        radius = radii[a]
        target = target_radii[a]
        if radius == target:
            continue
        if radius > target:
            radii[a] = max(target, radius * shrink_factor)
        else:
            largest = 0.0
            for k in range(owned_start[a], owned_start[a + 1]):
                largest = max(largest, pair_overlap[k])
            for slot in range(partner_offsets[a], partner_offsets[a + 1]):
                largest = max(largest, pair_overlap[partner_pairs[slot]])
            for w in range(wall_count):
                largest = max(largest, wall_overlap[a, w])
            if largest <= overlap_limit * radius:
                radii[a] = min(target, radius * grow_factor)
        if radii[a] != target:
            remaining += 1
    return remaining
