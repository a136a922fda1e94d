"""PNG plots of a run (matplotlib, Agg backend) and the particle size distribution (PSD) table.

PSD table layout (CSV, written by :class:`PSDTable`, read by :func:`read_psd_table`)::

    step,time,total_mass,mass_fraction_0.001_0.002,mass_fraction_0.002_0.004,mass_fraction_0.004_0.008
    0,0.0,1.25,0.0,0.0,1.0
    5000,0.05,1.25,0.01,0.24,0.75

* ``step`` (integer), ``time`` (simulation time) and ``total_mass`` (mass of all particles in
  the classes) come first;
* then one column per size class ``i`` named ``mass_fraction_<lower>_<upper>``, where
  ``<lower>`` and ``<upper>`` are the class edges written with Python's ``repr`` (so they read
  back exactly; class ``i`` holds sizes in ``[edges[i], edges[i + 1])``), in increasing order and
  contiguous (the upper edge of a class is the lower edge of the next);
* a row holds the mass fraction of each class, normalised by ``total_mass`` (each row sums to 1).

The unit and meaning of "size" (diameter or radius) are the caller's; the plots label the axis
with ``size_label``.  Every PNG is written atomically.
"""
from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from .. import validation
from ..errors import ValidationError
from .atomic import atomic_write
from .thermo import ThermoTable, read_thermo

__all__ = [
    "PSD_FRACTION_PREFIX", "PSDTable", "write_psd_table", "read_psd_table", "psd_column_names",
    "plot_thermo", "plot_psd", "plot_events", "plot_calibration", "plot_power",
    "power_columns", "POWER_SUFFIX",
]

#: Prefix of the class columns of a PSD table.
PSD_FRACTION_PREFIX = "mass_fraction_"
# units of the event table's columns, for the axis of `plot events`
EVENT_UNITS = {"time": "s", "diameter": "m", "x": "m", "y": "m", "z": "m", "damage": "J"}
#: Suffix of the wall power columns of a thermo table (``<wall>_power`` [W],
#: :meth:`fragdem.Simulation.wall_loads`).
POWER_SUFFIX = "_power"
_PSD_LEADING = ("step", "time", "total_mass")


# ----------------------------------------------------------------------------------------------
# PSD table


def _edges(value) -> np.ndarray:
    try:
        edges = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"edges = {value!r} must be a list of numbers") from None
    if edges.ndim != 1 or edges.size < 2:
        raise ValidationError(f"edges = {value!r} must list at least two class edges")
    if not np.all(np.isfinite(edges)) or np.any(edges < 0.0):
        raise ValidationError(f"edges = {value!r} must be finite sizes >= 0")
    if np.any(np.diff(edges) <= 0.0):
        raise ValidationError(f"edges = {value!r} must increase strictly")
    return edges


def psd_column_names(edges) -> list[str]:
    """Names of the columns of a PSD table with these class edges."""
    edges = _edges(edges)
    return list(_PSD_LEADING) + [f"{PSD_FRACTION_PREFIX}{float(lo)!r}_{float(hi)!r}"
                                 for lo, hi in zip(edges[:-1], edges[1:])]


def _psd_row(step, time, mass_per_class, classes: int) -> dict[str, object]:
    step = validation.integer_at_least("step", step, 0)
    time = validation.finite("time", time)
    try:
        mass = np.asarray(mass_per_class, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"mass_per_class = {mass_per_class!r} must be numbers") from None
    if mass.shape != (classes,):
        raise ValidationError(f"mass_per_class has shape {mass.shape}: must be ({classes},), "
                              f"one mass per size class")
    if not np.all(np.isfinite(mass)) or np.any(mass < 0.0):
        raise ValidationError("mass_per_class must hold finite masses >= 0")
    total = float(mass.sum())
    if not total > 0.0:
        raise ValidationError("mass_per_class sums to 0: the fractions are undefined")
    return {"step": step, "time": time, "total_mass": total, "fractions": mass / total}


