"""The thermo table: one CSV line of global quantities every few steps.

Layout (plain CSV, ``,`` separated, ``\\n`` line ends, UTF-8)::

    step,time,particles,contacts,kinetic_energy_translational,kinetic_energy_rotational,max_overlap_ratio,deep_contacts,inserted_mass,inserted_count,removed_mass,removed_count,wall_time
    0,0.0,1000,0,0.0,0.0,0.0,0,0.0,0,0.0,0,0.0123
    100,1e-05,1000,2450,0.0123456789012345,1.2e-07,0.0031,0,0.0,0,0.0,0,1.52

* the first line is the header: the columns given at construction (default
  :data:`DEFAULT_COLUMNS`) followed by any ``extra_columns``;
* every further line is one row; integers are written as integers, floats with ``repr`` (full
  double precision, ``nan``/``inf`` allowed), booleans as 0/1; text is not allowed.

Rows are appended, flushed and ``fsync``-ed one by one (they are rare), so a killed run loses at
most the line being written; :func:`read_thermo` and resuming ignore such an incomplete last
line.  Resuming (``resume=True``) keeps the header, drops the rows after ``resume_step``
(rewriting the file atomically) and appends after them.
"""
from __future__ import annotations

import numbers
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from .. import validation
from ..errors import ValidationError
from .atomic import atomic_write

__all__ = ["DEFAULT_COLUMNS", "ThermoTable", "read_thermo", "format_value"]

#: Columns of a thermo table unless others are given.
DEFAULT_COLUMNS: tuple[str, ...] = (
    "step", "time", "particles", "contacts", "kinetic_energy_translational",
    "kinetic_energy_rotational", "max_overlap_ratio", "deep_contacts", "inserted_mass",
    "inserted_count", "removed_mass", "removed_count", "wall_time",
)
# inserted_mass [kg] / inserted_count: particles the feeds inserted since the start (cumulative);
# removed_mass [kg] / removed_count: particles removed on leaving the domain (cumulative)

_FORBIDDEN_IN_NAMES = set(',"\'\r\n\t')


def _column_names(columns: Iterable[str]) -> tuple[str, ...]:
    if isinstance(columns, str):
        raise ValidationError(f"columns = {columns!r} must be a list of column names")
    names = tuple(columns)
    for name in names:
        if not isinstance(name, str) or not name or name != name.strip() \
                or _FORBIDDEN_IN_NAMES & set(name):
            raise ValidationError(f"column name {name!r} must be a non-empty string without "
                                  f"commas, quotes, tabs, line breaks or surrounding spaces")
    seen = set()
    for name in names:
        if name in seen:
            raise ValidationError(f"column name {name!r} is given twice")
        seen.add(name)
    if not names:
        raise ValidationError("columns = () must name at least one column")
    return names


def format_value(name: str, value) -> str:
    """Text of one cell: integers exactly, floats with ``repr`` (round-trips exactly)."""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "biuf":
        return format_value(name, value.item())
    raise ValidationError(f"column {name!r} = {value!r} must be a real number")


def _split(line: str) -> list[str]:
    return [cell.strip() for cell in line.split(",")]


