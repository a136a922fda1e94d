"""The shape of a rigid clump: sphere centres and radii in the body frame, and the mass
properties of their union.

A template is moved to its centre of mass and principal axes when it is made: ``centres``
are then relative to the centre of mass, in the frame where the inertia tensor is diagonal
(``principal_inertia_per_density``, ascending). An orientation of a clump rotates this frame
into the world frame.

Mass properties of the union of the spheres (overlaps counted once), per unit density:

* no two spheres overlap: exact, the sums of the spheres' volumes 4/3 pi r^3 and inertias
  (2/5 m r^2 about the own centre, plus m (|d|^2 1 - d d^T) for the offset d: the parallel-axis
  theorem); ``volume_error`` and ``inertia_error`` are 0;
* spheres overlap: the union's chords along x are exact (the merged intervals of the spheres
  on each line, with their moments of order 0, 1, 2 in closed form), and the lines are
  sampled over the (y, z) bounding rectangle by a randomised quasi-Monte Carlo rule
  (scrambled Sobol points, ``replicates`` independent scramblings; Owen, "Randomly permuted
  (t,m,s)-nets and (t,s)-sequences", 1995). The estimate is the mean over the replicates, and
  ``volume_error`` / ``inertia_error`` are 3 standard errors of that mean (relative to the
  volume and to the largest principal moment).
"""
from __future__ import annotations

import math

import numpy as np

from .. import validation
from ..errors import ValidationError

#: 2/5: the moment of inertia of a solid sphere is 2/5 m r^2 (as fragdem.integrate)
SPHERE_INERTIA_FACTOR = 0.4


def sphere_mass(density, radius):
    """m = rho 4/3 pi r^3, written as Simulation.add_particles writes it (the same operations
    in the same order: a clump of one sphere has the mass of that sphere, bit for bit)."""
    return density * 4.0 / 3.0 * math.pi * radius ** 3


