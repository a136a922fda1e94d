"""Size distributions, insertion regions, and filling a region with non-overlapping spheres.

Size distributions
    :class:`Monodisperse`, :class:`Uniform`, :class:`Normal`, :class:`LogNormal` and
    :class:`DiscreteTable` all draw sphere *diameters* [m] with ``sample(count, rng)``.
    ``basis="number"`` means the stated distribution is the distribution of particle counts;
    ``basis="mass"`` means it is the distribution of mass (volume) fraction.  Particles are
    always drawn one by one, so a mass-basis distribution is converted to a number density
    first: number density ∝ mass density / d³ (the q3 → q0 conversion of ISO 9276-1, for
    spheres of one material density).

Regions
    :class:`BoxRegion` and :class:`CylinderRegion`, each with ``volume()``,
    ``contains(points, margin)`` and ``sample_points(count, rng, margin)``.

Filling
    :func:`fill_region` places spheres by random sequential addition (RSA): target diameters are
    drawn first, sorted largest first, and each sphere is tried at uniformly random positions
    until it overlaps neither an already placed sphere nor a pre-existing particle.  A uniform
    grid (cell size at least the largest new diameter; pre-existing particles are listed in
    every cell their bounding box touches, so large ones cost no extra) keeps each overlap test
    O(1), so a fill is O(n).  RSA of equal spheres jams at a solid fraction of about 0.38
    (Talbot et al., "From car parking to protein adsorption", Colloids Surf. A 165 (2000)), and
    the free volume shrinks fast on the way there: with the default 200 attempts per sphere,
    equal spheres reach a solid fraction of only about 0.23 (about 0.26 with 1000 attempts, 0.3
    with 10 000); polydisperse fills placed largest first get further.  Beyond that
    :func:`fill_region` raises :class:`InsertionError`; denser packings need a compaction run
    afterwards.
"""
from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping

import numpy as np
from numba import njit

from . import validation
from .contact.mesh_kernels import distance_squared_to_triangle
from .contact.primitives import SHAPE_RADIUS, SHAPE_SIDE, cylinder_contact
from .errors import ValidationError
from .walls import wall_label

__all__ = [
    "WallObstacles",
    "wall_obstacles",
    "SizeDistribution",
    "Monodisperse",
    "Uniform",
    "Normal",
    "LogNormal",
    "DiscreteTable",
    "size_distribution_from_dict",
    "Region",
    "BoxRegion",
    "CylinderRegion",
    "InsertionError",
    "fill_region",
]

_BASES = ("number", "mass")

# Default lower truncation of a Normal distribution is mean - 3 std, but never below this fraction
# of the mean: diameters must stay positive, and in mass basis the number density ~ 1/d^3 would
# otherwise be dominated by vanishingly small particles.
_NORMAL_FLOOR_FRACTION_OF_MEAN = 0.01

# Default truncation of Normal and LogNormal distributions, in standard deviations.
_DEFAULT_TRUNCATION_SIGMAS = 3.0

# Points of the table used to invert the cumulative distribution of continuous distributions.
_INVERSE_TABLE_POINTS = 4097

# fill_region refuses volume fractions at or above this value (far beyond the RSA jamming limit).
_MAX_VOLUME_FRACTION = 0.6

# A volume-fraction fill that needs more spheres than this is refused (memory guard).
_MAX_PARTICLES = 20_000_000

# Upper bound on the number of cells of the spatial hash grid (8 bytes each).
_MAX_GRID_CELLS = 1 << 23

# Upper bound on (pre-existing particle, grid cell) entries of the spatial hash (8 bytes each).
_MAX_EXISTING_CELL_ENTRIES = 1 << 26


def _sphere_volume(diameters):
    """Volume of spheres of the given diameters (V = pi d^3 / 6)."""
    return (math.pi / 6.0) * np.asarray(diameters, dtype=np.float64) ** 3