def _read_lines(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a table; an incomplete last line (killed writer) is dropped."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValidationError(f"path = {str(path)!r}: no such file") from None
    lines = text.split("\n")
    complete = text.endswith("\n")
    if complete:
        lines.pop()  # the empty string after the final line break
    if not lines or (len(lines) == 1 and not complete):
        raise ValidationError(f"{str(path)!r} has no complete header line")
    header = _split(lines[0])
    rows = [_split(line) for line in lines[1:]]
    if rows and not complete:
        rows.pop()  # the writer was killed in the middle of this line
    for number, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise ValidationError(f"{str(path)!r} line {number} has {len(row)} values: the "
                                  f"header has {len(header)} columns")
    return header, rows


def _parse_cell(path: Path, column: str, text: str, line: int) -> float | int:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise ValidationError(f"{str(path)!r} line {line}, column {column!r}: {text!r} is not a "
                              f"number") from None


def read_thermo(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a table written by :class:`ThermoTable` (or any numeric CSV with a header).

    Returns one array per column, in header order: int64 when every value of the column is an
    integer, float64 otherwise (also for a table without rows).
    """
    path = Path(path)
    header, rows = _read_lines(path)
    _column_names(header)
    result: dict[str, np.ndarray] = {}
    for j, column in enumerate(header):
        values = [_parse_cell(path, column, row[j], i) for i, row in enumerate(rows, start=2)]
        if values and all(isinstance(v, int) for v in values):
            result[column] = np.array(values, dtype=np.int64)
        else:
            result[column] = np.array(values, dtype=np.float64)
    return result


class ThermoTable:
    """Append-only CSV table of global quantities (see the module docstring for the layout).

    ``ThermoTable(path)`` starts a new table (an existing file is replaced atomically by the
    header).  ``ThermoTable(path, resume=True, resume_step=s)`` continues an existing table: its
    header must equal the requested columns, rows with ``step > s`` are dropped (all rows are
    kept when ``resume_step`` is None) and new rows are appended; without an existing file it
    starts a new one.  Use it as a context manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike, columns: Sequence[str] | None = None,
                 extra_columns: Sequence[str] = (), *, resume: bool = False,
                 resume_step: int | None = None) -> None:
        base = DEFAULT_COLUMNS if columns is None else columns
        self._columns = _column_names(list(base) + list(extra_columns))
        self._path = Path(path)
        if resume_step is not None:
            if not resume:
                raise ValidationError(f"resume_step = {resume_step!r} needs resume=True")
            resume_step = validation.integer_at_least("resume_step", resume_step, 0)
            if "step" not in self._columns:
                raise ValidationError("resume_step needs a 'step' column; columns are "
                                      f"{list(self._columns)}")
        if resume and self._path.exists():
            self._resume(resume_step)
        else:
            self._rewrite([])
        self._handle = open(self._path, "a", encoding="utf-8", newline="\n")

    @property
    def path(self) -> Path:
        return self._path

    @property
    def columns(self) -> tuple[str, ...]:
        return self._columns

    def _rewrite(self, rows: list[list[str]]) -> None:
        with atomic_write(self._path, "w", newline="\n") as handle:
            handle.write(",".join(self._columns) + "\n")
            for row in rows:
                handle.write(",".join(row) + "\n")

    def _resume(self, resume_step: int | None) -> None:
        header, rows = _read_lines(self._path)
        if tuple(header) != self._columns:
            raise ValidationError(f"cannot resume {str(self._path)!r}: its columns {header} "
                                  f"differ from the requested columns {list(self._columns)}")
        if resume_step is not None:
            j = self._columns.index("step")
            kept = []
            for number, row in enumerate(rows, start=2):
                step = _parse_cell(self._path, "step", row[j], number)
                if step <= resume_step:
                    kept.append(row)
            rows = kept
        self._rewrite(rows)

    def append(self, row: Mapping[str, object]) -> None:
        """Write one row (a value for every column, no others), flush it and ``fsync`` it."""
        if self._handle is None:
            raise ValidationError(f"the table {str(self._path)!r} is closed")
        if not isinstance(row, Mapping):
            raise ValidationError(f"row = {row!r} must be a mapping of column name to value")
        unknown = [name for name in row if name not in self._columns]
        if unknown:
            hints = "".join(validation.suggestion(str(name), self._columns) for name in unknown)
            raise ValidationError(f"row has unknown columns {unknown}{hints}: the columns are "
                                  f"{list(self._columns)}")
        missing = [name for name in self._columns if name not in row]
        if missing:
            raise ValidationError(f"row misses the columns {missing}")
        line = ",".join(format_value(name, row[name]) for name in self._columns)
        self._handle.write(line + "\n")
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> ThermoTable:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - safety net only
        handle = getattr(self, "_handle", None)
        if handle is not None:
            handle.close()

