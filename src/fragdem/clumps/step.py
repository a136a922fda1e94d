"""What a :class:`fragdem.Simulation` with clumps does at each stage of a step: the insertion
of clumps (``Simulation.add_clumps``), the integration of clumps and of their spheres, the
exclusion groups of the neighbour build, the energies, and the refusal of what is not
supported with clumps yet. The Simulation calls these from small hooks; without clumps none
of it runs.
"""
from __future__ import annotations

import warnings

import numpy as np

from .. import validation
from ..errors import ValidationError
from ..integrate import final_integrate, initial_integrate
from .integrate import (displacement_since_build, final_integrate_clumps,
                        initial_integrate_clumps)
from .rotation import rotation_matrices
from .template import ClumpTemplate

#: |q| may differ from 1 by this much (rounding of a quaternion written with few digits);
#: such a quaternion is divided by its norm
QUATERNION_NORM_TOLERANCE = 1e-6


class FragmentationOffWarning(UserWarning):
    """Fragmentation is off because the simulation has non-spherical particles (clumps)."""


def add_clumps(sim, template, positions, orientations=None, material=None, velocities=None,
               angular_velocities=None) -> np.ndarray:
    """Insert clumps of ``template`` (see :meth:`fragdem.Simulation.add_clumps`); returns
    their ids."""
    if not isinstance(template, ClumpTemplate):
        raise ValidationError(f"template = {template!r} must be a fragdem.ClumpTemplate")
    if material is None:
        raise ValidationError("add_clumps needs material= (the name of a material)")
    _refuse_unsupported(sim)
    positions = _rows("positions", positions, 3, None)
    count = positions.shape[0]
    orientations = (np.tile([1.0, 0.0, 0.0, 0.0], (count, 1)) if orientations is None
                    else _rows("orientations", orientations, 4, count))
    norms = np.linalg.norm(orientations, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
    if bad.size:
        first = int(bad[0])
        raise ValidationError(
            f"orientations[{first}] = {validation.as_written(orientations[first])} has norm "
            f"{norms[first]:.9g}: must be a unit quaternion (w, x, y, z), |q| within "
            f"{QUATERNION_NORM_TOLERANCE:g} of 1")
    orientations = orientations / norms[:, None]
    velocities = np.zeros((count, 3)) if velocities is None else \
        _rows("velocities", velocities, 3, count)
    omega = np.zeros((count, 3)) if angular_velocities is None else \
        _rows("angular_velocities", angular_velocities, 3, count)
    material_index = sim.materials.index(material)
    density = sim.materials.materials[material_index].density
    mass = template.mass(density)
    inertia = template.principal_inertia(density)
    rotations = rotation_matrices(orientations)
    # pi = I R^T omega (the body frame's angular momentum)
    momenta = inertia * np.einsum("nba,nb->na", rotations, omega)
    body = template.centres
    spheres = body.shape[0]
    # the spheres: x_k = X + R b_k, v_k = V + omega x R b_k (as the kernels place them)
    levers = np.einsum("nab,kb->nka", rotations, body)
    sphere_positions = positions[:, None, :] + levers
    sphere_velocities = velocities[:, None, :] + np.cross(omega[:, None, :], levers)
    clumps = sim.clumps
    first_row = clumps.count
    first_particle = sim.particles.count
    ids = sim.add_particles(sphere_positions.reshape(-1, 3), np.tile(template.radii, count),
                            material, velocities=sphere_velocities.reshape(-1, 3),
                            angular_velocities=np.repeat(omega, spheres, axis=0))
    particles = sim.particles
    rows = slice(first_particle, particles.count)
    # the effective mass of a clump's sphere in a contact is the clump's (see arrays.py)
    particles.masses[rows] = mass
    particles.clump[rows] = np.repeat(np.arange(first_row, first_row + count, dtype=np.int32),
                                      spheres)
    if sim._running:
        # inserted during a run (a feed): the next half kick takes the loads of a body that
        # touches nothing, its weight M g (the clump sums F_1 + sum_{k>1} (F_k - m_k g) with
        # lever arms on F_k - m_k g: every F_k = m_k g gives F = M g and no torque), where a
        # sphere fed during a run starts from zero force
        particles.forces[rows] = mass * np.asarray(sim.gravity, np.float64)
        particles.torques[rows] = 0.0
    if template not in clumps.templates:
        clumps.templates.append(template)
    return clumps.append(
        clumps.templates.index(template), ids.reshape(count, spheres), body,
        material=np.full(count, material_index, np.int32), positions=positions,
        velocities=velocities, orientations=orientations, angular_velocities=omega,
        body_angular_momenta=momenta, masses=np.full(count, mass),
        inertia=np.tile(inertia, (count, 1)),
        size_diameters=np.full(count, template.equivalent_diameter))


def _refuse_unsupported(sim):
    """Clumps in a periodic domain or on several MPI ranks are not supported yet."""
    if sim.periodic.any():
        raise ValidationError(f"periodic = {sim.periodic.tolist()}: clumps in a periodic "
                              "domain are not supported yet")
    if sim.comm.Get_size() > 1:
        raise ValidationError("clumps on several MPI ranks (a domain decomposition) are not "
                              "supported yet: run a simulation with clumps on one rank")


def _take_edits(sim):
    """The clumps' arrays as edited between runs (positions, orientations, velocities,
    angular_velocities in the world frame): the orientations checked and divided by their
    norms, pi = I R^T omega, and the spheres placed (as add_clumps does: the same bits for
    arrays that were not edited)."""
    clumps = sim.clumps
    norms = np.linalg.norm(clumps.orientations, axis=1)
    bad = np.flatnonzero(~(np.abs(norms - 1.0) <= QUATERNION_NORM_TOLERANCE))
    if bad.size:
        first = int(bad[0])
        raise ValidationError(
            f"sim.clumps.orientations[{first}] = "
            f"{validation.as_written(clumps.orientations[first])} has norm {norms[first]:.9g}: "
            f"must be a unit quaternion, |q| within {QUATERNION_NORM_TOLERANCE:g} of 1")
    for name in ("positions", "velocities", "angular_velocities"):
        if not np.all(np.isfinite(getattr(clumps, name))):
            raise ValidationError(f"sim.clumps.{name} must be finite numbers")
    clumps.orientations /= norms[:, None]
    rotations = rotation_matrices(clumps.orientations)
    clumps.body_angular_momenta[:] = clumps.inertia * np.einsum(
        "nba,nb->na", rotations, clumps.angular_velocities)
    members = clumps.member_rows(sim)
    owner = np.repeat(np.arange(clumps.count), np.diff(clumps.member_start))
    levers = np.einsum("nab,nb->na", rotations[owner], clumps.member_body)
    particles = sim.particles
    particles.positions[members] = clumps.positions[owner] + levers
    particles.velocities[members] = clumps.velocities[owner] + np.cross(
        clumps.angular_velocities[owner], levers)
    particles.angular_velocities[members] = clumps.angular_velocities[owner]


def _rows(name, values, width, count):
    try:
        values = np.array(values, dtype=np.float64, ndmin=2)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} = {validation.as_written(values)} must be numbers") \
            from None
    if count is not None and values.shape == (1, width) and count != 1:
        values = np.repeat(values, count, axis=0)
    expected = f"({'n' if count is None else count}, {width})"
    if values.ndim != 2 or values.shape[1] != width or (count is not None
                                                         and values.shape[0] != count):
        raise ValidationError(f"{name} has shape {values.shape}: must be {expected}")
    if not np.all(np.isfinite(values)):
        raise ValidationError(f"{name} must be finite numbers")
    return values


