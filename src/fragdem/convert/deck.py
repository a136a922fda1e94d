"""Reading a LIGGGHTS input deck: logical lines, words, variables and their substitution.

As the LIGGGHTS (LAMMPS) input parser does: ``#`` starts a comment outside quotes; a line whose
last character (comments removed) is ``&`` continues on the next line; ``include FILE`` reads
another deck in place. When a command is read, ``${name}`` and ``$x`` (a one-letter name) are
replaced by the variable's value and ``$(formula)`` by the formula's value, except inside single
or double quotes; words in single or double quotes are one word. ``variable NAME STYLE ...`` defines a variable: ``equal`` (a
formula, evaluated when used: :mod:`fragdem.convert.expressions`), ``index``, ``loop``,
``world``, ``universe``, ``uloop`` (the first value; ``next`` and ``jump`` loops are not
followed), ``string``, ``format``-free ``internal``; ``delete`` removes one. ``atom`` style and
the others are kept as known but cannot be evaluated.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import ValidationError
from .expressions import ExpressionError, evaluate

__all__ = ["Command", "DeckError", "Variables", "logical_lines", "split_words"]


class DeckError(ValidationError):
    """A deck that cannot be read or converted: the message names the file and line."""


@dataclass(frozen=True)
class Command:
    """One command of a deck: where it starts, its words after substitution, and its text as
    written (continuation lines joined, comment removed)."""

    file: str
    line: int
    words: tuple[str, ...]
    text: str

    @property
    def name(self) -> str:
        return self.words[0] if self.words else ""

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"

    def style(self) -> str:
        """``fix ID group STYLE`` -> STYLE; other commands: their name."""
        return self.words[3] if self.name == "fix" and len(self.words) > 3 else self.name


def _strip_comment(line: str) -> str:
    quote = None
    for position, character in enumerate(line):
        if quote:
            if character == quote:
                quote = None
        elif character in "\"'":
            quote = character
        elif character == "#":
            return line[:position]
    return line


def logical_lines(path: Path, _depth: int = 0) -> list[tuple[str, int, str]]:
    """(file name, first line number, text) of each logical line of a deck: comments removed,
    ``&`` continuations joined, blank lines skipped (``include`` is followed by the
    converter, which calls this again)."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as error:
        raise DeckError(f"deck {str(path)!r} cannot be read: {error.strerror or error}") \
            from None
    lines = []
    pending, start = "", 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw).rstrip()
        if not pending:
            start = number
        if line.endswith("&"):
            pending += line[:-1] + " "
            continue
        line = pending + line
        pending = ""
        if line.strip():
            lines.append((Path(path).name, start, line.strip()))
    if pending.strip():
        lines.append((Path(path).name, start, pending.strip()))
    return lines


def split_words(text: str) -> tuple[str, ...]:
    """Words separated by white space; a quoted word ("..." or '...') is one word."""
    words, current, quote, quoted = [], [], None, False
    for character in text:
        if quote:
            if character == quote:
                quote = None
            else:
                current.append(character)
        elif character in "\"'":
            quote, quoted = character, True
        elif character.isspace():
            if current or quoted:
                words.append("".join(current))
            current, quoted = [], False
        else:
            current.append(character)
    if quote:
        raise DeckError(f"unclosed quote in {text!r}")
    if current or quoted:
        words.append("".join(current))
    return tuple(words)


_REFERENCE = re.compile(r"\$(?:\{(?P<braced>[^}]*)\}|\((?P<formula>[^)]*(?:\([^)]*\)[^)]*)*)\)"
                        r"|(?P<letter>[A-Za-z0-9_]))")

#: variable styles whose first value is taken (loops are not followed)
LIST_STYLES = ("index", "loop", "world", "universe", "uloop")


@dataclass
class Variable:
    name: str
    style: str
    value: str          # the formula (equal), the first value (index, ...), the text (string)
    line: int


