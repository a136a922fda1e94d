"""Unresolved fragmentation (seed document, unresolved_fragmentation on).

A particle whose breakage probability reaches its strength becomes *fragmented*: it stays one
DEM particle (same mass, same contact radius) and carries the size distribution of its fragments
in halving classes d/2, d/4, ..., d/2^K (``particles.psd``, numbers of fragments per class) and
their Sauter diameter (``particles.d_sauter``). Later impacts keep adding damage; whenever p
grows the PSD is recomputed from the new p. Since t10 = A p / 100 grows with p and the
cumulative distribution finer than any size grows with t10, the PSD only ever gets finer: a
particle can crack further but its fragments never re-join.
"""
from __future__ import annotations


from .size_distribution import halving_class_diameters, halving_class_numbers, sauter_diameter


def refine(simulation, stage, rows, newly_fragmented):
    """Set fragmented = 1 and recompute PSD and Sauter diameter of ``rows`` from their p."""
    particles = simulation.particles
    classes = stage.model.fragment_size_classes
    size_param = stage.material_arrays["size_param"]
    newly = set(int(row) for row in newly_fragmented)
    for row in rows:
        diameter = 2.0 * particles.target_radii[row]
        t10 = size_param[particles.material[row]] * particles.breakage_probability[row] / 100.0
        numbers = halving_class_numbers(diameter, t10, classes)
        particles.psd[row] = numbers
        particles.d_sauter[row] = sauter_diameter(halving_class_diameters(diameter, classes),
                                                  numbers)
        particles.fragmented[row] = 1
        if int(row) in newly:
            stage.events.append({
                "step": simulation.step, "time": simulation.time,
                "parent_id": int(particles.ids[row]), "diameter": diameter,
                "x": float(particles.positions[row, 0]), "y": float(particles.positions[row, 1]),
                "z": float(particles.positions[row, 2]),
                "p": float(particles.breakage_probability[row]),
                "damage": float(particles.damage[row]), "requested_t10": t10,
                "realised_t10": t10, "fragment_count": 0, "fragment_ids": ""})
            stage.unwritten_events += 1