def groups(sim):
    """The neighbour build's exclusion groups: each particle's clump (None without clumps)."""
    return sim.particles.clump if sim.clumps.count else None


def prepare(sim):
    """At the start of a run: clumps, and a feed of clumps, need a domain without periodic
    axes and one MPI rank; after an edit
    (``Simulation.particles_edited``, and before the first run) the clumps' spheres are
    placed from the clumps' arrays; with a fragmentation model the run says once that
    fragmentation is off."""
    clumps = sim.clumps
    if not clumps.count:
        from .tables import clumps_expected
        if clumps_expected(sim):
            # a clump feed: refused at the start of the run, not at its first packet
            _refuse_unsupported(sim)
        return
    _refuse_unsupported(sim)
    if not sim._forces_current:
        _take_edits(sim)
    if sim.contact_model.fragmentation and not clumps.fragmentation_warned:
        clumps.fragmentation_warned = True
        warnings.warn(
            f"fragmentation is off: the simulation has {clumps.count} non-spherical particles "
            "(clumps); as the model prescribes, only the impact damage and the breakage "
            "probability of each particle (per clump for a clump) are tracked, and nothing "
            "breaks", FragmentationOffWarning, stacklevel=4)


def _clump_arguments(sim, member_rows):
    clumps = sim.clumps
    particles = sim.particles
    return (clumps.count, clumps.kernel_order(sim), sim.timestep, clumps.positions,
            clumps.velocities, clumps.orientations, clumps.angular_velocities,
            clumps.body_angular_momenta, clumps.masses, clumps.inertia, clumps.forces,
            clumps.torques, clumps.member_start, member_rows, clumps.member_body,
            particles.positions, particles.velocities, particles.angular_velocities,
            particles.masses, np.asarray(sim.gravity, np.float64), particles.forces,
            particles.torques)


