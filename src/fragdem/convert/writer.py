"""Writing a converted deck: ``DIR/case.toml``, the meshes it uses in ``DIR/meshes/`` and the
particle tables of ``read_data`` beside it, all referred to by paths relative to ``DIR``.

The TOML is written with tomlkit: top-level tables and arrays of tables, vectors on one line,
and the small tables of an entry (a region, a size distribution, a motion) inline. The case's ``[conversion]`` table names the deck and lists
every note (line, command, kind, effect); the commands that were not translated or were
translated with a difference are also written as comments at the top, where a reader of the
file sees them first.
"""
from __future__ import annotations

import csv
import shutil
from pathlib import Path

import tomlkit

from ..errors import ValidationError
from .assemble import material_name
from .state import Conversion, Note

__all__ = ["write_case", "case_text", "unique_notes"]

TABLE_COLUMNS = ("x", "y", "z", "diameter", "vx", "vy", "vz", "wx", "wy", "wz", "material")


def unique_notes(notes: list[Note]) -> list[Note]:
    """The notes in line order, each once."""
    seen, result = set(), []
    for note in sorted(notes, key=lambda note: note.line):
        key = (note.line, note.command, note.effect)
        if key not in seen:
            seen.add(key)
            result.append(note)
    return result


def case_text(case: dict, deck: Path, notes: list[Note]) -> str:
    """The TOML text of a converted case, with its [conversion] table and the header
    comments."""
    document = dict(case)
    document["conversion"] = {"source": deck.name,
                              "notes": [note.as_dict() for note in notes]}
    lines = [f"# fragdem case converted from the LIGGGHTS deck {deck.name} "
             "(fragdem convert).",
             "# The [conversion] table at the end lists every command that was not translated "
             "or was",
             "# translated with a difference; fragdem run prints them when it starts."]
    shown = [note for note in notes if note.kind != "ignored"]
    if shown:
        lines.append("#")
        for note in shown:
            lines.append(f"# line {note.line} ({note.kind}): {note.command}")
            lines.append(f"#     {note.effect}")
    return "\n".join(lines) + "\n\n" + tomlkit.dumps(_document(document))


def _inline(value):
    """A mapping as an inline table (its own mappings too)."""
    if isinstance(value, dict):
        table = tomlkit.inline_table()
        for key, item in value.items():
            if item is not None:
                table[key] = _inline(item)
        return table
    if isinstance(value, list):
        return [_inline(item) for item in value]
    return value


def _entry(entry: dict, inline_below: bool = True):
    """One table: its mappings inline (``insert`` stays a table whose own mappings are
    inline, as [particles.insert] with region = {...})."""
    table = tomlkit.table()
    for key, value in entry.items():
        if value is None:
            continue
        if isinstance(value, dict) and key == "insert":
            table[key] = _entry(value)
        elif isinstance(value, dict):
            table[key] = _inline(value) if inline_below else _entry(value)
        elif key == "transforms":
            table[key] = _inline(value)     # [{move = [..]}, {scale = f}, ...]
        elif isinstance(value, list) and value and all(isinstance(item, dict) for item in value):
            array = tomlkit.aot()
            for item in value:
                array.append(_entry(item))
            table[key] = array
        else:
            table[key] = _inline(value)
    return table


def _document(case: dict):
    document = tomlkit.document()
    for key, value in case.items():
        if isinstance(value, list):
            array = tomlkit.aot()
            for item in value:
                array.append(_entry(item))
            document[key] = array
        else:
            document[key] = _entry(value)
    return document


def write_case(case: dict, conversion: Conversion, directory: Path) -> Path:
    """Write the case, its meshes and its particle tables into ``directory``; returns the
    path of ``case.toml``."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        for name, source in conversion.files.items():
            target = directory / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
        for table in conversion.particle_tables:
            with open(directory / f"{table['name']}.csv", "w", encoding="utf-8",
                      newline="") as handle:
                writer = csv.writer(handle)
                writer.writerow(TABLE_COLUMNS)
                for row in table["rows"]:
                    writer.writerow([repr(float(row[key])) for key in TABLE_COLUMNS[:-1]]
                                    + [material_name(row["type"])])
        target = directory / "case.toml"
        target.write_text(case_text(case, conversion.deck, unique_notes(conversion.notes)),
                          encoding="utf-8")
    except OSError as error:
        raise ValidationError(f"output folder {str(directory)!r} cannot be written: "
                              f"{error.strerror or error}") from None
    return target
