"""``fragdem convert``: a LIGGGHTS input deck turned into a fragdem case file.

    from fragdem.convert import convert_deck
    result = convert_deck("in.packing", "packing_case")    # writes packing_case/case.toml
    result.case_path, result.notes

The deck is read command by command (:mod:`.deck`: comments, ``&`` continuations,
``include``, variables and their substitution); each command goes to the translator of its
family (:mod:`.domain`, :mod:`.contact`, :mod:`.walls`, :mod:`.particles`, :mod:`.control`);
:mod:`.assemble` makes the case mapping and :mod:`.writer` writes it with the meshes and
particle tables it uses. Every command that is not translated, or is translated with a
difference, becomes a note with its line number and what it would have done; the case's
``[conversion]`` table keeps them and ``fragdem run`` prints them. A deck is refused (a
:class:`DeckError` naming the line) only where the rest would not mean the same: other units
or atom styles, a normal or tangential model fragdem does not have, no time step, no run, no
particles.

A case runs once: the deck's runs add up to the case's steps. Changes between runs are kept
where the case has a key for them (the start and end times of feeds and mesh motions) and
noted where it has not (a new time step, walls added or removed later, a second motion of one
mesh).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from . import contact, control, domain, lattice, particles, walls
from .assemble import assemble
from .deck import Command, DeckError, Variables, logical_lines, split_words
from .state import Conversion, Fix, Note
from .writer import case_text, unique_notes, write_case

__all__ = ["convert_deck", "read_deck", "ConversionResult", "DeckError", "Note", "COMMANDS",
           "FIXES"]

#: translators of the commands, by name
COMMANDS = {
    "units": domain.units, "atom_style": domain.atom_style, "boundary": domain.boundary,
    "region": domain.region, "create_box": domain.create_box, "timestep": domain.timestep,
    "neighbor": domain.neighbor, "atom_modify": domain.atom_modify,
    "pair_style": contact.pair_style, "pair_coeff": contact.pair_coeff,
    "read_data": particles.read_data, "lattice": lattice.lattice,
    "create_atoms": lattice.create_atoms, "set": lattice.set_, "group": lattice.group,
    "run": control.run, "unfix": control.unfix,
    "thermo": control.thermo, "dump": control.dump, "restart": control.restart,
    **{name: control.ignored for name in control.NO_EFFECT if name != "variable"},
}
#: translators of the fixes, by style
FIXES = {
    "property/global": contact.property_global, "gravity": domain.gravity,
    "mesh/surface": walls.mesh_surface, "mesh/surface/planar": walls.mesh_surface,
    "mesh/surface/stress": walls.mesh_surface, "wall/gran": walls.wall_gran,
    "move/mesh": walls.move_mesh, "particletemplate/sphere": particles.template,
    "particledistribution/discrete": particles.distribution,
    "particledistribution/discrete/massbased": particles.distribution,
    "particledistribution/discrete/numberbased": particles.distribution,
    "insert/pack": particles.insert, "insert/stream": particles.insert,
    "insert/rate/region": particles.insert, "nve/sphere": control.integrate,
    **{style: control.ignored_fix for style in control.NO_EFFECT_FIXES},
}
#: commands of the input language that fragdem convert does not follow
FLOW = ("jump", "next", "if", "loop", "python", "shell", "partition")


@dataclass
class ConversionResult:
    case: dict                  # the case mapping (as parse_case takes it)
    notes: list[Note]           # every note, in line order
    case_path: Path | None      # DIR/case.toml, when written
    conversion: Conversion

    @property
    def untranslated(self) -> list[Note]:
        return [note for note in self.notes if note.kind == "untranslated"]

    @property
    def approximated(self) -> list[Note]:
        return [note for note in self.notes if note.kind == "approximated"]

    def text(self) -> str:
        """The case.toml text."""
        return case_text(self.case, self.conversion.deck, self.notes)


def _translate(conversion: Conversion, command: Command):
    name = command.name
    if name == "variable":
        note = conversion.variables.define(command)
        if note:
            conversion.note(command, *note)
        return
    if name == "fix":
        if len(command.words) < 4:
            raise DeckError(f"{command.where}: fix needs ID group style: {command.text!r}")
        handler = FIXES.get(command.style())
        if command.style() == "pour":
            raise contact.not_liggghts_3(command, "fix pour", 'Invalid fix style: "pour"')
        if handler is None:
            conversion.note(command, f"fix {command.style()} has no counterpart in fragdem: "
                            "its effect is missing from the case")
            # (kept, so that its unfix is known)
            conversion.fixes[command.words[1]] = Fix(command.words[1], command.style(),
                                                     command, conversion.step)
            return
        handler(conversion, command)
        return
    handler = COMMANDS.get(name)
    if handler is None:
        what = "the input language's control flow is not followed" if name in FLOW else \
            "no counterpart in fragdem: its effect is missing from the case"
        conversion.note(command, f"{name}: {what}")
        return
    handler(conversion, command)


def read_deck(path: str | os.PathLike) -> Conversion:
    """Read and translate the commands of a deck (not yet a case: see :func:`convert_deck`)."""
    deck = Path(path)
    if not deck.is_file():
        raise DeckError(f"deck {str(deck)!r} does not exist")
    conversion = Conversion(deck=deck)
    conversion.variables = Variables({"step": 0.0, "time": 0.0, "elapsed": 0.0, "dt": 0.0})
    queue = list(logical_lines(deck))
    depth = 0
    while queue:
        file, line, text = queue.pop(0)
        where = f"{file}:{line}"
        substituted = conversion.variables.substitute(text, where)
        command = Command(file, line, split_words(substituted), text)
        if not command.words:
            continue
        if command.name == "include":
            depth += 1
            if depth > 50:
                raise DeckError(f"{where}: include nests too deeply")
            if len(command.words) < 2:
                raise DeckError(f"{where}: include needs a file name")
            queue = list(logical_lines(deck.parent / command.words[1])) + queue
            continue
        try:
            _translate(conversion, command)
        except DeckError:
            raise
        except (IndexError, ValueError) as error:
            raise DeckError(f"{where}: {command.text!r} cannot be read ({error})") from None
    return conversion


def convert_deck(path: str | os.PathLike,
                 output_dir: str | os.PathLike | None = None) -> ConversionResult:
    """Convert the LIGGGHTS deck ``path``; with ``output_dir``, write ``case.toml`` (and the
    meshes and particle tables it uses) there."""
    conversion = read_deck(path)
    case = assemble(conversion)
    notes = unique_notes(conversion.notes)
    case_path = None
    if output_dir is not None:
        case_path = write_case(case, conversion, Path(output_dir))
    return ConversionResult(case, notes, case_path, conversion)
