"""What the translators collect while they read a deck, and the notes of the conversion.

The translators (one module per family of commands) read the commands in order and record
what the deck sets up in a :class:`Conversion`: the atom types and their properties, the
contact model, regions, walls, meshes, particle templates and distributions, insertions,
motions and the runs. :mod:`fragdem.convert.assemble` turns it into a case.

Time in a deck is counted in steps; ``step`` is the step the commands are read at (the sum of
the ``run`` commands before them), so a fix defined after ``run 1000`` starts at step 1000 and
an ``unfix`` ends it at the step it is read at.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .deck import Command, DeckError

__all__ = ["Conversion", "Note", "Fix", "NOTE_KINDS", "number", "integer"]

#: kinds of note: a command (or part) with no counterpart; one translated with a difference
#: said in the note; one with no effect on the result (output formatting, MPI layout)
NOTE_KINDS = ("untranslated", "approximated", "ignored")


@dataclass(frozen=True)
class Note:
    line: int
    command: str
    effect: str          # what the command does in LIGGGHTS, and what the case does instead
    kind: str = "untranslated"

    def as_dict(self) -> dict:
        return {"line": self.line, "command": self.command, "kind": self.kind,
                "effect": self.effect}


@dataclass
class Fix:
    """A fix of the deck: its style, the command and the steps it is active in."""

    id: str
    style: str
    command: Command
    start_step: int
    end_step: int | None = None            # set by unfix
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Conversion:
    deck: Path
    step: int = 0                            # the step the commands are read at
    timestep: float | None = None
    timestep_line: int | None = None
    type_count: int | None = None
    domain: dict | None = None               # lower, upper (from create_box / read_data)
    boundary: tuple[str, str, str] = ("f", "f", "f")
    regions: dict[str, dict] = field(default_factory=dict)
    properties: dict[str, tuple[str, Any, int]] = field(default_factory=dict)  # name: (scope,
    #                                          values, line)
    pair_model: dict[str, Any] | None = None  # slot names and settings of pair_style gran
    pair_line: int = 0
    fixes: dict[str, Fix] = field(default_factory=dict)
    removed_fixes: list[Fix] = field(default_factory=list)
    gravity: list[float] | None = None
    skin: float | None = None
    sort_every: int | None = None
    thermo_every: int | None = None
    vtk_every: int | None = None
    checkpoint_every: int | None = None
    particle_tables: list[dict] = field(default_factory=list)   # read_data, create_atoms
    lattice: dict | None = None              # the last lattice command (create_atoms)
    groups: dict[str, set] = field(default_factory=dict)   # name -> (table, row) indices
    integration_groups: list[str] = field(default_factory=list)   # groups of fix nve/sphere
    initial_overlap: float = 0.0    # the largest overlap of their atoms (fraction of a radius)
    type_densities: dict[int, set] = field(default_factory=dict)
    notes: list[Note] = field(default_factory=list)
    runs: int = 0
    variables: Any = None                    # fragdem.convert.deck.Variables
    files: dict[str, Path] = field(default_factory=dict)   # copies to make: name in the case
    #                                          folder -> source file

    def note(self, command: Command, effect: str, kind: str = "untranslated"):
        assert kind in NOTE_KINDS, kind
        self.notes.append(Note(command.line, " ".join(command.text.split()), effect, kind))

    @property
    def time(self) -> float:
        return self.step * (self.timestep or 0.0)

    def active(self, *styles: str) -> list[Fix]:
        """The fixes of these styles ever defined (removed ones included), in deck order."""
        every = sorted(list(self.fixes.values()) + self.removed_fixes,
                       key=lambda fix: fix.command.line)
        return [fix for fix in every if not styles or fix.style in styles]

    def fix(self, fix_id: str, command: Command, what: str) -> Fix:
        if fix_id not in self.fixes:
            raise DeckError(f"{command.where}: {what} {fix_id!r} is not defined before this "
                            f"command (defined fixes: {sorted(self.fixes)})")
        return self.fixes[fix_id]


def number(conversion_or_variables, word: str, command: Command, what: str) -> float:
    """A number of a command, or ``v_name`` (the variable's value now)."""
    variables = getattr(conversion_or_variables, "variables", conversion_or_variables)
    if word.startswith("v_"):
        return variables.number(word[2:], command.where)
    try:
        return float(word)
    except ValueError:
        raise DeckError(f"{command.where}: {what} = {word!r} is not a number: "
                        f"{command.text!r}") from None


def integer(conversion_or_variables, word: str, command: Command, what: str) -> int:
    value = number(conversion_or_variables, word, command, what)
    if value != int(value):
        raise DeckError(f"{command.where}: {what} = {word!r} must be a whole number: "
                        f"{command.text!r}")
    return int(value)