class PSDTable:
    """Append-only PSD table (layout in the module docstring).

    ``PSDTable(path, edges)`` starts a new table; ``resume=True`` (with ``resume_step``)
    continues an existing one with the same edges, dropping rows after ``resume_step``.
    """

    def __init__(self, path: str | os.PathLike, edges, *, resume: bool = False,
                 resume_step: int | None = None, extra_columns: Sequence[str] = ()) -> None:
        self._edges = _edges(edges)
        self._names = psd_column_names(self._edges)
        # numeric columns after the classes (e.g. fragmentation_off: fragdem.clumps.tables)
        self._extra = tuple(extra_columns)
        self._table = ThermoTable(path, columns=[*self._names, *self._extra], resume=resume,
                                  resume_step=resume_step)

    @property
    def path(self) -> Path:
        return self._table.path

    @property
    def edges(self) -> np.ndarray:
        return self._edges.copy()

    def append(self, step: int, time: float, mass_per_class, extra=None) -> None:
        """Add the row of ``step`` at ``time``: ``mass_per_class`` (C,) is normalised to
        fractions; ``extra``: the values of the extra columns (a mapping)."""
        row = _psd_row(step, time, mass_per_class, len(self._edges) - 1)
        values: dict[str, object] = {"step": row["step"], "time": row["time"],
                                     "total_mass": row["total_mass"]}
        for name, fraction in zip(self._names[len(_PSD_LEADING):], row["fractions"]):
            values[name] = float(fraction)
        for name in self._extra:
            values[name] = extra[name]
        self._table.append(values)

    def close(self) -> None:
        self._table.close()

    def __enter__(self) -> PSDTable:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def write_psd_table(path: str | os.PathLike, edges, steps: Sequence[int], times: Sequence[float],
                    masses) -> Path:
    """Write a whole PSD table at once; ``masses`` has shape (T, C)."""
    masses = np.asarray(masses, dtype=np.float64)
    if len(steps) != len(times) or masses.ndim != 2 or masses.shape[0] != len(steps):
        raise ValidationError(f"steps ({len(steps)}), times ({len(times)}) and masses "
                              f"{masses.shape} must describe the same number of rows")
    with PSDTable(path, edges) as table:
        for step, time, mass in zip(steps, times, masses):
            table.append(step, time, mass)
    return Path(path)