class ClumpTemplate:
    """A rigid clump of spheres: ``centres`` (n, 3) [m] and ``radii`` (n,) [m] in any frame;
    stored relative to the centre of mass of their union, in its principal axes.

    ``samples`` (lines per replicate, a power of 2) and ``replicates`` set the accuracy of the
    quadrature used when spheres overlap (see the module docstring); ``seed`` makes it
    reproducible.

    >>> shape = ClumpTemplate(centres=[[-5e-4, 0, 0], [5e-4, 0, 0]], radii=[1e-3, 1e-3])
    """

    def __init__(self, centres, radii, *, samples: int = 2 ** 14, replicates: int = 8,
                 seed: int = 20020415):
        centres, radii = _checked_spheres(centres, radii)
        samples = validation.integer_at_least("samples", samples, 16)
        if samples & (samples - 1):
            raise ValidationError(f"samples = {samples} is out of range: must be a power of 2 "
                                  "(Sobol points)")
        replicates = validation.integer_at_least("replicates", replicates, 2)
        self.sphere_count = radii.shape[0]
        with np.errstate(over="ignore", invalid="ignore"):   # (overflow is refused below)
            self.overlapping = _any_overlap(centres, radii)
            if self.overlapping:
                volume, first, second, volume_error, moment_errors = _union_moments(
                    centres, radii, samples, replicates, seed)
            else:
                volume, first, second = _exact_moments(centres, radii)
                volume_error, moment_errors = 0.0, None
        # centre of mass (weights v_k / V: exactly the centre for one sphere) and the inertia
        # tensor about it, per unit density: J = tr(S) 1 - S for the second moments S about
        # the centre of mass
        centre_of_mass = first
        with np.errstate(over="ignore", invalid="ignore"):
            tensor = np.trace(second) * np.eye(3) - second
        if not (np.isfinite(volume) and volume > 0.0 and np.all(np.isfinite(tensor))
                and np.all(np.isfinite(centre_of_mass))):
            raise ValidationError(f"ClumpTemplate: centres and radii of magnitude up to "
                                  f"{max(np.abs(centres).max(), radii.max()):.3g} m are out of "
                                  "range: the volume or the inertia of the union overflows")
        rotation, moments = _principal_axes(tensor)
        self.input_centre_of_mass = centre_of_mass
        # columns: the principal axes in the frame the centres were given in
        self.input_rotation = rotation
        self.centres = (centres - centre_of_mass) @ rotation
        self.radii = radii
        self.volume = float(volume)
        self.principal_inertia_per_density = moments
        self.volume_error = float(volume_error)
        self.inertia_error = 0.0 if moment_errors is None else float(moment_errors)
        # the size of the clump in the breakage criterion: the diameter of the sphere of the
        # same volume
        self.equivalent_diameter = float((6.0 * self.volume / math.pi) ** (1.0 / 3.0))
        # how the spheres fit a mesh (fragdem.clumps.from_mesh.MeshFit), for a template made
        # from one; not in the state (a loaded template has None)
        self.mesh_fit = None

    # -- state (checkpoints): the computed properties as they are, so that a loaded template
    # is the same to the bit (nothing is integrated again)
    STATE_ARRAYS = ("centres", "radii", "principal_inertia_per_density",
                    "input_centre_of_mass", "input_rotation")
    STATE_VALUES = (("sphere_count", "int"), ("overlapping", "bool"), ("volume", "float"),
                    ("volume_error", "float"), ("inertia_error", "float"),
                    ("equivalent_diameter", "float"))
    # the report of a fill of a mesh (fragdem.clumps.from_mesh): what the template was made
    # from, not what it is; a loaded template has None
    NOT_IN_STATE = frozenset({"mesh_fit"})

    def state_dict(self) -> dict:
        """The body-frame spheres and every computed property."""
        state = {name: getattr(self, name) for name in self.STATE_ARRAYS}
        state.update((name, getattr(self, name)) for name, _ in self.STATE_VALUES)
        return state

    @classmethod
    def from_state_dict(cls, state) -> "ClumpTemplate":
        """The template of a :meth:`state_dict` (checked: shapes, positive radii)."""
        from ..state_dict import StateError, StateReader
        state = StateReader.of(state)
        template = cls.__new__(cls)
        for name, kind in cls.STATE_VALUES:
            setattr(template, name, state.value(name, kind))
        spheres = template.sphere_count
        shapes = {"centres": (spheres, 3), "radii": (spheres,),
                  "principal_inertia_per_density": (3,), "input_centre_of_mass": (3,),
                  "input_rotation": (3, 3)}
        for name in cls.STATE_ARRAYS:
            setattr(template, name, state.array(name, np.float64, shapes[name]))
        template.mesh_fit = None
        if spheres < 1 or not np.all(template.radii > 0.0):
            raise StateError(f"{state.name('radii', 'array')}: a clump template needs one "
                             "sphere or more, of radii > 0")
        return template

    def __repr__(self):
        return (f"ClumpTemplate({self.sphere_count} spheres, volume {self.volume:.6g} m^3"
                f"{', overlapping' if self.overlapping else ''})")

    def mass(self, density: float) -> float:
        """Mass [kg] of the clump at ``density``: the sum of the spheres' masses when none
        overlap (as fragdem computes a sphere's), else density x volume of the union."""
        if not self.overlapping:
            return float(sum(sphere_mass(density, radius) for radius in self.radii))
        return float(density * self.volume)

    def principal_inertia(self, density: float) -> np.ndarray:
        """Principal moments of inertia [kg m^2] at ``density``. Without overlaps, the sum over
        the spheres of 2/5 m r^2 + m (|b|^2 - b_a^2) for the centre b in the principal frame
        (parallel-axis theorem), so a clump of one sphere at its centre has 2/5 m r^2 as
        fragdem.integrate computes it; with overlaps, density x the union's moments."""
        if self.overlapping:
            return density * self.principal_inertia_per_density
        moments = np.zeros(3)
        for centre, radius in zip(self.centres, self.radii):
            mass = sphere_mass(density, float(radius))
            squared = float(centre @ centre)
            for axis in range(3):
                moments[axis] += (SPHERE_INERTIA_FACTOR * mass * radius * radius
                                  + mass * (squared - centre[axis] * centre[axis]))
        return moments


def _checked_spheres(centres, radii):
    try:
        centres = np.array(centres, dtype=np.float64, ndmin=2)
        radii = np.array(radii, dtype=np.float64, ndmin=1)
    except (TypeError, ValueError):
        raise ValidationError(f"ClumpTemplate: centres = {validation.as_written(centres)} and "
                              f"radii = {validation.as_written(radii)} must be numbers") from None
    if centres.ndim != 2 or centres.shape[1] != 3 or centres.shape[0] < 1:
        raise ValidationError(f"ClumpTemplate: centres has shape {centres.shape}: must be (n, 3)"
                              " with n >= 1")
    if radii.shape != (centres.shape[0],):
        raise ValidationError(f"ClumpTemplate: radii has shape {radii.shape}: must be "
                              f"({centres.shape[0]},), one per centre")
    if not np.all(np.isfinite(centres)):
        raise ValidationError("ClumpTemplate: centres must be finite numbers [m]")
    bad = ~(np.isfinite(radii) & (radii > 0.0))
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise ValidationError(f"ClumpTemplate: radius = {validation.as_written(radii[first])} "
                              f"(sphere {first}) is out of range: must be > 0 [m]")
    return centres, radii


def _any_overlap(centres, radii) -> bool:
    """Whether two spheres overlap (share volume; spheres that only touch do not)."""
    gap = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2)
    reach = radii[:, None] + radii[None, :]
    upper = np.triu_indices(radii.shape[0], 1)
    return bool(np.any(gap[upper] < reach[upper]))