def _check_generator(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ValidationError(f"rng = {rng!r} must be a numpy.random.Generator "
                              "(for example numpy.random.default_rng(seed))")
    return rng


# ---------------------------------------------------------------------------------------------
# Size distributions
# ---------------------------------------------------------------------------------------------


class SizeDistribution:
    """Base class: a distribution of sphere diameters [m]."""

    basis: str = "number"

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``count`` diameters [m] (independent particles, so by number)."""
        count = validation.integer_at_least("count", count, 0)
        rng = _check_generator(rng)
        if count == 0:
            return np.empty(0, dtype=np.float64)
        return self._sample(count, rng)

    def _sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def min_diameter(self) -> float:
        """Smallest diameter that can be drawn [m]."""
        raise NotImplementedError

    def max_diameter(self) -> float:
        """Largest diameter that can be drawn [m] (an upper bound used for spacing)."""
        raise NotImplementedError


class _TabulatedInverse:
    """Inverse-CDF sampler for a number density given on [lower, upper].

    The density is tabulated on a geometric grid, integrated with the trapezoidal rule to a
    cumulative distribution, and a uniform variate is mapped back by linear interpolation
    (inverse transform sampling; Devroye, "Non-Uniform Random Variate Generation", 1986, II.2).
    """

    def __init__(self, lower: float, upper: float,
                 log_number_density: Callable[[np.ndarray], np.ndarray], what: str):
        grid = np.geomspace(lower, upper, _INVERSE_TABLE_POINTS)
        log_density = log_number_density(grid)
        # Subtract the maximum before exponentiating so far-tail windows do not underflow.
        density = np.exp(log_density - np.max(log_density))
        # Trapezoidal rule per grid interval.
        interval_mass = 0.5 * (density[1:] + density[:-1]) * np.diff(grid)
        cumulative = np.concatenate(([0.0], np.cumsum(interval_mass)))
        total = cumulative[-1]
        if not (np.isfinite(total) and total > 0.0):
            raise ValidationError(f"{what}: the truncation window [{lower:g}, {upper:g}] m "
                                  "holds no probability; widen min_diameter/max_diameter")
        self.grid = grid
        self.cumulative = cumulative / total

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        return np.interp(rng.random(count), self.cumulative, self.grid)


class Monodisperse(SizeDistribution):
    """All spheres have the same ``diameter`` [m]."""

    def __init__(self, diameter: float):
        self.diameter = validation.positive("diameter", diameter)

    def _sample(self, count, rng):
        return np.full(count, self.diameter)

    def min_diameter(self) -> float:
        return self.diameter

    def max_diameter(self) -> float:
        return self.diameter

    def __repr__(self) -> str:
        return f"Monodisperse(diameter={self.diameter!r})"


class Uniform(SizeDistribution):
    """Diameters [m] uniformly distributed between min_diameter and max_diameter, by number or
    mass."""

    def __init__(self, min_diameter: float, max_diameter: float, basis: str = "number"):
        self.lower = validation.positive("min_diameter", min_diameter)
        self.upper = validation.positive("max_diameter", max_diameter)
        if not self.upper > self.lower:
            raise ValidationError(f"max_diameter = {max_diameter!r} is out of range: must be > "
                                  f"min_diameter = {min_diameter!r} (use Monodisperse for a "
                                  "single size)")
        self.basis = validation.choice("basis", basis, _BASES)

    def _sample(self, count, rng):
        uniform_variates = rng.random(count)
        if self.basis == "number":
            return self.lower + uniform_variates * (self.upper - self.lower)
        # Mass basis: number density ∝ 1/d^3 on [a, b], so F(d) = (a^-2 - d^-2) / (a^-2 - b^-2);
        # inverted analytically: d = (a^-2 - u (a^-2 - b^-2))^(-1/2).
        inverse_square_lower = self.lower ** -2
        inverse_square_upper = self.upper ** -2
        diameters = (inverse_square_lower
                     - uniform_variates * (inverse_square_lower - inverse_square_upper)) ** -0.5
        return np.clip(diameters, self.lower, self.upper)

    def min_diameter(self) -> float:
        return self.lower

    def max_diameter(self) -> float:
        return self.upper

    def __repr__(self) -> str:
        return (f"Uniform(min_diameter={self.lower!r}, max_diameter={self.upper!r}, "
                f"basis={self.basis!r})")


def _truncation_bounds(min_diameter, max_diameter, default_lower, default_upper, what):
    lower = (default_lower if min_diameter is None
             else validation.positive("min_diameter", min_diameter))
    upper = (default_upper if max_diameter is None
             else validation.positive("max_diameter", max_diameter))
    if not upper > lower:
        raise ValidationError(f"{what}: max_diameter = {upper!r} is out of range: must be > "
                              f"min_diameter = {lower!r} (defaults: min {default_lower:g} m, "
                              f"max {default_upper:g} m)")
    return lower, upper


class Normal(SizeDistribution):
    """Normal (Gaussian) distribution of diameter, truncated.

    ``mean`` and ``std`` [m] describe the untruncated distribution (by number or by mass, see
    ``basis``).  It is truncated to [min_diameter, max_diameter]; by default to
    mean ± 3 std, with the lower end raised to at least 1 % of the mean so diameters stay
    positive (in mass basis the number density grows like 1/d^3, so a lower end near zero would
    produce huge numbers of tiny particles: give ``min_diameter`` explicitly if you need one).
    """

    def __init__(self, mean: float, std: float, basis: str = "number",
                 min_diameter: float | None = None, max_diameter: float | None = None):
        self.mean = validation.positive("mean", mean)
        self.std = validation.positive("std", std)
        self.basis = validation.choice("basis", basis, _BASES)
        default_lower = max(self.mean - _DEFAULT_TRUNCATION_SIGMAS * self.std,
                            _NORMAL_FLOOR_FRACTION_OF_MEAN * self.mean)
        default_upper = self.mean + _DEFAULT_TRUNCATION_SIGMAS * self.std
        self.lower, self.upper = _truncation_bounds(min_diameter, max_diameter, default_lower,
                                                    default_upper, "Normal")
        mass_basis = self.basis == "mass"

        def log_number_density(diameters):
            # Gaussian density exp(-(d - mean)^2 / (2 std^2)); mass basis divides by d^3.
            log_density = -0.5 * ((diameters - self.mean) / self.std) ** 2
            return log_density - 3.0 * np.log(diameters) if mass_basis else log_density

        self._inverse = _TabulatedInverse(self.lower, self.upper, log_number_density, "Normal")

    def _sample(self, count, rng):
        return self._inverse.sample(count, rng)

    def min_diameter(self) -> float:
        return self.lower

    def max_diameter(self) -> float:
        return self.upper

    def __repr__(self) -> str:
        return (f"Normal(mean={self.mean!r}, std={self.std!r}, basis={self.basis!r}, "
                f"min_diameter={self.lower!r}, max_diameter={self.upper!r})")


class LogNormal(SizeDistribution):
    """Log-normal distribution of diameter, truncated.

    ``median`` [m] is the median diameter and ``sigma`` the standard deviation of ln(d) of the
    stated (number or mass) distribution.  Truncated to [min_diameter, max_diameter]; by default
    to exp(ln median ± 3 sigma).
    """

    def __init__(self, median: float, sigma: float, basis: str = "number",
                 min_diameter: float | None = None, max_diameter: float | None = None):
        self.median = validation.positive("median", median)
        self.sigma = validation.positive("sigma", sigma)
        self.basis = validation.choice("basis", basis, _BASES)
        spread = math.exp(_DEFAULT_TRUNCATION_SIGMAS * self.sigma)
        self.lower, self.upper = _truncation_bounds(min_diameter, max_diameter,
                                                    self.median / spread, self.median * spread,
                                                    "LogNormal")
        log_median = math.log(self.median)
        mass_basis = self.basis == "mass"

        def log_number_density(diameters):
            # Log-normal density (1/d) exp(-(ln d - ln median)^2 / (2 sigma^2)); mass basis
            # divides by d^3.
            log_d = np.log(diameters)
            log_density = -0.5 * ((log_d - log_median) / self.sigma) ** 2 - log_d
            return log_density - 3.0 * log_d if mass_basis else log_density

        self._inverse = _TabulatedInverse(self.lower, self.upper, log_number_density, "LogNormal")

    def _sample(self, count, rng):
        return self._inverse.sample(count, rng)

    def min_diameter(self) -> float:
        return self.lower

    def max_diameter(self) -> float:
        return self.upper

    def __repr__(self) -> str:
        return (f"LogNormal(median={self.median!r}, sigma={self.sigma!r}, basis={self.basis!r}, "
                f"min_diameter={self.lower!r}, max_diameter={self.upper!r})")


class DiscreteTable(SizeDistribution):
    """A table of diameters [m] with their fractions (by number or by mass; normalised here)."""

    def __init__(self, diameters, fractions, basis: str = "number"):
        diameter_list = _number_list("diameters", diameters)
        fraction_list = _number_list("fractions", fractions)
        if len(diameter_list) != len(fraction_list):
            raise ValidationError(f"fractions has {len(fraction_list)} entries but diameters has "
                                  f"{len(diameter_list)}: they must have the same length")
        self.diameters = np.array([validation.positive(f"diameters[{index}]", value)
                                   for index, value in enumerate(diameter_list)])
        raw_fractions = np.array([validation.non_negative(f"fractions[{index}]", value)
                                  for index, value in enumerate(fraction_list)])
        total = raw_fractions.sum()
        if not total > 0.0:
            raise ValidationError(f"fractions = {fraction_list!r} is out of range: the sum "
                                  "must be > 0")
        self.fractions = raw_fractions / total
        self.basis = validation.choice("basis", basis, _BASES)
        # Mass basis: number weight of a class = mass fraction / d^3 (ISO 9276-1 q3 -> q0).
        weights = self.fractions / self.diameters ** 3 if self.basis == "mass" else self.fractions
        self.number_fractions = weights / weights.sum()
        self._cumulative = np.cumsum(self.number_fractions)
        self._cumulative[-1] = 1.0

    def _sample(self, count, rng):
        classes = np.searchsorted(self._cumulative, rng.random(count), side="right")
        classes = np.minimum(classes, len(self.diameters) - 1)
        return self.diameters[classes]

    def min_diameter(self) -> float:
        return float(self.diameters[self.fractions > 0.0].min())

    def max_diameter(self) -> float:
        return float(self.diameters[self.fractions > 0.0].max())

    def __repr__(self) -> str:
        return (f"DiscreteTable(diameters={self.diameters.tolist()!r}, "
                f"fractions={self.fractions.tolist()!r}, basis={self.basis!r})")


def _number_list(name: str, values) -> list:
    if isinstance(values, (str, bytes)) or np.ndim(values) != 1:
        raise ValidationError(f"{name} = {values!r} must be a one-dimensional list of numbers")
    values = list(values)
    if not values:
        raise ValidationError(f"{name} = [] must hold at least one number")
    return values


_DISTRIBUTION_KINDS: dict[str, type[SizeDistribution]] = {
    "monodisperse": Monodisperse,
    "uniform": Uniform,
    "normal": Normal,
    "lognormal": LogNormal,
    "discrete": DiscreteTable,
}


def size_distribution_from_dict(description: Mapping) -> SizeDistribution:
    """Build a size distribution from a mapping such as
    ``{"kind": "lognormal", "median": 2e-3, "sigma": 0.2, "basis": "mass"}``.

    ``kind`` is one of ``monodisperse``, ``uniform``, ``normal``, ``lognormal``, ``discrete``;
    the other keys are the keyword arguments of the matching class.
    """
    if not isinstance(description, Mapping):
        raise ValidationError(f"size distribution = {description!r} must be a mapping with a "
                              f"'kind' key, one of {list(_DISTRIBUTION_KINDS)}")
    if "kind" not in description:
        for key in description:
            hint = validation.suggestion(str(key), ["kind"])
            if hint:
                raise ValidationError(f"size distribution key {key!r} is not known{hint}")
        raise ValidationError(f"size distribution = {dict(description)!r} has no 'kind' key: "
                              f"give one of {list(_DISTRIBUTION_KINDS)}")
    kind = validation.choice("kind", description["kind"], _DISTRIBUTION_KINDS)
    cls = _DISTRIBUTION_KINDS[kind]
    parameters = list(inspect.signature(cls.__init__).parameters.values())[1:]
    allowed = [parameter.name for parameter in parameters]
    arguments = {}
    for key, value in description.items():
        if key == "kind":
            continue
        if key not in allowed:
            raise ValidationError(f"size distribution key {key!r} is not known for kind {kind!r}: "
                                  f"allowed keys are {['kind'] + allowed}"
                                  + validation.suggestion(str(key), allowed))
        arguments[key] = value
    for parameter in parameters:
        if parameter.default is inspect.Parameter.empty and parameter.name not in arguments:
            raise ValidationError(f"size distribution of kind {kind!r} needs the key "
                                  f"{parameter.name!r} (keys: {allowed})")
    return cls(**arguments)


# ---------------------------------------------------------------------------------------------
# Regions
# ---------------------------------------------------------------------------------------------

_BOX_KIND = 0
_CYLINDER_KIND = 1
_AXES = ("x", "y", "z")


@njit(cache=True, error_model="numpy")
def _sample_point(kind, parameters, margin, rng, out):
    """One point uniformly inside the region shrunk by ``margin`` (written to ``out``)."""
    if kind == _BOX_KIND:
        for axis in range(3):
            low = parameters[axis] + margin
            high = parameters[3 + axis] - margin
            out[axis] = low + rng.random() * (high - low)
    else:
        axis = int(parameters[3])
        radius = parameters[4]
        height = parameters[5]
        first = (axis + 1) % 3
        second = (axis + 2) % 3
        # Uniform in a disc: r = R sqrt(u) because the area element is r dr dtheta
        # (inverse transform sampling).
        radial = math.sqrt(rng.random()) * (radius - margin)
        angle = 2.0 * math.pi * rng.random()
        out[first] = parameters[first] + radial * math.cos(angle)
        out[second] = parameters[second] + radial * math.sin(angle)
        out[axis] = parameters[axis] + margin + rng.random() * (height - 2.0 * margin)


@njit(cache=True, error_model="numpy")
def _sample_points_kernel(kind, parameters, margins, rng, out):
    for index in range(out.shape[0]):
        _sample_point(kind, parameters, margins[index], rng, out[index])


def _as_points(points) -> tuple[np.ndarray, bool]:
    """(n, 3) float array and whether a single point (3,) was given."""
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"points = {points!r} must be an array of shape (n, 3) [m]") from None
    single = array.shape == (3,)
    if single:
        array = array.reshape(1, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValidationError(f"points has shape {array.shape}: must be (n, 3) or (3,) [m]")
    return array, single


def _as_margins(margin, count: int) -> np.ndarray:
    try:
        array = np.asarray(margin, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"margin = {margin!r} must be a number or an array of {count} "
                              "numbers [m]") from None
    if array.ndim == 0:
        array = np.full(count, float(array))
    if array.shape != (count,):
        raise ValidationError(f"margin has shape {array.shape}: must be a number or shape "
                              f"({count},) [m]")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        bad = array[~(np.isfinite(array) & (array >= 0.0))][0]
        raise ValidationError(f"margin = {bad!r} is out of range: must be finite and >= 0 [m]")
    return array


class Region:
    """Base class of insertion regions (subclasses: :class:`BoxRegion`, :class:`CylinderRegion`)."""

    _kind: int
    _parameters: np.ndarray
    _rounding_tolerance: float

    def volume(self) -> float:
        """Volume [m^3]."""
        raise NotImplementedError

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners [m] of the axis-aligned box around the region."""
        raise NotImplementedError

    def max_margin(self) -> float:
        """Radius [m] of the largest sphere that fits inside."""
        raise NotImplementedError

    def clearance(self, points) -> np.ndarray:
        """Distance [m] from each point to the boundary (positive inside, negative outside)."""
        return self._clearance(_as_points(points)[0])

    def contains(self, points, margin=0.0):
        """Whether a sphere of radius ``margin`` [m] around each point lies fully inside.

        ``points`` is (n, 3) or (3,); ``margin`` a number or an (n,) array.  Boundary distances
        within a few rounding errors (1e-14 of the coordinate scale) count as inside.
        """
        array, single = _as_points(points)
        margins = _as_margins(margin, array.shape[0])
        inside = self._clearance(array) >= margins - self._rounding_tolerance
        return bool(inside[0]) if single else inside

    def sample_points(self, count: int, rng: np.random.Generator, margin=0.0) -> np.ndarray:
        """``count`` points [m] uniformly distributed inside the region shrunk by ``margin``.

        ``margin`` is a number or an array of ``count`` numbers (one per point), each at most
        :meth:`max_margin`.
        """
        count = validation.integer_at_least("count", count, 0)
        rng = _check_generator(rng)
        margins = _as_margins(margin, count)
        limit = self.max_margin()
        if count and margins.max() > limit:
            raise ValidationError(f"margin = {validation.as_written(margins.max())} is out of "
                                  "range: must be <= "
                                  f"{limit:g} m, the radius of the largest sphere that fits in "
                                  f"{self!r}")
        out = np.empty((count, 3), dtype=np.float64)
        if count:
            _sample_points_kernel(self._kind, self._parameters, margins, rng, out)
        return out

    def _clearance(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class BoxRegion(Region):
    """Axis-aligned box between the corners ``lower`` and ``upper`` [m]."""

    def __init__(self, lower, upper):
        self.lower = validation.vector3("lower", lower)
        self.upper = validation.vector3("upper", upper)
        if not np.all(self.upper > self.lower):
            raise ValidationError(f"upper = {self.upper.tolist()!r} is out of range: must exceed "
                                  f"lower = {self.lower.tolist()!r} on every axis (x, y, z)")
        self._kind = _BOX_KIND
        self._parameters = np.concatenate((self.lower, self.upper))
        scale = max(np.abs(self._parameters).max(), (self.upper - self.lower).max())
        self._rounding_tolerance = 64.0 * np.finfo(np.float64).eps * scale

    def volume(self) -> float:
        return float(np.prod(self.upper - self.lower))

    def bounding_box(self):
        return self.lower.copy(), self.upper.copy()

    def max_margin(self) -> float:
        return float(0.5 * (self.upper - self.lower).min())

    def _clearance(self, points):
        return np.minimum(points - self.lower, self.upper - points).min(axis=1)

    def __repr__(self) -> str:
        return f"BoxRegion(lower={self.lower.tolist()!r}, upper={self.upper.tolist()!r})"


class CylinderRegion(Region):
    """Circular cylinder: base disc centred at ``base_center`` [m], along ``axis`` ('x', 'y' or
    'z') from the base up to ``height`` [m], with ``radius`` [m]."""

    def __init__(self, base_center, axis: str, radius: float, height: float):
        self.base_center = validation.vector3("base_center", base_center)
        self.axis = validation.choice("axis", axis, _AXES)
        self.radius = validation.positive("radius", radius)
        self.height = validation.positive("height", height)
        self._axis_index = _AXES.index(self.axis)
        self._kind = _CYLINDER_KIND
        self._parameters = np.array([*self.base_center, float(self._axis_index), self.radius,
                                     self.height])
        scale = np.abs(self.base_center).max() + max(self.radius, self.height)
        self._rounding_tolerance = 64.0 * np.finfo(np.float64).eps * scale

    def volume(self) -> float:
        # Cylinder volume pi R^2 h.
        return math.pi * self.radius ** 2 * self.height

    def bounding_box(self):
        lower = self.base_center - self.radius
        upper = self.base_center + self.radius
        lower[self._axis_index] = self.base_center[self._axis_index]
        upper[self._axis_index] = self.base_center[self._axis_index] + self.height
        return lower, upper

    def max_margin(self) -> float:
        return min(self.radius, 0.5 * self.height)

    def _clearance(self, points):
        offsets = points - self.base_center
        axial = offsets[:, self._axis_index]
        first = offsets[:, (self._axis_index + 1) % 3]
        second = offsets[:, (self._axis_index + 2) % 3]
        radial = np.hypot(first, second)
        return np.minimum(np.minimum(axial, self.height - axial), self.radius - radial)

    def __repr__(self) -> str:
        return (f"CylinderRegion(base_center={self.base_center.tolist()!r}, axis={self.axis!r}, "
                f"radius={self.radius!r}, height={self.height!r})")


# ---------------------------------------------------------------------------------------------
# Filling a region
# ---------------------------------------------------------------------------------------------


class InsertionError(ValidationError):
    """fill_region could not place every requested sphere."""

    def __init__(self, message: str, *, placed_count: int = 0, requested_count: int = 0,
                 positions=None, radii=None):
        super().__init__(message)
        self.placed_count = placed_count
        self.requested_count = requested_count
        # the spheres that were placed (largest first), as fill_region would have returned them
        self.positions = np.empty((0, 3)) if positions is None else positions
        self.radii = np.empty(0) if radii is None else radii

    def __reduce__(self):
        return (_rebuild_insertion_error, (str(self), self.placed_count, self.requested_count,
                                           self.positions, self.radii))


def _rebuild_insertion_error(message, placed_count, requested_count, positions=None,
                             radii=None):
    return InsertionError(message, placed_count=placed_count, requested_count=requested_count,
                          positions=positions, radii=radii)


@njit(cache=True, error_model="numpy")
def _clipped_index(coordinate, origin, cell_size, cell_count):
    """Grid index along one axis, clipped to [0, cell_count - 1]."""
    index = int(math.floor((coordinate - origin) / cell_size))
    return min(max(index, 0), cell_count - 1)


@njit(cache=True, error_model="numpy")
def _cell_of(point, grid_origin, cell_size, grid_dims):
    """Flat (row-major) index of the grid cell holding ``point``."""
    cell = 0
    for axis in range(3):
        index = _clipped_index(point[axis], grid_origin[axis], cell_size, grid_dims[axis])
        cell = cell * grid_dims[axis] + index
    return cell


@njit(cache=True, error_model="numpy")
def _existing_cell_ranges(position, radius, grid_origin, cell_size, grid_dims, low, high):
    """Index ranges (inclusive, clipped) of the cells touched by a sphere's bounding box."""
    for axis in range(3):
        low[axis] = _clipped_index(position[axis] - radius, grid_origin[axis], cell_size,
                                   grid_dims[axis])
        high[axis] = _clipped_index(position[axis] + radius, grid_origin[axis], cell_size,
                                    grid_dims[axis])


@njit(cache=True, error_model="numpy")
def _bin_existing(positions, radii, grid_origin, cell_size, grid_dims):
    """Compressed cell lists of pre-existing spheres: sphere j is listed in every cell its
    bounding box touches, so spheres of any size are found from the 27 cells around a point.

    Returns (cell_start, members): the spheres of cell c are members[cell_start[c]:cell_start[c+1]].
    """
    cell_count = grid_dims[0] * grid_dims[1] * grid_dims[2]
    cell_start = np.zeros(cell_count + 1, dtype=np.int64)
    low = np.empty(3, dtype=np.int64)
    high = np.empty(3, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            members = np.empty(cell_start[cell_count], dtype=np.int64)
            filled = cell_start[:cell_count].copy()
        for index in range(radii.shape[0]):
            _existing_cell_ranges(positions[index], radii[index], grid_origin, cell_size,
                                  grid_dims, low, high)
            for ix in range(low[0], high[0] + 1):
                for iy in range(low[1], high[1] + 1):
                    for iz in range(low[2], high[2] + 1):
                        cell = (ix * grid_dims[1] + iy) * grid_dims[2] + iz
                        if sweep == 0:
                            cell_start[cell + 1] += 1
                        else:
                            members[filled[cell]] = index
                            filled[cell] += 1
        if sweep == 0:
            for cell in range(cell_count):
                cell_start[cell + 1] += cell_start[cell]
    return cell_start, members


@njit(cache=True, error_model="numpy")
def _touches(point, radius, other_position, other_radius):
    """Whether two spheres overlap: centre distance < r_i + r_j (touching is allowed)."""
    dx = point[0] - other_position[0]
    dy = point[1] - other_position[1]
    dz = point[2] - other_position[2]
    contact = radius + other_radius
    return dx * dx + dy * dy + dz * dz < contact * contact


@njit(cache=True, error_model="numpy")
def _overlaps_any(point, radius, positions, radii, cell_head, next_in_cell, existing_positions,
                  existing_radii, existing_start, existing_members, grid_origin, cell_size,
                  grid_dims):
    """Whether a sphere at ``point`` overlaps a placed sphere or a pre-existing one.

    Placed spheres sit in the cell of their centre (linked lists); since the cell size is at
    least the largest new diameter, any overlapping one is in the 27 cells around ``point``.
    """
    cell_x = _clipped_index(point[0], grid_origin[0], cell_size, grid_dims[0])
    cell_y = _clipped_index(point[1], grid_origin[1], cell_size, grid_dims[1])
    cell_z = _clipped_index(point[2], grid_origin[2], cell_size, grid_dims[2])
    for ix in range(max(cell_x - 1, 0), min(cell_x + 2, grid_dims[0])):
        for iy in range(max(cell_y - 1, 0), min(cell_y + 2, grid_dims[1])):
            for iz in range(max(cell_z - 1, 0), min(cell_z + 2, grid_dims[2])):
                cell = (ix * grid_dims[1] + iy) * grid_dims[2] + iz
                other = cell_head[cell]
                while other >= 0:
                    if _touches(point, radius, positions[other], radii[other]):
                        return True
                    other = next_in_cell[other]
                for slot in range(existing_start[cell], existing_start[cell + 1]):
                    other = existing_members[slot]
                    if _touches(point, radius, existing_positions[other], existing_radii[other]):
                        return True
    return False


@njit(cache=True, error_model="numpy")
def _touches_walls(candidate, radius, plane_points, plane_normals, plane_shapes, vertices,
                   triangles):
    """Whether a sphere at ``candidate`` overlaps (or is behind) a one-sided plane wall, overlaps
    a cylinder wall (a row of ``plane_shapes`` with a radius, fragdem.walls.WallSet.shapes)
    or a triangle of a mesh wall (touching, distance = radius, is allowed)."""
    for w in range(plane_points.shape[0]):
        if plane_shapes[w, SHAPE_RADIUS] != 0.0:
            signed_distance = cylinder_contact(
                candidate[0], candidate[1], candidate[2], plane_points[w, 0],
                plane_points[w, 1], plane_points[w, 2], plane_normals[w, 0],
                plane_normals[w, 1], plane_normals[w, 2], plane_shapes[w, SHAPE_RADIUS],
                plane_shapes[w, SHAPE_SIDE], 0.0, 0.0)[0]
        else:
            signed_distance = ((candidate[0] - plane_points[w, 0]) * plane_normals[w, 0]
                               + (candidate[1] - plane_points[w, 1]) * plane_normals[w, 1]
                               + (candidate[2] - plane_points[w, 2]) * plane_normals[w, 2])
        if signed_distance < radius:
            return True
    radius_squared = radius * radius
    for t in range(triangles.shape[0]):
        if distance_squared_to_triangle(candidate[0], candidate[1], candidate[2], vertices,
                                        triangles, t) < radius_squared:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _random_sequential_addition(kind, parameters, radii, existing_positions, existing_radii,
                                grid_origin, cell_size, grid_dims, max_attempts, pooled_attempts,
                                rng, positions, plane_points, plane_normals, plane_shapes,
                                mesh_vertices, mesh_triangles):
    """Place spheres of ``radii`` in order, writing their centres to ``positions``, off the
    other spheres and the walls (planes, triangles).

    Each sphere has ``max_attempts`` tries, or, where ``pooled_attempts`` > 0, the spheres
    share that many tries (a sphere may use all that the ones before it left). Returns how many
    were placed (stops at the first sphere that runs out of tries).
    """
    remaining = pooled_attempts
    existing_start, existing_members = _bin_existing(existing_positions, existing_radii,
                                                     grid_origin, cell_size, grid_dims)
    cell_head = np.full(grid_dims[0] * grid_dims[1] * grid_dims[2], -1, dtype=np.int64)
    next_in_cell = np.full(radii.shape[0], -1, dtype=np.int64)
    candidate = np.empty(3, dtype=np.float64)
    for index in range(radii.shape[0]):
        radius = radii[index]
        placed = False
        limit = remaining if pooled_attempts > 0 else max_attempts
        used = 0
        for _attempt in range(limit):
            used += 1
            _sample_point(kind, parameters, radius, rng, candidate)
            if not _overlaps_any(candidate, radius, positions, radii, cell_head, next_in_cell,
                                 existing_positions, existing_radii, existing_start,
                                 existing_members, grid_origin, cell_size, grid_dims) and \
                    not _touches_walls(candidate, radius, plane_points, plane_normals,
                                       plane_shapes,
                                       mesh_vertices, mesh_triangles):
                positions[index, :] = candidate
                cell = _cell_of(candidate, grid_origin, cell_size, grid_dims)
                next_in_cell[index] = cell_head[cell]
                cell_head[cell] = index
                placed = True
                break
        remaining -= used
        if not placed:
            return index
    return radii.shape[0]


class WallObstacles:
    """Walls that inserted spheres keep off: plane walls (points, unit normals pointing to the
    particle side) and triangles (world vertices (V, 3), vertex indices (T, 3))."""

    def __init__(self, plane_points, plane_normals, vertices, triangles, plane_names=None,
                 plane_shapes=None):
        self.plane_points = np.ascontiguousarray(plane_points, dtype=np.float64).reshape(-1, 3)
        self.plane_normals = np.ascontiguousarray(plane_normals, dtype=np.float64).reshape(-1, 3)
        # cylinder walls among them: rows with a radius (fragdem.walls.WallSet.shapes)
        self.plane_shapes = (np.zeros((len(self.plane_points), 4)) if plane_shapes is None else
                             np.ascontiguousarray(plane_shapes, dtype=np.float64).reshape(-1, 4))
        # for messages: the walls' names (default "plane wall <index>")
        self.plane_names = (list(plane_names) if plane_names is not None else
                            [f"plane wall {index}" for index in range(len(self.plane_points))])
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)

    @classmethod
    def none(cls) -> "WallObstacles":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))

    def near(self, lower, upper, radius) -> "WallObstacles":
        """Only the triangles whose bounding box comes within ``radius`` of the box."""
        if self.triangles.shape[0] == 0:
            return self
        corners = self.vertices[self.triangles]            # (T, 3, 3)
        keep = np.all((corners.min(axis=1) <= np.asarray(upper) + radius)
                      & (corners.max(axis=1) >= np.asarray(lower) - radius), axis=1)
        return WallObstacles(self.plane_points, self.plane_normals, self.vertices,
                             self.triangles[keep], self.plane_names, self.plane_shapes)