def read_psd_table(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a PSD table: ``(times (T,), edges (C + 1,), fractions (T, C))``."""
    columns = read_thermo(path)
    names = list(columns)
    if names[:2] != ["step", "time"]:
        raise ValidationError(f"{str(path)!r} is not a PSD table: it must start with the "
                              f"columns step,time (found {names[:2]})")
    class_names = [name for name in names if name.startswith(PSD_FRACTION_PREFIX)]
    if not class_names:
        raise ValidationError(f"{str(path)!r} has no {PSD_FRACTION_PREFIX}<lower>_<upper> columns")
    edges: list[float] = []
    for name in class_names:
        parts = name[len(PSD_FRACTION_PREFIX):].split("_")
        try:
            lower, upper = (float(part) for part in parts)
        except ValueError:
            raise ValidationError(f"{str(path)!r}: column {name!r} must be named "
                                  f"{PSD_FRACTION_PREFIX}<lower>_<upper>") from None
        if not edges:
            edges.append(lower)
        elif lower != edges[-1]:
            raise ValidationError(f"{str(path)!r}: column {name!r} does not start at the upper "
                                  f"edge {validation.as_written(edges[-1])} of the previous class")
        edges.append(upper)
    edges_array = _edges(edges)
    times = columns["time"].astype(np.float64)
    fractions = np.column_stack([columns[name].astype(np.float64) for name in class_names]) \
        if len(times) else np.zeros((0, len(class_names)))
    return times, edges_array, fractions


# ----------------------------------------------------------------------------------------------
# plotting helpers


def _figure(rows: int = 1, height: float = 4.0) -> tuple[Figure, list]:
    figure = Figure(figsize=(7.0, height * rows), layout="constrained")
    FigureCanvasAgg(figure)
    axes = [figure.add_subplot(rows, 1, i + 1) for i in range(rows)]
    return figure, axes


def _save(figure: Figure, out_png: str | os.PathLike) -> Path:
    target = Path(out_png)
    if target.suffix.lower() != ".png":
        raise ValidationError(f"out_png = {str(out_png)!r} must end with '.png'")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120)
    with atomic_write(target, "wb") as handle:
        handle.write(buffer.getvalue())
    return target


def _no_data(axis, text: str) -> None:
    axis.text(0.5, 0.5, text, transform=axis.transAxes, ha="center", va="center")


# ----------------------------------------------------------------------------------------------
# plots


def plot_thermo(thermo_csv: str | os.PathLike, out_png: str | os.PathLike) -> Path:
    """Energies (every column whose name contains ``energy``, and their sum), the particle
    count and, when the table has wall power columns (``<wall>_power``), the power of each
    wall's drive over time, from a thermo table (:mod:`fragdem.io.thermo`)."""
    table = read_thermo(thermo_csv)
    if "time" not in table:
        raise ValidationError(f"{str(thermo_csv)!r} has no 'time' column: columns are "
                              f"{list(table)}")
    energies = [name for name in table if "energy" in name]
    if not energies:
        raise ValidationError(f"{str(thermo_csv)!r} has no energy column (a name containing "
                              f"'energy'): columns are {list(table)}")
    time = table["time"]
    has_count = "particles" in table
    powers = power_columns(table)
    figure, axes = _figure(1 + int(has_count) + int(bool(powers)), 3.2)
    axis = axes[0]
    for name in energies:
        axis.plot(time, table[name], label=name.replace("_", " "))
    if len(energies) > 1:
        axis.plot(time, np.sum([table[name] for name in energies], axis=0), "k--", label="total")
    axis.set_ylabel("energy [J]")
    axis.set_xlabel("time [s]")
    axis.legend(fontsize="small")
    axis.grid(True, alpha=0.3)
    if has_count:
        axes[1].plot(time, table["particles"], color="tab:green")
        axes[1].set_ylabel("particles")
        axes[1].set_xlabel("time [s]")
        axes[1].grid(True, alpha=0.3)
    if powers:
        _power_axis(axes[-1], time, table, powers, window=1)
    if len(time) == 0:
        _no_data(axis, "no rows yet")
    figure.suptitle(Path(thermo_csv).name)
    return _save(figure, out_png)


def power_columns(table) -> list[str]:
    """The wall power columns (``<wall>_power``) of a thermo table, in table order."""
    return [name for name in table if name.endswith(POWER_SUFFIX) and len(name) > len(POWER_SUFFIX)]


def _running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Centred running mean over ``window`` rows (shorter at the ends); NaN rows are skipped."""
    if window <= 1 or values.size == 0:
        return values
    finite = np.isfinite(values)
    kernel = np.ones(window)
    total = np.convolve(np.where(finite, values, 0.0), kernel, mode="same")
    count = np.convolve(finite.astype(float), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1.0), np.nan)


def _power_axis(axis, time, table, columns, window: int) -> None:
    for k, name in enumerate(columns):
        values = np.asarray(table[name], dtype=np.float64)
        label = name[:-len(POWER_SUFFIX)].replace("_", " ")
        mean = float(np.nanmean(values)) if np.any(np.isfinite(values)) else math.nan
        colour = f"C{k % 10}"
        if window > 1:
            axis.plot(time, values, color=colour, alpha=0.25, lw=0.8)
            axis.plot(time, _running_mean(values, window), color=colour,
                      label=f"{label} (mean {mean:.4g} W; running mean of {window} rows)")
        else:
            axis.plot(time, values, color=colour, label=f"{label} (mean {mean:.4g} W)")
    axis.axhline(0.0, color="0.5", lw=0.8)
    axis.set_ylabel("power of the wall drive [W]")
    axis.set_xlabel("time [s]")
    axis.legend(fontsize="small")
    axis.grid(True, alpha=0.3)


def plot_power(thermo_csv: str | os.PathLike, out_png: str | os.PathLike, *,
               window: int | None = None) -> Path:
    """Power the drive of each wall delivers to the particles over time (the ``<wall>_power``
    columns [W] of a thermo table; for a rotating mill -torque . omega), with a running mean over
    ``window`` rows (default: about a twentieth of the rows), and below it the energy each wall
    has delivered since the first row [J] (trapezoidal integral of the power over time).

    The power columns are written when walls move or mesh walls exist, or with
    ``ThermoWriter(wall_loads=True)``; a table without them is refused with a message."""
    table = read_thermo(thermo_csv)
    if "time" not in table:
        raise ValidationError(f"{str(thermo_csv)!r} has no 'time' column: columns are "
                              f"{list(table)}")
    columns = power_columns(table)
    if not columns:
        raise ValidationError(
            f"{str(thermo_csv)!r} has no wall power column (a name ending in '{POWER_SUFFIX}', "
            "e.g. mesh_drum_power): the thermo table has wall load columns only when walls move "
            "or mesh walls exist, or with ThermoWriter(wall_loads=True); columns are "
            f"{list(table)}")
    time = np.asarray(table["time"], dtype=np.float64)
    rows = len(time)
    if window is None:
        window = max(1, rows // 20)
    window = validation.integer_at_least("window", window, 1)
    figure, (axis, energy_axis) = _figure(2, 3.2)
    _power_axis(axis, time, table, columns, window)
    for k, name in enumerate(columns):
        values = np.nan_to_num(np.asarray(table[name], dtype=np.float64))
        energy = np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1])
                                                  * np.diff(time))]) if rows else values
        energy_axis.plot(time, energy, color=f"C{k % 10}",
                         label=name[:-len(POWER_SUFFIX)].replace("_", " "))
    energy_axis.set_ylabel("energy delivered [J]")
    energy_axis.set_xlabel("time [s]")
    energy_axis.legend(fontsize="small")
    energy_axis.grid(True, alpha=0.3)
    if rows == 0:
        _no_data(axis, "no rows yet")
    figure.suptitle(f"{Path(thermo_csv).name}: wall power")
    return _save(figure, out_png)


def plot_psd(psd_csv: str | os.PathLike, out_png: str | os.PathLike, *,
             size_label: str = "particle size [m]", max_curves: int = 40) -> Path:
    """Cumulative mass fraction finer than a size versus size (log x), one curve per saved time
    (at most ``max_curves``, evenly picked, first and last included), coloured by time."""
    max_curves = validation.integer_at_least("max_curves", max_curves, 1)
    times, edges, fractions = read_psd_table(psd_csv)
    figure, (axis,) = _figure(1, 4.5)
    cumulative = np.concatenate([np.zeros((len(times), 1)), np.cumsum(fractions, axis=1)], axis=1)
    sizes = edges
    if sizes[0] == 0.0:  # no place for size 0 on a log axis
        sizes, cumulative = sizes[1:], cumulative[:, 1:]
    if len(times) == 0:
        _no_data(axis, "no rows yet")
    else:
        picked = np.unique(np.linspace(0, len(times) - 1, min(max_curves, len(times)))
                           .round().astype(int))
        norm = Normalize(vmin=float(times.min()), vmax=float(times.max())
                         if times.max() > times.min() else float(times.min()) + 1.0)
        mappable = ScalarMappable(norm=norm, cmap="viridis")
        for index in picked:
            axis.plot(sizes, cumulative[index], marker=".", color=mappable.to_rgba(times[index]))
        figure.colorbar(mappable, ax=axis, label="time [s]")
    axis.set_xscale("log")
    axis.set_xlim(float(sizes[0]), float(sizes[-1]))
    axis.set_ylim(-0.02, 1.02)
    axis.set_xlabel(size_label)
    axis.set_ylabel("cumulative mass fraction finer")
    axis.grid(True, which="both", alpha=0.3)
    axis.set_title("particle size distribution")
    return _save(figure, out_png)


def _read_event_column(path: Path, column: str | None) -> tuple[str, np.ndarray]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValidationError(f"events_csv = {str(path)!r}: no such file") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise ValidationError(f"{str(path)!r} has no header line")
    if not text.endswith(("\n", "\r")) and len(rows) > 1:
        rows.pop()  # incomplete last line of a writer that was killed
    header = [name.strip() for name in rows[0]]
    if column is None:
        column = "time" if "time" in header else "step" if "step" in header else None
        if column is None:
            raise ValidationError(f"{str(path)!r} needs a 'time' or 'step' column: columns are "
                                  f"{header}")
    elif column not in header:
        raise ValidationError(f"column = {column!r} is not in {str(path)!r}: columns are "
                              f"{header}{validation.suggestion(column, header)}")
    j = header.index(column)
    # a table of a run with clumps has a kind column: only the rows of kind breakage are
    # events (fragdem.clumps.tables)
    kind = header.index("kind") if "kind" in header else None
    values = []
    for number, row in enumerate(rows[1:], start=2):
        if not row or (kind is not None and len(row) > kind and row[kind] != "breakage"):
            continue
        try:
            values.append(float(row[j]))
        except (IndexError, ValueError):
            raise ValidationError(f"{str(path)!r} line {number}: column {column!r} must hold a "
                                  f"number") from None
    return column, np.array(values, dtype=np.float64)


def plot_events(events_csv: str | os.PathLike, out_png: str | os.PathLike, *,
                column: str | None = None, bins: int | None = None,
                interval: float | None = None) -> Path:
    """Histogram of breakage events per interval of ``time`` (or ``step``).

    ``events_csv`` has one line per event and a ``time`` or ``step`` column (``column`` picks
    one; by default ``time`` if present).  The intervals are ``interval`` wide, or ``bins``
    equal intervals over the range of the events (default: about the square root of the number
    of events, between 10 and 50).
    """
    column, values = _read_event_column(Path(events_csv), column)
    if bins is not None and interval is not None:
        raise ValidationError("give bins or interval, not both")
    figure, (axis,) = _figure(1, 4.0)
    if values.size == 0:
        _no_data(axis, "no breakage events")
    else:
        low, high = float(values.min()), float(values.max())
        if interval is not None:
            width = validation.positive("interval", interval)
            count = max(1, math.ceil((high - low) / width) + (1 if high == low else 0))
            edges = low + width * np.arange(count + 1)
            if edges[-1] <= high:
                edges = np.append(edges, edges[-1] + width)
        else:
            if bins is None:
                bins = min(50, max(10, round(math.sqrt(values.size))))
            bins = validation.integer_at_least("bins", bins, 1)
            if high == low:
                low, high = low - 0.5, high + 0.5
            edges = np.linspace(low, high, bins + 1)
        counts, edges = np.histogram(values, bins=edges)
        axis.stairs(counts, edges, fill=True, alpha=0.7, color="tab:red")
        unit = EVENT_UNITS.get(column, "")
        axis.set_title(f"{values.size} breakage events, interval {edges[1] - edges[0]:.4g}"
                       f"{' ' + unit if unit else ''}")
    axis.set_xlabel(f"{column} [{EVENT_UNITS[column]}]" if column in EVENT_UNITS else column)
    axis.set_ylabel("breakage events per interval")
    axis.grid(True, alpha=0.3)
    return _save(figure, out_png)


def _vector(name: str, value) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a list of numbers") from None
    if array.ndim != 1 or not np.all(np.isfinite(array)):
        raise ValidationError(f"{name} must be a one-dimensional list of finite numbers")
    return array


def plot_calibration(energies, probabilities, fit_curve_x, fit_curve_y,
                     out_png: str | os.PathLike, *, log_x: bool | None = None,
                     xlabel: str = "impact energy", title: str = "breakage probability") -> Path:
    """Measured breakage probability against energy (points) with the fitted curve (line).

    ``log_x=None`` uses a log energy axis when all energies are > 0.
    """
    energies, probabilities = _vector("energies", energies), _vector("probabilities", probabilities)
    curve_x, curve_y = _vector("fit_curve_x", fit_curve_x), _vector("fit_curve_y", fit_curve_y)
    if energies.shape != probabilities.shape:
        raise ValidationError(f"energies ({energies.size}) and probabilities "
                              f"({probabilities.size}) must have the same length")
    if curve_x.shape != curve_y.shape:
        raise ValidationError(f"fit_curve_x ({curve_x.size}) and fit_curve_y ({curve_y.size}) "
                              f"must have the same length")
    if np.any((probabilities < 0.0) | (probabilities > 1.0)):
        raise ValidationError("probabilities must lie in [0, 1]")
    if log_x is None:
        xs = np.concatenate([energies, curve_x])
        log_x = bool(xs.size) and bool(np.all(xs > 0.0))
    figure, (axis,) = _figure(1, 4.5)
    axis.plot(energies, probabilities, "o", label="measured")
    order = np.argsort(curve_x, kind="stable")
    axis.plot(curve_x[order], curve_y[order], "-", label="fit")
    if log_x:
        axis.set_xscale("log")
    axis.set_ylim(-0.02, 1.02)
    axis.set_xlabel(xlabel)
    axis.set_ylabel("breakage probability")
    axis.set_title(title)
    axis.legend()
    axis.grid(True, which="both", alpha=0.3)
    return _save(figure, out_png)