def _exact_moments(centres, radii):
    """Volume, centre of mass and second moments S = int (x - c)(x - c)^T dV about it of
    spheres that do not overlap (S of a sphere about its centre: 1/5 r^2 v 1)."""
    volumes = 4.0 / 3.0 * math.pi * radii ** 3
    volume = float(volumes.sum())
    weights = volumes / volume
    centre = weights @ centres
    offsets = centres - centre
    second = np.einsum("k,ka,kb->ab", volumes, offsets, offsets)
    second += np.eye(3) * float(np.sum(volumes * radii ** 2)) / 5.0
    return volume, centre, second


def _union_moments(centres, radii, samples, replicates, seed):
    """Volume, centre of mass and second moments about it of the union of overlapping spheres,
    and 3 standard errors of the volume (relative) and of the principal moments (relative to
    the largest): exact chords along x over randomised Sobol lines in (y, z)."""
    from scipy.stats import qmc

    origin = centres.mean(axis=0)   # moments about a point inside: less cancellation
    local = centres - origin
    low = (local[:, 1:] - radii[:, None]).min(axis=0)
    high = (local[:, 1:] + radii[:, None]).max(axis=0)
    area = float(np.prod(high - low))
    estimates = []
    for replicate in range(replicates):
        points = qmc.Sobol(d=2, scramble=True, seed=seed + replicate).random(samples)
        y = low[0] + points[:, 0] * (high[0] - low[0])
        z = low[1] + points[:, 1] * (high[1] - low[1])
        zeroth, first, second = _chord_moments(local, radii, y, z)
        weight = area / samples
        estimates.append(weight * np.array([
            zeroth.sum(), first.sum(), (y * zeroth).sum(), (z * zeroth).sum(),
            second.sum(), (y * y * zeroth).sum(), (z * z * zeroth).sum(),
            (y * first).sum(), (z * first).sum(), (y * z * zeroth).sum()]))
    estimates = np.array(estimates)

    def properties(row):
        volume = row[0]
        centre = row[1:4] / volume
        raw = np.array([[row[4], row[7], row[8]], [row[7], row[5], row[9]],
                        [row[8], row[9], row[6]]])
        second = raw - volume * np.outer(centre, centre)
        tensor = np.trace(second) * np.eye(3) - second
        return volume, centre, second, np.linalg.eigvalsh(tensor)

    volume, centre, second, moments = properties(estimates.mean(axis=0))
    per_replicate = [properties(row) for row in estimates]
    volumes = np.array([entry[0] for entry in per_replicate])
    principal = np.array([entry[3] for entry in per_replicate])
    scale = math.sqrt(replicates)
    volume_error = 3.0 * volumes.std(ddof=1) / scale / volume
    moment_error = 3.0 * float(principal.std(axis=0, ddof=1).max()) / scale / moments.max()
    return volume, centre + origin, second, volume_error, moment_error


def _chord_moments(centres, radii, y, z):
    """For each line (y, z) along x: int 1, int x, int x^2 dx over the union of the spheres'
    chords (intervals merged, each point counted once)."""
    lines = y.shape[0]
    squared = (radii[None, :] ** 2 - (y[:, None] - centres[None, :, 1]) ** 2
               - (z[:, None] - centres[None, :, 2]) ** 2)
    inside = squared > 0.0
    half = np.sqrt(np.where(inside, squared, 0.0))
    low = np.where(inside, centres[None, :, 0] - half, np.inf)
    high = np.where(inside, centres[None, :, 0] + half, -np.inf)
    order = np.argsort(low, axis=1)
    low = np.take_along_axis(low, order, axis=1)
    high = np.take_along_axis(high, order, axis=1)
    zeroth = np.zeros(lines)
    first = np.zeros(lines)
    second = np.zeros(lines)

    def flush(mask, a, b):
        mask = mask & (b > a)
        a, b = a[mask], b[mask]
        zeroth[mask] += b - a
        first[mask] += 0.5 * (b * b - a * a)
        second[mask] += (b ** 3 - a ** 3) / 3.0

    current_low, current_high = low[:, 0].copy(), high[:, 0].copy()
    for k in range(1, radii.shape[0]):
        a, b = low[:, k], high[:, k]
        separate = a > current_high
        flush(separate, current_low, current_high)
        current_low = np.where(separate, a, current_low)
        current_high = np.where(separate, b, np.maximum(current_high, b))
    flush(np.ones(lines, np.bool_), current_low, current_high)
    return zeroth, first, second


def _principal_axes(tensor):
    """(rotation whose columns are the principal axes, right-handed; principal moments
    ascending). A tensor that is diagonal already keeps its axes (permuted), so its moments
    are its diagonal exactly."""
    off_diagonal = tensor - np.diag(np.diag(tensor))
    if not np.any(off_diagonal):
        moments = np.diag(tensor).copy()
        order = np.argsort(moments, kind="stable")
        rotation = np.eye(3)[:, order]
        moments = moments[order]
    else:
        moments, rotation = np.linalg.eigh(0.5 * (tensor + tensor.T))
    if np.linalg.det(rotation) < 0.0:
        rotation[:, 2] = -rotation[:, 2]
    return rotation, moments