def _check_region_in_front_of_planes(region, walls, radius, requested):
    """A region whose every point lies less than ``radius`` in front of one plane wall (on its
    particle side), or behind it, can hold no sphere: say which wall, not that the region is
    full."""
    lower, upper = region.bounding_box()
    corners = np.array([[x, y, z] for x in (lower[0], upper[0]) for y in (lower[1], upper[1])
                        for z in (lower[2], upper[2])])
    for name, point, normal, shape in zip(walls.plane_names, walls.plane_points,
                                          walls.plane_normals, walls.plane_shapes):
        if shape[0] != 0.0:
            continue   # a cylinder wall
        room = float(np.max((corners - point) @ normal))
        if room < radius:
            where = ("lies behind" if room <= 0.0 else
                     f"reaches only {room:.6g} m in front of")
            raise InsertionError(
                f"fill_region placed 0 of {requested} spheres: {region!r} {where} {name} "
                f"(through {tuple(float(c) for c in point)}, normal "
                f"{tuple(float(c) for c in normal)}, the particles on the side the normal points "
                f"to), and the largest sphere needs {radius:.6g} m there; move the region "
                "inside the walls", placed_count=0, requested_count=requested)


def wall_obstacles(simulation) -> WallObstacles:
    """The plane and mesh walls of ``simulation`` where they are at its current time (the
    meshes that are walls then: MeshWall.contacts_from)."""
    points, normals, _, _ = simulation.walls.arrays(simulation.materials.index, simulation.time)
    vertices, triangles = [np.zeros((0, 3))], [np.zeros((0, 3), np.int64)]
    meshes = simulation.__dict__.get("mesh_walls")
    offset = 0
    for mesh in (meshes.meshes if meshes is not None else []):
        if not mesh.has_contacts(simulation.time, simulation.timestep):
            continue    # (no wall yet: LIGGGHTS' insertion does not see it either)
        vertices.append(mesh.vertices_at(simulation.time))
        triangles.append(mesh.triangles + offset)
        offset += vertices[-1].shape[0]
    names = [wall_label(wall, index) for index, wall in enumerate(simulation.walls.walls)]
    return WallObstacles(points, normals, np.concatenate(vertices), np.concatenate(triangles),
                         names, simulation.walls.shapes())


