"""Fragment size distribution of a broken sphere (Bruchmueller et al. 2011, seed document).

Conventions
-----------
* ``x = fragment diameter / parent diameter`` is the size ratio, ``0 < x <= 1``.
* ``t_n`` is the MASS FRACTION (0..1, not percent) of the parent's mass in fragments FINER than
  ``d/n`` (JK breakage-index convention). The seed document words it as "larger than", which
  contradicts t10 = A p growing with the breakage probability; the finer-than reading is used.
* Breakage index (seed document): ``t10 = A p`` with ``A`` in percent here (0..100, the material
  property ``breakage_size_param``) so ``t10 = A p / 100``; ``t25 = 0.5 t10``; ``t50 = 0.26 t10``.
* ``P(x)`` is the cumulative mass fraction finer than ``x``:
  through the points (1/50, t50), (1/25, t25), (1/10, t10) and (1, 1), linear in ``log x`` between
  neighbouring points (interpolation chosen here), and below 1/50 the power law
  ``P(x) = t50 (50 x)**m`` with ``m = ln(t25/t50) / ln 2 = ln(0.5/0.26) / ln 2 ~ 0.943``, the
  log-log slope between 1/50 and 1/25 (derived here), so P(0) = 0 and P is continuous and
  non-decreasing in x, and non-decreasing in t10 at every x.
* For ``t10 = 0`` the same formula gives the no-fines limit: all mass sits between d/10 and d
  (``P(x) = log10(10 x)`` there, 0 below d/10). ``P`` is continuous in t10, so t10 -> 0 and
  t10 = 0 agree. A particle with breakage probability p = 0 is not broken at all: the caller does
  not call these functions (in the unresolved mode it keeps ``d_sauter = d``).

Number of fragments: a sphere of size ratio x has the mass fraction x**3 of the parent, so the
number of fragment spheres per parent with sizes in [a, b] is ``N(a, b) = integral_a^b x**-3 dP``
(derived here; evaluated in closed form on each piece of P, see :func:`fragment_number_between`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import validation
from ..errors import ValidationError

# Seed document: t25 = 0.5 t10 and t50 = 0.26 t10.
T25_PER_T10 = 0.5
T50_PER_T10 = 0.26
# Size ratios x of the points through which P(x) passes: (1/50, t50), (1/25, t25), (1/10, t10), (1, 1).
KNOT_SIZE_RATIOS = (1.0 / 50.0, 1.0 / 25.0, 1.0 / 10.0, 1.0)
# Exponent of the fine tail P = t50 (50 x)**m below x = 1/50: the log-log slope between the points
# (1/50, t50) and (1/25, t25) (derived here: m = ln(t25/t50) / ln(2)).
FINE_TAIL_EXPONENT = math.log(T25_PER_T10 / T50_PER_T10) / math.log(2.0)

# Seed document: "a hard-coded maximum number of fragments (which is set to 50)".
DEFAULT_MAX_FRAGMENTS = 50

# Size classes of the resolved scheme: edges x_j = 2**(-j/3), i.e. each class holds spheres of half
# the volume of the next coarser class (chosen here). 60 classes reach x = 2**-20 ~ 1e-6, far below
# anything a fragment budget can resolve.
RESOLUTION_CLASS_RATIO = 2.0 ** (-1.0 / 3.0)
RESOLUTION_CLASS_COUNT = 60

FINES_MODES = ("lump", "ledger")
# relative tolerance of a parent's density against mass / (pi/6 d^3): within it every fragment
# is smaller than the parent
DENSITY_TOLERANCE = 1e-6


# ---------------------------------------------------------------------------------------------
# Breakage index and cumulative distribution
# ---------------------------------------------------------------------------------------------
def breakage_indices(p, A):
    """Breakage indices (t10, t25, t50) as mass fractions finer than d/10, d/25, d/50.

    Seed document: ``t10 = A p`` (A in percent here, so ``t10 = A p / 100``), ``t25 = 0.5 t10``,
    ``t50 = 0.26 t10``.

    Parameters
    ----------
    p : float
        Breakage probability, in [0, 1].
    A : float
        Maximum achievable t10 in percent (material property ``breakage_size_param``), in [0, 100].
    """
    p = validation.in_range("breakage probability p", p, 0.0, 1.0)
    A = validation.in_range("breakage_size_param A (percent)", A, 0.0, 100.0)
    t10 = A * p / 100.0  # seed document, A in percent
    return t10, T25_PER_T10 * t10, T50_PER_T10 * t10


def _checked_t10(t10) -> float:
    return validation.in_range("t10 (mass fraction finer than d/10)", t10, 0.0, 1.0)


@njit(cache=True, error_model="numpy")
def _cumulative_at(size_ratio, t10):
    """P(x) at one size ratio x >= 0 (module docstring), no checks; for kernels."""
    if size_ratio >= 1.0:
        return 1.0
    knot_p = (T50_PER_T10 * t10, T25_PER_T10 * t10, t10, 1.0)
    if size_ratio < KNOT_SIZE_RATIOS[0]:
        # Power-law tail P = t50 (50 x)**m below x = 1/50 (derived here, see FINE_TAIL_EXPONENT).
        return knot_p[0] * (size_ratio / KNOT_SIZE_RATIOS[0]) ** FINE_TAIL_EXPONENT
    # Linear in log(x) between the knots (interpolation chosen here, see module docstring).
    piece = 0
    while size_ratio >= KNOT_SIZE_RATIOS[piece + 1]:
        piece += 1
    low = math.log(KNOT_SIZE_RATIOS[piece])
    fraction = (math.log(size_ratio) - low) / (math.log(KNOT_SIZE_RATIOS[piece + 1]) - low)
    return knot_p[piece] + fraction * (knot_p[piece + 1] - knot_p[piece])


@njit(cache=True, error_model="numpy")
def _cumulative_into(size_ratio, t10, out):
    for k in range(size_ratio.shape[0]):
        out[k] = _cumulative_at(size_ratio[k], t10)
    return out


def _cumulative_unchecked(size_ratio: np.ndarray, t10: float) -> np.ndarray:
    flat = np.ascontiguousarray(size_ratio, dtype=np.float64).reshape(-1)
    return _cumulative_into(flat, float(t10), np.empty_like(flat)).reshape(np.shape(size_ratio))


def cumulative_mass_fraction_finer(size_ratio, t10):
    """Cumulative mass fraction P(x) of fragments finer than ``x = size / d`` (see module docstring).

    Parameters
    ----------
    size_ratio : float or array_like
        Size ratios x >= 0 (values >= 1 give P = 1, x = 0 gives P = 0).
    t10 : float
        Mass fraction finer than d/10, in [0, 1].

    Returns
    -------
    float for a scalar input, otherwise a float64 array of the input's shape.
    """
    t10 = _checked_t10(t10)
    x = np.asarray(size_ratio, dtype=np.float64)
    if not np.all(np.isfinite(x)) or np.any(x < 0.0):
        raise ValidationError(f"size_ratio = {size_ratio!r} is out of range: must be finite and >= 0")
    result = _cumulative_unchecked(np.atleast_1d(x).astype(np.float64), t10).reshape(x.shape)
    return float(result) if x.ndim == 0 else result


def fragment_number_between(lower_ratio, upper_ratio, t10):
    """Number of fragment spheres per parent with size ratio in [lower, upper]: integral x**-3 dP.

    Derived here, piece by piece of P (x**3 is a sphere's mass fraction of the parent):

    * where P is linear in ln x with slope s = dP/dln x: ``s (a**-3 - b**-3) / 3``;
    * on the tail P = t50 (50 x)**m: ``t50 m 50**m (a**(m-3) - b**(m-3)) / (3 - m)``.

    Vectorised over ``lower_ratio``/``upper_ratio`` (broadcast); requires 0 < lower <= upper <= 1.
    """
    t10 = _checked_t10(t10)
    lower, upper = np.broadcast_arrays(np.asarray(lower_ratio, dtype=np.float64),
                                       np.asarray(upper_ratio, dtype=np.float64))
    if (not np.all(np.isfinite(lower)) or not np.all(np.isfinite(upper)) or np.any(lower <= 0.0)
            or np.any(upper > 1.0) or np.any(lower > upper)):
        raise ValidationError(f"size ratio interval [{lower_ratio!r}, {upper_ratio!r}] is out of "
                              "range: must satisfy 0 < lower <= upper <= 1")
    return _number_unchecked(lower, upper, t10)


@njit(cache=True, error_model="numpy")
def _number_at(lower, upper, t10):
    """N(lower, upper) of :func:`fragment_number_between` for 0 < lower <= upper <= 1, no
    checks; for kernels."""
    knot_p = (T50_PER_T10 * t10, T25_PER_T10 * t10, t10, 1.0)
    number = 0.0
    # Log-linear pieces between neighbouring knots: s (a**-3 - b**-3) / 3.
    for piece in range(len(KNOT_SIZE_RATIOS) - 1):
        low = KNOT_SIZE_RATIOS[piece]
        high = KNOT_SIZE_RATIOS[piece + 1]
        slope = (knot_p[piece + 1] - knot_p[piece]) / math.log(high / low)
        a = min(max(lower, low), high)
        b = min(max(upper, low), high)
        number += slope * (a ** -3 - b ** -3) / 3.0
    # Power-law tail below 1/50: t50 m 50**m (a**(m-3) - b**(m-3)) / (3 - m).
    exponent = FINE_TAIL_EXPONENT
    tail_factor = (knot_p[0] * exponent * (1.0 / KNOT_SIZE_RATIOS[0]) ** exponent
                   / (3.0 - exponent))
    a = min(lower, KNOT_SIZE_RATIOS[0])
    b = min(upper, KNOT_SIZE_RATIOS[0])
    return number + tail_factor * (a ** (exponent - 3.0) - b ** (exponent - 3.0))


@njit(cache=True, error_model="numpy")
def _number_into(lower, upper, t10, out):
    for k in range(lower.shape[0]):
        out[k] = _number_at(lower[k], upper[k], t10)
    return out


def _number_unchecked(lower: np.ndarray, upper: np.ndarray, t10: float) -> np.ndarray:
    lower, upper = np.broadcast_arrays(np.asarray(lower, np.float64), np.asarray(upper, np.float64))
    shape = lower.shape
    lower = np.ascontiguousarray(lower).reshape(-1)
    upper = np.ascontiguousarray(upper).reshape(-1)
    return _number_into(lower, upper, float(t10), np.empty_like(lower)).reshape(shape)


# ---------------------------------------------------------------------------------------------
# Resolved fragmentation: fragment spheres
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FragmentSizes:
    """Fragment spheres of one broken parent (SI units).

    Attributes
    ----------
    diameters : (n,) target diameters of the fragment spheres [m], all < parent diameter.
    masses : (n,) fragment masses [kg]; ``masses = density pi/6 diameters**3``.
    fines_mass : mass [kg] removed from the DEM as unresolved fines ("ledger"; 0 for "lump").
    fines_class_diameters : representative diameters [m] of the size classes of the fines
        (coarse to fine; empty for "lump"). The last entry may be the tail below the finest
        class edge, represented by that edge.
    fines_class_masses : masses [kg] of those classes; they sum to ``fines_mass``.
    requested_t10 : the t10 asked for.
    realised_t10 : mass fraction of the parent in fragments with diameter < d/10 and in ledger
        fines classes whose representative diameter is < d/10.
    """

    diameters: np.ndarray
    masses: np.ndarray
    fines_mass: float
    fines_class_diameters: np.ndarray
    fines_class_masses: np.ndarray
    requested_t10: float
    realised_t10: float

    @property
    def count(self) -> int:
        return int(self.masses.size)


def resolution_class_edges() -> np.ndarray:
    """Size-ratio edges 1 = x_0 > x_1 > ... > x_J of the resolved scheme's classes, x_j = 2**(-j/3)."""
    return RESOLUTION_CLASS_RATIO ** np.arange(RESOLUTION_CLASS_COUNT + 1, dtype=np.float64)


def resolved_fragment_masses(parent_mass, parent_diameter, t10, max_fragments=DEFAULT_MAX_FRAGMENTS,
                             fines="lump", density=None) -> FragmentSizes:
    """Turn P(x) into at most ``max_fragments`` fragment spheres of one broken parent.

    Scheme (chosen here):

    1. Size classes x in [x_{j+1}, x_j], x_j = 2**(-j/3) (:func:`resolution_class_edges`). Class
       mass fraction ``P(x_j) - P(x_{j+1})``; mean sphere mass fraction = class mass / N(class)
       with N from :func:`fragment_number_between`.
    2. Coarse to fine, each class (plus any mass carried from coarser classes) is realised with
       ``count = round(mass / mean sphere mass)`` equal spheres whose diameter is adjusted so the
       class mass is exact. ``count = 0`` carries the mass on to the next finer class.
    3. When a class needs more spheres than the remaining budget, or the budget is used up, the
       rest is the unresolved mass ("fines"):

       * ``"lump"``: the remaining budget b >= 1 spheres share the unresolved mass equally (they
         are the smallest fragments and each is at least as heavy as a mean sphere of the class that
         did not fit); with no budget left it is shared equally by the spheres of the finest
         resolved class. DEM mass is conserved exactly: ``sum(masses) = parent_mass``.
       * ``"ledger"``: the unresolved mass leaves the DEM as ``fines_mass`` with its class masses;
         ``sum(masses) + fines_mass = parent_mass``. If fewer than two fragments would remain, the
         lump result is returned instead (a broken particle always gives at least two fragments).

    4. At least two fragments: for any t10 (also t10 = 0, and any budget >= 2) the scheme gives >= 2
       spheres; should it ever give one, that sphere is split into two equal halves.

    Parameters
    ----------
    parent_mass : float
        Mass of the broken particle [kg], > 0.
    parent_diameter : float
        Its diameter [m], > 0.
    t10 : float
        Mass fraction finer than d/10, in [0, 1] (see :func:`breakage_indices`).
    max_fragments : int
        Fragment budget, >= 2 (seed document default 50).
    fines : {"lump", "ledger"}
        What happens to the mass too fine to resolve.
    density : float, optional
        Fragment density [kg/m^3]; default ``parent_mass / (pi/6 d^3)``. If given it must agree with
        that value (relative 1e-6), so that every fragment is smaller than the parent.
    """
    parent_mass = validation.positive("parent_mass", parent_mass)
    parent_diameter = validation.positive("parent_diameter", parent_diameter)
    t10 = _checked_t10(t10)
    max_fragments = validation.integer_at_least("max_fragments", max_fragments, 2)
    fines = validation.choice("fines", fines, FINES_MODES)
    parent_volume = math.pi / 6.0 * parent_diameter ** 3
    implied_density = parent_mass / parent_volume
    if density is None:
        density = implied_density
    else:
        density = validation.positive("density", density)
        if abs(density - implied_density) > DENSITY_TOLERANCE * implied_density:
            raise ValidationError(
                f"density = {density!r} is inconsistent with parent_mass / (pi/6 parent_diameter^3) "
                f"= {implied_density!r}: must agree to a relative {DENSITY_TOLERANCE}")

    masses = np.empty(max_fragments)
    diameters = np.empty(max_fragments)
    class_diameters = np.empty(FINES_CLASS_ROOM)
    class_masses = np.empty(FINES_CLASS_ROOM)
    count, fines_mass, classes, realised_t10 = fragment_sizes_into(
        parent_mass, parent_diameter, t10, max_fragments, fines == "ledger", density,
        resolution_class_edges(), masses, diameters, class_diameters, class_masses)
    return FragmentSizes(diameters=diameters[:count], masses=masses[:count],
                         fines_mass=fines_mass, fines_class_diameters=class_diameters[:classes],
                         fines_class_masses=class_masses[:classes], requested_t10=t10,
                         realised_t10=realised_t10)


@njit(cache=True, error_model="numpy")
def descending_order(values):
    """Indices that sort ``values`` from the largest down, equal values in their order (a
    stable insertion sort: fragment counts are small, and numba's merge sort takes a second and
    a half to compile)."""
    order = np.arange(values.shape[0])
    for k in range(1, values.shape[0]):
        index = order[k]
        slot = k
        while slot > 0 and values[order[slot - 1]] < values[index]:
            order[slot] = order[slot - 1]
            slot -= 1
        order[slot] = index
    return order


# room for the fines classes of one parent: every unresolved class plus the tail below the
# finest edge
FINES_CLASS_ROOM = RESOLUTION_CLASS_COUNT + 1


@njit(cache=True, error_model="numpy")
def fragment_sizes_into(parent_mass, parent_diameter, t10, max_fragments, ledger, density, edges,
                        masses, diameters, fines_class_diameters, fines_class_masses):
    """The scheme of :func:`resolved_fragment_masses` without checks, for kernels.

    ``edges`` are :func:`resolution_class_edges`; ``masses`` and ``diameters`` need room for
    ``max_fragments`` (>= 2) values, the fines class arrays for ``FINES_CLASS_ROOM``. Writes the
    fragments coarse to fine and returns (fragment count, fines mass [kg], fines class count,
    realised t10).
    """
    classes = edges.shape[0] - 1
    cumulative = np.empty(classes + 1)
    for j in range(classes + 1):
        cumulative[j] = _cumulative_at(edges[j], t10)
    cumulative[0] = 1.0
    class_mass = np.empty(classes)
    class_number = np.empty(classes)
    for j in range(classes):
        class_mass[j] = max(cumulative[j] - cumulative[j + 1], 0.0)
        class_number[j] = _number_at(edges[j + 1], edges[j], t10)

    # groups of equal spheres, coarse to fine: sphere count and mass fraction of one sphere
    group_count = np.zeros(classes + 1, np.int64)
    group_each = np.zeros(classes + 1)
    groups = 0
    budget = max_fragments
    carry = 0.0
    stop = classes  # first class not resolved
    budget_break = False
    for j in range(classes):
        if class_mass[j] <= 0.0 or class_number[j] <= 0.0:
            continue
        available = class_mass[j] + carry
        mean_sphere_mass = class_mass[j] / class_number[j]
        count = int(math.floor(available / mean_sphere_mass + 0.5))   # round half up
        if count == 0:
            carry = available
            continue
        if count > budget:
            stop, budget_break = j, True
            break
        group_count[groups] = count
        group_each[groups] = available / count
        groups += 1
        budget -= count
        carry = 0.0
        if budget == 0:
            stop, budget_break = j + 1, True
            break

    # Unresolved mass fraction: carried remainder plus everything finer than the stop edge.
    tail = cumulative[stop]
    if not budget_break and carry > 0.0 and groups > 0:
        # The classes ran out (only for t10 = 0 or huge budgets): the rounding remainder is not
        # fines, it belongs to the finest resolved class.
        group_each[groups - 1] += carry / group_count[groups - 1]
        carry = 0.0
    unresolved = carry + tail
    resolved_count = 0
    for g in range(groups):
        resolved_count += group_count[g]
    use_ledger = ledger and resolved_count >= 2
    if not use_ledger and unresolved > 0.0:
        # lump: the unresolved mass goes to the remaining budget, else to the finest group
        if budget_break and budget > 0:
            group_count[groups] = budget
            group_each[groups] = unresolved / budget
            groups += 1
        elif groups > 0:
            group_each[groups - 1] += unresolved / group_count[groups - 1]
        else:
            group_count[groups] = 2
            group_each[groups] = unresolved / 2.0
            groups += 1
    count = 0
    fraction_sum = 0.0
    for g in range(groups):
        for _ in range(group_count[g]):
            masses[count] = group_each[g]
            fraction_sum += group_each[g]
            count += 1
    if count < 2:  # safety net: a broken particle gives two halves at least
        total = fraction_sum if count else 1.0
        masses[0] = masses[1] = 0.5 * total
        count = 2
        fraction_sum = total

    fines_mass = 0.0
    fines_classes = 0
    if use_ledger:
        fines_mass = parent_mass * unresolved
        # the unresolved classes, coarse to fine, at the size of their mean sphere
        # x = (mass / number)**(1/3); the tail below the finest edge shown at that edge
        for j in range(stop, classes):
            if class_mass[j] > 0.0 and class_number[j] > 0.0:
                fines_class_masses[fines_classes] = class_mass[j]
                fines_class_diameters[fines_classes] = np.cbrt(class_mass[j] / class_number[j])
                fines_classes += 1
        if cumulative[classes] > 0.0:
            fines_class_masses[fines_classes] = cumulative[classes]
            fines_class_diameters[fines_classes] = edges[classes]
            fines_classes += 1
        if carry > 0.0:
            if fines_classes:
                fines_class_masses[0] += carry
            else:
                fines_class_masses[0] = carry
                fines_class_diameters[0] = edges[stop]
                fines_classes = 1
        class_sum = 0.0
        for k in range(fines_classes):
            class_sum += fines_class_masses[k]
        for k in range(fines_classes):
            # class masses in kg, summing to fines_mass to round-off
            fines_class_masses[k] *= fines_mass / class_sum
            fines_class_diameters[k] *= parent_diameter

    # Masses in kg; scale so that fragments + fines = parent mass to round-off.
    scale = (parent_mass - fines_mass) / fraction_sum
    for k in range(count):
        masses[k] *= scale
    # coarse to fine (stable for equal masses)
    sorted_masses = masses[:count][descending_order(masses[:count])]
    # t10 (seed document: mass fraction finer than d/10) of what the parent became: fragments
    # and ledger classes, each by its diameter (the ledger's classes reach up to the coarsest
    # class the budget could not resolve, often above d/10)
    finer_than_tenth = 0.0
    for k in range(fines_classes):
        if fines_class_diameters[k] < parent_diameter / 10.0:
            finer_than_tenth += fines_class_masses[k]
    for k in range(count):
        masses[k] = sorted_masses[k]
        # Sphere of the parent's density: d = (6 m / (pi rho))**(1/3).
        diameters[k] = np.cbrt(6.0 * masses[k] / (math.pi * density))
        if diameters[k] < parent_diameter / 10.0:
            finer_than_tenth += masses[k]
    return count, fines_mass, fines_classes, min(1.0, finer_than_tenth / parent_mass)


# ---------------------------------------------------------------------------------------------
# Unresolved fragmentation: halving classes d/2, d/4, ..., d/2^K
# ---------------------------------------------------------------------------------------------
def halving_class_edges(class_count) -> np.ndarray:
    """Size-ratio boundaries of the halving classes, coarse to fine, length K + 1.

    Class k (k = 1..K) of representative size d/2**k holds the fragments with x in
    (2**-(k+0.5), 2**-(k-0.5)] (chosen here: the representative size is the geometric centre of
    its class, so every fragment is represented within a factor sqrt(2) of its size), except that
    class 1 also holds everything coarser (x up to 1) and class K everything finer (x down to 0):
    edges = [1, 2**-1.5, 2**-2.5, ..., 2**-(K-0.5), 0].
    """
    class_count = validation.integer_at_least("class_count K", class_count, 1)
    inner = 2.0 ** -(np.arange(1, class_count, dtype=np.float64) + 0.5)
    return np.concatenate([[1.0], inner, [0.0]])


def halving_class_mass_fractions(t10, class_count) -> np.ndarray:
    """Mass fraction of each halving class (see :func:`halving_class_edges`), shape (K,), sum 1.

    ``f_k = P(upper edge) - P(lower edge)`` (seed document PSD, classes chosen here). These are
    for fragmented particles; a particle with p = 0 is not fragmented (the caller keeps
    d_sauter = d). t10 = 0 (e.g. A = 0 with p > 0) is allowed and gives the no-fines limit of P,
    continuous in t10: everything coarser than d/10, i.e. in classes 1..3 (0.452, 0.301, 0.247),
    not all of it in class 1.
    """
    t10 = _checked_t10(t10)
    edges = halving_class_edges(class_count)
    return halving_fractions_into(t10, edges, np.empty(edges.size - 1))


@njit(cache=True, error_model="numpy")
def halving_fractions_into(t10, edges, fractions):
    """:func:`halving_class_mass_fractions` into ``fractions`` for the class ``edges``, no
    checks; for kernels."""
    classes = edges.shape[0] - 1
    upper = 1.0                      # P(1) = 1
    for k in range(classes):
        lower = _cumulative_at(edges[k + 1], t10) if k < classes - 1 else 0.0   # P(0) = 0
        fractions[k] = max(upper - lower, 0.0)
        upper = lower
    return fractions


@njit(cache=True, error_model="numpy")
def halving_numbers_into(parent_diameter, t10, edges, numbers):
    """Numbers n_k of :func:`halving_class_numbers` into ``numbers``; returns their Sauter
    diameter (:func:`sauter_diameter`). No checks; for kernels."""
    halving_fractions_into(t10, edges, numbers)
    volume_sum = 0.0
    surface_sum = 0.0
    for k in range(numbers.shape[0]):
        class_diameter = parent_diameter * 2.0 ** -(k + 1)
        # n_k = f_k d**3 / d_k**3 (halving_class_numbers)
        numbers[k] *= (parent_diameter / class_diameter) ** 3
        volume_sum += class_diameter ** 3 * numbers[k]
        surface_sum += class_diameter ** 2 * numbers[k]
    # Sauter diameter sum d**3 n / sum d**2 n (seed document)
    return volume_sum / surface_sum


def halving_class_diameters(parent_diameter, class_count) -> np.ndarray:
    """Representative diameters d/2, d/4, ..., d/2**K (seed document)."""
    parent_diameter = validation.positive("parent_diameter", parent_diameter)
    class_count = validation.integer_at_least("class_count K", class_count, 1)
    return parent_diameter * 2.0 ** -np.arange(1, class_count + 1, dtype=np.float64)


def halving_class_numbers(parent_diameter, t10, class_count) -> np.ndarray:
    """Number of fragments n_k of size d/2**k per broken parent.

    ``n_k = f_k d**3 / d_k**3 = f_k 2**(3k)`` (derived here: class mass f_k M realised by spheres of
    mass M (d_k/d)**3), so ``sum n_k d_k**3 = d**3`` to round-off.
    """
    t10 = _checked_t10(t10)
    parent_diameter = validation.positive("parent_diameter", parent_diameter)
    edges = halving_class_edges(class_count)
    numbers = np.empty(edges.size - 1)
    halving_numbers_into(parent_diameter, t10, edges, numbers)
    return numbers


def sauter_diameter(class_diameters, numbers) -> float:
    """Sauter diameter ``sum d_i**3 n_i / sum d_i**2 n_i`` (seed document)."""
    diameters = np.asarray(class_diameters, dtype=np.float64)
    counts = np.asarray(numbers, dtype=np.float64)
    if diameters.shape != counts.shape or diameters.ndim != 1 or diameters.size == 0:
        raise ValidationError(f"class_diameters (shape {diameters.shape}) and numbers (shape "
                              f"{counts.shape}) must be 1-d arrays of the same non-zero length")
    if not np.all(np.isfinite(diameters)) or np.any(diameters <= 0.0):
        raise ValidationError(f"class_diameters = {class_diameters!r} must be finite and > 0")
    if not np.all(np.isfinite(counts)) or np.any(counts < 0.0) or not np.any(counts > 0.0):
        raise ValidationError(f"numbers = {numbers!r} must be finite, >= 0 and not all 0")
    return float(np.sum(diameters ** 3 * counts) / np.sum(diameters ** 2 * counts))


@dataclass(frozen=True)
class HalvingClassPSD:
    """Unresolved fragment PSD of one broken parent in halving classes (see halving_class_psd)."""

    t10: float
    class_diameters: np.ndarray
    mass_fractions: np.ndarray
    numbers: np.ndarray
    sauter_diameter: float


def halving_class_psd(p, A, class_count, parent_diameter=1.0) -> HalvingClassPSD:
    """Halving-class PSD of a parent broken with probability p (t10 = A p / 100).

    ``numbers`` are per broken parent of diameter ``parent_diameter`` (default 1, i.e. numbers per
    unit parent, diameters as size ratios). For a fragmented particle ``d/2**K <= d_sauter <= d/2``.
    """
    t10, _, _ = breakage_indices(p, A)
    numbers = halving_class_numbers(parent_diameter, t10, class_count)
    diameters = halving_class_diameters(parent_diameter, class_count)
    return HalvingClassPSD(t10=t10, class_diameters=diameters,
                           mass_fractions=halving_class_mass_fractions(t10, class_count),
                           numbers=numbers, sauter_diameter=sauter_diameter(diameters, numbers))


# ---------------------------------------------------------------------------------------------
# Population PSD for output
# ---------------------------------------------------------------------------------------------
def log_spaced_class_edges(min_diameter, max_diameter, count) -> np.ndarray:
    """``count + 1`` logarithmically spaced diameter edges from min_diameter to max_diameter [m]."""
    min_diameter = validation.positive("min_diameter", min_diameter)
    max_diameter = validation.positive("max_diameter", max_diameter)
    if not max_diameter > min_diameter:
        raise ValidationError(f"max_diameter = {max_diameter!r} is out of range: must be > "
                              f"min_diameter = {min_diameter!r}")
    count = validation.integer_at_least("count", count, 1)
    return np.geomspace(min_diameter, max_diameter, count + 1)


def mass_histogram(diameters, masses, edges) -> np.ndarray:
    """Mass per diameter class [kg], classes [edges[i], edges[i+1]) (the last one closed).

    Particles outside [edges[0], edges[-1]] are not counted.
    """
    diameters = np.asarray(diameters, dtype=np.float64)
    masses = np.asarray(masses, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.float64)
    if diameters.shape != masses.shape or diameters.ndim != 1:
        raise ValidationError(f"diameters (shape {diameters.shape}) and masses (shape "
                              f"{masses.shape}) must be 1-d arrays of the same length")
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.isfinite(edges)) or np.any(
            np.diff(edges) <= 0.0):
        raise ValidationError(f"edges = {edges!r} must be at least two strictly increasing "
                              "finite numbers")
    if not np.all(np.isfinite(masses)) or np.any(masses < 0.0):
        raise ValidationError("masses must be finite and >= 0")
    histogram, _ = np.histogram(diameters, bins=edges, weights=masses)
    return histogram