def quiet_step_arguments(sim):
    """The clumps' argument group of the compiled loop of quiet steps
    (:func:`fragdem.multistep.advance_quiet_steps`): the arguments of the clump kernels but
    the first of ``initial_integrate_clumps`` (the pending kick, the loop's), None without
    clumps. The member rows stay valid in the loop: it returns before a neighbour
    build, the only place where rows move."""
    if not sim.clumps.count:
        return None
    return _clump_arguments(sim, sim.clumps.member_rows(sim))


def initial_integrate_step(sim, pending: bool):
    """The first half of a step with clumps: the pending closing kick, the half kick and drift
    of every sphere (fragdem.integrate; the clumps' spheres are then placed from their
    clumps), of every clump, and the neighbour-list test. Returns what
    Simulation._finish_step takes: True / False from the test, None without a valid list."""
    particles = sim.particles
    if pending:
        # (the clumps' closing kick in initial_integrate_clumps: the same bits)
        final_integrate(particles.count, particles.velocities, particles.angular_velocities,
                        particles.forces, particles.torques, particles.masses, particles.radii,
                        sim.timestep)
    initial_integrate(particles.count, particles.positions, particles.velocities,
                      particles.angular_velocities, particles.forces, particles.torques,
                      particles.masses, particles.radii, sim.timestep)
    member_rows = sim.clumps.member_rows(sim)
    initial_integrate_clumps(pending, *_clump_arguments(sim, member_rows))
    neighbors = sim.neighbors
    if not (neighbors.valid and neighbors.reference_positions.shape[0] == particles.count):
        return None
    moved = displacement_since_build(particles.count, particles.positions,
                                     neighbors.reference_positions, particles.radii,
                                     neighbors.reference_radii, sim._moved_since_build())
    return moved > 0.5 * neighbors.skin


def final_integrate_step(sim):
    """The closing half kick of every sphere and clump (the spheres of clumps from them)."""
    particles = sim.particles
    final_integrate(particles.count, particles.velocities, particles.angular_velocities,
                    particles.forces, particles.torques, particles.masses, particles.radii,
                    sim.timestep)
    member_rows = sim.clumps.member_rows(sim)
    final_integrate_clumps(*_clump_arguments(sim, member_rows))


def kinetic_energy(sim) -> tuple[float, float]:
    """(translational, rotational) kinetic energy of the free spheres and the clumps [J]."""
    particles = sim.particles
    free = particles.clump < 0
    velocities = particles.velocities[free]
    spins = particles.angular_velocities[free]
    masses = particles.masses[free]
    translational = 0.5 * float(np.sum(masses * np.einsum("ij,ij->i", velocities, velocities)))
    inertia = 0.4 * masses * particles.radii[free] ** 2
    rotational = 0.5 * float(np.sum(inertia * np.einsum("ij,ij->i", spins, spins)))
    clump_translational, clump_rotational = sim.clumps.kinetic_energy()
    return translational + clump_translational, rotational + clump_rotational


def gravitational_energy(sim) -> float:
    """-sum m g.x over the free spheres and the clumps (their centres of mass) [J]."""
    particles = sim.particles
    free = particles.clump < 0
    gravity = np.asarray(sim.gravity, np.float64)
    clumps = sim.clumps
    # (einsum, not BLAS: see fragdem._threads)
    return -(float(np.sum(particles.masses[free]
                          * np.einsum("ij,j->i", particles.positions[free], gravity)))
             + float(np.sum(clumps.masses * np.einsum("ij,j->i", clumps.positions, gravity))))


def vtk_point_data(sim) -> dict:
    """The VTK frames' fields of the clumps, per particle: ``clump_id`` (the id of the
    sphere's clump, -1 for a free sphere) and ``orientation`` (the clump's unit quaternion
    (w, x, y, z); (1, 0, 0, 0) for a free sphere)."""
    clumps = sim.clumps
    clump_of = sim.particles.clump
    inside = clump_of >= 0
    ids = np.full(clump_of.shape[0], -1, np.int64)
    ids[inside] = clumps.ids[clump_of[inside]]
    orientation = np.tile([1.0, 0.0, 0.0, 0.0], (clump_of.shape[0], 1))
    orientation[inside] = clumps.orientations[clump_of[inside]]
    return {"clump_id": ids, "orientation": orientation}


def load_clumps(sim, state):
    """The clumps of a state dict, after the particles (their spheres must be there)."""
    from ..state_dict import StateError
    from .arrays import ClumpArrays
    clumps = ClumpArrays.from_state_dict(state)
    clump_of = sim.particles.clump
    if clumps.count and sim.periodic.any():
        raise StateError("clumps in a periodic domain are not supported yet")
    members = np.flatnonzero(clump_of >= 0)
    if (members.size != clumps.member_ids.shape[0]
            or (members.size and clump_of.max() >= clumps.count)
            or not np.array_equal(np.sort(sim.particles.ids[members]), clumps.member_ids)):
        raise StateError(f"{state.name('member_ids', 'array')} are not the ids of the particles "
                         "whose clump index is set (particles/clump)")
    sim.clumps = clumps