def _existing_particles(existing_positions, existing_radii):
    if existing_positions is None and existing_radii is None:
        return np.empty((0, 3)), np.empty(0)
    if existing_positions is None or existing_radii is None:
        missing = "existing_positions" if existing_positions is None else "existing_radii"
        raise ValidationError(f"{missing} = None: existing_positions and existing_radii must be "
                              "given together")
    try:
        positions = np.asarray(existing_positions, dtype=np.float64)
        radii = np.asarray(existing_radii, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("existing_positions / existing_radii must be numeric arrays of "
                              "shape (m, 3) and (m,) [m]") from None
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValidationError(f"existing_positions has shape {positions.shape}: must be (m, 3) [m]")
    if radii.shape != (positions.shape[0],):
        raise ValidationError(f"existing_radii has shape {radii.shape}: must be "
                              f"({positions.shape[0]},) to match existing_positions")
    if not np.all(np.isfinite(positions)):
        raise ValidationError("existing_positions must contain finite numbers only")
    bad = ~(np.isfinite(radii) & (radii > 0.0))
    if np.any(bad):
        index = int(np.flatnonzero(bad)[0])
        raise ValidationError(f"existing_radii[{index}] = {validation.as_written(radii[index])} "
                              "is out of range: must be > 0 [m]")
    return positions, radii


def _draw_diameters_for_volume(distribution: SizeDistribution, target_volume: float,
                               rng: np.random.Generator) -> np.ndarray:
    """Draw diameters until their total sphere volume first reaches ``target_volume``."""
    chunks = []
    drawn_count = 0
    drawn_volume = 0.0
    chunk_size = 1024
    while True:
        diameters = distribution.sample(chunk_size, rng)
        cumulative = drawn_volume + np.cumsum(_sphere_volume(diameters))
        reached = int(np.searchsorted(cumulative, target_volume, side="left"))
        if reached < chunk_size:
            chunks.append(diameters[:reached + 1])
            return np.concatenate(chunks)
        chunks.append(diameters)
        drawn_count += chunk_size
        drawn_volume = float(cumulative[-1])
        if drawn_count >= _MAX_PARTICLES:
            raise ValidationError(f"volume_fraction: more than {_MAX_PARTICLES} spheres of "
                                  f"{distribution!r} would be needed to fill the region; use a "
                                  "smaller region, a lower volume_fraction or larger particles")
        mean_volume = drawn_volume / drawn_count
        estimate = 1.05 * (target_volume - drawn_volume) / mean_volume + 16.0
        chunk_size = int(min(max(1024.0, estimate), _MAX_PARTICLES))


def _hash_grid(bounding_lower, bounding_upper, min_cell_size: float, particle_count: int):
    """Origin, cell size and cell counts of a grid over the box padded by one cell.

    The cell size is at least ``min_cell_size`` (the largest new diameter), so two overlapping
    new spheres are always in the same or adjacent cells; it grows if the grid would hold far
    more cells than particles (a sparse fill of a big region).
    """
    cell_limit = min(_MAX_GRID_CELLS, 8 * particle_count + 4096)
    extent = bounding_upper - bounding_lower
    cell_size = min_cell_size
    while True:
        dims = np.ceil(extent / cell_size) + 2.0
        cell_count = float(np.prod(dims))
        if cell_count <= cell_limit:
            break
        cell_size *= 1.01 * (cell_count / cell_limit) ** (1.0 / 3.0)
    return bounding_lower - cell_size, float(cell_size), dims.astype(np.int64)


def _check_existing_binning(positions, radii, grid_origin, cell_size, grid_dims) -> None:
    """Refuse pre-existing particles that would be listed in an unreasonable number of cells."""
    if radii.size == 0:
        return
    low = np.clip(np.floor((positions - radii[:, None] - grid_origin) / cell_size), 0,
                  grid_dims - 1)
    high = np.clip(np.floor((positions + radii[:, None] - grid_origin) / cell_size), 0,
                   grid_dims - 1)
    entries = float(np.prod(high - low + 1.0, axis=1).sum())
    if entries > _MAX_EXISTING_CELL_ENTRIES:
        raise ValidationError(f"existing_radii: the {radii.size} pre-existing particles near the "
                              f"region would fill {entries:.3g} grid cell entries (limit "
                              f"{_MAX_EXISTING_CELL_ENTRIES}); they overlap each other heavily "
                              "or are huge compared with the new spheres")


def top_up_tries(count: int, max_attempts_per_particle: int, in_region: int,
                 target: int) -> int:
    """The pooled tries of a packet of ``count`` spheres that tops a region holding
    ``in_region`` particles up to ``target``: count x max_attempts / (1 - in_region / target),
    truncated, so the fuller the region already is, the more tries (LIGGGHTS 3.8 insert/pack,
    FixInsertPack::calc_maxtry with the insertion ratio np_region / particles_in_region); a
    region already full: count x max_attempts."""
    tries = count * max_attempts_per_particle
    fill_ratio = in_region / target
    if fill_ratio >= 1.0:
        return tries
    return max(tries, int(tries / (1.0 - fill_ratio)))


def fill_region(region: Region, distribution: SizeDistribution | Mapping, *,
                count: int | None = None, volume_fraction: float | None = None, seed: int = 0,
                existing_positions=None, existing_radii=None,
                max_attempts_per_particle: int = 200, pooled_attempts: bool = False,
                pooled_attempts_total: int | None = None,
                walls=None) -> tuple[np.ndarray, np.ndarray]:
    """Fill ``region`` with non-overlapping spheres drawn from ``distribution``.

    Give exactly one of ``count`` (number of spheres) or ``volume_fraction`` (solid volume of the
    new spheres / region volume, in (0, 0.6); diameters are drawn until their volume first
    reaches the target, so it is met or exceeded by at most one sphere).  Random sequential
    addition jams near 0.38 for equal spheres and with the default attempts reaches only about
    0.23 for them, so high fractions may not be reachable (see the module docstring).  New
    spheres avoid each other and the pre-existing particles (``existing_positions`` (m, 3),
    ``existing_radii`` (m,) [m]), which are not moved and not counted in ``volume_fraction``.
    Spheres touching (distance = r_i + r_j) are allowed. ``walls``: a
    :class:`WallObstacles` (e.g. :func:`wall_obstacles` of a simulation): new spheres also
    keep off its plane walls (on their particle side) and mesh-wall triangles.

    ``distribution`` is a :class:`SizeDistribution` or a mapping for
    :func:`size_distribution_from_dict`.  The result is deterministic for a given ``seed``.

    ``pooled_attempts``: the spheres share n x ``max_attempts_per_particle`` tries in all, so a
    sphere may take the tries that the ones before it did not need (LIGGGHTS' ``maxattempt``:
    "the command will make up to a total of M tries to insert the new particles ..., where
    M = # of inserted particles * ma", fix insert/pack documentation); otherwise each sphere has
    ``max_attempts_per_particle`` tries. ``pooled_attempts_total``: the pooled tries in all, in
    place of n x ``max_attempts_per_particle`` (at least that; with ``pooled_attempts`` only):
    a feed that tops a region up gives the more tries the fuller the region already is, as
    LIGGGHTS' insert/pack does (see :class:`fragdem.feed.Feed`).

    Returns ``(positions (n, 3), radii (n,))`` [m], largest sphere first.  Raises
    :class:`InsertionError` if a sphere cannot be placed in its tries; the error holds the
    spheres placed before it (``positions``, ``radii``).
    """
    if not isinstance(region, Region):
        raise ValidationError(f"region = {region!r} must be a BoxRegion or a CylinderRegion")
    if isinstance(distribution, Mapping):
        distribution = size_distribution_from_dict(distribution)
    elif not isinstance(distribution, SizeDistribution):
        raise ValidationError(f"distribution = {distribution!r} must be a size distribution "
                              "(Monodisperse, Uniform, Normal, LogNormal, DiscreteTable) or a "
                              "mapping with a 'kind' key")
    if (count is None) == (volume_fraction is None):
        raise ValidationError(f"count = {count!r}, volume_fraction = {volume_fraction!r}: give "
                              "exactly one of count or volume_fraction")
    seed = validation.integer_at_least("seed", seed, 0)
    max_attempts = validation.integer_at_least("max_attempts_per_particle",
                                               max_attempts_per_particle, 1)
    old_positions, old_radii = _existing_particles(existing_positions, existing_radii)
    if pooled_attempts_total is not None and not pooled_attempts:
        raise ValidationError(f"pooled_attempts_total = {pooled_attempts_total!r} is given "
                              "without pooled_attempts = True: it is the size of the pool")

    rng = np.random.default_rng(seed)
    if count is not None:
        diameters = distribution.sample(validation.integer_at_least("count", count, 0), rng)
    else:
        fraction = validation.in_range("volume_fraction", volume_fraction, 0.0,
                                       _MAX_VOLUME_FRACTION, low_open=True, high_open=True)
        diameters = _draw_diameters_for_volume(distribution, fraction * region.volume(), rng)
    requested = diameters.shape[0]
    new_radii = 0.5 * np.sort(diameters)[::-1]
    if requested == 0:
        return np.empty((0, 3)), np.empty(0)
    largest_radius = float(new_radii[0])
    if largest_radius > region.max_margin():
        raise InsertionError(f"fill_region placed 0 of {requested} spheres: the largest sphere "
                             f"(diameter {2.0 * largest_radius:.6g} m) does not fit in {region!r}; "
                             "use a larger region or smaller particles",
                             placed_count=0, requested_count=requested)

    # Only existing particles that can reach into the region's bounding box matter.
    bounding_lower, bounding_upper = region.bounding_box()
    gap = np.maximum(np.maximum(bounding_lower - old_positions, old_positions - bounding_upper),
                     0.0)
    relevant = np.linalg.norm(gap, axis=1) <= old_radii + largest_radius
    old_positions = np.ascontiguousarray(old_positions[relevant])
    old_radii = np.ascontiguousarray(old_radii[relevant])

    grid_origin, cell_size, grid_dims = _hash_grid(bounding_lower, bounding_upper,
                                                   2.0 * largest_radius, requested)
    _check_existing_binning(old_positions, old_radii, grid_origin, cell_size, grid_dims)
    positions = np.zeros((requested, 3), dtype=np.float64)
    if walls is None:
        walls = WallObstacles.none()
    elif not isinstance(walls, WallObstacles):
        raise ValidationError(f"walls = {walls!r} must be a fragdem.insertion.WallObstacles")
    _check_region_in_front_of_planes(region, walls, largest_radius, requested)
    pooled = requested * max_attempts if pooled_attempts else 0
    if pooled_attempts_total is not None:
        # (at least the spheres' count x max_attempts_per_particle)
        pooled = validation.integer_at_least("pooled_attempts_total", pooled_attempts_total,
                                             pooled)
    walls = walls.near(bounding_lower, bounding_upper, largest_radius)
    placed = _random_sequential_addition(region._kind, region._parameters,
                                         np.ascontiguousarray(new_radii), old_positions,
                                         old_radii, grid_origin, cell_size, grid_dims,
                                         max_attempts, pooled, rng, positions,
                                         walls.plane_points,
                                         walls.plane_normals, walls.plane_shapes,
                                         walls.vertices, walls.triangles)
    if placed < requested:
        achieved = float(_sphere_volume(2.0 * new_radii[:placed]).sum()) / region.volume()
        tries = (f"the {pooled} pooled tries ({requested} spheres, max_attempts_per_particle "
                 f"= {max_attempts})" if pooled_attempts else
                 f"max_attempts_per_particle = {max_attempts} tries")
        raise InsertionError(f"fill_region placed {placed} of {requested} requested spheres "
                             f"(solid fraction {achieved:.3f}): sphere {placed + 1} (diameter "
                             f"{2.0 * new_radii[placed]:.6g} m) found no free spot in "
                             f"{tries}; use a larger "
                             "region, a lower volume_fraction or count, or more attempts "
                             "(random sequential addition of equal spheres reaches about 0.23 "
                             "with 200 attempts and jams near 0.38)",
                             placed_count=placed, requested_count=requested,
                             positions=positions[:placed].copy(),
                             radii=new_radii[:placed].copy())
    return positions, new_radii.copy()