class Variables:
    """The variables of a deck as the commands define them, and their substitution."""

    def __init__(self, thermo: dict[str, float]):
        self.defined: dict[str, Variable] = {}
        self.thermo = thermo     # step, dt, time, elapsed: kept current by the converter

    def define(self, command: Command) -> tuple[str, str] | None:
        """Handle ``variable NAME STYLE ...``; returns a note (its text and kind) when it
        cannot be evaluated or only its first value is used."""
        words = command.words
        if len(words) < 3:
            raise DeckError(f"{command.where}: variable needs a name and a style: "
                            f"{command.text!r}")
        name, style = words[1], words[2]
        if style == "delete":
            self.defined.pop(name, None)
            return None
        values = words[3:]
        if style in ("equal", "string", "internal") and not values:
            raise DeckError(f"{command.where}: variable {name} {style} needs a value")
        if style in ("index", "world", "universe", "uloop"):
            value = values[0] if values else ""
        elif style == "loop":
            value = "1"          # (the first value of loop N)
        elif style in ("equal", "string", "internal"):
            value = " ".join(values)
        else:
            value = " ".join(values)
        if name in self.defined and style in LIST_STYLES:
            return None   # LAMMPS: an index-style variable that exists is not redefined
        self.defined[name] = Variable(name, style, value, command.line)
        if style not in ("equal", "string", "internal") + LIST_STYLES:
            return (f"variable style {style!r} is not evaluated (only equal, string and the "
                    "first value of index/loop/world/universe)", "untranslated")
        if style in LIST_STYLES and len(values) > 1:
            return (f"variable {name} {style} has {len(values)} values: the first, "
                    f"{values[0]!r}, is used (next/jump loops are not followed)",
                    "approximated")
        return None

    def value(self, name: str, where: str) -> str:
        """The text a reference ``${name}`` turns into."""
        variable = self.defined.get(name)
        if variable is None:
            raise DeckError(f"{where}: variable {name!r} is not defined (defined: "
                            f"{sorted(self.defined)})")
        if variable.style in ("equal", "internal"):
            return _number_text(self.number(name, where))
        if variable.style in ("string",) + LIST_STYLES:
            return variable.value
        raise DeckError(f"{where}: variable {name!r} of style {variable.style!r} cannot be "
                        "evaluated by fragdem convert")

    def number(self, name: str, where: str) -> float:
        """The value of variable ``name`` as a number."""
        variable = self.defined.get(name)
        if variable is None:
            raise DeckError(f"{where}: variable {name!r} is not defined (defined: "
                            f"{sorted(self.defined)})")
        if variable.style in ("equal", "internal"):
            try:
                return evaluate(variable.value, lambda token: self._lookup(token, where))
            except ExpressionError as error:
                raise DeckError(f"{where}: variable {name}: {error}") from None
        try:
            return float(variable.value)
        except ValueError:
            raise DeckError(f"{where}: variable {name} = {variable.value!r} is not a number") \
                from None

    def _lookup(self, token: str, where: str) -> float:
        if token.startswith("v_"):
            return self.number(token[2:], where)
        return float(self.thermo[token])

    def formula(self, text: str, where: str) -> float:
        try:
            return evaluate(text, lambda token: self._lookup(token, where))
        except ExpressionError as error:
            raise DeckError(f"{where}: {error}") from None

    def substitute(self, text: str, where: str) -> str:
        """``text`` with ``${name}``, ``$x`` and ``$(formula)`` replaced (outside single
        quotes, as LAMMPS does)."""
        if "$" not in text:
            return text

        def replace(match):
            if match.group("formula") is not None:
                return _number_text(self.formula(match.group("formula"), where))
            return self.value(match.group("braced") or match.group("letter"), where)
        # not inside single or double quotes: LIGGGHTS 3.8 leaves `variable s string
        # "${undefined}"` alone (measured), so that fix print can evaluate its text later
        parts = re.split(r"""('[^']*'|"[^"]*")""", text)
        return "".join(part if part[:1] in ("'", '"') else _REFERENCE.sub(replace, part)
                       for part in parts)


def _number_text(value: float) -> str:
    """A number as LAMMPS prints an equal-style value (an integer without a decimal point)."""
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(value)
